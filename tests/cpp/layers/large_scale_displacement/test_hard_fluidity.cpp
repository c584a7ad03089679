// Hard cases of the deformation model (paper §3): what the displacement carries: a one-voxel sheet, fluidity 0 and 1. Each asserts the invariants of a step
// (HardCaseFixtures.h) and its own figure.
#include "HardCaseFixtures.h"

using namespace vdbclay;
using namespace vdbclay::testing;

TEST(HardCase, SheetOneVoxelThickStaysAsItIsAndDentsUnderAFinger)
{
    // A sheet of one layer of full cells (z = 0), held along its border.
    Clay clay;
    // one layer of full cells needs the centred edge (the surface edge's ramp is 2.5 voxels wide)
    clay.setSculptEdge(SculptEdge::Centred);
    clay.addBox(Vec3d(-12.5, -12.5, -0.5), Vec3d(12.5, 12.5, 0.5));
    ASSERT_EQ(clay.activeVoxelCount(), 25u * 25u);
    Scene scene(clay);
    scene.fixBox(Vec3d(-13, -13, -1), Vec3d(-9.5, 13, 1));
    scene.fixBox(Vec3d(9.5, -13, -1), Vec3d(13, 13, 1));
    scene.fixBox(Vec3d(-13, -13, -1), Vec3d(13, -9.5, 1));
    scene.fixBox(Vec3d(-13, 9.5, -1), Vec3d(13, 13, 1));
    // A step without motion leaves the sheet as it is: its cells are full, not faint, and it is
    // one piece, not a crumb.
    const auto before = clay.grid().deepCopy();
    const StepStats idle = scene.step();
    expectSameDensity(clay.grid(), *before);
    EXPECT_EQ(idle.components, 1u);
    const double mass = clay.mass();
    const Tool finger = Tool::sphere(3.0, 1.0);
    const ToolId id = scene.addTool(finger, at(0, 0, 4.0));
    double worst = 0.0;
    StepStats st;
    for (int i = 1; i <= 16; ++i) {
        st = scene.moveTool(id, at(0, 0, 4.0 - 0.25 * i)); // the finger's bottom from z = 1 to -3
        expectTerminated(st);
        worst = std::max(worst, std::abs(st.massAfter - mass) / mass);
    }
    const double centreZ = centroid(clay, Coord(-2, -2, -8), Coord(2, 2, 8)).z();
    std::cout << "[ figures  ] sheet: worst mass drift " << worst << ", centre patch z " << centreZ << ", excess "
              << st.counter("excess_left") << ", pieces " << st.components << "\n";
    EXPECT_LT(worst, kMassTolerance);
    EXPECT_EQ(badValues(clay.grid()), 0u);
    EXPECT_EQ(st.counter("excess_left"), 0.0);
    expectEmptyCore(clay, finger, scene.pose(id), "sheet");
    EXPECT_LT(centreZ, -1.0); // the sheet followed the finger down
    // The held border did not move.
    for (float v : clay.sample({Vec3d(-11, -11, 0), Vec3d(11, 11, 0), Vec3d(-11, 11, 0), Vec3d(11, -11, 0)}))
        EXPECT_EQ(v, 1.0f);
}

TEST(HardCase, FluidityZeroTransmitsNothingAndFluidityOneCarriesAFreePieceRigidly)
{
    // Large-scale displacement alone (§3.1.3): a finger pushes a free ball 3 voxels after contact.
    auto push = [](double fluidity) {
        Clay clay;
        clay.addSphere(Vec3d(0.0), 4.0);
        Scene scene(clay);
        setFluidity(scene, fluidity);
        scene.setLayerEnabled(scene.layerIndex("mass_conservation"), false);
        scene.setLayerEnabled(scene.layerIndex("surface_tension"), false);
        const ToolId id = scene.addTool(Tool::sphere(3.0, 1.0), at(-7.5, 0, 0)); // touching
        for (int i = 1; i <= 12; ++i) scene.moveTool(id, at(-7.5 + 0.25 * i, 0, 0));
        return clay.copy();
    };
    const Clay ball = makeSphere(4.0);
    const Clay dry = push(1.0), fluid = push(0.0);
    const double dryShift = centroid(dry, Coord(-12), Coord(12)).x();
    std::cout << "[ figures  ] fluidity 1: ball centroid moved " << dryShift << " for a tool motion of 3; fluidity 0: "
              << maxDifference(fluid.grid(), ball.grid()) << " max change\n";
    expectSameDensity(fluid.grid(), ball.grid()); // fluidity 0: nothing moves
    EXPECT_NEAR(dryShift, 3.0, 0.1);              // fluidity 1: the piece moves with the tool
    expectRelativelyNear(dry.mass(), ball.mass(), kMassTolerance);
    EXPECT_EQ(badValues(dry.grid()), 0u);
}

TEST(HardCase, FluidityZeroAndOneKeepTheInvariantsOfAPress)
{
    for (double fluidity : {0.0, 1.0}) {
        SCOPED_TRACE(fluidity);
        Clay clay;
        clay.addBox(Vec3d(-5.5, -5.5, -0.5), Vec3d(5.5, 5.5, 7.5));
        Scene scene(clay);
        setFluidity(scene, fluidity);
        scene.addTool(Tool::box(Vec3d(-8, -8, -3), Vec3d(8, 8, -0.5), 1.0), Pose{}, true);
        const Tool finger = Tool::sphere(3.0, 1.0);
        const ToolId id = scene.addTool(finger, at(0, 0, 11.0));
        const double mass = clay.mass();
        double worst = 0.0;
        StepStats st;
        for (int i = 1; i <= 12; ++i) {
            st = scene.moveTool(id, at(0, 0, 11.0 - 0.25 * i));
            expectTerminated(st);
            worst = std::max(worst, std::abs(st.massAfter - mass) / mass);
        }
        const double bottomZ = centroid(clay, Coord(-6, -6, 0), Coord(6, 6, 3)).z();
        std::cout << "[ figures  ] press at fluidity " << fluidity << ": worst mass drift " << worst
                  << ", centroid z of the bottom slab " << bottomZ << "\n";
        EXPECT_LT(worst, kMassTolerance);
        EXPECT_EQ(badValues(clay.grid()), 0u);
        EXPECT_EQ(st.counter("excess_left"), 0.0);
        expectEmptyCore(clay, finger, scene.pose(id), fluidity > 0 ? "press, fluidity 1" : "press, fluidity 0");
    }
}
