// The memory budget of the operations that grow besides sculpting: a step's snapshot, the three
// layers' working memory, fixed boxes, tool rasterisation, pictures and a saved level set. Each is checked from the
// operation's bounds before allocating, refused with BudgetExceeded naming the budget, and leaves
// the clay, its history, the tools and the scene as they were.
#include "Fixtures.h"

#include "vdbclay/core/Errors.h"
#include "vdbclay/core/MemoryBudget.h"
#include "vdbclay/layers/mass_conservation/MassConservation.h"
#include "vdbclay/layers/surface_tension/SurfaceTension.h"
#include "vdbclay/scene/Scene.h"
#include "vdbclay/tools/Tool.h"
#include "vdbclay/view/Render.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <cmath>
#include <cstdio>
#include <functional>
#include <string>

using namespace vdbclay;
using namespace vdbclay::testing;
using openvdb::Coord;
using openvdb::Vec3d;

namespace {

Pose at(double x, double y, double z)
{
    Pose p;
    p.translation = Vec3d(x, y, z);
    return p;
}

/// Sets the budget for the test's scope.
class BudgetOf {
public:
    explicit BudgetOf(std::size_t bytes) : mPrevious(memoryBudget()) { setMemoryBudget(bytes); }
    ~BudgetOf() { setMemoryBudget(mPrevious); }

private:
    std::size_t mPrevious;
};

/// Expects `call` to throw BudgetExceeded whose message names `what` and the budget in bytes.
void expectRefused(const std::function<void()>& call, const std::string& what)
{
    try {
        call();
        ADD_FAILURE() << what << ": went through";
    } catch (const BudgetExceeded& e) {
        const std::string message = e.what();
        EXPECT_NE(message.find(what), std::string::npos) << message;
        EXPECT_NE(message.find("above the memory budget of " + std::to_string(memoryBudget()) + " bytes"),
                  std::string::npos)
            << message;
    }
}

/// A block on which a finger rests: the scene a press starts from.
struct Press {
    Clay clay;
    Scene scene;
    ToolId finger;

    explicit Press(double half) : clay(1.0), scene(clay)
    {
        clay.addBox(Vec3d(-half), Vec3d(half));
        finger = scene.addTool(Tool::sphere(3.0, 1.0), at(0, 0, half + 5.0));
    }
};

/// A block of 25^3 cells of clay with a cube of 5^3 cells of excess (density 3) at its centre.
openvdb::FloatGrid::Ptr blockWithExcess()
{
    Clay clay(1.0);
    clay.addBox(Vec3d(-12.0), Vec3d(12.0));
    openvdb::FloatGrid::Ptr grid = clay.grid().deepCopy();
    for (int x = -2; x <= 2; ++x)
        for (int y = -2; y <= 2; ++y)
            for (int z = -2; z <= 2; ++z) grid->tree().setValueOn(Coord(x, y, z), 3.0f);
    return grid;
}

/// A faint haze, one tile of 128^3 cells at density 0.1 (what a file or a dense array can hold),
/// and a ball of clay in its face that the faint cells beside it give to.
Clay hazeAroundABall()
{
    auto haze = openvdb::FloatGrid::create(0.0f);
    haze->tree().addTile(2, Coord(0), 0.1f, true);
    Clay clay = Clay::fromGrid(haze);
    clay.addSphere(Vec3d(0.0, 64.0, 64.0), 8.0);
    return clay;
}

/// Surface tension searching one cell around each faint cell: the haze's 2 M cells are scanned in
/// a fraction of a second (they search 8 cells around by default: 40 s here).
SurfaceTensionParams nearSearch()
{
    SurfaceTensionParams params;
    params.searchRadius = 1;
    return params;
}

/// A ball of clay with a tile of faint haze beside it, which gathers on it, and crumbs around it:
/// 60 lone cells of clay 2.5 cells off its surface, which surface tension gives back to it.
openvdb::FloatGrid::Ptr ballWithCrumbs()
{
    openvdb::FloatGrid::Ptr grid = makeSphere(10.0).grid().deepCopy();
    grid->tree().addTile(1, Coord(16, 0, 0), 0.1f, true);
    const int crumbs = 60;
    for (int i = 0; i < crumbs; ++i) { // a spiral over the sphere of radius 13, about 6 cells apart
        const double z = 1.0 - (2.0 * i + 1.0) / crumbs, r = std::sqrt(1.0 - z * z), phi = 2.39996323 * i;
        const Vec3d p = 13.0 * Vec3d(r * std::cos(phi), r * std::sin(phi), z);
        grid->tree().setValueOn(Coord(int(std::lround(p.x())), int(std::lround(p.y())), int(std::lround(p.z()))), 1.0f);
    }
    return grid;
}

/// The smallest budget within which `call` goes through on a copy of `grid`, found by bisection
/// from a budget that refuses it (`low`) and one that does not (`high`). Below the budget that
/// refuses it, a call makes the same checks whatever the budget, so it goes through exactly from
/// the largest of them up: one byte less is refused by that check, at that point of the work.
std::size_t smallestBudgetFor(const openvdb::FloatGrid& grid, const std::function<void(openvdb::FloatGrid&)>& call,
                              std::size_t low, std::size_t high)
{
    const auto fits = [&](std::size_t bytes) {
        BudgetOf budget(bytes);
        const openvdb::FloatGrid::Ptr copy = grid.deepCopy();
        try {
            call(*copy);
            return true;
        } catch (const BudgetExceeded&) {
            return false;
        }
    };
    EXPECT_FALSE(fits(low));
    EXPECT_TRUE(fits(high));
    while (high - low > 1) {
        const std::size_t middle = low + (high - low) / 2;
        (fits(middle) ? high : low) = middle;
    }
    return high;
}

/// Expects `call` on `grid` to be refused one byte below its smallest budget, naming `what`,
/// with `grid` then the same tree bit for bit, and to go through within it, giving `grid` bit
/// for bit what it gives without a budget. Returns that budget less what is held (2 x the clay).
double expectRefusedJustBelowItsNeed(openvdb::FloatGrid& grid, const std::function<void(openvdb::FloatGrid&)>& call,
                                     const std::string& what)
{
    const openvdb::FloatGrid::Ptr before = grid.deepCopy(), unbudgeted = grid.deepCopy();
    call(*unbudgeted);
    const std::size_t held = 2 * grid.tree().memUsage();
    const std::size_t need = smallestBudgetFor(grid, call, held, held + (std::size_t(256) << 20));
    {
        BudgetOf budget(need - 1);
        expectRefused([&] { call(grid); }, what);
    }
    expectIdentical(grid, *before);
    BudgetOf budget(need);
    call(grid);
    expectIdentical(grid, *unbudgeted);
    return double(need - held);
}

double massOf(const openvdb::FloatGrid& grid)
{
    double mass = 0.0;
    for (auto it = grid.cbeginValueOn(); it; ++it) mass += double(*it) * double(it.getVoxelCount());
    return mass;
}

} // namespace

