// What a layer may do during a step, and motions far from the clay: a layer that calls back into
// its scene or clay gets a StateError and the step rolls back (clay, poses, history); a motion
// through empty space takes no half-voxel sub-steps until the tool nears the clay.
#include "Fixtures.h"

#include "vdbclay/core/Errors.h"
#include "vdbclay/core/MemoryBudget.h"
#include "vdbclay/scene/Scene.h"
#include "vdbclay/tools/Tool.h"

#include <gtest/gtest.h>

#include <functional>
#include <string>

using namespace vdbclay;
using namespace vdbclay::testing;
using openvdb::Vec3d;

namespace {

/// A layer that runs `act` in its step.
class CallBackLayer final : public Layer {
public:
    explicit CallBackLayer(std::function<void()> act) : mAct(std::move(act)) {}
    std::string name() const override { return "call_back"; }
    void apply(LayerContext&) override { mAct(); }

private:
    std::function<void()> mAct;
};

/// A layer that changes nothing and says so (the scene then keeps its snapshot between steps),
/// or throws when told to.
class FailingLayer final : public Layer {
public:
    explicit FailingLayer(const bool& fail) : mFail(fail) {}
    std::string name() const override { return "failing"; }
    LayerTraits traits() const override
    {
        LayerTraits t;
        t.reportsEveryChange = true;
        return t;
    }
    void apply(LayerContext&) override
    {
        if (mFail) throw std::runtime_error("this step fails after the layers moved the clay");
    }

private:
    const bool& mFail;
};

Pose at(double x, double y, double z)
{
    Pose p;
    p.translation = Vec3d(x, y, z);
    return p;
}

} // namespace

TEST(HostileSteps, ALayerCallingBackIntoItsSceneOrClayGetsAStateErrorAndTheStepRollsBack)
{
    const std::vector<std::pair<std::string, std::function<void(Scene&, Clay&)>>> acts = {
        {"step during a step", [](Scene& s, Clay&) { s.step(); }},
        {"remove a layer during a step", [](Scene& s, Clay&) { s.removeLayer(0); }},
        {"add a layer during a step", [](Scene& s, Clay&) { s.addLayer("surface_tension"); }},
        {"add a tool during a step", [](Scene& s, Clay&) { s.addTool(Tool::sphere(1.0, 1.0)); }},
        {"add to the clay while a scene step", [](Scene&, Clay& c) { c.addSphere(Vec3d(0.0), 3.0); }},
        {"undo while a scene step", [](Scene&, Clay& c) { c.undo(); }},
    };
    for (const auto& [message, act] : acts) {
        SCOPED_TRACE(message);
        Clay clay = makeSphere(8.0);
        Scene scene(clay);
        const ToolId tool = scene.addTool(Tool::sphere(3.0, 1.0), at(0, 0, 12));
        scene.moveTool(tool, at(0, 0, 10));
        Scene* self = &scene;
        scene.addLayer(std::make_unique<CallBackLayer>([self, &clay, act = act] { act(*self, clay); }));
        const auto before = clay.grid().deepCopy();
        const std::size_t undo = clay.history().undoDepth(), layers = scene.layerCount();
        try {
            scene.moveTool(tool, at(0, 0, 8));
            ADD_FAILURE() << "the step went through";
        } catch (const StateError& e) {
            EXPECT_NE(std::string(e.what()).find("cannot " + message), std::string::npos) << e.what();
        }
        expectSameDensity(clay.grid(), *before);
        EXPECT_EQ(clay.history().undoDepth(), undo);
        EXPECT_EQ(scene.layerCount(), layers);
        EXPECT_EQ(scene.pose(tool).translation, Vec3d(0, 0, 10));
        scene.removeLayer(scene.layerIndex("call_back"));
        EXPECT_NO_THROW(scene.moveTool(tool, at(0, 0, 8))); // the scene steps again once the layer is gone
    }
}

