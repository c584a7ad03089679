// Rigid tools (paper §3.1, §3.2.2): local densities, poses, placement and allowed directions.
#include "Fixtures.h"

#include "vdbclay/core/Clay.h"
#include "vdbclay/core/Errors.h"
#include "vdbclay/tools/Tool.h"

#include <gtest/gtest.h>
#include <openvdb/openvdb.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <string>

namespace {

using namespace vdbclay;
using namespace vdbclay::testing;
using openvdb::Coord;
using openvdb::Vec3d;

/// Sum of the active values, tiles counted voxel by voxel.
double densitySum(const openvdb::FloatGrid& grid)
{
    double sum = 0.0;
    for (auto it = grid.cbeginValueOn(); it; ++it) sum += double(*it) * double(it.getVoxelCount());
    return sum;
}

/// The unit step of each direction bit: +x, -x, +y, -y, +z, -z.
const Vec3d kAxes[6] = {Vec3d(1, 0, 0),  Vec3d(-1, 0, 0), Vec3d(0, 1, 0),
                        Vec3d(0, -1, 0), Vec3d(0, 0, 1),  Vec3d(0, 0, -1)};

openvdb::Mat3d rotationAboutZ(double angle)
{
    openvdb::Mat3d r = openvdb::Mat3d::identity();
    r(0, 0) = std::cos(angle);
    r(0, 1) = -std::sin(angle);
    r(1, 0) = std::sin(angle);
    r(1, 1) = std::cos(angle);
    return r;
}

Pose translation(const Vec3d& t)
{
    Pose pose;
    pose.translation = t;
    return pose;
}

/// Expects `call` to throw InvalidArgument whose message names `what`.
void expectInvalid(const std::function<void()>& call, const std::string& what)
{
    try {
        call();
        ADD_FAILURE() << "no exception; expected one naming " << what;
    } catch (const InvalidArgument& e) {
        EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
    }
}

TEST(Tool, SphereDensityIntegratesTheSoftEdge)
{
    // A tool sphere is centred on a lattice point, where the lattice sum oscillates about the
    // integral more than off-centre (-3.6e-3 at r = 4, +9.6e-4 at r = 10): radii from 13 voxels.
    for (double r : {13.7, 16.0, 20.0, 24.0}) {
        SCOPED_TRACE(r);
        const Tool tool = Tool::sphere(r, 1.0);
        expectRelativelyNear(densitySum(tool.localDensity()), sphereRampMass(r), 5e-4);
        expectDensitiesWithin(tool.localDensity(), 0.0f, 1.0f);
    }
    // World units: 16 voxels of 0.5.
    const Tool fine = Tool::sphere(8.0, 0.5);
    expectRelativelyNear(densitySum(fine.localDensity()) * 0.125, sphereRampMass(8.0, 0.5), 5e-4);
}

TEST(Tool, WholeVoxelTranslationReproducesTheDensityBitForBit)
{
    // h = 0.1 makes the world translation inexact in binary (0.3 / 0.1 != 3): it still counts.
    for (double h : {1.0, 0.1}) {
        SCOPED_TRACE(h);
        const Tool tool = Tool::capsule(Vec3d(-0.3, 0.1, 0.2) * h, Vec3d(4.1, 2.2, -1.3) * h, 2.6 * h, h);
        const Coord shift(3, -5, 17);
        const PlacedTool placed = tool.place(translation(shift.asVec3d() * h));
        ASSERT_EQ(placed.density->activeVoxelCount(), tool.localDensity().activeVoxelCount());
        auto acc = placed.density->getConstAccessor();
        std::size_t mismatches = 0;
        for (auto it = tool.localDensity().cbeginValueOn(); it; ++it)
            if (!acc.isValueOn(it.getCoord() + shift) || !sameBits(*it, acc.getValue(it.getCoord() + shift)))
                ++mismatches;
        EXPECT_EQ(mismatches, 0u);
        const openvdb::CoordBBox local = tool.localBounds();
        EXPECT_EQ(placed.bounds, openvdb::CoordBBox(local.min() + shift, local.max() + shift));
        EXPECT_EQ(placed.density->voxelSize()[0], h);
        // The directions move with it too.
        const PlacedTool unmoved = tool.place(Pose());
        auto dirs = placed.directions->getConstAccessor();
        std::size_t moved = 0;
        for (auto it = unmoved.directions->cbeginValueOn(); it; ++it)
            if (dirs.getValue(it.getCoord() + shift) != *it) ++moved;
        EXPECT_EQ(moved, 0u);
        EXPECT_EQ(placed.directions->activeVoxelCount(), unmoved.directions->activeVoxelCount());
    }
}

TEST(Tool, QuarterTurnOfABoxSwapsItsExtents)
{
    const Vec3d lo(-3.3, -2.0, -1.6), hi(5.2, 7.45, 4.0);
    const Tool tool = Tool::box(lo, hi, 1.0);
    Pose pose;
    pose.rotation = rotationAboutZ(0.5 * kPi); // local (x, y, z) -> world (-y, x, z)
    pose.translation = Vec3d(2.0, -1.0, 3.0);
    const PlacedTool placed = tool.place(pose);
    const Tool expected = Tool::box(Vec3d(-hi[1], lo[0], lo[2]) + pose.translation,
                                    Vec3d(-lo[1], hi[0], hi[2]) + pose.translation, 1.0);
    EXPECT_LE(maxDifference(*placed.density, expected.localDensity()), 1e-5);
    expectRelativelyNear(densitySum(*placed.density), (hi - lo).product(), 1e-6);
}

TEST(Tool, AnUnrotatedPlacementMatchesARotationByAHairsBreadth)
{
    // Unrotated, the tool is sampled axis by axis; a rotation of 1e-10 rad takes the general
    // path, point by point. The two agree to rounding: no sample is shifted, none dropped.
    const Tool tool = Tool::capsule(Vec3d(-5, 1, 0), Vec3d(9, -3, 4), 4.5, 1.0);
    Pose unrotated;
    unrotated.translation = Vec3d(10.3, -4.1, 2.7);
    Pose hair = unrotated;
    hair.rotation = openvdb::math::rotation<openvdb::Mat3d>(Vec3d(1, 2, 3).unit(), 1e-10);
    const PlacedTool a = tool.place(unrotated), b = tool.place(hair);
    ASSERT_GT(a.density->activeVoxelCount(), 1000u);
    EXPECT_EQ(a.density->activeVoxelCount(), b.density->activeVoxelCount());
    EXPECT_LE(maxDifference(*a.density, *b.density), 1e-6);
    std::size_t mismatches = 0;
    auto acc = b.directions->getConstAccessor();
    for (auto it = a.directions->cbeginValueOn(); it; ++it)
        if (acc.getValue(it.getCoord()) != *it) ++mismatches;
    EXPECT_LE(mismatches, a.directions->activeVoxelCount() / 1000);
    expectRelativelyNear(densitySum(*a.density), densitySum(tool.localDensity()), 2e-3);
}

TEST(Tool, PlacementDoesNotDependOnThreadCount)
{
    const Tool tool = Tool::capsule(Vec3d(-5, 1, 0), Vec3d(9, -3, 4), 4.5, 1.0);
    Pose pose;
    pose.rotation = openvdb::math::rotation<openvdb::Mat3d>(Vec3d(1, 2, 3).unit(), 0.7);
    pose.translation = Vec3d(10.3, -4.1, 2.7);
    const PlacedTool threaded = tool.place(pose);
    PlacedTool serial;
    {
        tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
        serial = tool.place(pose);
    }
    ASSERT_GT(threaded.density->activeVoxelCount(), 1000u);
    expectSameDensity(*threaded.density, *serial.density);
    EXPECT_EQ(threaded.directions->activeVoxelCount(), serial.directions->activeVoxelCount());
    std::size_t mismatches = 0;
    auto acc = serial.directions->getConstAccessor();
    for (auto it = threaded.directions->cbeginValueOn(); it; ++it)
        if (acc.getValue(it.getCoord()) != *it) ++mismatches;
    EXPECT_EQ(mismatches, 0u);
    // A rigid motion keeps the volume (up to the resampling of the soft edge).
    expectRelativelyNear(densitySum(*threaded.density), densitySum(tool.localDensity()), 2e-3);
}

TEST(Tool, SphereDirectionsPointOutward)
{
    const Tool tool = Tool::sphere(8.0, 1.0);
    const PlacedTool placed = tool.place(Pose());
    auto dirs = placed.directions->getConstAccessor();
    EXPECT_EQ(dirs.getValue(Coord(5, 0, 0)), directionBit(kPlusX));
    EXPECT_EQ(dirs.getValue(Coord(-6, 0, 0)), directionBit(kMinusX));
    EXPECT_EQ(dirs.getValue(Coord(0, 0, 7)), directionBit(kPlusZ));
    EXPECT_EQ(dirs.getValue(Coord(4, 4, 0)), directionBit(kPlusX) | directionBit(kPlusY));
    EXPECT_EQ(dirs.getValue(Coord(0, 0, 0)), kAllDirections);
    EXPECT_EQ(placed.directions->activeVoxelCount(), placed.density->activeVoxelCount());
    EXPECT_FALSE(dirs.isValueOn(Coord(10, 0, 0)));
    EXPECT_EQ(dirs.getValue(Coord(10, 0, 0)), kAllDirections);

    // No cell but the centre allows a move towards the centre.
    std::size_t inward = 0, cells = 0;
    for (auto it = placed.directions->cbeginValueOn(); it; ++it) {
        const Coord c = it.getCoord();
        if (c == Coord(0)) continue;
        ++cells;
        for (int bit = 0; bit < 6; ++bit)
            if ((*it >> bit & 1) && kAxes[bit].dot(c.asVec3d()) < 0.0) ++inward;
    }
    EXPECT_GT(cells, 2000u);
    EXPECT_EQ(inward, 0u);
}

TEST(Tool, PosedSphereDirectionsPointAwayFromItsCentre)
{
    const Tool tool = Tool::sphere(7.0, 1.0);
    Pose pose;
    pose.rotation = openvdb::math::rotation<openvdb::Mat3d>(Vec3d(1, -1, 2).unit(), 0.4);
    pose.translation = Vec3d(3.25, -2.5, 0.75);
    const PlacedTool placed = tool.place(pose);
    std::size_t inward = 0, cells = 0;
    for (auto it = placed.directions->cbeginValueOn(); it; ++it) {
        const Vec3d offset = it.getCoord().asVec3d() - pose.translation;
        if (offset.length() < 1.0) continue; // the cells around the centre have no outward direction
        ++cells;
        for (int bit = 0; bit < 6; ++bit)
            if ((*it >> bit & 1) && kAxes[bit].dot(offset) <= 0.0) ++inward;
    }
    EXPECT_GT(cells, 1000u);
    EXPECT_EQ(inward, 0u);
}

TEST(Tool, BoxInwardDistanceIsTheDistanceToTheNearestFace)
{
    // Faces on cell centres: the face cells are half full. Inside a box the nearest point of the
    // boundary is straight along one axis, so the Manhattan distance the propagation measures
    // equals the Chebyshev and Euclidean ones: 0.5 (the half voxel of ramp outside the face) +
    // the distance to the nearest face.
    const Vec3d half(5.0, 3.0, 4.0);
    const Tool tool = Tool::box(-half, half, 1.0);
    auto dist = tool.inwardDistance().getConstAccessor();
    EXPECT_FLOAT_EQ(dist.getValue(Coord(0, 0, 0)), 3.5f);
    EXPECT_FLOAT_EQ(dist.getValue(Coord(4, 0, 0)), 1.5f);
    EXPECT_FLOAT_EQ(dist.getValue(Coord(-3, 1, 2)), 2.5f);
    EXPECT_FLOAT_EQ(dist.getValue(Coord(5, 0, 0)), 0.5f);  // a face cell: its density
    EXPECT_FLOAT_EQ(dist.getValue(Coord(5, 3, 0)), 0.25f); // an edge cell: its density
    EXPECT_FLOAT_EQ(dist.getValue(Coord(6, 0, 0)), 0.0f);  // outside

    std::size_t wrong = 0, full = 0;
    auto density = tool.localDensity().getConstAccessor();
    for (auto it = tool.inwardDistance().cbeginValueOn(); it; ++it) {
        if (density.getValue(it.getCoord()) < 1.0f) continue;
        ++full;
        double nearest = 1e9;
        for (int a = 0; a < 3; ++a) nearest = std::min(nearest, half[a] + 0.5 - std::abs(it.getCoord()[a]));
        if (*it != float(nearest)) ++wrong;
    }
    EXPECT_EQ(full, 9u * 5u * 7u);
    EXPECT_EQ(wrong, 0u);

    // The box's directions: straight out of the nearest face.
    const PlacedTool placed = tool.place(Pose());
    auto dirs = placed.directions->getConstAccessor();
    EXPECT_EQ(dirs.getValue(Coord(3, 0, 1)), directionBit(kPlusX));
    EXPECT_EQ(dirs.getValue(Coord(0, -2, 0)), directionBit(kMinusY));
    EXPECT_EQ(dirs.getValue(Coord(1, 0, -3)), directionBit(kMinusZ));
}

TEST(Tool, SculptedClayAsToolMatchesTheSphereTool)
{
    // Radii of 7 and 20 voxels: the larger one has a full interior stored as tiles.
    for (double h : {1.0, 0.5}) {
        SCOPED_TRACE(h);
        const double r = (h == 1.0 ? 7.0 : 20.0) * h;
        Clay clay(h);
        clay.setSculptEdge(SculptEdge::Centred); // a tool's own edge, to compare bit for bit
        clay.addSphere(Vec3d(0.0), r);
        if (h == 0.5) {
            EXPECT_GT(clay.statistics().tileCount, 0u);
        }
        const Tool fromClay = Tool::fromDensity(clay.grid());
        const Tool sphere = Tool::sphere(r, h);
        EXPECT_EQ(fromClay.voxelSize(), h);
        EXPECT_EQ(fromClay.localDensity().activeVoxelCount(), sphere.localDensity().activeVoxelCount());
        EXPECT_LE(maxDifference(fromClay.localDensity(), sphere.localDensity()), 1e-6);
        EXPECT_LE(maxDifference(fromClay.inwardDistance(), sphere.inwardDistance()), 1e-6);
    }
}

TEST(Tool, ClosedMeshMatchesTheBoxTool)
{
    const openvdb::Vec3s lo(-4.5f, -3.5f, -2.5f), hi(4.5f, 3.5f, 6.0f);
    const Tool mesh = Tool::fromMesh(makeBoxMesh(lo, hi), 1.0);
    const Tool box = Tool::box(Vec3d(lo), Vec3d(hi), 1.0);
    expectRelativelyNear(densitySum(mesh.localDensity()), densitySum(box.localDensity()), 0.02);
    expectRelativelyNear(densitySum(box.localDensity()), 9.0 * 7.0 * 8.5, 1e-6);
    // The interiors agree: the same full cells away from the soft edge.
    EXPECT_EQ(mesh.localDensity().tree().getValue(Coord(0, 0, 0)), 1.0f);
    EXPECT_EQ(mesh.localDensity().tree().getValue(Coord(3, -2, 4)), 1.0f);
}

TEST(Tool, CylinderHasItsVolume)
{
    const double r = 6.0, length = 20.0;
    // Along an axis and tilted (the axis (12, 16, 0) / 20).
    const Vec3d ends[2][2] = {{Vec3d(0, 0, -10), Vec3d(0, 0, 10)}, {Vec3d(-6.2, -8.1, 0.3), Vec3d(5.8, 7.9, 0.3)}};
    for (const auto& end : ends) {
        SCOPED_TRACE(end[1]);
        const Tool tool = Tool::cylinder(end[0], end[1], r, 1.0);
        expectRelativelyNear(densitySum(tool.localDensity()), kPi * r * r * length, 0.01);
        // Flat caps: the axis point one voxel beyond an end is empty, unlike a capsule's.
        const Vec3d axis = (end[1] - end[0]).unit();
        const Coord beyond = Coord::round(end[1] + 1.5 * axis);
        EXPECT_EQ(tool.localDensity().tree().getValue(beyond), 0.0f);
    }
}

TEST(Tool, CapsuleIntegratesTheSoftEdge)
{
    const Vec3d a(0.3, -0.2, -7.1), b(2.9, 12.4, 3.3);
    const Tool tool = Tool::capsule(a, b, 3.3, 1.0);
    expectRelativelyNear(densitySum(tool.localDensity()), capsuleRampMass(3.3, (b - a).length()), 2e-3);
}

TEST(Tool, RejectsBadInput)
{
    const Tool tool = Tool::sphere(3.0, 1.0);
    Pose scaled;
    scaled.rotation = 1.1 * openvdb::Mat3d::identity();
    expectInvalid([&] { tool.place(scaled); }, "pose.rotation");
    Pose sheared;
    sheared.rotation(0, 1) = 0.01;
    expectInvalid([&] { tool.place(sheared); }, "pose.rotation");
    Pose mirrored;
    mirrored.rotation(2, 2) = -1.0;
    expectInvalid([&] { tool.place(mirrored); }, "determinant");
    Pose nanRotation;
    nanRotation.rotation(1, 1) = std::nan("");
    expectInvalid([&] { tool.place(nanRotation); }, "pose.rotation");
    expectInvalid([&] { tool.place(translation(Vec3d(0.0, std::nan(""), 0.0))); }, "pose.translation");
    expectInvalid([&] { tool.place(translation(Vec3d(INFINITY, 0.0, 0.0))); }, "pose.translation");

    expectInvalid([] { Tool::sphere(0.0, 1.0); }, "radius");
    expectInvalid([] { Tool::sphere(-2.0, 1.0); }, "radius");
    expectInvalid([] { Tool::sphere(2.0, 0.0); }, "voxel_size");
    expectInvalid([] { Tool::sphere(2.0, std::nan("")); }, "voxel_size");
    expectInvalid([] { Tool::capsule(Vec3d(0.0), Vec3d(1.0), -1.0, 1.0); }, "radius");
    expectInvalid([] { Tool::cylinder(Vec3d(0.0), Vec3d(0, 0, 5), 0.0, 1.0); }, "radius");
    expectInvalid([] { Tool::cylinder(Vec3d(1.0), Vec3d(1.0), 2.0, 1.0); }, "a and b");
    expectInvalid([] { Tool::box(Vec3d(1, 0, 0), Vec3d(0, 1, 1), 1.0); }, "min_corner");
    expectInvalid([] { Tool::fromDensity(*openvdb::FloatGrid::create(0.0f)); }, "density > 0");
    // A rejected pose leaves the tool usable.
    EXPECT_GT(tool.place(Pose()).density->activeVoxelCount(), 100u);
}

} // namespace

