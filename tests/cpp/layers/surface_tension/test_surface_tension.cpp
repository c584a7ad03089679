// Layer 3, surface tension (§3.3): faint flat cells give their matter to denser ones, a stretched
// neck separates, crumbs are eaten by the clay or dropped, tools are respected, the result is
// deterministic with any number of threads, and both passes agree with the dense reference.
#include "layers/surface_tension/DenseSurfaceTension.h"
#include "Fixtures.h"

#include "vdbclay/core/Clay.h"
#include "vdbclay/core/Errors.h"
#include "vdbclay/layers/surface_tension/SurfaceTension.h"

#include <gtest/gtest.h>
#include <openvdb/openvdb.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <iostream>
#include <limits>
#include <random>
#include <set>
#include <vector>

namespace {

using openvdb::Coord;
using openvdb::FloatGrid;
using vdbclay::applySurfaceTension;
using vdbclay::SurfaceTensionParams;
using vdbclay::SurfaceTensionStats;
using vdbclay::testing::expectRelativelyNear;
using vdbclay::testing::expectSameDensity;

double radiusOf(const Coord& c) { return c.asVec3d().length(); }

FloatGrid::Ptr sphereGrid(double radius, const openvdb::Vec3d& center = openvdb::Vec3d(0.0))
{
    vdbclay::Clay clay;
    clay.addSphere(center, radius);
    return clay.grid().deepCopy();
}

/// A radius-8 sphere in a faint haze of density 0.05 between radii 9.5 and 11.
FloatGrid::Ptr hazySphere()
{
    FloatGrid::Ptr grid = sphereGrid(8.0);
    auto acc = grid->getAccessor();
    for (auto c = openvdb::CoordBBox(Coord(-11), Coord(11)).begin(); c; ++c) {
        const double r = radiusOf(*c);
        if (r >= 9.5 && r <= 11.0) acc.setValueOn(*c, 0.05f);
    }
    return grid;
}

/// The fog-volume invariant: active iff > 0, inactive values exactly 0, all finite.
void expectFogInvariant(const FloatGrid& grid)
{
    std::size_t bad = 0;
    for (auto it = grid.cbeginValueAll(); it; ++it) {
        if (!std::isfinite(*it)) ++bad;
        else if (it.isValueOn() ? !(*it > 0.0f) : *it != 0.0f) ++bad;
    }
    EXPECT_EQ(bad, 0u);
}

/// Number of 6-connected components of the cells (tiles included) whose density passes `keep`.
std::size_t componentCount(const FloatGrid& grid, const std::function<bool(float)>& keep)
{
    std::set<Coord> cells;
    for (auto it = grid.cbeginValueOn(); it; ++it) {
        if (!keep(*it)) continue;
        openvdb::CoordBBox box;
        it.getBoundingBox(box);
        for (auto c = box.begin(); c; ++c) cells.insert(*c);
    }
    std::size_t count = 0;
    while (!cells.empty()) {
        ++count;
        std::vector<Coord> stack{*cells.begin()};
        cells.erase(cells.begin());
        while (!stack.empty()) {
            const Coord c = stack.back();
            stack.pop_back();
            for (int axis = 0; axis < 3; ++axis)
                for (int step : {-1, 1}) {
                    Coord n = c;
                    n[axis] += step;
                    if (cells.erase(n)) stack.push_back(n);
                }
        }
    }
    return count;
}

std::size_t activeComponents(const FloatGrid& grid)
{
    return componentCount(grid, [](float v) { return v > 0.0f; });
}
std::size_t denseComponents(const FloatGrid& grid, double iso = 0.6)
{
    return componentCount(grid, [iso](float v) { return double(v) >= iso; });
}

/// Sets a 2x2x2 cube of full cells whose lowest corner is `lo`; returns its mass.
double addCube(FloatGrid& grid, const Coord& lo)
{
    auto acc = grid.getAccessor();
    for (auto c = openvdb::CoordBBox(lo, lo.offsetBy(1)).begin(); c; ++c) acc.setValueOn(*c, 1.0f);
    return 8.0;
}

TEST(SurfaceTension, HazeIsGatheredOntoTheSphere)
{
    FloatGrid::Ptr grid = hazySphere();
    const double massBefore = vdbclay::testing::densitySum(*grid);
    const auto nearSphere = [](const Coord& c) { return radiusOf(c) <= 9.0; };
    const double sphereBefore = vdbclay::testing::densitySumWhere(*grid, nearSphere);
    const double hazeMass = massBefore - sphereBefore;
    ASSERT_GT(hazeMass, 50.0);

    const SurfaceTensionStats first = applySurfaceTension(*grid, nullptr, SurfaceTensionParams());
    EXPECT_GT(first.cellsMoved, 1000u);
    for (int i = 0; i < 2; ++i) applySurfaceTension(*grid, nullptr, SurfaceTensionParams());

    std::size_t hazeLeft = 0;
    for (auto it = grid->cbeginValueOn(); it; ++it)
        if (radiusOf(it.getCoord()) > 10.0 && *it > 0.01f) ++hazeLeft;
    EXPECT_EQ(hazeLeft, 0u);
    expectRelativelyNear(vdbclay::testing::densitySum(*grid), massBefore, 1e-6);
    // The haze went onto the sphere's border.
    expectRelativelyNear(vdbclay::testing::densitySumWhere(*grid, nearSphere), sphereBefore + hazeMass, 1e-6);
    expectFogInvariant(*grid);
}

TEST(SurfaceTension, CrispShapesAreLeftAlone)
{
    struct Case {
        const char* name;
        std::function<void(vdbclay::Clay&)> build;
    };
    const std::vector<Case> cases = {
        {"sphere r8", [](vdbclay::Clay& c) { c.addSphere(openvdb::Vec3d(0.0), 8.0); }},
        {"sphere r5.3 off-grid", [](vdbclay::Clay& c) { c.addSphere(openvdb::Vec3d(0.3, -0.4, 0.45), 5.3); }},
        {"capsule", [](vdbclay::Clay& c) { c.addCapsule(openvdb::Vec3d(-5, 0, 0), openvdb::Vec3d(5, 2, 1), 3.4); }},
    };
    for (const Case& c : cases) {
        SCOPED_TRACE(c.name);
        vdbclay::Clay clay;
        c.build(clay);
        FloatGrid::Ptr grid = clay.grid().deepCopy();
        const SurfaceTensionStats stats = applySurfaceTension(*grid, nullptr, SurfaceTensionParams());
        EXPECT_EQ(stats.cellsMoved, 0u);
        EXPECT_EQ(stats.crumbsRemoved, 0u);
        expectSameDensity(*grid, clay.grid());
    }
}

TEST(SurfaceTension, FaintBoxEdgesSettle)
{
    // A box's soft edge is the product of the faces' ramps: along its edges and corners cells of
    // density 0.01 and 0.001 sit between faint neighbours, flat; they go to the faces.
    vdbclay::Clay clay;
    // the centred edge's product of ramps
    clay.setSculptEdge(vdbclay::SculptEdge::Centred);
    clay.addBox(openvdb::Vec3d(-4.6), openvdb::Vec3d(4.6, 3.2, 2.7));
    FloatGrid::Ptr grid = clay.grid().deepCopy();
    const double massBefore = vdbclay::testing::densitySum(*grid);
    std::vector<std::size_t> moved;
    for (int i = 0; i < 4; ++i) moved.push_back(applySurfaceTension(*grid, nullptr, SurfaceTensionParams()).cellsMoved);
    EXPECT_GT(moved.front(), 0u);
    EXPECT_EQ(moved.back(), 0u);
    EXPECT_LT(grid->activeVoxelCount(), clay.grid().activeVoxelCount());
    EXPECT_EQ(denseComponents(*grid), 1u);
    expectRelativelyNear(vdbclay::testing::densitySum(*grid), massBefore, 1e-6);
    expectFogInvariant(*grid);
}

TEST(SurfaceTension, FaintTilesAreSeen)
{
    // A full tile block and, beside it, a faint tile: no leaf at all, yet the faint cells within
    // reach (layers y = 9..15, 8 x 8 each; layer 8 sits on a steep step) give to the block.
    FloatGrid::Ptr grid = FloatGrid::create(0.0f);
    grid->fill(openvdb::CoordBBox(Coord(0, 0, 0), Coord(7, 7, 7)), 1.0f, true);
    grid->fill(openvdb::CoordBBox(Coord(0, 8, 0), Coord(7, 15, 7)), 0.1f, true);
    ASSERT_EQ(grid->tree().leafCount(), 0u);
    const double massBefore = vdbclay::testing::densitySum(*grid);
    EXPECT_EQ(applySurfaceTension(*grid, nullptr, SurfaceTensionParams()).cellsMoved, 7u * 64u);
    EXPECT_EQ(vdbclay::testing::densitySumWhere(*grid, [](const Coord& c) { return c.y() >= 9; }), 0.0);
    expectRelativelyNear(vdbclay::testing::densitySum(*grid), massBefore, 1e-6);
    expectFogInvariant(*grid);
}

TEST(SurfaceTension, AFaintTileOfAnUpperNodeIsSeenToo)
{
    // A faint 128^3 tile (one value of an upper internal node) and a full 8^3 tile beside its
    // +x face. With a search of one step and any gradient allowed (so that the 2 M faint cells
    // cost little), exactly the faint layer touching the block gives it its matter.
    FloatGrid::Ptr grid = FloatGrid::create(0.0f);
    grid->fill(openvdb::CoordBBox(Coord(0, 0, 0), Coord(127, 127, 127)), 0.1f, true);
    grid->fill(openvdb::CoordBBox(Coord(128, 0, 0), Coord(135, 7, 7)), 1.0f, true);
    ASSERT_EQ(grid->tree().leafCount(), 0u);
    SurfaceTensionParams params;
    params.searchRadius = 1;
    params.targetGradient = 1.0;
    const double massBefore = vdbclay::testing::densitySum(*grid);
    EXPECT_EQ(applySurfaceTension(*grid, nullptr, params).cellsMoved, 64u);
    EXPECT_EQ(vdbclay::testing::densitySumWhere(
                  *grid, [](const Coord& c) { return c.x() == 127 && c.y() <= 7 && c.z() <= 7; }),
              0.0);
    expectRelativelyNear(vdbclay::testing::densitySum(*grid), massBefore, 1e-6);
    expectFogInvariant(*grid);
}

TEST(SurfaceTension, FaintMatterGoesToTheClayNotToADenserFaintNeighbour)
{
    // A faint plateau (0.2, x in [0, 2]) with one slightly denser faint cell (0.25) in its
    // middle, and a block of clay from x = 4. Each faint cell's closest denser cell is the 0.25
    // one, where the plateau's matter would gather, cross the iso value and grow a spike; its
    // closest cells of the clay are the block's face, two to four steps away.
    FloatGrid::Ptr grid = FloatGrid::create(0.0f);
    auto acc = grid->getAccessor();
    for (int x = 4; x <= 11; ++x)
        for (int y = -4; y <= 4; ++y)
            for (int z = -4; z <= 4; ++z) acc.setValueOn(Coord(x, y, z), 1.0f);
    for (int x = 0; x <= 2; ++x)
        for (int y = -2; y <= 2; ++y)
            for (int z = -2; z <= 2; ++z) acc.setValueOn(Coord(x, y, z), 0.2f);
    acc.setValueOn(Coord(1, 0, 0), 0.25f);
    const auto plateau = [](const Coord& c) { return c.x() <= 2; };
    const auto block = [](const Coord& c) { return c.x() >= 4; };
    const double plateauBefore = vdbclay::testing::densitySumWhere(*grid, plateau);
    const double blockBefore = vdbclay::testing::densitySumWhere(*grid, block);

    const SurfaceTensionStats stats = applySurfaceTension(*grid, nullptr, SurfaceTensionParams());

    EXPECT_EQ(stats.cellsMoved, 75u); // every plateau cell gave
    EXPECT_EQ(vdbclay::testing::densitySumWhere(*grid, plateau), 0.0);
    EXPECT_NEAR(vdbclay::testing::densitySumWhere(*grid, block), blockBefore + plateauBefore, 1e-5);
    EXPECT_EQ(grid->tree().getValue(Coord(1, 0, 0)), 0.0f);
    expectFogInvariant(*grid);
}

TEST(SurfaceTension, FaintMatterFillsTheFlatSurfaceRatherThanFeedingATip)
{
    // A flat block (top z = 0) with a two-cell spike at x = y = 0, and one faint cell at
    // (2, 0, 2): the spike's tip (0, 0, 2) and the surface cell (2, 0, 0) below it are both two
    // steps away. By density alone each would take half, and the tip would grow; weighted by
    // 1 + k^4 (k the neighbours in the clay: 1 for the tip, 5 for the surface cell) the surface
    // takes 626 / 628 of it.
    FloatGrid::Ptr grid = FloatGrid::create(0.0f);
    auto acc = grid->getAccessor();
    for (int x = -6; x <= 6; ++x)
        for (int y = -6; y <= 6; ++y)
            for (int z = -5; z <= 0; ++z) acc.setValueOn(Coord(x, y, z), 1.0f);
    acc.setValueOn(Coord(0, 0, 1), 1.0f);
    acc.setValueOn(Coord(0, 0, 2), 1.0f);
    const Coord faint(2, 0, 2), tip(0, 0, 2), flat(2, 0, 0);
    acc.setValueOn(faint, 0.1f);
    const double mass = vdbclay::testing::densitySum(*grid);

    const SurfaceTensionStats stats = applySurfaceTension(*grid, nullptr, SurfaceTensionParams());

    const double toTip = double(grid->tree().getValue(tip)) - 1.0, toFlat = double(grid->tree().getValue(flat)) - 1.0;
    std::cout << "[ figures  ] faint cell between a tip and a flat surface: tip took " << toTip << ", surface "
              << toFlat << " of 0.1\n";
    EXPECT_EQ(stats.cellsMoved, 1u);
    EXPECT_EQ(grid->tree().getValue(faint), 0.0f);
    EXPECT_NEAR(toFlat, 0.1 * 626.0 / 628.0, 1e-6);
    EXPECT_NEAR(toTip, 0.1 * 2.0 / 628.0, 1e-6);
    EXPECT_NEAR(vdbclay::testing::densitySum(*grid), mass, 1e-5);
    expectFogInvariant(*grid);
}

TEST(SurfaceTension, StretchedNeckSeparatesIntoTwoParts)
{
    // Two blocks whose faces (density 0.5) are joined by a one-voxel neck of density 0.2.
    vdbclay::Clay clay;
    clay.addBox(openvdb::Vec3d(-10, -4, -4), openvdb::Vec3d(-2, 4, 4));
    clay.addBox(openvdb::Vec3d(2, -4, -4), openvdb::Vec3d(10, 4, 4));
    FloatGrid::Ptr grid = clay.grid().deepCopy();
    auto acc = grid->getAccessor();
    const std::vector<Coord> neck = {Coord(-1, 0, 0), Coord(0, 0, 0), Coord(1, 0, 0)};
    for (const Coord& c : neck) acc.setValueOn(c, 0.2f);
    ASSERT_EQ(activeComponents(*grid), 1u);
    const auto left = [](const Coord& c) { return c.x() < 0; };
    const auto right = [](const Coord& c) { return c.x() > 0; };
    const double leftBefore = vdbclay::testing::densitySumWhere(clay.grid(), left), rightBefore = vdbclay::testing::densitySumWhere(clay.grid(), right);
    const double massBefore = vdbclay::testing::densitySum(*grid);

    for (int i = 0; i < 3; ++i) applySurfaceTension(*grid, nullptr, SurfaceTensionParams());

    const auto after = grid->getConstAccessor();
    for (const Coord& c : neck) {
        EXPECT_FALSE(after.isValueOn(c));
        EXPECT_EQ(after.getValue(c), 0.0f);
    }
    EXPECT_EQ(activeComponents(*grid), 2u);
    EXPECT_EQ(denseComponents(*grid), 2u);
    expectRelativelyNear(vdbclay::testing::densitySum(*grid), massBefore, 1e-6);
    // The middle cell is shared between the two equally dense faces: each side takes 0.3.
    EXPECT_NEAR(vdbclay::testing::densitySumWhere(*grid, left), leftBefore + 0.3, 1e-5);
    EXPECT_NEAR(vdbclay::testing::densitySumWhere(*grid, right), rightBefore + 0.3, 1e-5);
    expectFogInvariant(*grid);
}

TEST(SurfaceTension, CrumbIsEatenByTheClay)
{
    // The sphere's cells reach x = 8; cells 9 to 14 are void; the crumb fills x = 15, 16.
    FloatGrid::Ptr grid = sphereGrid(8.0);
    const double crumbMass = addCube(*grid, Coord(15, 0, 0));
    const double massBefore = vdbclay::testing::densitySum(*grid);
    const auto nearSphere = [](const Coord& c) { return radiusOf(c) <= 9.0; };
    const double sphereBefore = vdbclay::testing::densitySumWhere(*grid, nearSphere);

    const SurfaceTensionStats stats = applySurfaceTension(*grid, nullptr, SurfaceTensionParams());
    EXPECT_EQ(stats.crumbsRemoved, 1u);
    EXPECT_DOUBLE_EQ(stats.crumbMassReturned, crumbMass);
    EXPECT_EQ(stats.crumbMassDropped, 0.0);
    EXPECT_EQ(vdbclay::testing::densitySumWhere(*grid, [](const Coord& c) { return c.x() >= 12; }), 0.0);
    expectRelativelyNear(vdbclay::testing::densitySum(*grid), massBefore, 1e-6);
    expectRelativelyNear(vdbclay::testing::densitySumWhere(*grid, nearSphere), sphereBefore + crumbMass, 1e-6);
    expectFogInvariant(*grid);
}

/// Surface tension over the whole clay, and over a second copy seeded with its every active cell:
/// the two paths of the crumb search on the same clay.
struct WholeAndSeeded {
    FloatGrid::Ptr whole, seeded;
    SurfaceTensionStats wholeStats, seededStats;
    double massBefore = 0.0;

