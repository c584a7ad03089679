// The clay volume: mass, sparsity, statistics, sampling, dense exchange, determinism.
#include "Fixtures.h"

#include <tbb/global_control.h>

#include <numeric>

using namespace vdbclay;
using namespace vdbclay::testing;
using openvdb::Coord;
using openvdb::Vec3d;

TEST(Clay, EmptyClayHasNoMassNoVoxelsNoBounds)
{
    Clay clay(0.5);
    EXPECT_EQ(clay.mass(), 0.0);
    EXPECT_EQ(clay.activeVoxelCount(), 0u);
    EXPECT_FALSE(clay.worldBounds().has_value());
    EXPECT_TRUE(clay.mesh().triangles.empty());
}

TEST(Clay, SphereMassMatchesAnalyticVolume)
{
    // The lattice sum of the soft edge matches its exact integral; both approach 4/3 pi r^3 as
    // 1 + 1/(4 r^2), well inside the marching-cubes error at these resolutions.
    for (double r : {8.0, 16.0, 32.0, 64.0}) {
        const Clay clay = makeSphere(r, 1.0, Vec3d(0.3, -0.2, 0.1));
        expectRelativelyNear(clay.mass(), sphereRampMass(r), 2e-4);
        expectRelativelyNear(clay.mass(), sphereVolume(r), 0.3 / (r * r));
    }
}

TEST(Clay, MassIsInWorldUnitsForAnyVoxelSize)
{
    for (double h : {1e-3, 0.1, 2.0, 1e3}) {
        const Clay clay = makeSphere(16.0 * h, h, Vec3d(3.0 * h, -2.0 * h, 0.5 * h));
        expectRelativelyNear(clay.mass(), sphereRampMass(16.0 * h, h), 2e-4);
    }
}

TEST(Clay, FullInteriorIsStoredAsTilesAndCounted)
{
    const Clay clay = makeSphere(64.0);
    const ClayStatistics s = clay.statistics();
    EXPECT_GT(s.tileCount, 100u);
    // Every voxel of the box summed from a dense copy agrees with the tile-aware sum.
    const auto dense = clay.toDense(Coord(-66), Coord(66));
    const double denseSum = std::accumulate(dense.begin(), dense.end(), 0.0);
    EXPECT_NEAR(clay.mass(), denseSum, 1e-9 * denseSum);
    std::uint64_t nonzero = 0;
    for (float v : dense) nonzero += v > 0.0f;
    EXPECT_EQ(s.activeVoxels, nonzero);
    EXPECT_EQ(clay.activeVoxelCount(), nonzero);
}

TEST(Clay, MassCountsTheTilesOfEveryLevel)
{
    // A tile of the root (4096^3), one of an upper internal node (128^3), one of a lower node
    // (8^3) and a leaf voxel: the mass is their exact sum.
    auto grid = openvdb::FloatGrid::create(0.0f);
    grid->fill(openvdb::CoordBBox(Coord(4096, 0, 0), Coord(8191, 4095, 4095)), 0.125f, true);
    grid->fill(openvdb::CoordBBox(Coord(0, 0, 0), Coord(127, 127, 127)), 1.0f, true);
    grid->fill(openvdb::CoordBBox(Coord(128, 0, 0), Coord(135, 7, 7)), 0.5f, true);
    grid->tree().setValueOn(Coord(200, 0, 0), 0.25f);
    ASSERT_EQ(grid->tree().leafCount(), 1u);
    ASSERT_EQ(grid->tree().activeTileCount(), 3u);
    const Clay clay = Clay::fromGrid(grid);
    EXPECT_DOUBLE_EQ(clay.mass() / std::pow(clay.voxelSize(), 3),
                     0.125 * std::pow(4096.0, 3) + std::pow(128.0, 3) + 0.5 * 512 + 0.25);
}

TEST(Clay, MemoryOfLargeSphereIsFarBelowDenseArray)
{
    const Clay clay = makeSphere(128.0);
    const double denseBytes = 257.0 * 257.0 * 257.0 * sizeof(float);
    const double bytes = double(clay.memoryBytes());
    std::cout << "[ figures  ] radius-128 sphere: sparse " << bytes / 1e6 << " MB, dense box " << denseBytes / 1e6
              << " MB, ratio " << denseBytes / bytes << "\n";
    EXPECT_LT(bytes, denseBytes / 4.0);
    EXPECT_EQ(clay.statistics().memoryBytes, clay.memoryBytes());
}

TEST(Clay, BoundsCoverTheSphereCells)
{
    const Vec3d c(10.0, -4.0, 2.0);
    const Clay clay = makeSphere(6.0, 1.0, c);
    const auto b = clay.worldBounds();
    ASSERT_TRUE(b.has_value());
    for (int a = 0; a < 3; ++a) {
        EXPECT_NEAR(b->min()[a], c[a] - 6.5, 1.0);
        EXPECT_NEAR(b->max()[a], c[a] + 6.5, 1.0);
        EXPECT_LE(b->min()[a], c[a] - 6.0);
        EXPECT_GE(b->max()[a], c[a] + 6.0);
    }
}

