// A tool's sampled fields (its density and inward distance on a dense lattice) and the sampling
// of an unrotated placement, which Tool::place does for every block of a moving tool each step.
#pragma once

#include "vdbclay/core/Blocks.h"

#include <openvdb/openvdb.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <vector>

namespace vdbclay {

namespace detail {

/// A tool's density and inward distance as dense arrays over its bounds padded by one empty
/// cell, x slowest and z fastest.
struct ToolFields {
    openvdb::CoordBBox box;
    std::size_t nx = 0, ny = 0, nz = 0;
    std::vector<float> density, distance;

    std::size_t index(const openvdb::Coord& c) const
    {
        const openvdb::Coord r = c - box.min();
        return (std::size_t(r.x()) * ny + std::size_t(r.y())) * nz + std::size_t(r.z());
    }

    /// Trilinear value of `field` at `p`, in index units relative to box.min(). At integer
    /// positions the weights are 0 and the stored value comes back unchanged. Outside the box
    /// the field is 0, as it is on the padding.
    float sample(const std::vector<float>& field, const openvdb::Vec3d& p) const
    {
        const double fx = std::floor(p[0]), fy = std::floor(p[1]), fz = std::floor(p[2]);
        if (fx < 0.0 || fy < 0.0 || fz < 0.0 || fx + 1.0 >= double(nx) || fy + 1.0 >= double(ny)
            || fz + 1.0 >= double(nz))
            return 0.0f;
        return interpolate(field, std::size_t(fx), std::size_t(fy), std::size_t(fz), float(p[0] - fx),
                           float(p[1] - fy), float(p[2] - fz));
    }

    /// The trilinear value in the cell (x, y, z) at weights (wx, wy, wz): sample()'s arithmetic,
    /// along z, then y, then x.
    float interpolate(const std::vector<float>& field, std::size_t x, std::size_t y, std::size_t z, float wx,
                      float wy, float wz) const
    {
        const std::size_t sx = ny * nz;
        const float* v = field.data() + (x * ny + y) * nz + z;
        const float c0 = lerp(lerp(v[0], v[1], wz), lerp(v[nz], v[nz + 1], wz), wy);
        const float c1 = lerp(lerp(v[sx], v[sx + 1], wz), lerp(v[sx + nz], v[sx + nz + 1], wz), wy);
        return lerp(c0, c1, wx);
    }
    static float lerp(float a, float b, float w) { return a + (b - a) * w; }
};

/// The points base + (i, j, k), i, j, k in [-1, kBlockDim], of an unrotated placement: each axis
/// is sampled on its own, so the floors, weights and bounds sample() computes per point are
/// computed once per axis and point, with the same arithmetic (the same values, bit for bit).
class AxisAlignedLattice {
public:
    static constexpr int kPoints = kBlockDim + 2; // index i + 1 holds the point at offset i

    AxisAlignedLattice(const ToolFields& fields, const openvdb::Vec3d& base) : mFields(fields)
    {
        const std::size_t size[3] = {fields.nx, fields.ny, fields.nz};
        for (int a = 0; a < 3; ++a)
            for (int i = 0; i < kPoints; ++i) {
                const double p = base[a] + double(i - 1), f = std::floor(p);
                mInside[a][i] = !(f < 0.0) && !(f + 1.0 >= double(size[a]));
                mCell[a][i] = mInside[a][i] ? std::size_t(f) : 0;
                mWeight[a][i] = float(p - f);
            }
    }

    /// The field at the point of offset (x, y, z), each in [-1, kBlockDim].
    float at(const std::vector<float>& field, int x, int y, int z) const
    {
        ++x, ++y, ++z;
        if (!mInside[0][x] || !mInside[1][y] || !mInside[2][z]) return 0.0f;
        return mFields.interpolate(field, mCell[0][x], mCell[1][y], mCell[2][z], mWeight[0][x], mWeight[1][y],
                                   mWeight[2][z]);
    }

    /// The field at the n^3 points of offsets first .. first + n - 1 along each axis (first >= -1,
    /// first + n <= kBlockDim + 1), x slowest and z fastest: at()'s values, bit for bit, with
    /// each lerp along z and along y done once for the points that share it (a placed tool is
    /// sampled at a million points a step, and neighbouring points share three lerps in four).
    void fill(const std::vector<float>& field, int first, int n, float* out) const
    {
        int begin[3], count[3];
        if (!insideRuns(first + 1, n, begin, count)) {
            for (int x = 0; x < n; ++x)
                for (int y = 0; y < n; ++y)
                    for (int z = 0; z < n; ++z) out[(x * n + y) * n + z] = at(field, first + x, first + y, first + z);
            return;
        }
        std::fill(out, out + n * n * n, 0.0f); // the points outside the fields' box
        const int lx = count[0], ly = count[1], lz = count[2];
        if (!lx || !ly || !lz) return;
        const std::size_t cx = mCell[0][begin[0]], cy = mCell[1][begin[1]], cz = mCell[2][begin[2]];
        const std::size_t ny = mFields.ny, nz = mFields.nz;
        // Along z, on the lines (cx + i, cy + j) for i <= lx, j <= ly; then along y.
        float alongZ[kPoints + 1][kPoints + 1][kPoints], alongY[kPoints + 1][kPoints][kPoints];
        for (int i = 0; i <= lx; ++i)
            for (int j = 0; j <= ly; ++j) {
                const float* v = field.data() + ((cx + std::size_t(i)) * ny + cy + std::size_t(j)) * nz + cz;
                for (int k = 0; k < lz; ++k) alongZ[i][j][k] = ToolFields::lerp(v[k], v[k + 1], mWeight[2][begin[2] + k]);
            }
        for (int i = 0; i <= lx; ++i)
            for (int j = 0; j < ly; ++j)
                for (int k = 0; k < lz; ++k)
                    alongY[i][j][k] = ToolFields::lerp(alongZ[i][j][k], alongZ[i][j + 1][k], mWeight[1][begin[1] + j]);
        const int ox = begin[0] - first - 1, oy = begin[1] - first - 1, oz = begin[2] - first - 1;
        for (int i = 0; i < lx; ++i)
            for (int j = 0; j < ly; ++j)
                for (int k = 0; k < lz; ++k)
                    out[((ox + i) * n + oy + j) * n + oz + k] =
                        ToolFields::lerp(alongY[i][j][k], alongY[i + 1][j][k], mWeight[0][begin[0] + i]);
    }

private:
    /// Along each axis, the points of indices from .. from + n - 1 inside the fields' box, as one
    /// run (begin, count) whose cells follow one another; false when they do not (then fill()
    /// samples point by point).
    bool insideRuns(int from, int n, int* begin, int* count) const
    {
        for (int a = 0; a < 3; ++a) {
            begin[a] = from;
            while (begin[a] < from + n && !mInside[a][begin[a]]) ++begin[a];
            count[a] = 0;
            while (begin[a] + count[a] < from + n && mInside[a][begin[a] + count[a]]) ++count[a];
            for (int i = begin[a] + count[a]; i < from + n; ++i)
                if (mInside[a][i]) return false; // a second run
            for (int i = 1; i < count[a]; ++i)
                if (mCell[a][begin[a] + i] != mCell[a][begin[a]] + std::size_t(i)) return false;
        }
        return true;
    }

    const ToolFields& mFields;
    bool mInside[3][kPoints];
    std::size_t mCell[3][kPoints];
    float mWeight[3][kPoints];
};

} // namespace detail

} // namespace vdbclay