TEST(MemoryBudgets, AStepWhoseSnapshotWouldPassTheBudgetIsRefusedAndChangesNothing)
{
    Press press(40.0);
    const auto before = press.clay.grid().deepCopy();
    const std::size_t undo = press.clay.history().undoDepth();
    {
        // Below the clay's memory twice over: the snapshot (a copy of the tree) cannot fit.
        BudgetOf budget(std::size_t(1.5 * double(press.clay.memoryBytes())));
        expectRefused([&] { press.scene.moveTool(press.finger, at(0, 0, 42.5)); }, "this step's snapshot of the clay");
    }
    expectSameDensity(press.clay.grid(), *before);
    EXPECT_EQ(press.clay.history().undoDepth(), undo);
    EXPECT_EQ(press.scene.pose(press.finger).translation, Vec3d(0, 0, 45.0));
    EXPECT_TRUE(press.scene.moveTool(press.finger, at(0, 0, 42.5)).contact); // within the budget it steps
}

TEST(MemoryBudgets, LayerOnesWorkingFieldsAreCheckedBeforeTheyAreMadeAndTheStepRollsBack)
{
    Press press(40.0); // 81^3 cells, mostly tiles: the tree is small, the fields follow the cells
    // Layer 2 on the tree: its dense window (16 MB for this press) is checked on its own below.
    press.scene.layer(press.scene.layerIndex("mass_conservation")).setParam("window_cells", 0.0);
    const auto before = press.clay.grid().deepCopy();
    const std::size_t undo = press.clay.history().undoDepth();
    const double cells = double(press.clay.activeVoxelCount());
    {
        // Room for the snapshot, not for two sources' fields over every cell (44 bytes a cell).
        BudgetOf budget(std::size_t(4.0 * double(press.clay.memoryBytes()) + 10.0 * cells));
        expectRefused([&] { press.scene.moveTool(press.finger, at(0, 0, 42.5)); }, "layer 1's working fields");
    }
    expectSameDensity(press.clay.grid(), *before);
    EXPECT_EQ(press.clay.history().undoDepth(), undo);
    EXPECT_EQ(press.scene.pose(press.finger).translation, Vec3d(0, 0, 45.0));
    // A finite reach bounds the fields by the cells near the finger: the same budget suffices.
    BudgetOf budget(std::size_t(4.0 * double(press.clay.memoryBytes()) + 10.0 * cells));
    press.scene.layer(press.scene.layerIndex("large_scale_displacement")).setParam("reach", 6.0);
    EXPECT_TRUE(press.scene.moveTool(press.finger, at(0, 0, 42.5)).contact);
    EXPECT_EQ(press.clay.history().undoDepth(), undo + 1);
}

