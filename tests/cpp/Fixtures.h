// Builders and checkers shared by the engine tests.
#pragma once

#include "vdbclay/core/Clay.h"
#include "vdbclay/core/Mesh.h"

#include <gtest/gtest.h>
#include <openvdb/openvdb.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <random>

namespace vdbclay::testing {

constexpr double kPi = 3.14159265358979323846;

inline double sphereVolume(double r) { return 4.0 / 3.0 * kPi * r * r * r; }

// The soft edge clamp(0.5 - d / h, 0, 1) integrates to the volume plus a curvature term: the
// part outside the surface lies on a larger radius than the part inside. Exact integrals:
/// ... of a sphere of radius r: V + pi r h^2 / 3.
inline double sphereRampMass(double r, double h = 1.0) { return sphereVolume(r) + kPi * r * h * h / 3.0; }
/// ... of a capsule of radius r and axis length l: V + pi l h^2 / 12 + pi r h^2 / 3.
inline double capsuleRampMass(double r, double l, double h = 1.0)
{
    return kPi * r * r * l + kPi * l * h * h / 12.0 + sphereRampMass(r, h);
}

/// A sphere sculpted with the centred edge, whose density integrates to sphereRampMass.
inline Clay makeSphere(double radius, double voxelSize = 1.0, openvdb::Vec3d center = openvdb::Vec3d(0.0))
{
    Clay clay(voxelSize);
    clay.setSculptEdge(SculptEdge::Centred);
    clay.addSphere(center, radius);
    return clay;
}

/// An axis-aligned box [lo, hi] as a closed, outward-oriented 12-triangle mesh.
inline TriangleMesh makeBoxMesh(const openvdb::Vec3s& lo, const openvdb::Vec3s& hi)
{
    TriangleMesh m;
    for (int i = 0; i < 8; ++i)
        m.vertices.emplace_back(i & 1 ? hi[0] : lo[0], i & 2 ? hi[1] : lo[1], i & 4 ? hi[2] : lo[2]);
    // Counter-clockwise seen from outside.
    const unsigned quads[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
    for (const auto& q : quads) {
        m.triangles.emplace_back(q[0], q[1], q[2]);
        m.triangles.emplace_back(q[0], q[2], q[3]);
    }
    return m;
}

/// Bitwise float equality (distinguishes -0 from 0 and compares NaNs by pattern).
inline bool sameBits(float a, float b) { return std::memcmp(&a, &b, sizeof(float)) == 0; }

/// Expects the two grids to hold the same active voxels with bit-identical values.
inline void expectSameDensity(const openvdb::FloatGrid& a, const openvdb::FloatGrid& b)
{
    ASSERT_EQ(a.activeVoxelCount(), b.activeVoxelCount());
    auto acc = b.getConstAccessor();
    std::size_t mismatches = 0;
    for (auto it = a.cbeginValueOn(); it; ++it) {
        if (it.isVoxelValue()) {
            if (!acc.isValueOn(it.getCoord()) || !sameBits(*it, acc.getValue(it.getCoord()))) ++mismatches;
        } else {
            openvdb::CoordBBox box;
            it.getBoundingBox(box);
            for (auto c = box.begin(); c; ++c)
                if (!acc.isValueOn(*c) || !sameBits(*it, acc.getValue(*c))) ++mismatches;
        }
    }
    EXPECT_EQ(mismatches, 0u);
}

/// Expects the two grids to be the same tree bit for bit: the same nodes (the root's entries, the
/// internal nodes, leaves and tiles) and, in every node, the same values (inactive ones too) and
/// active states.
inline void expectIdentical(const openvdb::FloatGrid& a, const openvdb::FloatGrid& b)
{
    EXPECT_EQ(a.tree().root().getTableSize(), b.tree().root().getTableSize());
    EXPECT_EQ(a.tree().nodeCount(), b.tree().nodeCount());
    ASSERT_TRUE(a.tree().hasSameTopology(b.tree()));
    // With the same nodes the two walks over every value run in step.
    std::size_t mismatches = 0;
    auto ib = b.tree().cbeginValueAll();
    for (auto ia = a.tree().cbeginValueAll(); ia; ++ia, ++ib) {
        ASSERT_TRUE(ib);
        if (ia.getCoord() != ib.getCoord() || ia.getDepth() != ib.getDepth() || ia.isValueOn() != ib.isValueOn()
            || !sameBits(*ia, *ib))
            ++mismatches;
    }
    EXPECT_FALSE(ib);
    EXPECT_EQ(mismatches, 0u);
}

/// Every value of the grid (tiles included) lies in [lo, hi] and is finite.
inline void expectDensitiesWithin(const openvdb::FloatGrid& grid, float lo, float hi)
{
    std::size_t outside = 0;
    for (auto it = grid.cbeginValueAll(); it; ++it)
        if (!std::isfinite(*it) || *it < lo || *it > hi) ++outside;
    EXPECT_EQ(outside, 0u);
}

/// Sum of the densities, in double, tiles counted voxel by voxel.
/// The largest |a(c) - b(c + offset)| over both grids' active cells, tiles included.
inline double maxDifference(const openvdb::FloatGrid& a, const openvdb::FloatGrid& b, const openvdb::Coord& offset = openvdb::Coord(0))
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

inline double densitySum(const openvdb::FloatGrid& grid)
{
    double sum = 0.0;
    for (auto it = grid.cbeginValueOn(); it; ++it) sum += double(*it) * double(it.getVoxelCount());
    return sum;
}

/// Sum of the densities of the active cells (tiles included) for which `inside` holds.
template<typename Inside>
double densitySumWhere(const openvdb::FloatGrid& grid, Inside&& inside)
{
    double sum = 0.0;
    for (auto it = grid.cbeginValueOn(); it; ++it) {
        openvdb::CoordBBox box;
        it.getBoundingBox(box);
        for (auto c = box.begin(); c; ++c)
            if (inside(*c)) sum += *it;
    }
    return sum;
}

/// Expects |actual - expected| <= relative * |expected|.
inline void expectRelativelyNear(double actual, double expected, double relative)
{
    EXPECT_NEAR(actual, expected, relative * std::abs(expected)) << "relative error "
                                                                 << (actual - expected) / expected;
}

/// Applies one random sculpting edit inside the cube [-size, size]^3.
inline void randomEdit(Clay& clay, std::mt19937& rng, double size)
{
    std::uniform_real_distribution<double> coord(-size, size), radius(1.5, size / 3), strength(0.2, 1.0);
    std::uniform_int_distribution<int> kind(0, 6);
    const openvdb::Vec3d p(coord(rng), coord(rng), coord(rng)), q(coord(rng), coord(rng), coord(rng));
    const double s = kind(rng) % 2 ? 1.0 : strength(rng);
    switch (kind(rng)) {
    case 0: clay.addSphere(p, radius(rng), s); break;
    case 1: clay.removeSphere(p, radius(rng), s); break;
    case 2: clay.addBox(openvdb::math::minComponent(p, q), openvdb::math::maxComponent(p, q), s); break;
    case 3: clay.removeBox(openvdb::math::minComponent(p, q), openvdb::math::maxComponent(p, q), s); break;
    case 4: clay.addCapsule(p, q, radius(rng) / 2, s); break;
    case 5: clay.smoothSphere(p, radius(rng), s); break;
    default: clay.removeCapsule(p, q, radius(rng) / 2, s); break;
    }
}

} // namespace vdbclay::testing