    explicit WholeAndSeeded(const std::function<FloatGrid::Ptr()>& build) : whole(build()), seeded(build())
    {
        massBefore = vdbclay::testing::densitySum(*whole);
        std::vector<Coord> everyCell;
        for (auto it = seeded->cbeginValueOn(); it; ++it) everyCell.push_back(it.getCoord());
        wholeStats = applySurfaceTension(*whole, nullptr, SurfaceTensionParams());
        seededStats = applySurfaceTension(*seeded, nullptr, SurfaceTensionParams(), &everyCell);
    }

    /// Cells of the box whose values (active or not) differ between the two, bit for bit.
    std::size_t differingIn(const openvdb::CoordBBox& box) const
    {
        std::size_t differing = 0;
        for (auto c = box.begin(); c; ++c)
            differing += !vdbclay::testing::sameBits(whole->tree().getValue(*c), seeded->tree().getValue(*c));
        return differing;
    }
};

TEST(SurfaceTension, OverTheWholeClayFullLeavesCountAsLargeAndTheCrumbsBesideThemGoTheSameWay)
{
    // A block [0, 24)^3 of full cells (27 full leaves, their 8^3 cells all >= iso), a crumb of 8
    // cells 3 voxels off its +x face and a crumb of 2 cells touching nothing. Over the whole
    // clay the full leaves are marked large at once; given every cell as a seed, the search
    // walks them. Both give the same clay, bit for bit.
    const auto build = [] {
        FloatGrid::Ptr grid = FloatGrid::create(0.0f);
        auto acc = grid->getAccessor();
        for (auto c = openvdb::CoordBBox(Coord(0), Coord(23)).begin(); c; ++c) acc.setValueOn(*c, 1.0f);
        addCube(*grid, Coord(27, 10, 10));
        acc.setValueOn(Coord(12, 12, 28), 0.9f);
        acc.setValueOn(Coord(12, 13, 28), 0.8f);
        return grid;
    };
    const WholeAndSeeded r(build);
    EXPECT_EQ(r.wholeStats.crumbsRemoved, 2u);
    EXPECT_EQ(r.seededStats.crumbsRemoved, 2u);
    EXPECT_NEAR(r.wholeStats.crumbMassReturned, 8.0 + 0.9 + 0.8, 1e-6);
    // Nothing is left off the block, and the block kept every cell.
    EXPECT_EQ(vdbclay::testing::densitySumWhere(*r.whole, [](const Coord& c) { return c.x() >= 24 || c.z() >= 24; }),
              0.0);
    EXPECT_EQ(r.whole->activeVoxelCount(), openvdb::Index64(24 * 24 * 24));
    expectRelativelyNear(vdbclay::testing::densitySum(*r.whole), r.massBefore, 1e-6);
    EXPECT_EQ(r.differingIn(openvdb::CoordBBox(Coord(-2), Coord(32))), 0u);
}

TEST(SurfaceTension, APieceSmallWithinItsLeafButJoinedToTheBlockAcrossTheLeafFaceIsKept)
{
    // A block [0, 16)^3 (full leaves); in the leaf beside it (x in [16, 24)) a bar of 3 cells
    // joined to the block through the leaf's face, a piece of 9 cells on its own, and a crumb of
    // 2. Within their leaf all three are small; only the crumb is small in the clay. Over the
    // whole clay and from seeds, the crumb alone goes, and both give the same clay, bit for bit.
    const std::vector<Coord> bar{{16, 5, 5}, {17, 5, 5}, {18, 5, 5}};
    const std::vector<Coord> piece = [] {
        std::vector<Coord> cells;
        for (int y = 1; y <= 3; ++y)
            for (int z = 11; z <= 13; ++z) cells.emplace_back(21, y, z);
        return cells;
    }();
    const std::vector<Coord> crumb{{20, 12, 12}, {20, 12, 13}};
    const auto build = [&] {
        FloatGrid::Ptr grid = FloatGrid::create(0.0f);
        auto acc = grid->getAccessor();
        for (auto c = openvdb::CoordBBox(Coord(0), Coord(15)).begin(); c; ++c) acc.setValueOn(*c, 1.0f);
        for (const std::vector<Coord>* cells : {&bar, &piece, &crumb})
            for (const Coord& c : *cells) acc.setValueOn(c, 0.9f);
        return grid;
    };
    const WholeAndSeeded r(build);
    EXPECT_EQ(r.wholeStats.crumbsRemoved, 1u);
    EXPECT_EQ(r.seededStats.crumbsRemoved, 1u);
    EXPECT_NEAR(r.wholeStats.crumbMassReturned, 2 * 0.9, 1e-6);
    for (const Coord& c : crumb) EXPECT_EQ(r.whole->tree().getValue(c), 0.0f);
    for (const std::vector<Coord>* cells : {&bar, &piece})
        for (const Coord& c : *cells) EXPECT_GE(r.whole->tree().getValue(c), 0.9f);
    expectRelativelyNear(vdbclay::testing::densitySum(*r.whole), r.massBefore, 1e-6);
    EXPECT_EQ(r.differingIn(openvdb::CoordBBox(Coord(-2), Coord(26))), 0u);
}

TEST(SurfaceTension, CrumbIsDroppedWhenAsked)
{
    FloatGrid::Ptr grid = sphereGrid(8.0);
    const double crumbMass = addCube(*grid, Coord(15, 0, 0));
    const double massBefore = vdbclay::testing::densitySum(*grid);
    SurfaceTensionParams params;
    params.returnCrumbs = false;

    const SurfaceTensionStats stats = applySurfaceTension(*grid, nullptr, params);
    EXPECT_EQ(stats.crumbsRemoved, 1u);
    EXPECT_DOUBLE_EQ(stats.crumbMassDropped, crumbMass);
    EXPECT_EQ(stats.crumbMassReturned, 0.0);
    expectRelativelyNear(vdbclay::testing::densitySum(*grid), massBefore - crumbMass, 1e-6);
    expectFogInvariant(*grid);
}

TEST(SurfaceTension, SoftCrumbGoesWithItsRim)
{
    // A small sphere: 7 cells >= iso and a rim of 12 cells of density 0.29 around them.
    FloatGrid::Ptr grid = sphereGrid(8.0);
    vdbclay::Clay crumb;
    // the centred edge's rim of 0.29
    crumb.setSculptEdge(vdbclay::SculptEdge::Centred);
    crumb.addSphere(openvdb::Vec3d(16, 0, 0), 1.2);
    const double crumbMass = vdbclay::testing::densitySum(crumb.grid());
    ASSERT_EQ(crumb.grid().activeVoxelCount(), 19u);
    auto acc = grid->getAccessor();
    for (auto it = crumb.grid().cbeginValueOn(); it; ++it) acc.setValueOn(it.getCoord(), *it);
    const double massBefore = vdbclay::testing::densitySum(*grid);

    const SurfaceTensionStats stats = applySurfaceTension(*grid, nullptr, SurfaceTensionParams());
    EXPECT_EQ(stats.crumbsRemoved, 1u);
    EXPECT_NEAR(stats.crumbMassReturned, crumbMass, 1e-6 * crumbMass);
    EXPECT_EQ(vdbclay::testing::densitySumWhere(*grid, [](const Coord& c) { return c.x() >= 12; }), 0.0);
    expectRelativelyNear(vdbclay::testing::densitySum(*grid), massBefore, 1e-6);
}

TEST(SurfaceTension, LoneSmallClayIsKept)
{
    for (bool returnCrumbs : {true, false}) {
        SCOPED_TRACE(returnCrumbs ? "return" : "drop");
        FloatGrid::Ptr grid = FloatGrid::create(0.0f);
        addCube(*grid, Coord(3, -2, 5));
        FloatGrid::Ptr before = grid->deepCopy();
        SurfaceTensionParams params;
        params.returnCrumbs = returnCrumbs;
        const SurfaceTensionStats stats = applySurfaceTension(*grid, nullptr, params);
        EXPECT_EQ(stats.crumbsRemoved, 0u);
        expectSameDensity(*grid, *before);
    }
}

TEST(SurfaceTension, CrumbSearchStartsAtTheSeeds)
{
    FloatGrid::Ptr grid = sphereGrid(8.0);
    addCube(*grid, Coord(15, 0, 0));
    FloatGrid::Ptr before = grid->deepCopy();
    const std::vector<Coord> farAway = {Coord(100, 100, 100), Coord(0, 0, 0)};
    EXPECT_EQ(applySurfaceTension(*grid, nullptr, SurfaceTensionParams(), &farAway).crumbsRemoved, 0u);
    expectSameDensity(*grid, *before);
    // Only the seeds and their face neighbours start the search (a piece that became a crumb
    // holds such a cell): a seed diagonal to the crumb's corner does not reach it, a seed face
    // to face with it does.
    const std::vector<Coord> diagonal = {Coord(14, -1, -1)};
    EXPECT_EQ(applySurfaceTension(*grid, nullptr, SurfaceTensionParams(), &diagonal).crumbsRemoved, 0u);
    expectSameDensity(*grid, *before);
    const std::vector<Coord> faceToFace = {Coord(14, 0, 0)};
    EXPECT_EQ(applySurfaceTension(*grid, nullptr, SurfaceTensionParams(), &faceToFace).crumbsRemoved, 1u);
}

TEST(SurfaceTension, CellsUnderToolsNeitherGiveNorReceive)
{
    FloatGrid::Ptr grid = hazySphere();
    FloatGrid::Ptr before = grid->deepCopy();
    const double massBefore = vdbclay::testing::densitySum(*grid);
    // A full tool over the half x >= 0, haze and sphere alike.
    FloatGrid::Ptr tool = FloatGrid::create(0.0f);
    tool->fill(openvdb::CoordBBox(Coord(0, -16, -16), Coord(16, 16, 16)), 1.0f, true);

    for (int i = 0; i < 3; ++i) applySurfaceTension(*grid, tool.get(), SurfaceTensionParams());

    const auto b = before->getConstAccessor();
    const auto a = grid->getConstAccessor();
    std::size_t changedUnderTool = 0, hazeLeftOutside = 0;
    for (auto c = openvdb::CoordBBox(Coord(-12), Coord(12)).begin(); c; ++c) {
        if ((*c).x() >= 0 && !vdbclay::testing::sameBits(a.getValue(*c), b.getValue(*c))) ++changedUnderTool;
        if ((*c).x() < 0 && radiusOf(*c) > 10.0 && a.getValue(*c) > 0.01f) ++hazeLeftOutside;
    }
    EXPECT_EQ(changedUnderTool, 0u);
    EXPECT_EQ(hazeLeftOutside, 0u);
    expectRelativelyNear(vdbclay::testing::densitySum(*grid), massBefore, 1e-6);
    expectFogInvariant(*grid);
}

TEST(SurfaceTension, CrumbHeldByAToolIsKept)
{
    FloatGrid::Ptr grid = sphereGrid(8.0);
    addCube(*grid, Coord(15, 0, 0));
    FloatGrid::Ptr before = grid->deepCopy();
    FloatGrid::Ptr tool = FloatGrid::create(0.0f);
    tool->fill(openvdb::CoordBBox(Coord(16, 1, 1), Coord(18, 3, 3)), 0.5f, true);
    EXPECT_EQ(applySurfaceTension(*grid, tool.get(), SurfaceTensionParams()).crumbsRemoved, 0u);
    expectSameDensity(*grid, *before);
}

TEST(SurfaceTension, SameResultWithOneOrTwoThreads)
{
    const auto run = [](int threads) {
        tbb::global_control limit(tbb::global_control::max_allowed_parallelism, threads);
        FloatGrid::Ptr grid = hazySphere();
        addCube(*grid, Coord(15, 0, 0));
        for (int i = 0; i < 3; ++i) applySurfaceTension(*grid, nullptr, SurfaceTensionParams());
        return grid;
    };
    FloatGrid::Ptr serial = run(1);
    FloatGrid::Ptr threaded = run(2);
    FloatGrid::Ptr again = run(2);
    expectSameDensity(*threaded, *serial);
    expectSameDensity(*again, *threaded);
}

TEST(SurfaceTension, BadParametersThrowAndLeaveTheGrid)
{
    const double nan = std::numeric_limits<double>::quiet_NaN();
    const double inf = std::numeric_limits<double>::infinity();
    std::vector<std::pair<const char*, std::function<void(SurfaceTensionParams&)>>> cases = {
        {"lowDensity 0", [](SurfaceTensionParams& p) { p.lowDensity = 0.0; }},
        {"lowDensity 1", [](SurfaceTensionParams& p) { p.lowDensity = 1.0; }},
        {"lowDensity NaN", [nan](SurfaceTensionParams& p) { p.lowDensity = nan; }},
        {"targetGradient < 0", [](SurfaceTensionParams& p) { p.targetGradient = -0.1; }},
        {"targetGradient inf", [inf](SurfaceTensionParams& p) { p.targetGradient = inf; }},
        {"targetGradient NaN", [nan](SurfaceTensionParams& p) { p.targetGradient = nan; }},
        {"iso 0", [](SurfaceTensionParams& p) { p.iso = 0.0; }},
        {"iso 1.5", [](SurfaceTensionParams& p) { p.iso = 1.5; }},
        {"iso NaN", [nan](SurfaceTensionParams& p) { p.iso = nan; }},
        {"crumbMaxCells 0", [](SurfaceTensionParams& p) { p.crumbMaxCells = 0; }},
        {"searchRadius 0", [](SurfaceTensionParams& p) { p.searchRadius = 0; }},
        {"searchRadius 17", [](SurfaceTensionParams& p) { p.searchRadius = 17; }},
        {"returnRadius 0", [](SurfaceTensionParams& p) { p.returnRadius = 0; }},
    };
    FloatGrid::Ptr grid = hazySphere();
    addCube(*grid, Coord(15, 0, 0));
    FloatGrid::Ptr before = grid->deepCopy();
    for (const auto& c : cases) {
        SCOPED_TRACE(c.first);
        SurfaceTensionParams params;
        c.second(params);
        EXPECT_THROW(applySurfaceTension(*grid, nullptr, params), vdbclay::InvalidArgument);
        expectSameDensity(*grid, *before);
    }
}

} // namespace