namespace {

/// Follows the first allowed direction of each cell from `c` while `inside` holds it, at most
/// `most` steps: how many steps it took, and how many of the cells passed allowed a direction of
/// `unwanted` (added to `unwantedCells`).
std::size_t stepsOut(Coord c, const openvdb::Int32Grid::ConstAccessor& dirs, const openvdb::FloatGrid::ConstAccessor& inside,
                     int unwanted, std::size_t most, std::size_t& unwantedCells)
{
    std::size_t steps = 0;
    while (inside.isValueOn(c) && steps < most) {
        const int mask = dirs.getValue(c);
        if (mask & unwanted) ++unwantedCells;
        int bit = 0;
        while (!((mask >> bit) & 1)) ++bit;
        c = c + Coord(int(kAxes[bit].x()), int(kAxes[bit].y()), int(kAxes[bit].z()));
        ++steps;
    }
    return steps;
}

} // namespace

TEST(Tool, OverlaidPlatesThatMeetLetTheMatterBetweenThemOutSideways)
{
    // Two plates whose faces meet at z = 0: there each cell is half full of either, and each
    // plate's outward direction points into the other.
    const PlacedTool below = Tool::box(Vec3d(-6, -6, -3), Vec3d(6, 6, 0), 1.0).place(Pose());
    const PlacedTool above = Tool::box(Vec3d(-6, -6, 0), Vec3d(6, 6, 3), 1.0).place(Pose());
    const PlacedTool room = overlayTools({&below, &above});
    auto dirs = room.directions->getConstAccessor();
    auto density = room.density->getConstAccessor();
    EXPECT_EQ(below.directions->tree().getValue(Coord(0, 0, 0)), directionBit(kPlusZ));
    EXPECT_EQ(above.directions->tree().getValue(Coord(0, 0, 0)), directionBit(kMinusZ));
    EXPECT_EQ(density.getValue(Coord(0, 0, 0)), 1.0f);
    EXPECT_EQ(room.directions->activeVoxelCount(), room.density->activeVoxelCount());
    // Covered by one plate: its own directions.
    EXPECT_EQ(dirs.getValue(Coord(0, 0, 1)), directionBit(kMinusZ));
    EXPECT_EQ(dirs.getValue(Coord(2, -1, -1)), directionBit(kPlusZ));
    // On the rim both plates allow +x: that is kept.
    EXPECT_EQ(dirs.getValue(Coord(6, 0, 0)), directionBit(kPlusX));
    EXPECT_EQ(dirs.getValue(Coord(-6, -6, 0)), directionBit(kMinusX) | directionBit(kMinusY));
    // Inside the contact, towards the nearest rim, never into a plate.
    EXPECT_EQ(dirs.getValue(Coord(0, 0, 0)), directionBit(kPlusX) | directionBit(kMinusX) | directionBit(kPlusY) | directionBit(kMinusY));
    EXPECT_EQ(dirs.getValue(Coord(3, 1, 0)), directionBit(kPlusX));
    EXPECT_EQ(dirs.getValue(Coord(-4, 4, 0)), directionBit(kMinusX) | directionBit(kPlusY));
    // From every cell of the contact, following the first allowed direction leaves both plates
    // within 6 steps, through the contact only.
    std::size_t longest = 0, intoAPlate = 0;
    for (int x = -6; x <= 6; ++x)
        for (int y = -6; y <= 6; ++y)
            longest = std::max(longest, stepsOut(Coord(x, y, 0), dirs, density,
                                                 directionBit(kPlusZ) | directionBit(kMinusZ), 50, intoAPlate));
    EXPECT_EQ(intoAPlate, 0u);
    EXPECT_EQ(longest, 7u); // from the centre: 6 cells to the rim, then out
}