TEST(Clay, SamplingIsTrilinearInWorldUnits)
{
    const double h = 0.25;
    const Clay clay = makeSphere(4.0, h);
    const auto v = clay.sample({Vec3d(0.0), Vec3d(100.0, 0.0, 0.0), Vec3d(4.0, 0.0, 0.0), Vec3d(3.9, 0, 0)});
    ASSERT_EQ(v.size(), 4u);
    EXPECT_FLOAT_EQ(v[0], 1.0f);
    EXPECT_FLOAT_EQ(v[1], 0.0f);
    EXPECT_NEAR(v[2], 0.5f, 0.02f); // the soft edge is centred on the surface
    // Halfway between two cell centres the value is their mean.
    const auto cells = clay.sample({Vec3d(3.75, 0, 0), Vec3d(4.0, 0, 0)});
    const auto mid = clay.sample({Vec3d(3.875, 0, 0)});
    EXPECT_NEAR(mid[0], 0.5f * (cells[0] + cells[1]), 1e-6f);
}

TEST(Clay, DenseExchangeUsesXSlowestZFastest)
{
    Clay clay;
    clay.addSphere(Vec3d(7.0, 1.0, 2.0), 0.8);
    const Coord lo(0, 0, 0), hi(9, 4, 3);
    const auto dense = clay.toDense(lo, hi);
    ASSERT_EQ(dense.size(), 10u * 5u * 4u);
    const std::size_t argmax = std::max_element(dense.begin(), dense.end()) - dense.begin();
    EXPECT_EQ(argmax, (7u * 5u + 1u) * 4u + 2u);
    // And the array comes back as the same clay, bit for bit, wherever it is placed.
    const Clay back = Clay::fromDense(dense.data(), hi - lo + Coord(1), 1.0, lo);
    expectSameDensity(back.grid(), clay.grid());
    const Clay moved = Clay::fromDense(dense.data(), hi - lo + Coord(1), 1.0, Coord(1000, -20, 3));
    EXPECT_EQ(moved.sample({Vec3d(1007.0, -19.0, 5.0)})[0], clay.sample({Vec3d(7.0, 1.0, 2.0)})[0]);
}

TEST(Clay, FromDenseStoresOnlyMatterAndMakesTiles)
{
    std::vector<float> values(32 * 32 * 32, 0.0f);
    for (int x = 0; x < 16; ++x)
        for (int y = 0; y < 16; ++y)
            for (int z = 0; z < 16; ++z) values[(x * 32 + y) * 32 + z] = 1.0f;
    values[(20 * 32 + 20) * 32 + 20] = 0.25f;
    const Clay clay = Clay::fromDense(values.data(), Coord(32), 2.0);
    EXPECT_EQ(clay.activeVoxelCount(), 16u * 16u * 16u + 1u);
    EXPECT_EQ(clay.statistics().tileCount, 8u);
    EXPECT_DOUBLE_EQ(clay.mass(), (4096.0 + 0.25) * 8.0);
}

TEST(Clay, DenseBudgetRefusesLargeBoxes)
{
    Clay clay;
    clay.setDenseBudgetBytes(1000);
    EXPECT_THROW(clay.toDense(Coord(0), Coord(100)), BudgetExceeded);
    EXPECT_NO_THROW(clay.toDense(Coord(0), Coord(5)));
    clay.setDenseBudgetBytes(std::size_t(1) << 40);
    EXPECT_THROW(clay.toDense(Coord(-1000000), Coord(1000000)), BudgetExceeded);
}

TEST(Clay, ThreadedAndSerialEditsAgreeBitForBit)
{
    auto sculpt = [] {
        Clay clay;
        std::mt19937 rng(7);
        for (int i = 0; i < 25; ++i) randomEdit(clay, rng, 40.0);
        return clay;
    };
    const Clay threaded = sculpt();
    tbb::global_control serial(tbb::global_control::max_allowed_parallelism, 1);
    const Clay single = sculpt();
    expectSameDensity(threaded.grid(), single.grid());
    EXPECT_EQ(threaded.mass(), single.mass());
}

TEST(Clay, CopyIsDeepAndHasNoHistory)
{
    Clay clay = makeSphere(10.0);
    Clay twin = clay.copy();
    expectSameDensity(twin.grid(), clay.grid());
    twin.removeSphere(Vec3d(0.0), 5.0);
    EXPECT_GT(clay.mass(), twin.mass() + 100.0);
    EXPECT_EQ(twin.history().undoDepth(), 1u);
    EXPECT_FALSE(twin.redo());
}
