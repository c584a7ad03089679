// The hard cases of the deformation model (paper §3): extreme motions, geometries, parameters,
// scales and thresholds. Every case asserts the invariants of a step -- the mass kept (crumbs
// returned, the default), every value finite and >= 0 with inactive cells at 0, no matter in a
// tool's core once the relaxation has converged, termination -- and its own figure.
#include "SceneFixtures.h"

#include "vdbclay/layers/mass_conservation/MassConservation.h"


#include <tbb/global_control.h>

#include <algorithm>
#include <cmath>
#include <iostream>
#include <limits>
#include <vector>

using namespace vdbclay;
using namespace vdbclay::testing;
using openvdb::Coord;
using openvdb::Vec3d;

namespace {

constexpr double kMassTolerance = 1e-6; // relative, with crumbs returned
// The core bound. Once the relaxation has converged no cell holds more than excessThreshold
// times its capacity, 1 - tool density, so a cell full of tool holds nothing; float tool
// densities a rounding below 1 leave a capacity of about 1e-7.
constexpr float kCoreBound = 1e-6f;

void setFluidity(Scene& scene, double fluidity)
{
    setLayerParam(scene, "large_scale_displacement", "fluidity", fluidity);
}

/// Active values finite and >= 0, inactive values 0; returns the number of offending values.
std::size_t badValues(const openvdb::FloatGrid& grid)
{
    std::size_t bad = 0;
    for (auto it = grid.cbeginValueOn(); it; ++it)
        if (!std::isfinite(*it) || *it < 0.0f) bad += std::size_t(it.getVoxelCount());
    for (auto it = grid.cbeginValueOff(); it; ++it)
        if (*it != 0.0f) bad += std::size_t(it.getVoxelCount());
    return bad;
}

/// The step returned with its relaxation within the cap (per sub-step) and a finite leftover.
void expectTerminated(const StepStats& s, std::size_t cap = MassConservationParams{}.maxIterations)
{
    EXPECT_LE(s.counter("relax_iterations"), cap * std::max<std::size_t>(1, s.substeps));
    EXPECT_TRUE(std::isfinite(s.counter("excess_left"))) << s.counter("excess_left");
    EXPECT_GE(s.counter("excess_left"), 0.0);
}

struct Core {
    std::size_t cells = 0; ///< cells of the core (the check is void without any)
    float maxDensity = 0.0f;
    double density = 0.0; ///< summed clay density in the core
};

/// The core of the tools at their poses, their densities summed as the scene sums them: cells
/// full of tool whose six neighbours are full too, so that they lie at least about 1.5 voxels
/// inside the surface (the soft edge is one voxel wide, full from half a voxel inside).
Core coreOf(const Clay& clay, const std::vector<std::pair<const Tool*, Pose>>& tools)
{
    auto sum = openvdb::FloatGrid::create(0.0f);
    {
        auto acc = sum->getAccessor();
        for (const auto& [tool, pose] : tools) {
            const PlacedTool placed = tool->place(pose);
            for (auto it = placed.density->cbeginValueOn(); it; ++it)
                acc.setValueOn(it.getCoord(), std::min(1.0f, acc.getValue(it.getCoord()) + *it));
        }
    }
    auto toolAcc = sum->getConstAccessor();
    auto clayAcc = clay.grid().getConstAccessor();
    const auto full = [&](const Coord& c) { return toolAcc.getValue(c) >= 1.0f - 1e-6f; };
    Core core;
    for (auto it = sum->cbeginValueOn(); it; ++it) {
        const Coord c = it.getCoord();
        bool inner = full(c);
        for (const auto& o : kNeighbourOffsets) inner = inner && full(c.offsetBy(o[0], o[1], o[2]));
        if (!inner) continue;
        ++core.cells;
        const float d = clayAcc.getValue(c);
        core.maxDensity = std::max(core.maxDensity, d);
        core.density += d;
    }
    return core;
}

Core coreOf(const Clay& clay, const Tool& tool, const Pose& pose) { return coreOf(clay, {{&tool, pose}}); }

void expectEmptyCore(const Core& core, const char* what)
{
    std::cout << "[ figures  ] " << what << ": core of " << core.cells << " cells, max density " << core.maxDensity
              << "\n";
    EXPECT_GT(core.cells, 0u) << what;
    EXPECT_LE(core.maxDensity, kCoreBound) << what;
}

void expectEmptyCore(const Clay& clay, const Tool& tool, const Pose& pose, const char* what)
{
    expectEmptyCore(coreOf(clay, tool, pose), what);
}

/// The largest |a(c) - b(c + offset)| over both grids' active cells, tiles included.
double maxDifference(const openvdb::FloatGrid& a, const openvdb::FloatGrid& b, const Coord& offset = Coord(0))
{
    double worst = 0.0;
    auto aAcc = a.getConstAccessor();
    auto bAcc = b.getConstAccessor();
    for (auto it = a.cbeginValueOn(); it; ++it) {
        openvdb::CoordBBox box;
        it.getBoundingBox(box);
        for (auto c = box.begin(); c; ++c)
            worst = std::max(worst, std::abs(double(*it) - double(bAcc.getValue(*c + offset))));
    }
    for (auto it = b.cbeginValueOn(); it; ++it) {
        openvdb::CoordBBox box;
        it.getBoundingBox(box);
        for (auto c = box.begin(); c; ++c)
            worst = std::max(worst, std::abs(double(*it) - double(aAcc.getValue(*c - offset))));
    }
    return worst;
}

openvdb::Mat3d rotationAboutZ(double angle)
{
    return openvdb::math::rotation<openvdb::Mat3d>(Vec3d(0, 0, 1), angle);
}

/// A block of 11 x 11 x 8 cells on a static support, pressed by a finger that then slides: the
/// scene in voxel units, built at voxel size h with every position shifted by `shift` voxels.
struct PressRun {
    Clay clay;
    Scene scene{clay};
    Tool finger;
    ToolId fingerId;
    std::vector<StepStats> steps;

