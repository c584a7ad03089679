// Layer 2, mass conservation (paper §3.2): behaviour with figures, and agreement with a dense
// reference on small random grids.
#include "layers/mass_conservation/DenseMassConservation.h"
#include "layers/mass_conservation/RelaxationRules.h"
#include "layers/mass_conservation/RoomRoutes.h"
#include "Fixtures.h"

#include "vdbclay/core/Errors.h"
#include "vdbclay/layers/mass_conservation/MassConservation.h"

#include <gtest/gtest.h>
#include <openvdb/openvdb.h>
#include <openvdb/tools/Prune.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <iostream>
#include <limits>
#include <optional>
#include <random>
#include <string>
#include <vector>

namespace {

using openvdb::Coord;
using openvdb::CoordBBox;
using openvdb::FloatGrid;
using openvdb::Int32Grid;
using openvdb::Vec3d;
using vdbclay::conserveMass;
using vdbclay::kAllDirections;
using vdbclay::MassConservationParams;
using vdbclay::MassConservationStats;

class MassConservation : public ::testing::Test {
protected:
    static void SetUpTestSuite() { openvdb::initialize(); }
};

/// The cells of box at density value; tiles where the box covers whole nodes unless asked not to.
FloatGrid::Ptr makeBlock(const CoordBBox& box, float value, bool tiles = true)
{
    auto grid = FloatGrid::create(0.0f);
    if (tiles) {
        grid->tree().fill(box, value, true);
        openvdb::tools::prune(grid->tree());
    } else {
        auto acc = grid->getAccessor();
        for (auto c = box.begin(); c; ++c) acc.setValue(*c, value);
    }
    return grid;
}

double sphereToolDensity(const Coord& c, const Vec3d& center, double radius)
{
    const double d = (Vec3d(c.x(), c.y(), c.z()) - center).length();
    return std::clamp(0.5 - (d - radius), 0.0, 1.0);
}

CoordBBox sphereBox(const Vec3d& center, double radius)
{
    const double r = radius + 1.0;
    return CoordBBox(Coord::floor(center - Vec3d(r)), Coord::ceil(center + Vec3d(r)));
}

/// A sphere tool of soft edge clamp(0.5 - (|p - c| - r), 0, 1), one voxel per unit.
FloatGrid::Ptr makeSphereTool(const Vec3d& center, double radius)
{
    auto grid = FloatGrid::create(0.0f);
    auto acc = grid->getAccessor();
    const CoordBBox box = sphereBox(center, radius);
    for (auto c = box.begin(); c; ++c) {
        const double t = sphereToolDensity(*c, center, radius);
        if (t > 0.0) acc.setValue(*c, float(t));
    }
    return grid;
}

/// The 60 degree rule of §3.2.2 for a sphere: matter may leave along an axis whose component of
/// the normalised outward direction exceeds 0.5 (at least one always does, as 1/sqrt(3) > 0.5).
int sphereDirections(const Coord& c, const Vec3d& center)
{
    Vec3d g = Vec3d(c.x(), c.y(), c.z()) - center;
    if (g.length() < 1e-9) return kAllDirections;
    g.normalize();
    int mask = 0;
    for (int a = 0; a < 3; ++a) {
        if (g[a] > 0.5) mask |= 1 << (2 * a);
        if (g[a] < -0.5) mask |= 1 << (2 * a + 1);
    }
    return mask;
}

Int32Grid::Ptr makeSphereMasks(const Vec3d& center, double radius)
{
    auto grid = Int32Grid::create(kAllDirections);
    auto acc = grid->getAccessor();
    const CoordBBox box = sphereBox(center, radius);
    for (auto c = box.begin(); c; ++c)
        if (sphereToolDensity(*c, center, radius) > 0.0) acc.setValue(*c, sphereDirections(*c, center));
    return grid;
}

/// Calls f(cell, value) for every active cell, tiles expanded.
void forEachActiveCell(const FloatGrid& grid, const std::function<void(const Coord&, float)>& f)
{
    for (auto it = grid.cbeginValueOn(); it; ++it) {
        if (it.isVoxelValue()) {
            f(it.getCoord(), *it);
        } else {
            CoordBBox box;
            it.getBoundingBox(box);
            for (auto c = box.begin(); c; ++c) f(*c, *it);
        }
    }
}

/// Active values that are not finite and > 0, plus inactive values that are not exactly 0.
std::size_t invariantViolations(const FloatGrid& grid)
{
    std::size_t bad = 0;
    for (auto it = grid.cbeginValueOn(); it; ++it)
        if (!std::isfinite(*it) || !(*it > 0.0f)) ++bad;
    for (auto it = grid.cbeginValueOff(); it; ++it)
        if (*it != 0.0f) ++bad;
    return bad;
}

/// Cells whose density exceeds threshold * capacity.
std::size_t cellsWithExcess(const FloatGrid& grid, const FloatGrid* tool, double threshold)
{
    std::size_t count = 0;
    auto toolAcc = tool ? std::optional<FloatGrid::ConstAccessor>(tool->getConstAccessor()) : std::nullopt;
    forEachActiveCell(grid, [&](const Coord& c, float v) {
        const double cap = toolAcc ? std::max(0.0, 1.0 - double(toolAcc->getValue(c))) : 1.0;
        if (double(v) > threshold * cap) ++count;
    });
    return count;
}

MassConservationParams uncapped()
{
    MassConservationParams p;
    p.maxIterations = 50000000;
    return p;
}

// --- Mass and the print ------------------------------------------------------------------

TEST_F(MassConservation, KeepsMassWhenASphereToolIsPushedIntoABlock)
{
    auto clay = makeBlock(CoordBBox(Coord(0), Coord(23)), 1.0f);
    const Vec3d center(12.0, 12.0, 20.0);
    auto tool = makeSphereTool(center, 6.0);
    auto masks = makeSphereMasks(center, 6.0);
    const double before = vdbclay::testing::densitySum(*clay);

    const MassConservationStats stats = conserveMass(*clay, tool.get(), masks.get(), uncapped());

    EXPECT_TRUE(stats.converged);
    EXPECT_GT(stats.excessBefore, 500.0); // most of the sphere's 905 cells lie in the block
    EXPECT_EQ(stats.excessLeft, 0.0);
    vdbclay::testing::expectRelativelyNear(vdbclay::testing::densitySum(*clay), before, 1e-6);
    EXPECT_EQ(invariantViolations(*clay), 0u);
    EXPECT_EQ(cellsWithExcess(*clay, tool.get(), 1.01), 0u);
}

TEST_F(MassConservation, APrintRaisesARimAroundTheTool)
{
    // A slab z in [0, 20) and a sphere centred on its top face: the lower half of the sphere is
    // pushed in, and its matter must come up around it (Figure 3 of the paper: the footprint).
    const double radius = 6.0;
    const Vec3d center(24.0, 24.0, 19.5);
    auto clay = makeBlock(CoordBBox(Coord(0, 0, 0), Coord(47, 47, 19)), 1.0f);
    auto tool = makeSphereTool(center, radius);
    auto masks = makeSphereMasks(center, radius);
    auto toolAcc = tool->getConstAccessor();
    auto inTool = [&](const Coord& c) { return toolAcc.getValue(c) > 0.0f; };
    auto outsideTool = [&](const Coord& c) { return !inTool(c); };
    const double inToolBefore = vdbclay::testing::densitySumWhere(*clay, inTool), outsideBefore = vdbclay::testing::densitySumWhere(*clay, outsideTool);

    const MassConservationStats stats = conserveMass(*clay, tool.get(), masks.get(), uncapped());
    ASSERT_TRUE(stats.converged);

    const double left = inToolBefore - vdbclay::testing::densitySumWhere(*clay, inTool);
    const double arrived = vdbclay::testing::densitySumWhere(*clay, outsideTool) - outsideBefore;
    // The half sphere in the slab holds about 2/3 pi r^3 = 452 cells of tool.
    EXPECT_GT(left, 350.0);
    EXPECT_NEAR(left, arrived, 1e-6 * (inToolBefore + outsideBefore));
    EXPECT_EQ(cellsWithExcess(*clay, tool.get(), 1.01), 0u);

    std::size_t fullToolCells = 0;
    double matterUnderFullTool = 0.0;
    const CoordBBox box = sphereBox(center, radius);
    auto acc = clay->getConstAccessor();
    for (auto c = box.begin(); c; ++c) {
        if (toolAcc.getValue(*c) < 1.0f) continue;
        ++fullToolCells;
        matterUnderFullTool = std::max(matterUnderFullTool, double(acc.getValue(*c)));
    }
    EXPECT_GT(fullToolCells, 500u);
    EXPECT_LT(matterUnderFullTool, 1e-6);

    // The rim: matter above the slab's top (z >= 20) outside the tool. The relaxation also
    // spreads a thin film over the whole slab, so compare matter per column of the top face:
    // a ring of 4 cells around the tool against the rest.
    auto horizontal = [&](const Coord& c) { return std::hypot(c.x() - center.x(), c.y() - center.y()); };
    auto nearTool = [&](const Coord& c) { return horizontal(c) < radius + 4.0; };
    const double rim = vdbclay::testing::densitySumWhere(*clay, [&](const Coord& c) { return c.z() >= 20 && !inTool(c) && nearTool(c); });
    const double far = vdbclay::testing::densitySumWhere(*clay, [&](const Coord& c) { return c.z() >= 20 && !nearTool(c); });
    std::size_t nearColumns = 0, farColumns = 0;
    for (int x = 0; x < 48; ++x) {
        for (int y = 0; y < 48; ++y) {
            const Coord top(x, y, 20);
            if (!nearTool(top)) {
                ++farColumns;
            } else if (!inTool(top)) {
                ++nearColumns;
            }
        }
    }
    const double rimHeight = rim / double(nearColumns), farHeight = far / double(farColumns);
    std::cout << "[ info     ] displaced " << left << ", rim " << rim << " (" << rimHeight << " per column), "
              << "elsewhere above the slab " << far << " (" << farHeight << " per column), pops "
              << stats.iterations << "\n";
    EXPECT_GT(rim, 0.8 * left); // the excess is routed to the closest room, by the tool
    EXPECT_GT(rimHeight, 0.5);
    EXPECT_GT(rimHeight, 10.0 * farHeight);
    EXPECT_EQ(invariantViolations(*clay), 0u);
}

TEST_F(MassConservation, RoutedExcessRisesStraightToTheClosestSurface)
{
    // A full block z in [0, 10) with one unit of excess three cells under its top: the closest
    // room is straight up (the sides are 10 cells away). Routed, the unit climbs its column and
    // fills the air cell above the top, in three pops; under the paper's rule it random-walks.
    const Coord source(10, 10, 7), above(10, 10, 10);
    auto routed = makeBlock(CoordBBox(Coord(0), Coord(20, 20, 9)), 1.0f);
    routed->tree().setValueOn(source, 2.0f);
    auto paper = routed->deepCopy();
    const double mass = vdbclay::testing::densitySum(*routed);

    MassConservationParams withRoutes = uncapped(), paperRule = uncapped();
    withRoutes.routeRadius = 16;
    paperRule.routeRadius = 0;
    const MassConservationStats r = conserveMass(*routed, nullptr, nullptr, withRoutes);
    const MassConservationStats p = conserveMass(*paper, nullptr, nullptr, paperRule);
    const double routedAbove = routed->tree().getValue(above), paperAbove = paper->tree().getValue(above);
    std::cout << "[ figures  ] one unit of excess 3 cells deep: routed " << r.iterations << " pops, " << r.cellsTouched
              << " cells touched, " << routedAbove << " above the top; paper's rule " << p.iterations << " pops, "
              << p.cellsTouched << " cells touched, " << paperAbove << " above the top\n";
    EXPECT_EQ(r.iterations, 3u);
    EXPECT_EQ(r.cellsTouched, 4u);
    EXPECT_NEAR(routedAbove, 1.0, 1e-6);
    for (int z = 7; z <= 9; ++z) EXPECT_EQ(routed->tree().getValue(Coord(10, 10, z)), 1.0f);
    EXPECT_GT(p.cellsTouched, 20u);
    EXPECT_LT(paperAbove, 0.5);
    vdbclay::testing::expectRelativelyNear(vdbclay::testing::densitySum(*routed), mass, 1e-6);
    vdbclay::testing::expectRelativelyNear(vdbclay::testing::densitySum(*paper), mass, 1e-6);
    EXPECT_EQ(invariantViolations(*routed), 0u);
}

TEST_F(MassConservation, RoutesPassCellsALittleUnderFullOnTheirWayToTheSurface)
{
    // The same unit of excess three cells deep, but the cells of its column's neighbourhood
    // hold 0.98, as a deformed block's interior does where the splat rounds. Those are not
    // room (less than a tenth free): the unit still climbs straight to the air above, in three
    // pops, instead of filling the 0.98 cells around it and wandering on from there.
    const Coord source(10, 10, 7), above(10, 10, 10);
    auto clay = makeBlock(CoordBBox(Coord(0), Coord(20, 20, 9)), 1.0f);
    for (int x = 7; x <= 13; ++x)
        for (int y = 7; y <= 13; ++y)
            for (int z = 4; z <= 9; ++z)
                if (x != 10 || y != 10) clay->tree().setValueOn(Coord(x, y, z), 0.98f);
    clay->tree().setValueOn(source, 2.0f);
    const double mass = vdbclay::testing::densitySum(*clay);
    MassConservationParams routed = uncapped();
    routed.routeRadius = 16;
    const MassConservationStats stats = conserveMass(*clay, nullptr, nullptr, routed);
    const double arrived = clay->tree().getValue(above);
    std::cout << "[ figures  ] excess among cells at 0.98: " << stats.iterations << " pops, " << stats.cellsTouched
              << " cells touched, " << arrived << " above the top\n";
    EXPECT_EQ(stats.iterations, 3u);
    EXPECT_NEAR(arrived, 1.0, 1e-6);
    EXPECT_EQ(clay->tree().getValue(Coord(11, 10, 7)), 0.98f);
    vdbclay::testing::expectRelativelyNear(vdbclay::testing::densitySum(*clay), mass, 1e-6);
    EXPECT_EQ(invariantViolations(*clay), 0u);
}

TEST_F(MassConservation, ABlockCrossingTheThresholdAtOnceSettlesInOneCallUnderTheDefaultCap)
{
    // What layer 1 does to a pressed block whose cells the relaxation left at the allowed 1%
    // compression (P(128) at its 23rd contact step: 500476 cells from 1.0100 to 1.0101 at once):
    // every cell holds excess, about a hundredth of a cell, and it all must reach the surface.
    // Under the default cap the call settles it; under the old cap of 3e5 pops it stopped with
    // excess queued, which the next steps carried on (a cell reached 25 times its capacity).
    const CoordBBox box(Coord(0), Coord(79, 79, 39));
    auto pressed = makeBlock(box, 1.0101f, false);
    auto capped = pressed->deepCopy();
    const double mass = vdbclay::testing::densitySum(*pressed);
    MassConservationParams defaults;
    defaults.routeRadius = 16;
    const MassConservationStats settled = conserveMass(*pressed, nullptr, nullptr, defaults);
    MassConservationParams old = defaults;
    old.maxIterations = 300000;
    const MassConservationStats stopped = conserveMass(*capped, nullptr, nullptr, old);
    std::cout << "[ figures  ] " << box.volume() << " cells at 1.0101: " << settled.iterations << " pops under the default cap, excess left "
              << settled.excessLeft << "; capped at 3e5: excess left " << stopped.excessLeft << "\n";
    EXPECT_TRUE(settled.converged);
    EXPECT_EQ(settled.excessLeft, 0.0);
    EXPECT_EQ(cellsWithExcess(*pressed, nullptr, defaults.excessThreshold), 0u);
    EXPECT_GT(settled.iterations, old.maxIterations) << "the case needs more pops than the old cap";
    EXPECT_FALSE(stopped.converged);
    EXPECT_GT(stopped.excessLeft, 1.0);
    vdbclay::testing::expectRelativelyNear(vdbclay::testing::densitySum(*pressed), mass, 1e-6);
}

TEST_F(MassConservation, RoutesIntoAFullPocketStillConverge)
{
    // Five units of excess two cells from a one-cell cavity deep in a full block: the cavity is
    // the closest room of every cell around, so the routes lead there, and it holds one unit.
    // Without a bound on how often a cell follows its route, the rest would circle between the
    // cavity and its routed neighbours for ever; with it, the paper's rule takes over.
    auto clay = makeBlock(CoordBBox(Coord(0), Coord(20)), 1.0f, false);
    clay->tree().setValueOff(Coord(10, 10, 10), 0.0f);
    clay->tree().setValueOn(Coord(10, 10, 12), 6.0f);
    const double mass = vdbclay::testing::densitySum(*clay);
    MassConservationParams routed = uncapped();
    routed.routeRadius = 16;
    const MassConservationStats stats = conserveMass(*clay, nullptr, nullptr, routed);
    std::cout << "[ figures  ] pocket: " << stats.iterations << " pops, converged " << stats.converged
              << ", cavity " << clay->tree().getValue(Coord(10, 10, 10)) << "\n";
    EXPECT_TRUE(stats.converged);
    EXPECT_LT(stats.iterations, 10000000u);
    EXPECT_EQ(stats.excessLeft, 0.0);
    EXPECT_EQ(cellsWithExcess(*clay, nullptr, 1.01), 0u);
    EXPECT_GE(clay->tree().getValue(Coord(10, 10, 10)), 0.99f); // the cavity filled
    vdbclay::testing::expectRelativelyNear(vdbclay::testing::densitySum(*clay), mass, 1e-6);
    EXPECT_EQ(invariantViolations(*clay), 0u);
}

// --- Directions ----------------------------------------------------------------------------

TEST_F(MassConservation, HonoursDirectionMasks)
{
    // A column of clay cut across by a wide tool layer z in [0, 2): with only +z allowed in the
    // layer, nothing can end below it; with every direction allowed, matter does.
    const CoordBBox tooled(Coord(-24, -24, 0), Coord(31, 31, 1));
    auto tool = FloatGrid::create(0.0f);
    tool->tree().fill(tooled, 1.0f, true);
    auto upOnly = Int32Grid::create(kAllDirections);
    upOnly->tree().fill(tooled, 1 << 4, true);
    auto below = [](const Coord& c) { return c.z() < 0; };

    auto masked = makeBlock(CoordBBox(Coord(0, 0, 0), Coord(7, 7, 7)), 1.0f, false);
    const double before = vdbclay::testing::densitySum(*masked);
    const auto stats = conserveMass(*masked, tool.get(), upOnly.get(), uncapped());
    ASSERT_TRUE(stats.converged);
    EXPECT_EQ(vdbclay::testing::densitySumWhere(*masked, below), 0.0);
    EXPECT_LT(vdbclay::testing::densitySumWhere(*masked, [&](const Coord& c) { return tooled.isInside(c); }), 1e-6);
    vdbclay::testing::expectRelativelyNear(vdbclay::testing::densitySum(*masked), before, 1e-6);

    auto free = makeBlock(CoordBBox(Coord(0, 0, 0), Coord(7, 7, 7)), 1.0f, false);
    ASSERT_TRUE(conserveMass(*free, tool.get(), nullptr, uncapped()).converged);
    EXPECT_GT(vdbclay::testing::densitySumWhere(*free, below), 10.0);
}

TEST_F(MassConservation, ACellWithNoAllowedDirectionKeepsItsMatter)
{
    auto clay = FloatGrid::create(0.0f);
    clay->tree().setValue(Coord(3, 4, 5), 2.5f);
    auto pinned = Int32Grid::create(kAllDirections);
    pinned->tree().setValue(Coord(3, 4, 5), 0);

    const auto stats = conserveMass(*clay, nullptr, pinned.get(), uncapped());
    EXPECT_EQ(clay->tree().getValue(Coord(3, 4, 5)), 2.5f);
    EXPECT_EQ(clay->activeVoxelCount(), 1u);
    EXPECT_NEAR(stats.excessLeft, 1.5, 1e-12);
    EXPECT_NEAR(stats.excessBefore, 1.5, 1e-12);
}

// --- Seeds, tiles and the iteration cap ----------------------------------------------------

TEST_F(MassConservation, OnlyExplicitSeedsAreQueued)
{
    auto clay = FloatGrid::create(0.0f);
    clay->tree().setValue(Coord(0, 0, 0), 3.0f);
    clay->tree().setValue(Coord(20, 0, 0), 3.0f);
    const std::vector<Coord> seeds{Coord(20, 0, 0), Coord(5, 5, 5)};

    const auto stats = conserveMass(*clay, nullptr, nullptr, uncapped(), &seeds);
    EXPECT_TRUE(stats.converged);
    EXPECT_NEAR(stats.excessBefore, 2.0, 1e-12);
    EXPECT_EQ(clay->tree().getValue(Coord(0, 0, 0)), 3.0f); // not seeded: left alone
    EXPECT_LE(clay->tree().getValue(Coord(20, 0, 0)), 1.01f);
    EXPECT_NEAR(vdbclay::testing::densitySum(*clay), 6.0, 1e-5);
}

TEST_F(MassConservation, TilesAndLeavesGiveTheSameResult)
{
    // The tool sits over tiles of the pruned block: those cells must be found and densified.
    const CoordBBox box(Coord(-8, -8, -8), Coord(23, 23, 15));
    auto tiled = makeBlock(box, 1.0f, true);
    auto dense = makeBlock(box, 1.0f, false);
    ASSERT_GT(tiled->tree().activeTileCount(), 0u);
    const Vec3d center(8.0, 8.0, 14.0);
    auto tool = makeSphereTool(center, 5.0);
    auto masks = makeSphereMasks(center, 5.0);

    const auto a = conserveMass(*tiled, tool.get(), masks.get(), uncapped());
    const auto b = conserveMass(*dense, tool.get(), masks.get(), uncapped());
    EXPECT_TRUE(a.converged);
    EXPECT_GT(a.excessBefore, 150.0);
    EXPECT_EQ(a.iterations, b.iterations);
    EXPECT_EQ(a.cellsTouched, b.cellsTouched);
    EXPECT_EQ(cellsWithExcess(*tiled, tool.get(), 1.01), 0u);
    std::size_t mismatches = 0;
    auto acc = dense->getConstAccessor();
    forEachActiveCell(*tiled, [&](const Coord& c, float v) {
        if (!vdbclay::testing::sameBits(v, acc.getValue(c))) ++mismatches;
    });
    EXPECT_EQ(mismatches, 0u);
    EXPECT_EQ(tiled->activeVoxelCount(), dense->activeVoxelCount());
}

TEST_F(MassConservation, AToolsTilesAndLeavesGiveTheSameResult)
{
    // A support far wider than the clay, as tiles of every level, covering its bottom 4 layers:
    // the matter there (all of it excess under a full tool) is found as when the support is
    // made of leaves, and the relaxation is the same bit for bit.
    const CoordBBox box(Coord(0, 0, 0), Coord(31, 31, 15));
    auto viaTiles = makeBlock(box, 1.0f, true);
    auto viaLeaves = makeBlock(box, 1.0f, true);
    auto tiledTool = FloatGrid::create(0.0f);
    tiledTool->fill(CoordBBox(Coord(-256, -256, -256), Coord(511, 511, 3)), 1.0f, true);
    ASSERT_GT(tiledTool->tree().activeTileCount(), 0u);
    auto leafTool = tiledTool->deepCopy();
    leafTool->tree().voxelizeActiveTiles();
    ASSERT_EQ(leafTool->tree().activeTileCount(), 0u);
    auto up = Int32Grid::create(kAllDirections); // matter leaves the support upwards only
    up->fill(CoordBBox(Coord(-256, -256, -256), Coord(511, 511, 3)), 1 << 4, true);

    const auto a = conserveMass(*viaTiles, tiledTool.get(), up.get(), uncapped());
    const auto b = conserveMass(*viaLeaves, leafTool.get(), up.get(), uncapped());
    EXPECT_TRUE(a.converged);
    EXPECT_DOUBLE_EQ(a.excessBefore, 32.0 * 32.0 * 4.0);
    EXPECT_DOUBLE_EQ(b.excessBefore, a.excessBefore);
    EXPECT_EQ(a.iterations, b.iterations);
    EXPECT_NEAR(vdbclay::testing::densitySum(*viaTiles), 32.0 * 32.0 * 16.0, 1e-6 * 32.0 * 32.0 * 16.0);
    EXPECT_EQ(cellsWithExcess(*viaTiles, tiledTool.get(), 1.01), 0u);
    vdbclay::testing::expectSameDensity(*viaTiles, *viaLeaves);
}

TEST_F(MassConservation, FindsExcessHeldByTiles)
{
    // An over-full tile (one whole 8^3 node at 1.5) is found without seeds, with no tool at all.
    auto clay = makeBlock(CoordBBox(Coord(0), Coord(7)), 1.5f);
    ASSERT_EQ(clay->tree().activeTileCount(), 1u);
    const auto stats = conserveMass(*clay, nullptr, nullptr, uncapped());
    EXPECT_TRUE(stats.converged);
    EXPECT_NEAR(stats.excessBefore, 0.5 * 512, 1e-9);
    EXPECT_EQ(cellsWithExcess(*clay, nullptr, 1.01), 0u);
    EXPECT_NEAR(vdbclay::testing::densitySum(*clay), 1.5 * 512, 1e-6 * 1.5 * 512);
    EXPECT_GT(clay->activeVoxelCount(), 700u);
    EXPECT_EQ(invariantViolations(*clay), 0u);
}

TEST_F(MassConservation, CappedCallsCarryTheExcessOverAndConverge)
{
    const Vec3d center(12.0, 12.0, 22.0);
    auto tool = makeSphereTool(center, 6.0);
    auto masks = makeSphereMasks(center, 6.0);
    const double before = vdbclay::testing::densitySum(*makeBlock(CoordBBox(Coord(0), Coord(23)), 1.0f));

    // Under the paper's rule and routed (which needs fewer pops, so a smaller cap).
    for (const auto& [routeRadius, cap] : {std::pair<int, std::size_t>{0, 5000}, {16, 300}}) {
        SCOPED_TRACE("routeRadius " + std::to_string(routeRadius));
        auto clay = makeBlock(CoordBBox(Coord(0), Coord(23)), 1.0f);
        auto reference = clay->deepCopy();
        MassConservationParams capped;
        capped.maxIterations = cap;
        capped.routeRadius = routeRadius;
        MassConservationStats stats = conserveMass(*clay, tool.get(), masks.get(), capped);
        EXPECT_FALSE(stats.converged);
        EXPECT_EQ(stats.iterations, cap);
        EXPECT_GT(stats.excessLeft, 1.0);
        vdbclay::testing::expectRelativelyNear(vdbclay::testing::densitySum(*clay), before, 1e-6);

        int calls = 1;
        while (!stats.converged && calls < 100000) {
            const double carried = stats.excessLeft;
            stats = conserveMass(*clay, tool.get(), masks.get(), capped);
            ++calls;
            // Every cell holding excess is still queued when the cap hits, so the next call's
            // seeding finds exactly what was left: nothing is lost.
            EXPECT_DOUBLE_EQ(stats.excessBefore, carried);
        }
        EXPECT_TRUE(stats.converged);
        EXPECT_GT(calls, 3);
        vdbclay::testing::expectRelativelyNear(vdbclay::testing::densitySum(*clay), before, 1e-6);
        EXPECT_EQ(cellsWithExcess(*clay, tool.get(), 1.01), 0u);
        EXPECT_EQ(invariantViolations(*clay), 0u);

        // The restarts change the FIFO order, so the result is not the uncapped one voxel by voxel;
        // it is an equally valid relaxation of the same print.
        MassConservationParams whole = uncapped();
        whole.routeRadius = routeRadius;
        ASSERT_TRUE(conserveMass(*reference, tool.get(), masks.get(), whole).converged);
        vdbclay::testing::expectRelativelyNear(vdbclay::testing::densitySum(*reference), vdbclay::testing::densitySum(*clay), 1e-6);
    }
}

TEST_F(MassConservation, AnExcessWithNoRouteFillsTheHollowNextToItThenTheNeighbourNearestToFull)
{
    // One cell holding 0.3 of excess among neighbours with room (no routes: the pop's own rule).
    // Beyond the paper (fillFirst), all of it goes to the neighbour with most neighbours holding
    // matter, and among equals to the one nearest to full. The paper's rule gives 6/5 of it to
    // the six alike.
    const Coord c(0, 0, 0);
    const auto press = [&](bool fillFirst, const std::vector<std::pair<Coord, float>>& around) {
        auto clay = FloatGrid::create(0.0f);
        clay->tree().setValue(c, 1.3f);
        for (const auto& [at, value] : around) clay->tree().setValue(at, value);
        MassConservationParams params = uncapped();
        params.routeRadius = 0;
        params.fillFirst = fillFirst;
        EXPECT_TRUE(conserveMass(*clay, nullptr, nullptr, params).converged);
        return clay;
    };
    const Coord px(1, 0, 0), mx(-1, 0, 0), py(0, 1, 0), pz(0, 0, 1);
    const std::vector<std::pair<Coord, float>> partial{{px, 0.5f}, {mx, 0.2f}, {py, 0.7f}};
    auto filled = press(true, partial);
    EXPECT_NEAR(filled->tree().getValue(py), 1.0, 1e-6) << "the neighbour nearest to full takes all the excess";
    EXPECT_NEAR(filled->tree().getValue(c), 1.0, 1e-6);
    EXPECT_EQ(filled->tree().getValue(px), 0.5f);
    EXPECT_EQ(filled->tree().getValue(mx), 0.2f);
    EXPECT_EQ(filled->tree().getValue(pz), 0.0f);
    auto paper = press(false, partial);
    EXPECT_NEAR(paper->tree().getValue(px), 0.5 + 0.06, 1e-6) << "the paper's rule: 6/5 of 0.3 shared by six";
    EXPECT_NEAR(paper->tree().getValue(pz), 0.06, 1e-6);

    // Empty neighbours: +x has two neighbours holding matter besides the giver, +y and +z one.
    auto hollow = press(true, {{Coord(1, 1, 0), 0.8f}, {Coord(1, 0, 1), 0.8f}});
    EXPECT_NEAR(hollow->tree().getValue(px), 0.3, 1e-6) << "the hollow in the surface takes the excess";
    EXPECT_EQ(hollow->tree().getValue(py), 0.0f);
    EXPECT_EQ(hollow->tree().getValue(pz), 0.0f);
    EXPECT_EQ(hollow->tree().getValue(mx), 0.0f);
    // The hollow before the fuller cell: +x holds 0.7 beside one cell holding matter, +y is
    // empty in a corner of two.
    auto corner = press(true, {{px, 0.7f}, {Coord(1, 1, 0), 0.8f}, {Coord(0, 1, 1), 0.8f}});
    EXPECT_NEAR(corner->tree().getValue(py), 0.3, 1e-6);
    EXPECT_EQ(corner->tree().getValue(px), 0.7f);
}

// --- Agreement with the dense reference ----------------------------------------------------

struct RandomCase {
    unsigned seed;
    bool randomMasks; // random 6-bit masks in the tool (may trap matter: relies on the cap)
    bool overMove;
    double threshold;
    std::size_t maxIterations;
    bool fillFirst = true;
};

class MassConservationVsDense : public ::testing::TestWithParam<RandomCase> {
protected:
    static void SetUpTestSuite() { openvdb::initialize(); }
};

TEST_P(MassConservationVsDense, AgreesVoxelByVoxel)
{
    const RandomCase tc = GetParam();
    std::mt19937 rng(tc.seed);
    std::uniform_real_distribution<float> densityDist(0.0f, 1.5f);
    std::uniform_real_distribution<double> centerDist(-8.0, 8.0), radiusDist(2.5, 6.0);
    std::uniform_int_distribution<int> maskDist(0, kAllDirections);

    // 16^3 random cells straddling the origin (several leaves and top nodes), in a dense box
    // with a margin the matter cannot cross.
    const CoordBBox block(Coord(-8), Coord(7));
    const vdbclay::reference::DenseRegion box{Coord(-24), Coord(48)};
    const Vec3d center(centerDist(rng), centerDist(rng), centerDist(rng));
    const double radius = radiusDist(rng);

    std::vector<float> density(box.size(), 0.0f), toolDensity(box.size(), 0.0f);
    std::vector<int> directions(box.size(), kAllDirections);
    auto clay = FloatGrid::create(0.0f);
    auto tool = FloatGrid::create(0.0f);
    auto masks = Int32Grid::create(kAllDirections);
    auto clayAcc = clay->getAccessor();
    auto toolAcc = tool->getAccessor();
    auto maskAcc = masks->getAccessor();
    for (auto c = block.begin(); c; ++c) {
        const float d = densityDist(rng);
        density[box.index(*c)] = d;
        if (d > 0.0f) clayAcc.setValue(*c, d);
    }
    for (std::size_t i = 0; i < box.size(); ++i) {
        const Coord c = box.coord(i);
        const float t = float(sphereToolDensity(c, center, radius));
        if (t <= 0.0f) continue;
        const int mask = tc.randomMasks ? maskDist(rng) : sphereDirections(c, center);
        toolDensity[i] = t;
        directions[i] = mask;
        toolAcc.setValue(c, t);
        maskAcc.setValue(c, mask);
    }

    MassConservationParams params;
    params.overMove = tc.overMove;
    params.excessThreshold = tc.threshold;
    params.maxIterations = tc.maxIterations;
    params.fillFirst = tc.fillFirst;
    const double before = vdbclay::testing::densitySum(*clay);
    const auto sparse = conserveMass(*clay, tool.get(), masks.get(), params);
    const auto reference = vdbclay::reference::denseConserveMass(box, density, toolDensity, directions, params);

    EXPECT_EQ(sparse.iterations, reference.iterations);
    EXPECT_EQ(sparse.converged, reference.converged);
    EXPECT_GT(sparse.iterations, 1000u);
    double maxDifference = 0.0;
    std::size_t nonZero = 0;
    for (std::size_t i = 0; i < box.size(); ++i) {
        const float v = clayAcc.getValue(box.coord(i));
        maxDifference = std::max(maxDifference, std::abs(double(v) - double(density[i])));
        if (density[i] != 0.0f) ++nonZero;
    }
    EXPECT_LE(maxDifference, 1e-6);
    EXPECT_EQ(clay->activeVoxelCount(), nonZero); // nothing outside the box, nothing empty active
    EXPECT_EQ(invariantViolations(*clay), 0u);
    vdbclay::testing::expectRelativelyNear(vdbclay::testing::densitySum(*clay), before, 1e-6);
}

INSTANTIATE_TEST_SUITE_P(RandomGrids, MassConservationVsDense,
                         ::testing::Values(RandomCase{1, false, true, 1.01, 300000},
                                           RandomCase{2, false, true, 1.01, 300000},
                                           RandomCase{3, false, false, 1.01, 300000},
                                           RandomCase{4, false, true, 1.05, 300000},
                                           RandomCase{5, true, true, 1.01, 20000},
                                           RandomCase{6, true, false, 1.0, 20000},
                                           RandomCase{7, false, true, 1.01, 2000},
                                           RandomCase{8, false, true, 1.01, 300000, false},
                                           RandomCase{9, true, true, 1.01, 20000, false},
                                           RandomCase{10, false, false, 1.05, 300000, false}));

// --- Arguments and determinism -------------------------------------------------------------

TEST_F(MassConservation, RejectsBadParamsAndLeavesTheGridUnchanged)
{
    auto clay = makeBlock(CoordBBox(Coord(0), Coord(9)), 1.0f);
    clay->tree().setValue(Coord(4), 3.0f);
    auto before = clay->deepCopy();

    MassConservationParams lowThreshold, nanThreshold, infiniteThreshold, noIterations, negativeRoutes, farRoutes;
    lowThreshold.excessThreshold = 0.5;
    nanThreshold.excessThreshold = std::numeric_limits<double>::quiet_NaN();
    infiniteThreshold.excessThreshold = std::numeric_limits<double>::infinity();
    noIterations.maxIterations = 0;
    negativeRoutes.routeRadius = -1;
    farRoutes.routeRadius = 65;
    for (const auto& params : {lowThreshold, nanThreshold, infiniteThreshold, noIterations, negativeRoutes, farRoutes}) {
        EXPECT_THROW(conserveMass(*clay, nullptr, nullptr, params), vdbclay::InvalidArgument);
        vdbclay::testing::expectSameDensity(*clay, *before);
    }
    try {
        conserveMass(*clay, nullptr, nullptr, lowThreshold);
    } catch (const vdbclay::InvalidArgument& e) {
        EXPECT_NE(std::string(e.what()).find("excessThreshold"), std::string::npos) << e.what();
    }
}

TEST_F(MassConservation, IsDeterministic)
{
    const Vec3d center(10.3, 9.7, 15.2);
    auto tool = makeSphereTool(center, 6.5);
    auto masks = makeSphereMasks(center, 6.5);
    auto first = makeBlock(CoordBBox(Coord(0), Coord(19)), 1.0f);
    first->tree().setValue(Coord(3, 3, 3), 1.7f);
    auto second = first->deepCopy();

    const auto a = conserveMass(*first, tool.get(), masks.get(), MassConservationParams());
    const auto b = conserveMass(*second, tool.get(), masks.get(), MassConservationParams());
    EXPECT_GT(a.iterations, 1000u);
    EXPECT_EQ(a.iterations, b.iterations);
    EXPECT_EQ(a.cellsTouched, b.cellsTouched);
    vdbclay::testing::expectSameDensity(*first, *second);
}

} // namespace

