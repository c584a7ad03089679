// Hard cases of the deformation model (paper §3): matter squeezed out of tools: zero gaps, a tool enveloping the clay, a density exactly at the excess threshold. Each asserts the invariants of a step
// (HardCaseFixtures.h) and its own figure.
#include "HardCaseFixtures.h"

using namespace vdbclay;
using namespace vdbclay::testing;

namespace {

/// Two plates close on a 7^3 cube until their faces meet (the gap is 0): all the clay between
/// them must leave sideways, through cells full of tool. Then `settle` steps without motion.
struct ZeroGap {
    Clay clay;
    Scene scene{clay};
    Tool below = Tool::box(Vec3d(-6, -6, -3), Vec3d(6, 6, 0), 1.0);
    Tool above = Tool::box(Vec3d(-6, -6, 0), Vec3d(6, 6, 3), 1.0);
    double mass = 0.0, worstDrift = 0.0;
    StepStats last;

    explicit ZeroGap(int settle)
    {
        clay.addBox(Vec3d(-3.5), Vec3d(3.5));
        mass = clay.mass();
        const ToolId b = scene.addTool(below, at(0, 0, -4.0));
        const ToolId a = scene.addTool(above, at(0, 0, 4.0));
        for (int i = 1; i <= 16 + settle; ++i) {
            const double s = 0.25 * std::min(i, 16);
            last = i <= 16 ? scene.moveTools({{b, at(0, 0, -4.0 + s)}, {a, at(0, 0, 4.0 - s)}}) : scene.step();
            expectTerminated(last);
            worstDrift = std::max(worstDrift, std::abs(last.massAfter - mass) / mass);
        }
    }
    Core core() const { return coreOf(clay, {{&below, at(0, 0, 0)}, {&above, at(0, 0, 0)}}); }
};

} // namespace

TEST(HardCase, ClaySqueezedToZeroGapKeepsTheMassAndReportsWhatIsLeftInTheTools)
{
    const ZeroGap gap(2);
    const Core core = gap.core();
    std::cout << "[ figures  ] zero gap: worst mass drift " << gap.worstDrift << ", relax iterations "
              << gap.last.counter("relax_iterations") << ", excess left " << gap.last.counter("excess_left") << ", matter in the core "
              << core.density << " of " << gap.mass << " (" << core.cells << " cells)\n";
    EXPECT_LT(gap.worstDrift, kMassTolerance);
    EXPECT_EQ(badValues(gap.clay.grid()), 0u);
    ASSERT_GT(core.cells, 0u);
    // What the relaxation has not pushed out of the tools yet is carried over, not lost.
    if (core.maxDensity > kCoreBound) EXPECT_GE(gap.last.counter("excess_left"), 0.99 * core.density);
}

TEST(HardCase, ClaySqueezedToZeroGapLeavesTheGap)
{
    // Where the plates meet each cell's plates push against each other; the matter caught there
    // flows along the contact to its rim and out of both.
    const ZeroGap gap(8);
    const Core core = gap.core();
    std::cout << "[ figures  ] zero gap, settled: relax iterations " << gap.last.counter("relax_iterations") << ", excess left "
              << gap.last.counter("excess_left") << ", matter in the core " << core.density << " (max " << core.maxDensity
              << ") of " << gap.mass << ", worst mass drift " << gap.worstDrift << "\n";
    EXPECT_LT(gap.worstDrift, kMassTolerance);
    EXPECT_EQ(gap.last.counter("excess_left"), 0.0);
    EXPECT_LE(core.maxDensity, kCoreBound);
    EXPECT_LT(core.density, 1e-3);
}

TEST(HardCase, ClayPressedToZeroGapOntoASplitSupportLeavesTheGap)
{
    // A plate presses a 7^3 cube flat onto a table made of two supports that abut along x = 0:
    // the table's seam is a contact of its own (kept from step to step), which the plate's
    // contact with the table then crosses.
    const auto squeeze = [](bool pushesStop, std::size_t& cappedSteps) {
        Clay clay;
        clay.addBox(Vec3d(-3.5, -3.5, 0.5), Vec3d(3.5, 3.5, 7.5));
        const double mass = clay.mass();
        Scene scene(clay);
        setLayerParam(scene, "large_scale_displacement", "pushes_stop_at_supports", pushesStop);
        const Tool left = Tool::box(Vec3d(-6, -6, -3), Vec3d(0, 6, 0), 1.0);
        const Tool right = Tool::box(Vec3d(0, -6, -3), Vec3d(6, 6, 0), 1.0);
        const Tool plate = Tool::box(Vec3d(-6, -6, 0), Vec3d(6, 6, 3), 1.0);
        scene.addTool(left, Pose{}, true);
        scene.addTool(right, Pose{}, true);
        const ToolId id = scene.addTool(plate, at(0, 0, 8.0));
        const double cap = double(defaultParam<std::int64_t>("mass_conservation", "max_relax_iterations"));
        double worst = 0.0;
        StepStats st;
        cappedSteps = 0;
        for (int i = 1; i <= 40; ++i) {
            st = i <= 32 ? scene.moveTool(id, at(0, 0, 8.0 - 0.25 * i)) : scene.step();
            EXPECT_TRUE(std::isfinite(st.counter("excess_left")));
            EXPECT_GE(st.counter("excess_left"), 0.0);
            cappedSteps += st.counter("relax_iterations") >= cap * double(std::max<std::size_t>(1, st.substeps));
            worst = std::max(worst, std::abs(st.massAfter - mass) / mass);
        }
        const Core core = coreOf(clay, {{&left, Pose{}}, {&right, Pose{}}, {&plate, at(0, 0, 0)}});
        std::cout << "[ figures  ] zero gap on a split support" << (pushesStop ? "" : ", the paper's k-rule")
                  << ": worst mass drift " << worst << ", steps at the relaxation's cap " << cappedSteps
                  << ", relax iterations " << st.counter("relax_iterations") << ", excess left "
                  << st.counter("excess_left") << ", matter in the core " << core.density << " (max "
                  << core.maxDensity << ", " << core.cells << " cells) of " << mass << "\n";
        EXPECT_LT(worst, kMassTolerance);
        EXPECT_EQ(badValues(clay.grid()), 0u);
        EXPECT_EQ(st.counter("excess_left"), 0.0);
        EXPECT_GT(core.cells, 0u);
        EXPECT_LE(core.maxDensity, kCoreBound);
        EXPECT_LT(core.density, 1e-3);
    };
    // Under both rules four steps of the last voxels of the gap spend the relaxation's whole cap
    // (1e7 pops) and carry their excess on, never lost, and the gap is left clean in the end:
    // the excess leaves through a sheet that thins as it spreads (docs/design.md). More capped
    // steps would be a regression.
    for (const bool pushesStop : {false, true}) {
        std::size_t capped = 0;
        squeeze(pushesStop, capped);
        EXPECT_LE(capped, 4u) << (pushesStop ? "pushes stopped at the table" : "the paper's k-rule");
    }
}