TEST(Tool, AFingerPressedOnItsTableLetsTheMatterUnderItOutAlongTheTable)
{
    // A ball whose bottom cells sit just above a table's full cells: their outward directions
    // lead down into the table, where no clay fits. With the table a support they are walled
    // off, and those cells lead along the table to the ball's rim; as two tools alike (no
    // support), the ball's own directions stay.
    const PlacedTool table = Tool::box(Vec3d(-12, -12, -4), Vec3d(12, 12, -0.5), 1.0).place(Pose());
    Pose pose;
    pose.translation = Vec3d(0, 0, 3.0);
    const PlacedTool finger = Tool::sphere(3.0, 1.0).place(pose);
    ASSERT_EQ(table.density->tree().getValue(Coord(0, 0, -1)), 1.0f);
    ASSERT_EQ(finger.directions->tree().getValue(Coord(0, 0, 0)), directionBit(kMinusZ));
    const PlacedTool alike = overlayTools({&table, &finger});
    const PlacedTool pressed = overlayTools({&table, &finger}, 1);
    EXPECT_EQ(alike.directions->tree().getValue(Coord(0, 0, 0)), directionBit(kMinusZ));
    const int sideways = directionBit(kPlusX) | directionBit(kMinusX) | directionBit(kPlusY) | directionBit(kMinusY);
    auto dirs = pressed.directions->getConstAccessor();
    EXPECT_EQ(dirs.getValue(Coord(0, 0, 0)), sideways);
    // From every bottom cell of the ball, following the first allowed direction never points
    // into the table and leaves the ball within 4 steps.
    auto density = finger.density->getConstAccessor();
    std::size_t longest = 0, intoTheTable = 0, bottomCells = 0;
    for (int x = -3; x <= 3; ++x)
        for (int y = -3; y <= 3; ++y) {
            if (!density.isValueOn(Coord(x, y, 0))) continue;
            ++bottomCells;
            longest = std::max(longest, stepsOut(Coord(x, y, 0), dirs, density, directionBit(kMinusZ), 20, intoTheTable));
        }
    EXPECT_GT(bottomCells, 4u);
    EXPECT_EQ(intoTheTable, 0u);
    EXPECT_LE(longest, 4u);
}