TEST(MemoryBudgets, AFixedBoxBeyondTheBudgetIsRefusedAndTheSceneStepsAsWithoutIt)
{
    Press press(10.0), twin(10.0);
    {
        BudgetOf budget(std::size_t(64) << 20);
        // Its faces alone would take about 4e14 leaves.
        expectRefused([&] { press.scene.fixBox(Vec3d(-1e8), Vec3d(1e8)); }, "fixing this box of cells");
    }
    const StepStats a = press.scene.moveTool(press.finger, at(0, 0, 12.5));
    const StepStats b = twin.scene.moveTool(twin.finger, at(0, 0, 12.5));
    EXPECT_TRUE(a.contact);
    expectSameDensity(press.clay.grid(), twin.clay.grid()); // no cell was fixed
    EXPECT_EQ(a.substeps, b.substeps);
    EXPECT_NO_THROW(press.scene.fixBox(Vec3d(-100.0), Vec3d(100.0))); // a box of 200^3 cells fits
}

TEST(MemoryBudgets, ToolsAreRasterisedOnlyWithinTheBudget)
{
    BudgetOf budget(std::size_t(64) << 20);
    // 200^3 cells of dense fields (16.6 bytes a cell: 133 MB) do not fit 64 MiB; 100^3 do.
    expectRefused([] { Tool::sphere(100.0, 1.0); }, "rasterising this tool");
    expectRefused([] { Tool::box(Vec3d(0.0), Vec3d(300.0, 300.0, 100.0), 1.0); }, "rasterising this tool");
    expectRefused([] { Tool::capsule(Vec3d(-1e6, 0, 0), Vec3d(1e6, 0, 0), 10.0, 1.0); }, "rasterising this tool");
    expectRefused([] { Tool::fromMesh(makeBoxMesh(openvdb::Vec3s(0.0f), openvdb::Vec3s(250.0f)), 1.0); },
                  "rasterising this");
    EXPECT_NO_THROW(Tool::sphere(48.0, 1.0));
}

TEST(MemoryBudgets, PicturesAndTurntablesAreCheckedBeforeAnyFrameIsDrawn)
{
    const Clay clay = makeSphere(6.0);
    const TriangleMesh mesh = clay.mesh();
    Camera camera;
    camera.position = Vec3d(0, -40, 10);
    RenderSettings settings;
    settings.width = 2000;
    settings.height = 2000;
    BudgetOf budget(std::size_t(256) << 20);
    // 3600 frames of 2000 x 2000 keep 11 bytes a pixel: 158 GB.
    expectRefused([&] { turntable(mesh, camera, 3600, settings); }, "drawing these turntable frames");
    settings.supersample = 4; // 64 M samples of 28 bytes
    expectRefused([&] { renderMesh(mesh, camera, settings); }, "drawing this picture");
    expectRefused([&] { renderClay(clay, camera, settings); }, "drawing this picture");
    settings.width = settings.height = 64;
    EXPECT_EQ(turntable(mesh, camera, 3, settings).size(), 3u);
}

TEST(MemoryBudgets, LayerTwosDenseWindowIsCheckedBeforeItIsMade)
{
    const openvdb::FloatGrid::Ptr grid = blockWithExcess();
    const openvdb::FloatGrid::Ptr before = grid->deepCopy();
    // Held: the clay and a step's snapshot of it. The first window, the excess and a margin of 6
    // cells (17^3 cells of 14 bytes: 69 KB), does not fit 16 KB more.
    const std::size_t held = 2 * grid->tree().memUsage();
    // Without routes: their search (on the trees here, 2 MB of internal nodes around the origin)
    // is charged on its own (LayerTwosRouteSearchIsChargedAsItGrows).
    MassConservationParams params;
    params.routeRadius = 0;
    {
        BudgetOf budget(held + (16 << 10));
        expectRefused([&] { conserveMass(*grid, nullptr, nullptr, params); }, "layer 2's dense window");
        expectSameDensity(*grid, *before);
        // On the tree (no window) neither: its flags' internal nodes around the origin take 2 MB.
        MassConservationParams onTree = params;
        onTree.windowCells = 0;
        expectRefused([&] { conserveMass(*grid, nullptr, nullptr, onTree); }, "layer 2's relaxation on the tree");
        expectSameDensity(*grid, *before);
        // Within the budget, the window gives the same cells bit for bit as the tree.
        setMemoryBudget(held + (64 << 20));
        const openvdb::FloatGrid::Ptr treeResult = grid->deepCopy();
        EXPECT_TRUE(conserveMass(*treeResult, nullptr, nullptr, onTree).converged);
        const MassConservationStats stats = conserveMass(*grid, nullptr, nullptr, params);
        EXPECT_TRUE(stats.converged);
        EXPECT_GT(stats.cellsTouched, 125u);
        expectSameDensity(*grid, *treeResult);
    }
    EXPECT_NEAR(massOf(*grid), massOf(*before), 1e-3);
}