TEST(HardCase, ToolEnvelopingAllTheClayPushesItOutOrReportsTheExcess)
{
    // A ball of clay entirely inside a box tool placed over it: every cell of clay is excess.
    Clay clay;
    clay.addSphere(Vec3d(0.0), 3.0);
    const double mass = clay.mass();
    Scene scene(clay);
    const Tool box = Tool::box(Vec3d(-6), Vec3d(6), 1.0);
    const ToolId id = scene.addTool(box, Pose{});
    ASSERT_GT(coreOf(clay, box, Pose{}).density, 0.5 * mass); // the clay starts in the core
    StepStats st;
    int steps = 0;
    do {
        st = scene.step();
        ++steps;
        expectTerminated(st);
        expectRelativelyNear(st.massAfter, mass, kMassTolerance);
        // Until the relaxation converges, the step reports what is stuck or still queued.
        const Core core = coreOf(clay, box, scene.pose(id));
        if (core.maxDensity > kCoreBound) EXPECT_GT(st.counter("excess_left"), 0.0) << "matter in the core, none reported";
    } while (st.counter("excess_left") > 0.0 && steps < 10);
    const Core core = coreOf(clay, box, scene.pose(id));
    std::cout << "[ figures  ] enveloping tool: " << steps << " steps, excess left " << st.counter("excess_left")
              << ", core density " << core.density << " (max " << core.maxDensity << ") of " << mass << "\n";
    EXPECT_EQ(st.counter("excess_left"), 0.0);
    EXPECT_EQ(badValues(clay.grid()), 0u);
    expectEmptyCore(clay, box, scene.pose(id), "enveloping tool");
    // And then a motion of the enveloping tool keeps it so.
    st = scene.moveTool(id, at(1.0, 0.5, 0.0));
    expectTerminated(st);
    expectRelativelyNear(st.massAfter, mass, kMassTolerance);
    EXPECT_EQ(badValues(clay.grid()), 0u);
    if (st.counter("excess_left") == 0.0) expectEmptyCore(clay, box, scene.pose(id), "enveloping tool, moved");
}

TEST(HardCase, DensityExactlyAtTheExcessThresholdIsNotRelaxed)
{
    // The rule is strict: a cell holds excess when density > excessThreshold * capacity.
    const float justAbove = std::nextafter(1.01f, 2.0f);
    struct Case {
        double threshold;
        float value;
        bool relaxed;
    };
    // 1.01f is the float nearest 1.01 and lies below it (1.00999999...); double(1.01f) makes
    // the threshold exactly the cells' value.
    for (const Case& k : {Case{1.01, 1.01f, false}, Case{double(1.01f), 1.01f, false}, Case{1.01, justAbove, true},
                          Case{double(1.01f), justAbove, true}}) {
        SCOPED_TRACE(::testing::Message() << "threshold " << k.threshold << ", value " << k.value);
        const std::vector<float> values(6 * 6 * 6, k.value);
        Clay clay = Clay::fromDense(values.data(), Coord(6));
        const auto before = clay.grid().deepCopy();
        Scene scene(clay);
        setLayerParam(scene, "mass_conservation", "excess_threshold", double(k.threshold));
        const StepStats st = scene.step();
        expectTerminated(st);
        expectRelativelyNear(st.massAfter, st.massBefore, kMassTolerance);
        EXPECT_EQ(badValues(clay.grid()), 0u);
        if (k.relaxed) {
            EXPECT_GT(st.counter("relax_iterations"), 0u);
            EXPECT_EQ(st.counter("excess_left"), 0.0);
            // Converged: no cell is above the threshold any more.
            float highest = 0.0f;
            for (auto it = clay.grid().cbeginValueOn(); it; ++it) highest = std::max(highest, *it);
            EXPECT_LE(double(highest), k.threshold);
            EXPECT_GT(clay.activeVoxelCount(), 216u); // the block spread into its border
        } else {
            EXPECT_EQ(st.counter("relax_iterations"), 0u);
            expectSameDensity(clay.grid(), *before);
        }
    }
}