TEST(Tool, OverlaidToolsAllowOnlyTheDirectionsLeadingOutOfAll)
{
    // Two balls overlapping along x: where both cover a cell, every direction it allows is one
    // each ball allows; elsewhere the single ball's own; and the densities add up, clamped.
    const Tool ball = Tool::sphere(5.0, 1.0);
    const PlacedTool left = ball.place(Pose());
    Pose shifted;
    shifted.translation = Vec3d(4, 0, 0);
    const PlacedTool right = ball.place(shifted);
    const PlacedTool room = overlayTools({&left, &right});
    auto l = left.directions->getConstAccessor(), r = right.directions->getConstAccessor();
    auto ld = left.density->getConstAccessor(), rd = right.density->getConstAccessor();
    std::size_t both = 0, wrong = 0, badDensity = 0;
    for (auto it = room.directions->cbeginValueOn(); it; ++it) {
        const Coord c = it.getCoord();
        const bool inLeft = ld.isValueOn(c), inRight = rd.isValueOn(c);
        const int mask = *it;
        if (inLeft && inRight) {
            ++both;
            if ((l.getValue(c) & r.getValue(c)) && mask != (l.getValue(c) & r.getValue(c))) ++wrong;
        } else if (mask != (inLeft ? l.getValue(c) : r.getValue(c))) {
            ++wrong;
        }
        if (room.density->tree().getValue(c) != std::min(1.0f, ld.getValue(c) + rd.getValue(c))) ++badDensity;
        if (mask == 0) ++wrong;
    }
    EXPECT_GT(both, 100u);
    EXPECT_EQ(wrong, 0u);
    EXPECT_EQ(badDensity, 0u);
    // A cell in the lens between the centres: each ball pushes it towards the other's side.
    EXPECT_EQ(left.directions->tree().getValue(Coord(3, 0, 3)) & right.directions->tree().getValue(Coord(3, 0, 3)),
              directionBit(kPlusZ));
    EXPECT_EQ(room.directions->tree().getValue(Coord(3, 0, 3)), directionBit(kPlusZ));
}

