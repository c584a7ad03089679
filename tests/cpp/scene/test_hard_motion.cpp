// Hard cases of the deformation model (paper §3): motions: a long call cut into sub-steps, rotating tools, a tool far from any clay, empty clay. Each asserts the invariants of a step
// (HardCaseFixtures.h) and its own figure.
#include "HardCaseFixtures.h"

#include <tbb/global_control.h>

using namespace vdbclay;
using namespace vdbclay::testing;

TEST(HardCase, ToolMovingTwentyVoxelsInOneCallIsSubSteppedLikeHalfVoxelCalls)
{
    // A free ball of clay hit by a finger travelling 20 voxels in one call: the call is cut into
    // 40 half-voxel sub-steps, so the finger carries the clay instead of jumping over it, and the
    // result is that of 40 calls of half a voxel.
    auto run = [](bool oneCall, StepStats* out) {
        Clay clay;
        clay.addSphere(Vec3d(0.0), 4.0);
        Scene scene(clay);
        const Tool finger = Tool::sphere(3.0, 1.0);
        const ToolId id = scene.addTool(finger, at(-10, 0, 0));
        if (oneCall) {
            *out = scene.moveTool(id, at(10, 0, 0));
        } else {
            for (int i = 1; i <= 40; ++i) *out = scene.moveTool(id, at(-10 + 0.5 * i, 0, 0));
        }
        return std::make_pair(clay.copy(), scene.pose(id));
    };
    StepStats one, last;
    const auto [fast, pose] = run(true, &one);
    const auto [slow, slowPose] = run(false, &last);
    const double mass = makeSphere(4.0).mass();
    const Vec3d c = centroid(fast, Coord(-12), Coord(24));
    const double difference = maxDifference(fast.grid(), slow.grid());
    std::cout << "[ figures  ] 20-voxel call: " << one.substeps << " sub-steps, centroid x " << c.x()
              << ", max difference to 40 half-voxel calls " << difference << ", mass error "
              << (fast.mass() - mass) / mass << "\n";
    EXPECT_EQ(one.substeps, 40u);
    EXPECT_TRUE(one.contact);
    expectTerminated(one);
    expectRelativelyNear(fast.mass(), mass, kMassTolerance);
    EXPECT_EQ(badValues(fast.grid()), 0u);
    EXPECT_EQ(one.counter("excess_left"), 0.0);
    expectEmptyCore(fast, Tool::sphere(3.0, 1.0), pose, "20-voxel call");
    // The finger met the ball after 3 voxels and carried it the other 17.
    EXPECT_NEAR(c.x(), 17.0, 1.5);
    EXPECT_LT(fast.sample({Vec3d(0.0)})[0], 0.05f); // nothing left behind
    EXPECT_LT(difference, 1e-4);
}

TEST(HardCase, EmptyClayStepsDoNothingAndReturnZeros)
{
    Clay clay;
    Scene scene(clay);
    const ToolId id = scene.addTool(Tool::sphere(3.0, 1.0), at(0, 0, 0));
    scene.addTool(Tool::box(Vec3d(-5), Vec3d(5), 1.0), at(0, 0, -10), true);
    for (const StepStats& st : {scene.step(), scene.moveTool(id, at(0, 0, -3.0)), scene.moveTool(id, at(20, 0, 0))}) {
        EXPECT_EQ(st.massBefore, 0.0);
        EXPECT_EQ(st.massAfter, 0.0);
        EXPECT_EQ(st.counter("relax_iterations"), 0u);
        EXPECT_EQ(st.counter("excess_left"), 0.0);
        EXPECT_EQ(st.counter("cells_touched"), 0u);
        EXPECT_EQ(st.components, 0u);
        EXPECT_EQ(st.splits + st.fusions + st.counter("crumbs"), 0u);
        EXPECT_FALSE(st.contact);
        EXPECT_GE(st.substeps, 1u);
    }
    EXPECT_EQ(clay.activeVoxelCount(), 0u);
    EXPECT_EQ(clay.grid().tree().leafCount(), 0u);
    EXPECT_FALSE(clay.worldBounds().has_value());
}

TEST(HardCase, ToolFarFromAnyClayLeavesItBitIdentical)
{
    Clay clay;
    clay.addSphere(Vec3d(0.0), 5.0);
    clay.addBox(Vec3d(2.0, -2.0, -2.0), Vec3d(9.3, 2.0, 2.7)); // soft, partial cells too
    // Reference: a step with no tool at all.
    Clay reference = clay.copy();
    StepStats aloneStats;
    {
        Scene alone(reference);
        aloneStats = alone.step();
    }
    Scene scene(clay);
    const ToolId id = scene.addTool(Tool::sphere(3.0, 1.0), at(1000, 0, 0));
    const StepStats st = scene.moveTool(id, at(1005, 3, -2));
    std::cout << "[ figures  ] far tool: cells touched " << st.counter("cells_touched") << ", relax iterations "
              << st.counter("relax_iterations") << ", max change " << maxDifference(clay.grid(), reference.grid()) << "\n";
    EXPECT_FALSE(st.contact);
    expectTerminated(st);
    EXPECT_EQ(st.counter("excess_left"), 0.0);
    // The only relaxation is mass conservation settling what surface tension gave on the fresh
    // clay's soft edge: the same with the far tool as without any.
    EXPECT_EQ(st.counter("relax_iterations"), aloneStats.counter("relax_iterations"));
    expectSameDensity(clay.grid(), reference.grid());
    expectRelativelyNear(st.massAfter, st.massBefore, kMassTolerance);
    EXPECT_EQ(badValues(clay.grid()), 0u);
}

