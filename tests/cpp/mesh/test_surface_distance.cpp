// oneSidedDistance: the distance from one surface to another (the sweeps' and the benchmark
// suite's error against a reference run), on cubes whose distances are known exactly.
#include "vdbclay/core/Errors.h"
#include "vdbclay/core/Mesh.h"

#include <gtest/gtest.h>

#include <cmath>

using vdbclay::TriangleMesh;

namespace {

/// An axis-aligned cube [lo, lo + size]^3 as 12 outward triangles.
TriangleMesh cube(float lo, float size)
{
    TriangleMesh mesh;
    for (int i = 0; i < 8; ++i)
        mesh.vertices.emplace_back(lo + size * float(i & 1), lo + size * float(i >> 1 & 1), lo + size * float(i >> 2 & 1));
    const unsigned quads[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
    for (const auto& q : quads) {
        mesh.triangles.emplace_back(q[0], q[1], q[2]);
        mesh.triangles.emplace_back(q[0], q[2], q[3]);
    }
    return mesh;
}

} // namespace

TEST(SurfaceDistance, ASurfaceIsAtNoDistanceFromItself)
{
    const auto a = cube(0.0f, 2.0f);
    const auto [mean, max] = vdbclay::oneSidedDistance(a, a, 5000, 1);
    EXPECT_NEAR(mean, 0.0, 1e-6);
    EXPECT_NEAR(max, 0.0, 1e-6);
}

TEST(SurfaceDistance, ACubeInsideALargerOneIsAsFarAsTheGapAndTheCornersFarther)
{
    // The cube [1, 3]^3 inside [0, 4]^3: every point of a face of the small one is 1 from the
    // nearest face of the large one, so the mean is 1 and the max too.
    const auto inner = cube(1.0f, 2.0f), outer = cube(0.0f, 4.0f);
    const auto [mean, max] = vdbclay::oneSidedDistance(inner, outer, 20000, 7);
    EXPECT_NEAR(mean, 1.0, 1e-5);
    EXPECT_NEAR(max, 1.0, 1e-5);
    // The other way, the large cube's corners are sqrt(3) from the small one's, its face centres 1.
    const auto [back_mean, back_max] = vdbclay::oneSidedDistance(outer, inner, 20000, 7);
    EXPECT_GT(back_mean, 1.0);
    EXPECT_NEAR(back_max, std::sqrt(3.0), 1e-5);
}

TEST(SurfaceDistance, TheSameSeedGivesTheSameFigures)
{
    const auto a = cube(0.0f, 2.0f), b = cube(0.3f, 1.5f);
    EXPECT_EQ(vdbclay::oneSidedDistance(a, b, 3000, 5), vdbclay::oneSidedDistance(a, b, 3000, 5));
}

TEST(SurfaceDistance, AMeshWithoutATriangleIsRefused)
{
    TriangleMesh empty;
    EXPECT_THROW(vdbclay::oneSidedDistance(empty, cube(0.0f, 1.0f), 100, 1), vdbclay::InvalidArgument);
    EXPECT_THROW(vdbclay::oneSidedDistance(cube(0.0f, 1.0f), empty, 100, 1), vdbclay::InvalidArgument);
}