    PressRun(double h, const Coord& shift) : clay(h), finger(Tool::sphere(3.0 * h, h))
    {
        const Vec3d s(shift.x(), shift.y(), shift.z());
        clay.addBox((Vec3d(-5.5, -5.5, -0.5) + s) * h, (Vec3d(5.5, 5.5, 7.5) + s) * h);
        scene.addTool(Tool::box(Vec3d(-8, -8, -3) * h, Vec3d(8, 8, -0.5) * h, h), at(s.x() * h, s.y() * h, s.z() * h),
                      true);
        fingerId = scene.addTool(finger, pose(0.0, 11.0, s, h));
        for (int i = 1; i <= 8; ++i) steps.push_back(scene.moveTool(fingerId, pose(0.0, 11.0 - 0.25 * i, s, h)));
        for (int i = 1; i <= 4; ++i) steps.push_back(scene.moveTool(fingerId, pose(0.25 * i, 9.0, s, h)));
    }
    static Pose pose(double x, double z, const Vec3d& s, double h) { return at((x + s.x()) * h, s.y() * h, (z + s.z()) * h); }
};

} // namespace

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
    Clay clay;
    clay.addBox(Vec3d(-3.5, -3.5, 0.5), Vec3d(3.5, 3.5, 7.5));
    const double mass = clay.mass();
    Scene scene(clay);
    const Tool left = Tool::box(Vec3d(-6, -6, -3), Vec3d(0, 6, 0), 1.0);
    const Tool right = Tool::box(Vec3d(0, -6, -3), Vec3d(6, 6, 0), 1.0);
    const Tool plate = Tool::box(Vec3d(-6, -6, 0), Vec3d(6, 6, 3), 1.0);
    scene.addTool(left, Pose{}, true);
    scene.addTool(right, Pose{}, true);
    const ToolId id = scene.addTool(plate, at(0, 0, 8.0));
    double worst = 0.0;
    StepStats st;
    for (int i = 1; i <= 40; ++i) {
        st = i <= 32 ? scene.moveTool(id, at(0, 0, 8.0 - 0.25 * i)) : scene.step();
        expectTerminated(st);
        worst = std::max(worst, std::abs(st.massAfter - mass) / mass);
    }
    const Core core = coreOf(clay, {{&left, Pose{}}, {&right, Pose{}}, {&plate, at(0, 0, 0)}});
    std::cout << "[ figures  ] zero gap on a split support: worst mass drift " << worst << ", relax iterations "
              << st.counter("relax_iterations") << ", excess left " << st.counter("excess_left") << ", matter in the core " << core.density
              << " (max " << core.maxDensity << ", " << core.cells << " cells) of " << mass << "\n";
    EXPECT_LT(worst, kMassTolerance);
    EXPECT_EQ(badValues(clay.grid()), 0u);
    EXPECT_EQ(st.counter("excess_left"), 0.0);
    EXPECT_GT(core.cells, 0u);
    EXPECT_LE(core.maxDensity, kCoreBound);
    EXPECT_LT(core.density, 1e-3);
}