TEST(HostileSteps, StepsFailingBetweenKeptStepsPutTheClayBackBitForBitAndChangeNoLaterStep)
{
    // A step's snapshot is the last step's, brought up to date block by block. Failing every
    // other step after the layers have moved the clay must give back the clay that step began
    // with, and the steps that went through must give what they give in a scene that never failed.
    const auto run = [](bool failEveryOther) {
        auto clay = std::make_unique<Clay>(makeSphere(8.0));
        auto scene = std::make_unique<Scene>(*clay);
        const ToolId tool = scene->addTool(Tool::sphere(3.0, 1.0), at(0, 0, 11.75));
        bool fail = false;
        scene->addLayer(std::make_unique<FailingLayer>(fail));
        double z = 11.75;
        for (int i = 0; i < 16; ++i) {
            if (!failEveryOther && i % 2 == 1) continue; // the same 8 steps, none tried in between
            fail = failEveryOther && i % 2 == 1;
            const auto before = clay->grid().deepCopy();
            const std::size_t undo = clay->history().undoDepth();
            if (!fail) {
                z -= 0.25;
                scene->moveTool(tool, at(0, 0, z));
                continue;
            }
            EXPECT_THROW(scene->moveTool(tool, at(0, 0, z - 0.25)), std::runtime_error);
            expectSameDensity(clay->grid(), *before);
            EXPECT_EQ(clay->history().undoDepth(), undo);
        }
        return std::make_pair(std::move(clay), std::move(scene));
    };
    auto [failed, failedScene] = run(true);
    auto [plain, plainScene] = run(false);
    expectSameDensity(failed->grid(), plain->grid()); // 8 steps each; failures changed nothing
    const Clay start = makeSphere(8.0);
    for (int i = 0; i < 8; ++i) ASSERT_TRUE(failed->undo());
    expectSameDensity(failed->grid(), start.grid());
}

TEST(HostileSteps, AMotionThroughEmptySpaceTakesOneStepAndNearTheClayHalfVoxelSteps)
{
    Clay clay = makeSphere(6.0);
    Scene scene(clay);
    const ToolId tool = scene.addTool(Tool::sphere(2.0, 1.0), at(20, 0, 0));
    const double mass = clay.mass();
    EXPECT_EQ(scene.moveTool(tool, at(1e5, 0, 0)).substeps, 1u);
    EXPECT_EQ(clay.mass(), mass);
    // Back towards the clay: one jump to about 12 voxels out, then half-voxel steps to x = 5.
    const StepStats in = scene.moveTool(tool, at(5, 0, 0));
    EXPECT_TRUE(in.contact);
    EXPECT_GE(in.substeps, 10u);
    EXPECT_LE(in.substeps, 30u);
    EXPECT_THROW(scene.moveTool(tool, at(1e300, 0, 0)), InvalidArgument);
    EXPECT_THROW(scene.moveTool(tool, at(0, 0, 6e8)), InvalidArgument);
}

TEST(HostileSteps, EditsBeyondTheMemoryBudgetAreRefusedBeforeAllocating)
{
    Clay clay = makeSphere(6.0);
    const auto before = clay.grid().deepCopy();
    const std::size_t previous = memoryBudget();
    setMemoryBudget(std::size_t(64) << 20);
    EXPECT_THROW(clay.addBox(Vec3d(0.0), Vec3d(1000.0), 0.5), BudgetExceeded);
    EXPECT_THROW(clay.addSphere(Vec3d(0.0), 1e9), BudgetExceeded);
    EXPECT_THROW(clay.addCapsule(Vec3d(-1e8, 0, 0), Vec3d(1e8, 0, 0), 2.0), BudgetExceeded);
    EXPECT_THROW(clay.addMesh(makeBoxMesh(openvdb::Vec3s(0.0f), openvdb::Vec3s(1e4f))), BudgetExceeded);
    setMemoryBudget(previous);
    expectSameDensity(clay.grid(), *before);
    EXPECT_EQ(clay.history().undoDepth(), 1u);
    clay.removeSphere(Vec3d(0.0), 1e9); // clipped to the clay: quick, and removes it all
    EXPECT_EQ(clay.activeVoxelCount(), 0u);
}
