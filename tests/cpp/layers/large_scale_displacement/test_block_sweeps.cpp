// Layer 1's block solver for the paper's rule (BlockSweeps.h) against Dijkstra's order over
// the same cells (Propagation.h): every source's pseudo-distances, and the distances at which
// the sources meet, bit for bit, on the benchmark scenes' shapes and on shapes whose shortest
// paths bend (a ring, a C), a thin sheet, a tool touching a support, and two pieces.
#include "core/ClayBlocks.h"
#include "layers/large_scale_displacement/Attachments.h"
#include "layers/large_scale_displacement/BlockSweeps.h"
#include "layers/large_scale_displacement/Propagation.h"
#include "Fixtures.h"

#include <functional>
#include <random>

using namespace vdbclay;
using namespace vdbclay::testing;
using namespace vdbclay::detail;
using namespace vdbclay::detail::large_scale;
using openvdb::Coord;
using openvdb::Vec3d;

namespace {

constexpr float kBorder = 0.05f;

/// A scene as layer 1 sees it: the clay, the moving tools' densities, the supports' density
/// and the fixed cells (index space, voxel size 1).
struct Shapes {
    openvdb::FloatGrid::Ptr clay;
    std::vector<openvdb::FloatGrid::Ptr> tools;
    openvdb::FloatGrid::Ptr support;
    openvdb::BoolGrid::Ptr fixed;
};

openvdb::FloatGrid::Ptr sculpted(const std::function<void(Clay&)>& sculpt)
{
    Clay c(1.0);
    sculpt(c);
    return c.grid().deepCopy();
}

openvdb::FloatGrid::Ptr sphere(const Vec3d& centre, double radius)
{
    return sculpted([&](Clay& c) { c.addSphere(centre, radius); });
}

openvdb::BoolGrid::Ptr fixedBox(const Coord& lo, const Coord& hi)
{
    auto fixed = openvdb::BoolGrid::create(false);
    fixed->tree().fill(openvdb::CoordBBox(lo, hi), true, true);
    return fixed;
}

/// Densities made uneven, as after a few steps' splats (the shortest paths then bend at every
/// cell, and ties between paths are rare).
void roughen(openvdb::FloatGrid& grid, unsigned seed)
{
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> factor(0.6f, 1.0f);
    // Tiles stay as they are: uniform.
    for (auto leaf = grid.tree().beginLeaf(); leaf; ++leaf)
        for (auto v = leaf->beginValueOn(); v; ++v) v.setValue(*v * factor(rng));
}

struct Solved {
    std::vector<Propagation> dijkstra, sweeps;
};

/// Both solvers on the same attachments, as layer 1 makes them under the paper's rule.
Solved solveBoth(const Shapes& s)
{
    const int moving = int(s.tools.size()), immobile = moving;
    Attachments attached;
    const auto clay = s.clay->getConstAccessor();
    const openvdb::CoordBBox bounds = s.clay->evalActiveVoxelBoundingBox();
    for (int i = 0; i < moving; ++i) attached.attachTool(i, *s.tools[std::size_t(i)], clay, kBorder, bounds);
    if (s.fixed) attached.attachCells(immobile, *s.fixed, clay, kBorder, bounds);
    if (s.support) attached.attachTool(immobile, *s.support, clay, kBorder, bounds);
    std::vector<std::vector<Coord>> cellsOf;
    for (int i = 0; i <= immobile; ++i) cellsOf.push_back(attached.cellsOf(i));
    if (cellsOf.back().empty()) cellsOf.pop_back();
    const int sources = int(cellsOf.size());

    ClayBlocks blocks(*s.clay);
    Owners owners(blocks, attached, nullptr, immobile);
    Solved solved;
    for (int i = 0; i < sources; ++i) {
        solved.dijkstra.push_back(
            propagate(i, sources, immobile, cellsOf[std::size_t(i)], owners, blocks, kBorder, PropagationLimits{}));
        solved.sweeps.push_back(BlockSweeps(i, sources, owners, blocks, kBorder).run(cellsOf[std::size_t(i)]));
    }
    meetSources(solved.sweeps, cellsOf, blocks);
    return solved;
}

/// Every field equal bit for bit in every block either solver reached; returns the cells reached.
std::size_t expectSameFields(const Solved& solved)
{
    std::size_t reached = 0;
    EXPECT_EQ(solved.dijkstra.size(), solved.sweeps.size());
    for (std::size_t f = 0; f < solved.dijkstra.size(); ++f) {
        const Propagation &a = solved.dijkstra[f], &b = solved.sweeps[f];
        std::vector<std::uint32_t> touched = a.distance.blocks();
        touched.insert(touched.end(), b.distance.blocks().begin(), b.distance.blocks().end());
        std::size_t differing = 0;
        for (const std::uint32_t block : touched)
            for (int offset = 0; offset < kBlockCells; ++offset) {
                const CellId c = cellId(block, offset);
                differing += !sameBits(a.distance.value(c), b.distance.value(c));
                reached += a.distance.value(c) < kFar;
            }
        EXPECT_EQ(differing, 0u) << "field " << f;
        EXPECT_EQ(a.toSource.size(), b.toSource.size());
        if (a.toSource.size() != b.toSource.size()) continue;
        for (std::size_t t = 0; t < a.toSource.size(); ++t)
            EXPECT_EQ(a.toSource[t], b.toSource[t]) << "field " << f << " meeting source " << t;
    }
    return reached;
}

Shapes press(int n)
{
    Shapes s;
    const double top = n / 2.0 - 1.0;
    s.clay = sculpted([&](Clay& c) { c.addBox(Vec3d(-n / 2.0, -n / 2.0, 0), Vec3d(n / 2.0 - 1, n / 2.0 - 1, top)); });
    const double r = n / 8.0;
    s.tools.push_back(sphere(Vec3d(0, 0, top + r - 2.0), r));
    s.support = sculpted([&](Clay& c) { c.addBox(Vec3d(-n, -n, -4), Vec3d(n, n, -1)); });
    s.fixed = fixedBox(Coord(-n, -n, 0), Coord(n, n, 0));
    return s;
}

Shapes bend(int n)
{
    Shapes s;
    const double half = n / 16.0;
    s.clay = sculpted([&](Clay& c) { c.addBox(Vec3d(0, -half, -half), Vec3d(n - 1, half - 1, half - 1)); });
    s.tools.push_back(sphere(Vec3d(n - 1 - half, -half - half + 1.5, 0), half));
    s.fixed = fixedBox(Coord(-4, -n, -n), Coord(n / 8, n, n));
    return s;
}

Shapes hole(int n)
{
    Shapes s;
    const int t = std::max(2, n / 16);
    s.clay = sculpted([&](Clay& c) { c.addBox(Vec3d(0, 0, 0), Vec3d(n - 1, n - 1, t - 1)); });
    s.tools.push_back(sculpted([&](Clay& c) {
        c.addCapsule(Vec3d(n / 2.0, n / 2.0, t - 1.5), Vec3d(n / 2.0, n / 2.0, t + 4.0 * t), n / 10.0);
    }));
    s.fixed = openvdb::BoolGrid::create(false);
    const int c = n / 8;
    for (const int x : {0, n - c})
        for (const int y : {0, n - c}) s.fixed->tree().fill(openvdb::CoordBBox(Coord(x, y, -1), Coord(x + c - 1, y + c - 1, t)), true, true);
    return s;
}

class SweepsOnBenchmarkShapes : public ::testing::TestWithParam<std::tuple<char, int, bool>> {};

} // namespace