TEST(HardCase, SheetOneVoxelThickStaysAsItIsAndDentsUnderAFinger)
{
    // A sheet of one layer of full cells (z = 0), held along its border.
    Clay clay;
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

TEST(HardCase, TenThousandStepSoakKeepsTheMass)
{
    // A free ball of clay with a small finger inside, wobbling around a circle of radius 3 a
    // quarter voxel a step (and up and down): the ball is carried, so every step moves all of
    // its matter -- a press that goes back and forth only carves its own hole once and then
    // moves in it without contact. Away from the origin, so that the tiny grids do not span
    // the eight top-level nodes around it; one thread, since the result does not depend on
    // threads and hand-offs dominate steps this small.
    tbb::global_control serial(tbb::global_control::max_allowed_parallelism, 1);
    const Vec3d o(64.0);
    const double radius = 3.0;
    Clay clay;
    clay.addSphere(o + Vec3d(radius, 0, 0), 3.5);
    Scene scene(clay);
    scene.setCountComponents(false);
    const Tool finger = Tool::sphere(2.0, 1.0);
    const auto pose = [&](int i) {
        const double t = 0.25 / radius * i;
        return at(o.x() + radius * std::cos(t), o.y() + radius * std::sin(t), o.z() + 0.5 * std::sin(3 * t));
    };
    const ToolId id = scene.addTool(finger, pose(0));
    const double mass = clay.mass();
    double worst = 0.0, worstExcess = 0.0;
    std::size_t bad = 0, overCap = 0, notFinite = 0, contacts = 0;
    const std::size_t cap = MassConservationParams{}.maxIterations;
    StepStats st;
    for (int i = 1; i <= 10000; ++i) {
        st = scene.moveTool(id, pose(i));
        worst = std::max(worst, std::abs(st.massAfter - mass) / mass);
        worstExcess = std::max(worstExcess, st.counter("excess_left"));
        if (st.counter("relax_iterations") > cap * st.substeps) ++overCap;
        if (!std::isfinite(st.counter("excess_left"))) ++notFinite;
        contacts += st.contact;
        if (i % 1000 == 0) bad += badValues(clay.grid());
    }
    const Vec3d c = centroid(clay, Coord(40), Coord(88));
    std::cout << "[ figures  ] soak: 10000 steps, " << contacts << " in contact, worst mass drift " << worst
              << ", worst excess left " << worstExcess << ", active voxels " << clay.activeVoxelCount()
              << ", centroid " << c - o << " from the circle's centre\n";
    EXPECT_LE(worst, kMassTolerance);
    EXPECT_EQ(bad, 0u);
    EXPECT_EQ(overCap, 0u);
    EXPECT_EQ(notFinite, 0u);
    EXPECT_EQ(contacts, 10000u); // the finger never left the clay
    EXPECT_EQ(st.counter("excess_left"), 0.0);
    // A last move of under half a voxel to the nearest cell centre, where the small finger has a core.
    const Vec3d p = scene.pose(id).translation;
    const Pose centred = at(std::round(p.x()), std::round(p.y()), std::round(p.z()));
    st = scene.moveTool(id, centred);
    EXPECT_EQ(st.counter("excess_left"), 0.0);
    expectEmptyCore(clay, finger, centred, "soak");
    // The clay stayed a compact piece (it lags the finger and drifts, but does not smear out).
    const auto bounds = clay.worldBounds();
    ASSERT_TRUE(bounds.has_value());
    std::cout << "[ figures  ] soak: clay extent " << bounds->extents() << "\n";
    EXPECT_LT(bounds->extents().length(), 30.0);
    EXPECT_LT(clay.activeVoxelCount(), 3u * makeSphere(3.5).activeVoxelCount());
}

TEST(HardCase, ClayAMillionVoxelsFromTheOriginGivesTheTranslatedResult)
{
    // 2^20 voxels along x and -2^20 along z: a multiple of every block size, so both runs see the
    // same cells up to the shift.
    const Coord shift(1 << 20, 0, -(1 << 20));
    PressRun origin(1.0, Coord(0)), far(1.0, shift);
    const double difference = maxDifference(origin.clay.grid(), far.clay.grid(), shift);
    std::cout << "[ figures  ] 2^20 voxels away: max density difference " << difference << ", masses "
              << origin.clay.mass() << " / " << far.clay.mass() << "\n";
    EXPECT_LE(difference, 1e-5);
    expectRelativelyNear(far.clay.mass(), origin.clay.mass(), kMassTolerance);
    expectRelativelyNear(far.clay.mass(), far.steps.front().massBefore, kMassTolerance);
    for (const StepStats& s : far.steps) expectTerminated(s);
    EXPECT_TRUE(far.steps.back().contact);
    EXPECT_EQ(badValues(far.clay.grid()), 0u);
    EXPECT_EQ(far.steps.back().counter("excess_left"), 0.0);
    expectEmptyCore(far.clay, far.finger, far.scene.pose(far.fingerId), "2^20 voxels away");
}

namespace {

/// The press at voxel size h, its invariants checked; returns its largest density difference to
/// the same press at voxel size 1.
double pressAtVoxelSize(double h)
{
    SCOPED_TRACE(h);
    const PressRun unit(1.0, Coord(0));
    PressRun scaled(h, Coord(0));
    const double difference = maxDifference(unit.clay.grid(), scaled.clay.grid());
    std::cout << "[ figures  ] voxel size " << h << ": max density difference to voxel size 1 " << difference
              << ", mass / h^3 " << scaled.clay.mass() / (h * h * h) << " vs " << unit.clay.mass() << "\n";
    expectRelativelyNear(scaled.clay.mass() / (h * h * h), unit.clay.mass(), kMassTolerance);
    expectRelativelyNear(scaled.clay.mass(), scaled.steps.front().massBefore, kMassTolerance);
    for (std::size_t i = 0; i < scaled.steps.size(); ++i) {
        expectTerminated(scaled.steps[i]);
        EXPECT_EQ(scaled.steps[i].substeps, unit.steps[i].substeps);
        EXPECT_TRUE(scaled.steps[i].contact);
    }
    EXPECT_EQ(badValues(scaled.clay.grid()), 0u);
    EXPECT_EQ(scaled.steps.back().counter("excess_left"), 0.0);
    expectEmptyCore(scaled.clay, scaled.finger, scaled.scene.pose(scaled.fingerId), "scaled voxel size");
    return difference;
}

} // namespace

TEST(HardCase, VoxelSize1e3GivesTheDensitiesOfVoxelSize1)
{
    EXPECT_LE(pressAtVoxelSize(1e3), 1e-5);
}

TEST(HardCase, VoxelSize1em4KeepsTheInvariants)
{
    pressAtVoxelSize(1e-4);
}

TEST(HardCase, VoxelSize1em4GivesTheDensitiesOfVoxelSize1)
{
    EXPECT_LE(pressAtVoxelSize(1e-4), 1e-5);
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
    {
        Scene alone(reference);
        alone.step();
    }
    Scene scene(clay);
    const ToolId id = scene.addTool(Tool::sphere(3.0, 1.0), at(1000, 0, 0));
    const StepStats st = scene.moveTool(id, at(1005, 3, -2));
    std::cout << "[ figures  ] far tool: cells touched " << st.counter("cells_touched") << ", relax iterations "
              << st.counter("relax_iterations") << ", max change " << maxDifference(clay.grid(), reference.grid()) << "\n";
    EXPECT_FALSE(st.contact);
    expectTerminated(st);
    EXPECT_EQ(st.counter("excess_left"), 0.0);
    EXPECT_EQ(st.counter("relax_iterations"), 0u);
    expectSameDensity(clay.grid(), reference.grid());
    expectRelativelyNear(st.massAfter, st.massBefore, kMassTolerance);
    EXPECT_EQ(badValues(clay.grid()), 0u);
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

TEST(HardCase, DensityExactlyAtTheTensionThresholdDoesNotGiveItsMatter)
{
    // Faint cells are those with 0 < density < lowDensity: strict. A full 6^3 block beside a
    // flat plateau of 6^3 cells at density v (flat: its gradient is 0 inside).
    const float justBelow = std::nextafter(0.3f, 0.0f);
    struct Case {
        double lowDensity;
        float value;
        bool gives;
    };
    // 0.3f lies above 0.3 (0.30000001...); double(0.3f) makes the threshold exactly the value.
    for (const Case& k : {Case{0.3, 0.3f, false}, Case{double(0.3f), 0.3f, false}, Case{0.3, justBelow, true},
                          Case{double(0.3f), justBelow, true}}) {
        SCOPED_TRACE(::testing::Message() << "lowDensity " << k.lowDensity << ", value " << k.value);
        std::vector<float> values(12 * 6 * 6);
        for (int x = 0; x < 12; ++x)
            for (int i = 0; i < 36; ++i) values[x * 36 + i] = x < 6 ? 1.0f : k.value;
        Clay clay = Clay::fromDense(values.data(), Coord(12, 6, 6));
        const auto before = clay.grid().deepCopy();
        Scene scene(clay);
        setLayerParam(scene, "surface_tension", "tension_threshold", double(k.lowDensity));
        const StepStats st = scene.step();
        expectTerminated(st);
        expectRelativelyNear(st.massAfter, st.massBefore, kMassTolerance);
        EXPECT_EQ(badValues(clay.grid()), 0u);
        const float centre = clay.sample({Vec3d(9, 2, 2)})[0]; // inside the plateau
        if (k.gives) {
            EXPECT_GT(st.counter("cells_touched"), 0u);
            EXPECT_NE(centre, k.value);
        } else {
            EXPECT_EQ(centre, k.value);
            expectSameDensity(clay.grid(), *before);
        }
    }
}

TEST(HardCase, DensityExactlyAtTheIsoIsClayAndMakesACrumb)
{
    // Crumbs are components of cells >= iso: a lone cell at exactly the iso is a crumb of one
    // cell, returned to the block; just below the iso it is neither a crumb nor faint (> 0.3) and
    // stays. 0.6f lies above 0.6 (0.60000002...); a clay of iso double(0.6f) makes it exact.
    const float justBelow = std::nextafter(0.6f, 0.0f);
    struct Case {
        double iso;
        float value;
        bool crumb;
    };
    for (const Case& k : {Case{0.6, 0.6f, true}, Case{double(0.6f), 0.6f, true}, Case{0.6, justBelow, false},
                          Case{double(0.6f), justBelow, false}}) {
        SCOPED_TRACE(::testing::Message() << "iso " << k.iso << ", value " << k.value);
        std::vector<float> values(10 * 6 * 6, 0.0f);
        for (int x = 0; x < 6; ++x)
            for (int i = 0; i < 36; ++i) values[x * 36 + i] = 1.0f;
        values[(9 * 6 + 2) * 6 + 2] = k.value; // (9, 2, 2), two void cells from the block
        Clay clay = Clay::fromDense(values.data(), Coord(10, 6, 6), 1.0, Coord(0), k.iso);
        const double mass = clay.mass();
        const auto before = clay.grid().deepCopy();
        Scene scene(clay);
        const StepStats st = scene.step();
        expectTerminated(st);
        EXPECT_EQ(badValues(clay.grid()), 0u);
        expectRelativelyNear(clay.mass(), mass, kMassTolerance);
        const float lone = clay.grid().tree().getValue(Coord(9, 2, 2));
        if (k.crumb) {
            EXPECT_EQ(st.counter("crumbs"), 1u);
            EXPECT_EQ(lone, 0.0f);
            EXPECT_FALSE(clay.grid().tree().isValueOn(Coord(9, 2, 2)));
            EXPECT_EQ(st.components, 1u);
        } else {
            EXPECT_EQ(st.counter("crumbs"), 0u);
            EXPECT_EQ(lone, k.value);
            expectSameDensity(clay.grid(), *before);
        }
    }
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
