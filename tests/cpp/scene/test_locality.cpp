// A step's layers work near the cells that changed (the moving tools, the cells the other layers
// wrote since) instead of scanning the whole clay. These tests hold that to its promise: the
// same scene stepped with every layer forced to scan the whole clay gives the same grid, bit
// for bit, step after step.
#include "SceneFixtures.h"


using namespace vdbclay;
using namespace vdbclay::testing;
using openvdb::Vec3d;

namespace {

/// A layer that changes nothing. A layer the scene does not know makes every layer of the
/// pipeline look at the whole clay (Layer.h), which is the reference here.
class Nothing final : public Layer {
public:
    std::string name() const override { return "nothing"; }
    void apply(LayerContext&) override {}
};

/// Two copies of one scene, the second with every layer scanning the whole clay.
struct Twins {
    Clay localClay, wholeClay;
    Scene local{localClay}, whole{wholeClay};

    template<typename Build>
    explicit Twins(Build&& build)
    {
        build(localClay, local);
        build(wholeClay, whole);
        whole.addLayer(std::make_unique<Nothing>());
    }
    /// Steps both and expects the same grid and the same relaxation work.
    template<typename Move>
    void stepBoth(int steps, Move&& move)
    {
        std::size_t relaxed = 0, touched = 0;
        for (int i = 0; i < steps; ++i) {
            const StepStats a = move(local, i), b = move(whole, i);
            ASSERT_EQ(a.counter("relax_iterations"), b.counter("relax_iterations")) << "step " << i;
            ASSERT_EQ(a.counter("crumbs"), b.counter("crumbs")) << "step " << i;
            relaxed += a.counter("relax_iterations");
            touched += a.counter("cells_touched");
            expectSameDensity(localClay.grid(), wholeClay.grid());
            if (::testing::Test::HasFailure()) {
                ADD_FAILURE() << "the grids part at step " << i;
                return;
            }
        }
        std::cout << "[ figures  ] " << steps << " steps, relaxation pops " << relaxed << ", cells touched " << touched
                  << "\n";
        EXPECT_GT(relaxed, 0u); // the relaxation had work to do
    }
};

/// A slab of clay far below the scene: it makes the clay large next to what a step changes,
/// so that the layers take their local paths (they scan the whole clay when the changes are
/// many for its size).
void addFarSlab(Clay& clay) { clay.addBox(Vec3d(-48.5, -48.5, -60.5), Vec3d(48.5, 48.5, -50.5)); }

void setLargeScale(Scene& scene, double fluidity, double reach)
{
    setLayerParam(scene, "large_scale_displacement", "fluidity", fluidity);
    setLayerParam(scene, "large_scale_displacement", "reach", reach);
}

/// A fluid block on a support beside the far slab, a finger (tool 1) above it; a reach of 6.
void addPressedBlock(Clay& clay, Scene& scene)
{
    setLargeScale(scene, 0.1, 6.0);
    clay.addBox(Vec3d(-31.5, -31.5, -0.5), Vec3d(31.5, 31.5, 11.5));
    addFarSlab(clay);
    scene.addTool(Tool::box(Vec3d(-40, -40, -4), Vec3d(40, 40, -0.5), 1.0), Pose{}, true);
    scene.addTool(Tool::sphere(3.0, 1.0), at(0, 0, 15.0));
}

} // namespace

TEST(SceneLocality, ALocalPressGivesTheWholeClayResult)
{
    Twins twins(addPressedBlock);
    twins.stepBoth(24, [](Scene& scene, int i) { return scene.moveTool(1, at(0.1 * i, 0, 15.0 - 0.25 * (i + 1))); });
}

TEST(SceneLocality, ATearGivesTheWholeClayResult)
{
    // Pulling a dumbbell apart makes faint cells and crumbs: surface tension writes cells that
    // the next step's relaxation must see.
    Twins twins([](Clay& clay, Scene& scene) {
        clay.addBox(Vec3d(-20.5, -3.5, -3.5), Vec3d(-6.5, 3.5, 3.5));
        clay.addBox(Vec3d(6.5, -3.5, -3.5), Vec3d(20.5, 3.5, 3.5));
        clay.addBox(Vec3d(-7.0, -1.5, -1.5), Vec3d(7.0, 1.5, 1.5));
        addFarSlab(clay);
        scene.addTool(Tool::box(Vec3d(-3, -4, -4), Vec3d(3, 4, 4), 1.0), at(-23.5, 0, 0));
        scene.addTool(Tool::box(Vec3d(-3, -4, -4), Vec3d(3, 4, 4), 1.0), at(23.5, 0, 0));
    });
    twins.stepBoth(48, [](Scene& scene, int i) {
        const double s = 0.25 * (i + 1);
        return scene.moveTools({{0, at(-23.5 - s, 0, 0)}, {1, at(23.5 + s, 0, 0)}});
    });
}

TEST(SceneLocality, AHoleThroughFluidClayGivesTheWholeClayResult)
{
    Twins twins([](Clay& clay, Scene& scene) {
        setLargeScale(scene, 0.1, std::numeric_limits<double>::infinity());
        clay.addBox(Vec3d(-12.5, -12.5, -1.5), Vec3d(12.5, 12.5, 1.5));
        scene.fixBox(Vec3d(-13, -13, -2), Vec3d(-9, -9, 2));
        scene.fixBox(Vec3d(9, 9, -2), Vec3d(13, 13, 2));
        addFarSlab(clay);
        scene.addTool(Tool::cylinder(Vec3d(0, 0, 0), Vec3d(0, 0, 12), 2.5, 1.0), at(0, 0, 2.5));
    });
    twins.stepBoth(40, [](Scene& scene, int i) { return scene.moveTool(0, at(0, 0, 2.5 - 0.25 * (i + 1))); });
}

TEST(SceneLocality, FaintCellsNearATouchingAndAHoveringToolGiveTheWholeClayResult)
{
    // Surface tension scans only the leaves near what changed since its last run: the cells the
    // layers changed and where the tools were or are. A press leaves faint cells by the dent;
    // the tool then lifts off, and a second tool passes over them without touching the clay.
    // Here the grids agree and the local path runs (without the tools' blocks from the scene the
    // layer scans the whole clay); that the blocks a tool left must be scanned is shown on the
    // layer itself (SurfaceTension.TheFaintPassNearTheChangesGivesTheWholeScansResultAndNeeds...).
    Twins twins([](Clay& clay, Scene& scene) {
        addPressedBlock(clay, scene);
        scene.addTool(Tool::sphere(2.0, 1.0), at(-12, 0, 17.0));
    });
    std::size_t localLeaves = 0, wholeLeaves = 0;
    const auto move = [&](Scene& scene, int i) {
        const double z = i < 16 ? 15.0 - 0.25 * (i + 1) : 11.0 + 0.25 * (i - 15);
        const StepStats st = scene.moveTools({{1, at(0, 0, z)}, {2, at(-12 + 0.5 * i, 0, 14.5)}});
        (&scene == &twins.local ? localLeaves : wholeLeaves) += std::size_t(st.counter("faint_leaves_scanned"));
        return st;
    };
    twins.stepBoth(40, move);
    std::cout << "[ figures  ] faint-cell pass: " << localLeaves << " leaves scanned near the changes, " << wholeLeaves
              << " over the whole clay\n";
    EXPECT_LT(localLeaves, wholeLeaves / 4); // the local path was taken
}