TEST_P(SweepsOnBenchmarkShapes, EqualDijkstraBitForBit)
{
    const auto [scene, n, rough] = GetParam();
    Shapes s = scene == 'P' ? press(n) : scene == 'B' ? bend(n) : hole(n);
    if (rough) roughen(*s.clay, unsigned(n));
    const std::size_t reached = expectSameFields(solveBoth(s));
    // Both fields reach nearly all the clay: the comparison is over the whole piece.
    EXPECT_GT(double(reached), 1.5 * s.clay->activeVoxelCount()) << reached << " cells reached";
}

INSTANTIATE_TEST_SUITE_P(PBH, SweepsOnBenchmarkShapes,
                         ::testing::Combine(::testing::Values('P', 'B', 'H'), ::testing::Values(32, 64),
                                            ::testing::Bool()));

TEST(Sweeps, EqualDijkstraAroundTheHoleOfARing)
{
    // A square ring: the tool on one side, the fixed cells on the other, every path bends
    // around the hole.
    Shapes s;
    s.clay = sculpted([](Clay& c) {
        c.addBox(Vec3d(0, 0, 0), Vec3d(39, 39, 5));
        c.removeBox(Vec3d(8, 8, -2), Vec3d(31, 31, 8));
    });
    roughen(*s.clay, 3);
    s.tools.push_back(sphere(Vec3d(20, 3, 8), 4.0));
    s.fixed = fixedBox(Coord(16, 32, 0), Coord(23, 39, 5));
    const Solved solved = solveBoth(s);
    expectSameFields(solved);
    // The far side is reached around the ring: at least half its length beyond the straight line.
    const float far = solved.sweeps[0].toSource[1];
    EXPECT_GT(far, 40.0f) << "the tool meets the fixed cells at pseudo-distance " << far;
}