TEST(MemoryBudgets, ARefusedWindowRollsTheStepBack)
{
    Press press(20.0);
    press.scene.setLayerEnabled(press.scene.layerIndex("large_scale_displacement"), false);
    // Without routes, whose search is charged on its own.
    press.scene.layer(press.scene.layerIndex("mass_conservation")).setParam("route_radius", 0.0);
    const std::size_t undoBudget = press.clay.history().budgetBytes();
    press.clay.setUndoBudgetBytes(0); // the block's edit forgotten: the budget below is the clay's alone
    press.clay.setUndoBudgetBytes(undoBudget);
    const auto before = press.clay.grid().deepCopy();
    const std::size_t undo = press.clay.history().undoDepth();
    const std::size_t clay = press.clay.memoryBytes(), history = press.clay.history().memoryBytes();
    EXPECT_EQ(history, 0u);
    {
        // Room for the step's snapshot (the clay again) and 16 KB: not for the window around the
        // excess under the finger (13^3 cells at least, 23 bytes each: 50 KB).
        BudgetOf budget(2 * clay + history + (16 << 10));
        expectRefused([&] { press.scene.moveTool(press.finger, at(0, 0, 22.5)); }, "layer 2's dense window");
    }
    expectSameDensity(press.clay.grid(), *before);
    EXPECT_EQ(press.clay.history().undoDepth(), undo);
    EXPECT_EQ(press.scene.pose(press.finger).translation, Vec3d(0, 0, 25.0));
    BudgetOf budget(2 * clay + history + (64 << 20));
    EXPECT_TRUE(press.scene.moveTool(press.finger, at(0, 0, 22.5)).contact);
    EXPECT_EQ(press.clay.history().undoDepth(), undo + 1);
}

TEST(MemoryBudgets, LayerThreesScratchIsCheckedBeforeFaintTilesAreSplit)
{
    const openvdb::FloatGrid::Ptr grid = hazeAroundABall().grid().deepCopy();
    const openvdb::FloatGrid::Ptr before = grid->deepCopy();
    const openvdb::Index64 leaves = grid->tree().leafCount();
    // Split, what is left of the haze's tile is 4000 leaves and more (2.1 KB each: 8.4 MB).
    const std::size_t held = 2 * grid->tree().memUsage();
    const SurfaceTensionParams params = nearSearch();
    {
        BudgetOf budget(held + (1 << 20));
        expectRefused([&] { applySurfaceTension(*grid, nullptr, params); }, "layer 3's scratch");
    }
    expectSameDensity(*grid, *before);
    EXPECT_EQ(grid->tree().leafCount(), leaves); // no tile was split
    BudgetOf budget(held + (64 << 20));
    const SurfaceTensionStats stats = applySurfaceTension(*grid, nullptr, params);
    EXPECT_GT(stats.cellsMoved, 100u); // the haze around the ball gathers on it
    EXPECT_NEAR(massOf(*grid), massOf(*before), 1e-2);
}

TEST(MemoryBudgets, ARefusedScratchRollsTheStepBack)
{
    Clay clay = hazeAroundABall();
    clay.setUndoBudgetBytes(0); // the ball's edit forgotten: the budget below is the clay's alone
    clay.setUndoBudgetBytes(std::size_t(1) << 30);
    Scene scene(clay);
    scene.layer(scene.layerIndex("surface_tension")).setParam("search_radius", 1.0);
    // Layer 3 alone: layer 1's fields under the paper's rule would cover the haze's 2 M cells.
    scene.setLayerEnabled(scene.layerIndex("large_scale_displacement"), false);
    scene.setLayerEnabled(scene.layerIndex("mass_conservation"), false);
    const auto before = clay.grid().deepCopy();
    const std::size_t undo = clay.history().undoDepth();
    const std::size_t bytes = clay.memoryBytes(), history = clay.history().memoryBytes();
    {
        // The snapshot fits; the haze's leaves (8.4 MB) do not.
        BudgetOf budget(2 * bytes + history + (1 << 20));
        expectRefused([&] { scene.step(); }, "layer 3's scratch");
    }
    expectSameDensity(clay.grid(), *before);
    EXPECT_EQ(clay.history().undoDepth(), undo);
    BudgetOf budget(2 * bytes + history + (64 << 20));
    EXPECT_GT(scene.step().counter("cells_touched"), 100.0);
}