TEST(HardCase, RotatingBoxToolTurnsAFreePieceWithIt)
{
    // A square rod along z through the middle of a free bar elongated along x, turned 3 degrees a
    // step about its axis: a piece reached by one tool only moves rigidly with it (§3.1.1), so
    // after 30 steps the bar lies along y.
    Clay clay;
    clay.addBox(Vec3d(-8.5, -3.5, -3.5), Vec3d(8.5, 3.5, 3.5));
    const double mass = clay.mass();
    Scene scene(clay);
    const Tool rod = Tool::box(Vec3d(-2.5, -2.5, -6), Vec3d(2.5, 2.5, 6), 1.0);
    const ToolId id = scene.addTool(rod, Pose{});
    auto axisAngle = [&] {
        // The principal axis of the xy second moments, in degrees.
        const auto d = clay.toDense(Coord(-14, -14, -6), Coord(14, 14, 6));
        double m = 0, sxx = 0, syy = 0, sxy = 0;
        for (int x = -14; x <= 14; ++x)
            for (int y = -14; y <= 14; ++y)
                for (int z = -6; z <= 6; ++z) {
                    const double v = d[(std::size_t(x + 14) * 29 + (y + 14)) * 13 + (z + 6)];
                    m += v, sxx += v * x * x, syy += v * y * y, sxy += v * x * y;
                }
        return 0.5 * std::atan2(2 * sxy, sxx - syy) * 180.0 / kPi;
    };
    const double angleBefore = axisAngle();
    double worst = 0.0;
    StepStats st;
    Pose pose;
    for (int i = 1; i <= 30; ++i) {
        pose.rotation = rotationAboutZ(3.0 * i * kPi / 180.0);
        st = scene.moveTool(id, pose);
        expectTerminated(st);
        worst = std::max(worst, std::abs(st.massAfter - mass) / mass);
        if (i % 10 == 0) {
            EXPECT_EQ(badValues(clay.grid()), 0u);
            if (st.counter("excess_left") == 0.0) expectEmptyCore(clay, rod, pose, "rotating rod");
        }
    }
    const double angleAfter = axisAngle();
    std::cout << "[ figures  ] rotating rod: principal axis " << angleBefore << " -> " << angleAfter
              << " degrees, worst mass drift " << worst << ", pieces " << st.components << "\n";
    EXPECT_LT(worst, kMassTolerance);
    EXPECT_EQ(st.counter("excess_left"), 0.0);
    EXPECT_NEAR(angleBefore, 0.0, 1e-6);
    EXPECT_NEAR(std::abs(angleAfter), 90.0, 5.0);
    EXPECT_EQ(st.components, 1u);
}

TEST(HardCase, RotatingBoxToolStirsSupportedClayAndKeepsItsCoreEmpty)
{
    // The same rod turning in a block held on a support: the clay around it is stirred, not carried.
    Clay clay;
    clay.addBox(Vec3d(-6.5, -6.5, -0.5), Vec3d(6.5, 6.5, 7.5));
    const double mass = clay.mass();
    Scene scene(clay);
    scene.addTool(Tool::box(Vec3d(-9, -9, -3), Vec3d(9, 9, -0.5), 1.0), Pose{}, true);
    const Tool rod = Tool::box(Vec3d(-2.5, -3.5, 0), Vec3d(2.5, 3.5, 8), 1.0);
    Pose pose = at(0, 0, 2.0);
    const ToolId id = scene.addTool(rod, pose);
    double worst = 0.0;
    StepStats st;
    for (int i = 1; i <= 30; ++i) {
        pose.rotation = rotationAboutZ(4.0 * i * kPi / 180.0);
        st = scene.moveTool(id, pose);
        expectTerminated(st);
        worst = std::max(worst, std::abs(st.massAfter - mass) / mass);
    }
    const double corner = centroid(clay, Coord(-8, -8, 0), Coord(8, 8, 10)).length();
    std::cout << "[ figures  ] stirring rod: worst mass drift " << worst << ", excess left " << st.counter("excess_left")
              << ", centroid offset " << corner << "\n";
    EXPECT_LT(worst, kMassTolerance);
    EXPECT_EQ(badValues(clay.grid()), 0u);
    EXPECT_EQ(st.counter("excess_left"), 0.0);
    expectEmptyCore(clay, rod, pose, "stirring rod");
    // The block stays on its support, around the rod.
    const auto bounds = clay.worldBounds();
    ASSERT_TRUE(bounds.has_value());
    EXPECT_GT(bounds->min().z(), -1.0);
}