// --- Against the dense reference ------------------------------------------------------------

struct FaintCase {
    unsigned seed;
    std::size_t searchRadius;
    bool withTool;
};

class SurfaceTensionVsDense : public ::testing::TestWithParam<FaintCase> {};

TEST_P(SurfaceTensionVsDense, FaintCellsMoveAsTheReferenceSays)
{
    const FaintCase k = GetParam();
    const vdbclay::reference::DenseBox box{20, 20, 20};
    std::mt19937 rng(k.seed);
    // Faint enough that no cell can gather up to the iso value in one pass (6 x 0.08 + 0.08 < 0.6):
    // the pass then makes no crumb, so the case checks the faint-cell pass alone.
    std::uniform_real_distribution<float> faint(0.01f, 0.08f), u(0.0f, 1.0f);
    // One dense block (a single piece: no crumbs) in a random haze of faint cells.
    std::vector<float> clay(box.size(), 0.0f), tool(box.size(), 0.0f);
    for (int x = 3; x < 17; ++x)
        for (int y = 3; y < 17; ++y)
            for (int z = 3; z < 17; ++z) {
                const bool block = x >= 7 && x < 13 && y >= 7 && y < 13 && z >= 7 && z < 13;
                clay[box.at(x, y, z)] = block ? 1.0f : (u(rng) < 0.35f ? faint(rng) : 0.0f);
            }
    if (k.withTool)
        for (int x = 3; x < 17; ++x)
            for (int y = 3; y < 17; ++y) tool[box.at(x, y, 14)] = 0.7f;
    auto grid = vdbclay::reference::toSparse(box, clay);
    auto toolGrid = vdbclay::reference::toSparse(box, tool);
    SurfaceTensionParams params;
    params.searchRadius = k.searchRadius;
    const SurfaceTensionStats stats = vdbclay::applySurfaceTension(*grid, k.withTool ? toolGrid.get() : nullptr, params);
    const std::size_t givers = vdbclay::reference::denseFaintCellPass(
        box, clay, tool, params.lowDensity, params.targetGradient, int(params.searchRadius), params.iso);
    EXPECT_EQ(stats.cellsMoved, givers);
    EXPECT_GT(givers, 50u);
    EXPECT_EQ(stats.crumbsRemoved, 0u);
    auto acc = grid->getConstAccessor();
    double worst = 0.0;
    for (int x = 0; x < box.nx; ++x)
        for (int y = 0; y < box.ny; ++y)
            for (int z = 0; z < box.nz; ++z)
                worst = std::max(worst, std::abs(double(acc.getValue(Coord(x, y, z))) - clay[box.at(x, y, z)]));
    EXPECT_LT(worst, 1e-6);
}