// --- The dense window against the tree -----------------------------------------------------

TEST_F(MassConservation, TheWindowAndTheTreeGiveBitIdenticalResults)
{
    // A sphere pushed into a block. Under the paper's rule (no routes) the excess spreads far
    // from the seeds, so the window grows several times, and a small budget makes it give up
    // halfway and leave the work to the tree. Routed, the excess goes straight to the surface
    // by the sphere; the three paths must agree there too.
    const Vec3d center(16.0, 16.0, 24.0);
    auto tool = makeSphereTool(center, 7.0);
    auto masks = makeSphereMasks(center, 7.0);
    auto block = makeBlock(CoordBBox(Coord(0), Coord(31, 31, 23)), 1.0f);
    for (const bool fillFirst : {false, true})
        for (int routeRadius : {0, 16})
            for (std::size_t cap : {std::size_t(3000), std::size_t(50000000)}) {
                SCOPED_TRACE("fillFirst " + std::to_string(fillFirst) + ", routeRadius " + std::to_string(routeRadius));
                MassConservationParams onTree = uncapped(), windowed = uncapped(), overBudget = uncapped();
                onTree.maxIterations = windowed.maxIterations = overBudget.maxIterations = cap;
                onTree.routeRadius = windowed.routeRadius = overBudget.routeRadius = routeRadius;
                onTree.fillFirst = windowed.fillFirst = overBudget.fillFirst = fillFirst;
                onTree.windowCells = 0;
                overBudget.windowCells = 20000; // the seeds fit, the paper rule's spread does not
                auto a = block->deepCopy(), b = block->deepCopy(), c = block->deepCopy();
                const MassConservationStats sa = conserveMass(*a, tool.get(), masks.get(), onTree);
                const MassConservationStats sb = conserveMass(*b, tool.get(), masks.get(), windowed);
                const MassConservationStats sc = conserveMass(*c, tool.get(), masks.get(), overBudget);
                if (routeRadius == 0 && !fillFirst) {
                    if (cap > 3000) EXPECT_GT(sa.cellsTouched, 20000u) << "the excess must spread beyond the small budget";
                    else EXPECT_FALSE(sa.converged);
                } else {
                    EXPECT_GT(sa.iterations, 1000u);
                }
                vdbclay::testing::expectSameDensity(*a, *b);
                vdbclay::testing::expectSameDensity(*a, *c);
                for (const MassConservationStats* s : {&sb, &sc}) {
                    EXPECT_EQ(s->iterations, sa.iterations);
                    EXPECT_EQ(s->cellsTouched, sa.cellsTouched);
                    EXPECT_EQ(s->excessBefore, sa.excessBefore);
                    EXPECT_EQ(s->excessLeft, sa.excessLeft);
                    EXPECT_EQ(s->converged, sa.converged);
                }
            }
}