TEST(Tool, IndexPoseDoesNotDependOnTheVoxelSize)
{
    // A caller's pose x * h comes back as x voxels exactly at every voxel size, although the
    // division alone misses some (10.5e-4 / 1e-4 = 10.500000000000002).
    ASSERT_NE(10.5e-4 / 1e-4, 10.5);
    const openvdb::Mat3d turn = openvdb::math::rotation<openvdb::Mat3d>(Vec3d(1, 2, -1).unit(), 0.3);
    std::size_t inexact = 0, cases = 0;
    for (double h : {1e-4, 0.1, 0.3, 1.0, 1e3})
        for (int i = -48; i <= 48; ++i) {
            const Vec3d voxels(0.25 * i, 11.0 - 0.25 * i, (1 << 20) + 0.5 * i);
            Pose world;
            world.rotation = turn;
            world.translation = voxels * h;
            const Pose index = toIndexPose(world, h);
            ++cases;
            if (index.translation != voxels || index.rotation != turn) ++inexact;
        }
    EXPECT_EQ(inexact, 0u) << "of " << cases;
    // Any other translation moves by at most half the quantum.
    Pose odd;
    odd.translation = Vec3d(0.1234567891, -7.777777777, 3.0e-9);
    const Pose index = toIndexPose(odd, 1.0);
    for (int a = 0; a < 3; ++a) EXPECT_LE(std::abs(index.translation[a] - odd.translation[a]), 0.5 * kIndexTranslationQuantum);
    EXPECT_EQ(index.translation[2], 0.0);
    Pose bad;
    bad.translation = Vec3d(std::nan(""), 0, 0);
    EXPECT_THROW(toIndexPose(bad, 1.0), InvalidArgument);
    EXPECT_THROW(toIndexPose(Pose(), 0.0), InvalidArgument);
}