INSTANTIATE_TEST_SUITE_P(RandomHaze, SurfaceTensionVsDense,
                         ::testing::Values(FaintCase{1, 1, false}, FaintCase{2, 8, false}, FaintCase{3, 3, true},
                                           FaintCase{4, 8, true}));

// --- Crumbs against the dense reference -----------------------------------------------------

struct CrumbCase {
    unsigned seed;
    std::size_t crumbMaxCells, returnRadius;
    bool returnCrumbs, withTool;
};

class CrumbsVsDense : public ::testing::TestWithParam<CrumbCase> {};

TEST_P(CrumbsVsDense, CrumbsGoWhereTheReferenceSays)
{
    const CrumbCase k = GetParam();
    const vdbclay::reference::DenseBox box{24, 24, 24};
    std::mt19937 rng(k.seed);
    std::uniform_real_distribution<float> faint(0.01f, 0.08f), soft(0.1f, 0.55f), solid(0.6f, 1.0f), u(0.0f, 1.0f);
    std::uniform_int_distribution<int> size(1, 12), face(0, 5);
    const int steps[6][3] = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
    std::vector<float> clay(box.size(), 0.0f), tool(box.size(), 0.0f);
    // Matter stays in [3, 20]^3: the box's faces are empty, as the reference needs.
    const auto inner = [](int x, int y, int z) { return x >= 3 && y >= 3 && z >= 3 && x <= 20 && y <= 20 && z <= 20; };
    for (int x = 3; x <= 20; ++x)
        for (int y = 3; y <= 20; ++y)
            for (int z = 3; z <= 20; ++z) {
                const bool block = x >= 9 && x < 15 && y >= 9 && y < 15 && z >= 9 && z < 15;
                clay[box.at(x, y, z)] = block ? 1.0f : (u(rng) < 0.1f ? faint(rng) : 0.0f);
            }
    // Blobs of 1 to 12 cells >= iso grown by random steps from centres 6 apart, some with a soft
    // rim: crumbs, pieces just over the crumb size, and blobs merged with the block or each other.
    std::vector<openvdb::Coord> centres;
    for (int x : {4, 10, 16})
        for (int y : {4, 10, 16})
            for (int z : {4, 10, 16})
                if (!(x == 10 && y == 10 && z == 10)) centres.emplace_back(x + 2, y + 2, z + 2);
    std::shuffle(centres.begin(), centres.end(), rng);
    for (int b = 0; b < 10; ++b) {
        std::vector<openvdb::Coord> cells{centres[b]};
        const int n = size(rng);
        for (int tries = 0; int(cells.size()) < n && tries < 100; ++tries) {
            const openvdb::Coord c = cells[std::uniform_int_distribution<std::size_t>(0, cells.size() - 1)(rng)];
            const auto& s = steps[face(rng)];
            const openvdb::Coord m = c.offsetBy(s[0], s[1], s[2]);
            if (inner(m.x(), m.y(), m.z()) && std::find(cells.begin(), cells.end(), m) == cells.end()) cells.push_back(m);
        }
        for (const openvdb::Coord& c : cells) clay[box.at(c.x(), c.y(), c.z())] = solid(rng);
        for (const openvdb::Coord& c : cells)
            for (const auto& s : steps) {
                const int x = c.x() + s[0], y = c.y() + s[1], z = c.z() + s[2];
                if (inner(x, y, z) && clay[box.at(x, y, z)] < 0.1f && u(rng) < 0.4f) clay[box.at(x, y, z)] = soft(rng);
            }
    }
    if (k.withTool)
        for (int x = 3; x <= 20; ++x)
            for (int y = 3; y <= 20; ++y) tool[box.at(x, y, 17)] = 0.7f;
    auto grid = vdbclay::reference::toSparse(box, clay);
    auto toolGrid = vdbclay::reference::toSparse(box, tool);
    const double massBefore = vdbclay::testing::densitySum(*grid);
    SurfaceTensionParams params;
    params.crumbMaxCells = k.crumbMaxCells;
    params.returnRadius = k.returnRadius;
    params.returnCrumbs = k.returnCrumbs;
    const SurfaceTensionStats stats = vdbclay::applySurfaceTension(*grid, k.withTool ? toolGrid.get() : nullptr, params);
    const std::size_t givers = vdbclay::reference::denseFaintCellPass(
        box, clay, tool, params.lowDensity, params.targetGradient, int(params.searchRadius), params.iso);
    const vdbclay::reference::DenseCrumbStats dense = vdbclay::reference::denseCrumbPass(
        box, clay, tool, params.iso, params.crumbMaxCells, params.returnRadius, params.returnCrumbs);
    std::cout << "[ figures  ] crumbs vs dense, seed " << k.seed << ": crumbs " << stats.crumbsRemoved << " / "
              << dense.crumbs << ", returned " << stats.crumbMassReturned << ", dropped " << stats.crumbMassDropped
              << ", faint givers " << stats.cellsMoved << ", interacting " << dense.interacting << "\n";
    EXPECT_EQ(stats.cellsMoved, givers);
    EXPECT_GE(dense.crumbs, 2u); // the case holds crumbs
    EXPECT_EQ(dense.interacting, 0u); // ... that the order of their removal does not affect
    EXPECT_EQ(stats.crumbsRemoved, dense.crumbs);
    EXPECT_NEAR(stats.crumbMassReturned, dense.massReturned, 1e-9 * massBefore);
    EXPECT_NEAR(stats.crumbMassDropped, dense.massDropped, 1e-9 * massBefore);
    auto acc = grid->getConstAccessor();
    double worst = 0.0;
    std::size_t activeMismatch = 0;
    for (int x = 0; x < box.nx; ++x)
        for (int y = 0; y < box.ny; ++y)
            for (int z = 0; z < box.nz; ++z) {
                const openvdb::Coord c(x, y, z);
                const float expected = clay[box.at(x, y, z)];
                worst = std::max(worst, std::abs(double(acc.getValue(c)) - expected));
                if (acc.isValueOn(c) != (expected > 0.0f)) ++activeMismatch;
            }
    EXPECT_LT(worst, 1e-6);
    EXPECT_EQ(activeMismatch, 0u);
    EXPECT_EQ(grid->activeVoxelCount(), openvdb::Index64(std::count_if(clay.begin(), clay.end(), [](float v) { return v > 0.0f; })));
    const double massAfter = vdbclay::testing::densitySum(*grid);
    expectRelativelyNear(massAfter, massBefore - stats.crumbMassDropped, 1e-6);
}

