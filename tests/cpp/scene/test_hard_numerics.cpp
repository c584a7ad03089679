// Hard cases of the deformation model (paper §3): numerics: a ten-thousand-step soak, clay far from the origin, voxel sizes from 1e-4 to 1e3. Each asserts the invariants of a step
// (HardCaseFixtures.h) and its own figure.
#include "HardCaseFixtures.h"

#include <tbb/global_control.h>

using namespace vdbclay;
using namespace vdbclay::testing;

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
    const std::size_t cap = std::size_t(defaultParam<std::int64_t>("mass_conservation", "max_relax_iterations"));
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