TEST(Sweeps, EqualDijkstraInsideAC)
{
    Shapes s;
    s.clay = sculpted([](Clay& c) {
        c.addBox(Vec3d(0, 0, 0), Vec3d(30, 30, 6));
        c.removeBox(Vec3d(6, 6, -2), Vec3d(40, 24, 9)); // open on the +x side
    });
    roughen(*s.clay, 5);
    s.tools.push_back(sphere(Vec3d(28, 2, 7.5), 3.0));
    s.support = sculpted([](Clay& c) { c.addBox(Vec3d(26, 26, -4), Vec3d(32, 32, -1)); });
    EXPECT_GT(expectSameFields(solveBoth(s)), 1000u);
}

TEST(Sweeps, EqualDijkstraInAThinSheetAndWhereATouchesTheSupport)
{
    // A sheet one voxel thick; the tool presses its middle and reaches down to the support.
    Shapes s;
    s.clay = sculpted([](Clay& c) { c.addBox(Vec3d(0, 0, 0), Vec3d(47, 47, 0)); });
    roughen(*s.clay, 7);
    s.tools.push_back(sphere(Vec3d(24, 24, 1.5), 4.0));
    s.support = sculpted([](Clay& c) {
        c.addBox(Vec3d(-4, -4, -5), Vec3d(51, 51, -1));
        c.addSphere(Vec3d(24, 24, -2.5), 3.0); // under the tool: both hold the same cells' neighbours
    });
    const Solved solved = solveBoth(s);
    EXPECT_GT(expectSameFields(solved), 1000u);
    EXPECT_LT(solved.sweeps[0].toSource[1], 3.0) << "the tool touches the support through the sheet";
}

TEST(Sweeps, EqualDijkstraOnTwoPieces)
{
    // The tool presses one piece; the other, apart, is held by fixed cells: no field crosses
    // the gap, and the tool never meets the fixed cells.
    Shapes s;
    s.clay = sculpted([](Clay& c) {
        c.addBox(Vec3d(0, 0, 0), Vec3d(20, 20, 10));
        c.addBox(Vec3d(30, 0, 0), Vec3d(50, 20, 10));
    });
    roughen(*s.clay, 11);
    s.tools.push_back(sphere(Vec3d(10, 10, 12), 3.0));
    s.tools.push_back(sphere(Vec3d(40, 10, 12), 3.0));
    s.fixed = fixedBox(Coord(30, 0, 0), Coord(50, 20, 1));
    const Solved solved = solveBoth(s);
    EXPECT_GT(expectSameFields(solved), 5000u);
    EXPECT_EQ(solved.sweeps[0].toSource[2], double(kFar)) << "the first tool's piece holds no fixed cell";
    EXPECT_LT(solved.sweeps[1].toSource[2], 12.0);
}