TEST(MemoryBudgets, ALevelSetIsWrittenOnlyWithinTheBudget)
{
    const Clay clay = makeSphere(24.0);
    const auto before = clay.grid().deepCopy();
    const std::filesystem::path path = std::filesystem::path(::testing::TempDir()) / "budget_level_set.vdb";
    std::filesystem::remove(path);
    {
        // The negated copy alone is the clay's size again.
        BudgetOf budget(std::size_t(1.5 * double(clay.memoryBytes())));
        expectRefused([&] { clay.save(path.string(), /*withLevelSet=*/true); }, "writing the clay's level set");
        EXPECT_FALSE(std::filesystem::exists(path)); // refused before the file was begun
        clay.save(path.string()); // the density alone writes within it
    }
    expectSameDensity(clay.grid(), *before);
    BudgetOf budget(std::size_t(256) << 20);
    clay.save(path.string(), true);
    // The level set beside the density is its surface: read back as clay, the same matter within 1 %.
    EXPECT_NEAR(Clay::load(path.string(), "surface").mass() / clay.mass(), 1.0, 0.01);
    std::filesystem::remove(path);
}

TEST(MemoryBudgets, LayerTwosRelaxationOnTheTreeIsChargedAsItGrowsAndARefusedCallChangesNothing)
{
    const openvdb::FloatGrid::Ptr grid = blockWithExcess();
    MassConservationParams onTree;
    onTree.windowCells = 0;
    onTree.routeRadius = 0;           // the route search is charged on its own (below)
    onTree.maxIterations = 40960; // of the 810 k pops it takes: the bisection runs it 28 times
    MassConservationStats stats;
    const auto relax = [&](openvdb::FloatGrid& g) { stats = conserveMass(g, nullptr, nullptr, onTree); };
    const double need = expectRefusedJustBelowItsNeed(*grid, relax, "layer 2's relaxation on the tree");
    // The check before the first pop asks 1.5 KB (the queue of the 125 seeds); the others come
    // every 8192 pops, and the flags' internal nodes around the origin alone take 2 MB. So the
    // refused call was stopped by a check after 8192 pops or more had written cells.
    EXPECT_EQ(stats.iterations, 40960u);
    EXPECT_GT(need, 2e6);
    std::printf("[ figures  ] relaxation on the tree: %zu pops, %zu cells, needs %.0f bytes\n", stats.iterations,
                stats.cellsTouched, need);
}

TEST(MemoryBudgets, LayerTwosRouteSearchIsChargedAsItGrows)
{
    const openvdb::FloatGrid::Ptr grid = blockWithExcess();
    // Routes within 40 cells, the pops on the dense window: the search's box (87^3 cells, 6 bytes
    // each) then needs more than the window, so the smallest budget is the search's.
    MassConservationParams params;
    params.routeRadius = 40;
    MassConservationStats stats;
    const auto relax = [&](openvdb::FloatGrid& g) { stats = conserveMass(g, nullptr, nullptr, params); };
    const double need = expectRefusedJustBelowItsNeed(*grid, relax, "layer 2's routes to room");
    EXPECT_TRUE(stats.converged);
    std::printf("[ figures  ] route search and relaxation: needs %.0f bytes\n", need);
}

TEST(MemoryBudgets, LayerThreesCrumbSearchIsChargedAsItGrowsAndARefusedCallChangesNothing)
{
    const openvdb::FloatGrid::Ptr grid = ballWithCrumbs();
    const SurfaceTensionParams defaults;
    SurfaceTensionStats stats;
    const auto smooth = [&](openvdb::FloatGrid& g) { stats = applySurfaceTension(g, nullptr, defaults); };
    const double need = expectRefusedJustBelowItsNeed(*grid, smooth, "layer 3's crumb search");
    // Refused, the call had split the haze's tile, moved its faint cells and removed crumbs.
    EXPECT_EQ(stats.crumbsRemoved, 60u);
    EXPECT_GT(stats.cellsMoved, 100u);
    std::printf("[ figures  ] surface tension with 60 crumbs: needs %.0f bytes\n", need);
}
