// The memory budget of the operations that grow besides sculpting: a step's snapshot, layer 1's
// working fields, fixed boxes, tool rasterisation and pictures. Each is checked from the
// operation's bounds before allocating, refused with BudgetExceeded naming the budget, and leaves
// the clay, its history, the tools and the scene as they were.
#include "Fixtures.h"

#include "vdbclay/core/Errors.h"
#include "vdbclay/core/MemoryBudget.h"
#include "vdbclay/scene/Scene.h"
#include "vdbclay/tools/Tool.h"
#include "vdbclay/view/Render.h"

#include <gtest/gtest.h>

#include <functional>
#include <string>

using namespace vdbclay;
using namespace vdbclay::testing;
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
