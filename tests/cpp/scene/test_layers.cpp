// The layer interface: the registry the build generates, parameters by name, traits, named
// counters keyed by layer, custom layers feeding undo and the watchers, and plug-ins.
#include "SceneFixtures.h"

#include "vdbclay/mesh/IncrementalMesher.h"
#include "vdbclay/scene/LayerRegistry.h"

#include <cstdio>
#include <fstream>

namespace vdbclay::testing {
namespace {

using openvdb::Coord;
using openvdb::Vec3d;

// The paper's three layers come first, in its order; a layer added to the build's list comes
// after them, and these tests need no change for it.
const std::vector<std::string> kPaper{"large_scale_displacement", "mass_conservation", "surface_tension"};
const std::vector<std::string> kBuiltins = builtinLayerNames();

TEST(LayerRegistry, TheBuildListsThePapersThreeLayersFirstAndTheSceneRunsTheList)
{
    ASSERT_GE(kBuiltins.size(), 3u);
    EXPECT_EQ(std::vector<std::string>(kBuiltins.begin(), kBuiltins.begin() + 3), kPaper);
    Clay clay;
    Scene scene(clay);
    EXPECT_EQ(scene.layerNames(), kBuiltins);
    for (const std::string& name : kBuiltins) EXPECT_EQ(createBuiltinLayer(name)->name(), name);
}

TEST(LayerRegistry, AnUnknownNameIsRefusedNamingTheKnownOnes)
{
    try {
        createBuiltinLayer("gravity");
        FAIL() << "no error";
    } catch (const InvalidArgument& e) {
        EXPECT_NE(std::string(e.what()).find("mass_conservation"), std::string::npos) << e.what();
    }
}

TEST(LayerParams, EveryBuiltinParameterReadsItsDefaultAndAcceptsIt)
{
    std::size_t count = 0;
    for (const std::string& name : kPaper) {
        auto layer = createBuiltinLayer(name);
        for (const ParamSpec& spec : layer->parameters()) {
            EXPECT_EQ(layer->param(spec.name), spec.defaultValue) << name << "." << spec.name;
            EXPECT_FALSE(spec.doc.empty()) << name << "." << spec.name;
            layer->setParam(spec.name, spec.defaultValue);
            ++count;
        }
    }
    EXPECT_EQ(count, 22u); // 9 + 7 + 6
}

TEST(LayerParams, ASetValueReadsBackAndABadOneIsRefusedWithItsRangeLeavingTheValue)
{
    auto large = createBuiltinLayer("large_scale_displacement");
    large->setParam("fluidity", 0.25);
    EXPECT_EQ(std::get<double>(large->param("fluidity")), 0.25);
    try {
        large->setParam("fluidity", 1.5);
        FAIL() << "no error";
    } catch (const InvalidArgument& e) {
        EXPECT_NE(std::string(e.what()).find("[0, 1]"), std::string::npos) << e.what();
    }
    EXPECT_EQ(std::get<double>(large->param("fluidity")), 0.25);
    EXPECT_THROW(large->setParam("fluidity", std::string("dry")), InvalidArgument);
    EXPECT_THROW(large->setParam("reach", 0.0), InvalidArgument); // (0, inf]
    large->setParam("reach", std::numeric_limits<double>::infinity());
    large->setParam("splat", std::string("point"));
    EXPECT_EQ(std::get<std::string>(large->param("splat")), "point");
    EXPECT_THROW(large->setParam("splat", std::string("spray")), InvalidArgument);
    EXPECT_THROW(large->setParam("no_such_parameter", 1.0), InvalidArgument);

    auto mass = createBuiltinLayer("mass_conservation");
    mass->setParam("route_radius", 8.0); // an integral number is a whole number
    EXPECT_EQ(std::get<std::int64_t>(mass->param("route_radius")), 8);
    EXPECT_THROW(mass->setParam("route_radius", 2.5), InvalidArgument);
    EXPECT_THROW(mass->setParam("route_radius", std::int64_t(65)), InvalidArgument);
    EXPECT_EQ(std::get<std::int64_t>(mass->param("route_radius")), 8);
    EXPECT_THROW(mass->setParam("over_move", 1.0), InvalidArgument); // a flag is true or false
}

TEST(LayerParams, ASettingChangesTheStep)
{
    // Fluid clay (fluidity 0) does not carry the tool's motion into the clay beyond it.
    auto run = [](double fluidity) {
        Clay clay;
        clay.addBox(Vec3d(-6.5), Vec3d(6.5));
        Scene scene(clay);
        setLayerParam(scene, "large_scale_displacement", "fluidity", fluidity);
        const ToolId finger = scene.addTool(Tool::sphere(3.0, 1.0), at(0, 0, 10));
        for (int i = 1; i <= 12; ++i) scene.moveTool(finger, at(0, 0, 10 - 0.5 * i));
        return centroid(clay, Coord(-12), Coord(12)).z();
    };
    const double dry = run(1.0), fluid = run(0.0);
    std::cout << "[ figures  ] centroid z after the press: dry " << dry << ", fluid " << fluid << "\n";
    EXPECT_LT(dry, fluid - 0.5) << "dry clay moves down with the tool as a whole";
}

TEST(StepStatistics, CountersAreKeyedByLayerName)
{
    Clay clay;
    clay.addBox(Vec3d(-8.5), Vec3d(8.5));
    Scene scene(clay);
    scene.fixBox(Vec3d(-9.0), Vec3d(9.0, 9.0, -8.0)); // held at the bottom: the press deforms it
    const ToolId finger = scene.addTool(Tool::sphere(3.0, 1.0), at(0, 0, 11.6));
    StepStats s;
    for (int i = 1; i <= 8; ++i) s = scene.moveTool(finger, at(0, 0, 11.6 - 0.5 * i));
    ASSERT_EQ(s.layers.size(), kBuiltins.size());
    for (std::size_t i = 0; i < s.layers.size(); ++i) EXPECT_EQ(s.layers[i].name, kBuiltins[i]);
    const LayerStepStats* mass = s.layer("mass_conservation");
    ASSERT_NE(mass, nullptr);
    EXPECT_GT(mass->report.value("relax_iterations"), 0.0);
    EXPECT_EQ(s.counter("relax_iterations"), mass->report.value("relax_iterations"));
    double touched = 0.0;
    for (const LayerStepStats& l : s.layers) touched += l.report.value("cells_touched");
    EXPECT_EQ(s.counter("cells_touched"), touched);
    EXPECT_GT(touched, 0.0);
    EXPECT_EQ(s.layer("no_such_layer"), nullptr);
    // Layer 1's profile: its stages' times are parts of the layer's time.
    const LayerStepStats* large = s.layer("large_scale_displacement");
    ASSERT_NE(large, nullptr);
    double stages = 0.0;
    for (const char* stage : {"ms_attach", "ms_propagate", "ms_displace", "ms_splat", "ms_write"}) {
        EXPECT_GE(large->report.value(stage), 0.0) << stage;
        stages += large->report.value(stage);
    }
    EXPECT_GT(stages, 0.0);
    EXPECT_LE(stages, large->milliseconds * 1.0001);
}

/// Fills a box of 2^3 empty cells; declares whether it reports those cells.
class AddToBoxLayer final : public Layer {
public:
    AddToBoxLayer(bool reports, std::string name) : mReports(reports), mName(std::move(name)) {}
    std::string name() const override { return mName; }
    LayerTraits traits() const override { return {mReports, false}; }
    void apply(LayerContext& c) override
    {
        auto acc = c.density.getAccessor();
        for (int x = 20; x < 22; ++x)
            for (int y = 0; y < 2; ++y)
                for (int z = 0; z < 2; ++z) {
                    acc.setValueOn(Coord(x, y, z), acc.getValue(Coord(x, y, z)) + 1.0f);
                    if (mReports) c.changed.emplace_back(x, y, z);
                }
        c.report.count("boxes", 1.0);
    }

private:
    bool mReports;
    std::string mName;
};

TEST(CustomLayer, ItsChangesFeedUndoAndTheMesherWhetherItReportsThemOrNot)
{
    for (const bool reports : {true, false}) {
        SCOPED_TRACE(reports ? "reports its cells" : "reports nothing");
        Clay clay;
        clay.addSphere(Vec3d(0.0), 5.0);
        Scene scene(clay);
        IncrementalMesher mesher(clay);
        const double sphereVolume = enclosedVolume(mesher.update());
        const auto before = clay.grid().deepCopy();
        const double mass = clay.mass();
        scene.addLayer(std::make_unique<AddToBoxLayer>(reports, "add_to_box"));
        const StepStats s = scene.step();
        EXPECT_EQ(s.counter("boxes"), 1.0);
        EXPECT_NEAR(clay.mass() - mass, 8.0, 1e-6);
        // The mesher re-meshes what the step changed: the new box is in its mesh.
        const TriangleMesh incremental = mesher.update(), full = clay.mesh();
        EXPECT_EQ(incremental.triangles.size(), full.triangles.size());
        EXPECT_NEAR(enclosedVolume(incremental), enclosedVolume(full), 1e-9 * enclosedVolume(full));
        EXPECT_GT(enclosedVolume(full), sphereVolume + 1.0) << "the block is in the mesh";
        ASSERT_TRUE(scene.undo());
        expectSameDensity(clay.grid(), *before);
    }
}

/// Adds 0.005 to every cell denser than 0.5 (within the threshold: no later layer moves them, so
/// the step's mass and undo know them from this layer's report alone) and reports what it
/// changed: as cells, or, when `listsBlocks` and the scene says the cells are too many to list,
/// as the leaf blocks holding them.
class SwellLayer final : public Layer {
public:
    explicit SwellLayer(bool listsBlocks) : mListsBlocks(listsBlocks) {}
    std::string name() const override { return "swell"; }
    LayerTraits traits() const override { return {true, false}; }
    void apply(LayerContext& c) override
    {
        std::vector<Coord> cells, blocks;
        for (auto leaf = c.density.tree().beginLeaf(); leaf; ++leaf) {
            const std::size_t before = cells.size();
            for (auto v = leaf->beginValueOn(); v; ++v)
                if (*v > 0.5f) {
                    v.setValue(*v + 0.005f);
                    cells.push_back(v.getCoord());
                }
            if (cells.size() > before) blocks.push_back(leaf->origin());
        }
        lastCells = cells.size();
        if (mListsBlocks && c.changedBlocks && c.tooManyCellsToList && c.tooManyCellsToList(cells.size())) {
            c.changedBlocks->insert(c.changedBlocks->end(), blocks.begin(), blocks.end());
            ++blockLists;
        } else {
            c.changed.insert(c.changed.end(), cells.begin(), cells.end());
        }
    }
    int blockLists = 0;
    std::size_t lastCells = 0;

private:
    bool mListsBlocks;
};

TEST(CustomLayer, ListingItsBlocksInsteadOfTooManyCellsLeavesTheStepsAndTheirUndoAsListingTheCells)
{
    // Two scenes alike but for how the first layer reports: the clay after each step, the
    // steps' mass, and undoing them all must agree bit for bit.
    Clay cellsClay, blocksClay;
    for (Clay* c : {&cellsClay, &blocksClay}) c->addSphere(Vec3d(0.0), 12.0);
    const auto start = cellsClay.grid().deepCopy();
    Scene cells(cellsClay), blocks(blocksClay);
    cells.addLayer(std::make_unique<SwellLayer>(false), 0);
    auto swell = std::make_unique<SwellLayer>(true);
    SwellLayer* swelling = swell.get();
    blocks.addLayer(std::move(swell), 0);
    for (int step = 0; step < 4; ++step) {
        const double massBefore = cellsClay.mass();
        const StepStats a = cells.step(), b = blocks.step();
        EXPECT_EQ(a.massAfter, b.massAfter) << step;
        EXPECT_NEAR(b.massAfter - massBefore, 0.005 * double(swelling->lastCells), 1e-3) << step;
        expectSameDensity(blocksClay.grid(), cellsClay.grid());
    }
    // Every step changed more cells (those of a ball of radius 12) than the scene keeps a record
    // of for this clay (16 a leaf and 4096 more), so every step's list went as blocks.
    EXPECT_EQ(swelling->blockLists, 4);
    for (int step = 0; step < 4; ++step) {
        ASSERT_TRUE(cells.undo());
        ASSERT_TRUE(blocks.undo());
    }
    expectSameDensity(blocksClay.grid(), *start);
    expectSameDensity(cellsClay.grid(), *start);
}

TEST(CustomLayer, ANameAlreadyInThePipelineIsRefusedAndThePipelineKept)
{
    Clay clay;
    Scene scene(clay);
    EXPECT_THROW(scene.addLayer(std::make_unique<AddToBoxLayer>(true, "surface_tension")), InvalidArgument);
    EXPECT_THROW(scene.addLayer(std::make_unique<AddToBoxLayer>(true, "")), InvalidArgument);
    EXPECT_EQ(scene.layerNames(), kBuiltins);
    scene.removeLayer(scene.layerIndex("surface_tension"));
    scene.addLayer("surface_tension", 0);
    EXPECT_EQ(scene.layerNames()[0], "surface_tension");
}

TEST(LayerPlugin, ALoadedLayerRunsAndItsParametersAreSetByName)
{
    Clay clay;
    clay.addSphere(Vec3d(0.0), 5.0);
    const double mass = clay.mass();
    Scene scene(clay);
    scene.loadLayer(VDBCLAY_TEST_PLUGIN_0, 0);
    ASSERT_EQ(scene.layerNames()[0], "scale_from_plugin");
    Layer& plugin = scene.layer(0);
    plugin.setParam("factor", 0.5);
    EXPECT_THROW(plugin.setParam("factor", 3.0), InvalidArgument);
    for (const std::string& name : kBuiltins) scene.setLayerEnabled(scene.layerIndex(name), false);
    const StepStats s = scene.step();
    EXPECT_EQ(s.counter("scaled"), 1.0);
    EXPECT_NEAR(clay.mass(), 0.5 * mass, 1e-6 * mass);
    scene.removeLayer(0); // unloads the library once the layer is gone
    EXPECT_EQ(scene.layerNames(), kBuiltins);
}

TEST(LayerPlugin, AMissingFileAWrongVersionAndNoEntryPointAreRefusedLeavingTheScene)
{
    Clay clay;
    Scene scene(clay);
    const std::string missing = ::testing::TempDir() + "no_such_layer.so";
    std::remove(missing.c_str());
    EXPECT_THROW(scene.loadLayer(missing), IoError);
    const std::string notALibrary = ::testing::TempDir() + "not_a_library.so";
    std::ofstream(notALibrary) << "not an ELF file";
    EXPECT_THROW(scene.loadLayer(notALibrary), IoError);
    try {
        scene.loadLayer(VDBCLAY_TEST_PLUGIN_1);
        FAIL() << "no error";
    } catch (const InvalidArgument& e) {
        EXPECT_NE(std::string(e.what()).find("version 999"), std::string::npos) << e.what();
    }
    try {
        scene.loadLayer(VDBCLAY_TEST_PLUGIN_2);
        FAIL() << "no error";
    } catch (const InvalidArgument& e) {
        EXPECT_NE(std::string(e.what()).find("VDBCLAY_LAYER_PLUGIN"), std::string::npos) << e.what();
    }
    EXPECT_EQ(scene.layerNames(), kBuiltins);
}

} // namespace
} // namespace vdbclay::testing