TEST_F(MassConservation, RoutesFoundOnFlatArraysAndOnTheTreesAreTheSameMasks)
{
    // A sphere pushed into a block, through direction masks: the cells under the tool hold excess
    // and start the walks. The flat arrays' routes are read through both of their ways out (the
    // reader and a window's copy) and compared cell by cell with the trees'.
    const Vec3d center(16.0, 16.0, 24.0);
    auto tool = makeSphereTool(center, 7.0);
    auto masks = makeSphereMasks(center, 7.0);
    auto block = makeBlock(CoordBBox(Coord(0), Coord(31, 31, 23)), 1.0f);
    std::vector<Coord> seeds;
    for (auto it = tool->cbeginValueOn(); it; ++it)
        if (block->tree().isValueOn(it.getCoord())) seeds.push_back(it.getCoord());
    const auto flat = vdbclay::detail::routesToRoom(*block, tool.get(), masks.get(), 1.01, 16, seeds, 0);
    const auto trees = vdbclay::detail::routesToRoom(*block, tool.get(), masks.get(), 1.01, 16, seeds, 0, true);
    const CoordBBox box(Coord(-20), Coord(52, 52, 44)); // beyond the walks' box on every side
    std::vector<std::uint8_t> fromFlat(box.volume()), fromTrees(box.volume());
    flat.copyInto(box, fromFlat.data());
    trees.copyInto(box, fromTrees.data());
    vdbclay::detail::RouteMasks::Reader flatReader(flat), treeReader(trees);
    std::size_t routed = 0, i = 0;
    for (auto c = box.begin(); c; ++c, ++i) {
        ASSERT_EQ(fromFlat[i], fromTrees[i]) << *c;
        ASSERT_EQ(flatReader.at(*c), treeReader.at(*c)) << *c;
        ASSERT_EQ(flatReader.at(*c), int(fromFlat[i])) << *c;
        if (fromFlat[i] & vdbclay::detail::kRouted) ++routed;
    }
    EXPECT_GT(seeds.size(), 100u);
    EXPECT_GT(routed, 1000u) << "the walks must route the block's cells around the tool";
}