// Seeds whose crumbs are independent (see DenseCrumbStats::interacting): crumbs returned, dropped,
// of at most 3 or 12 cells, out of reach (radius 2 or 3) and beside a tool.
INSTANTIATE_TEST_SUITE_P(RandomCrumbs, CrumbsVsDense,
                         ::testing::Values(CrumbCase{11, 8, 32, true, false}, CrumbCase{21, 8, 32, true, true},
                                           CrumbCase{21, 3, 32, true, false}, CrumbCase{30, 8, 3, true, false},
                                           CrumbCase{15, 8, 32, false, true}, CrumbCase{31, 12, 2, false, false}));

TEST(SurfaceTension, TheFaintPassNearTheChangesGivesTheWholeScansResultAndNeedsWhereAToolLeft)
{
    // A haze around a sphere, part of it under a tool: the first pass gathers the haze the tool
    // does not cover. The tool then goes. Scanning only near where it was gives what a scan of
    // the whole clay gives, bit for bit; scanning near nothing misses the faint cells it left.
    FloatGrid::Ptr grid = hazySphere();
    vdbclay::Clay far; // clay far from both, whose leaves a local scan leaves alone
    far.addBox(openvdb::Vec3d(40.0), openvdb::Vec3d(80.0));
    auto acc = grid->getAccessor();
    for (auto v = far.grid().cbeginValueOn(); v; ++v) {
        openvdb::CoordBBox box;
        v.getBoundingBox(box);
        for (auto c = box.begin(); c; ++c) acc.setValueOn(*c, *v);
    }
    FloatGrid::Ptr tool = FloatGrid::create(0.0f);
    const openvdb::CoordBBox under(Coord(-4, -4, 8), Coord(4, 4, 12));
    tool->tree().fill(under, 1.0f, true);
    SurfaceTensionParams params;
    applySurfaceTension(*grid, tool.get(), params);

    FloatGrid::Ptr whole = grid->deepCopy(), near = grid->deepCopy(), nowhere = grid->deepCopy();
    const SurfaceTensionStats all = applySurfaceTension(*whole, nullptr, params);
    const std::vector<openvdb::CoordBBox> whereTheToolWas{under};
    const SurfaceTensionStats local = applySurfaceTension(*near, nullptr, params, nullptr, nullptr, &whereTheToolWas);
    const std::vector<openvdb::CoordBBox> none;
    const SurfaceTensionStats missed = applySurfaceTension(*nowhere, nullptr, params, nullptr, nullptr, &none);
    std::cout << "[ figures  ] faint cells given after the tool left: whole scan " << all.cellsMoved << " over "
              << all.faintLeavesScanned << " leaves, near the tool " << local.cellsMoved << " over "
              << local.faintLeavesScanned << ", near nothing " << missed.cellsMoved << "\n";
    ASSERT_GT(all.cellsMoved, 0u); // the cells the tool covered give now
    EXPECT_EQ(local.cellsMoved, all.cellsMoved);
    EXPECT_LT(local.faintLeavesScanned, all.faintLeavesScanned);
    expectSameDensity(*near, *whole);
    EXPECT_EQ(missed.cellsMoved, 0u);
}
