#include "io/GridConversion.h"

#include "vdbclay/core/Errors.h"
#include "vdbclay/core/MemoryBudget.h"

#include "core/SurfaceQuads.h"

#include <openvdb/tools/LevelSetRebuild.h>
#include <openvdb/tools/Prune.h>

#include <algorithm>
#include <cmath>
#include <sstream>

namespace vdbclay::io_detail {

namespace {

std::string vectorText(double x, double y, double z)
{
    std::ostringstream s;
    s.precision(9);
    s << "(" << x << ", " << y << ", " << z << ")";
    return s.str();
}

} // namespace

openvdb::Vec3d gridOrigin(const openvdb::math::Transform& transform)
{
    if (!transform.isLinear())
        throw InvalidArgument("the grid's transform is not linear (a frustum or another projective map): vdbclay reads "
                              "cubic, axis-aligned voxels; resample the grid to a linear transform first");
    openvdb::Mat4d m;
    try {
        m = transform.baseMap()->getAffineMap()->getMat4();
    } catch (const openvdb::Exception& e) {
        // A scale of 0 (or nearly): OpenVDB refuses to make its affine form (found by the fuzz target).
        throw InvalidArgument(std::string("the grid's transform is degenerate (") + e.what()
                              + "): vdbclay reads cubic voxels of a size in [1e-4, 1e6]");
    }
    const double h = m[0][0];
    // OpenVDB's matrices act on row vectors: rows 0-2 are the index axes in world space, row 3 the translation.
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) {
            if (r == c || m[r][c] == 0.0) continue;
            throw InvalidArgument("the grid's transform is rotated or sheared: vdbclay reads axis-aligned voxels; "
                                  "resample the grid to an axis-aligned transform (OpenVDB's tools::resampleToMatch)");
        }
    if (!(m[1][1] == h && m[2][2] == h))
        throw InvalidArgument("the grid's transform scales the axes unevenly (voxel size " + vectorText(m[0][0], m[1][1], m[2][2])
                              + "): vdbclay reads cubic voxels; resample the grid to one voxel size");
    if (!(h > 0.0) || !std::isfinite(h))
        throw InvalidArgument("the grid's voxel size must be finite and > 0 (its transform is mirrored or degenerate)");
    const openvdb::Vec3d origin(m[3][0], m[3][1], m[3][2]);
    for (int a = 0; a < 3; ++a)
        if (!(std::abs(origin[a] / h) < double(1 << 30)))
            throw InvalidArgument("the grid's transform translates it by " + vectorText(origin[0], origin[1], origin[2])
                                  + ", which is " + vectorText(origin[0] / h, origin[1] / h, origin[2] / h)
                                  + " voxels: vdbclay keeps a translation within +-2^30 voxels; move the grid nearer the origin");
    return origin;
}

openvdb::FloatGrid::Ptr densityFromLevelSet(const openvdb::FloatGrid& levelSet, double iso)
{
    const double h = levelSet.voxelSize()[0];
    const float background = levelSet.background();
    if (!(double(background) >= h) || !std::isfinite(background))
        throw InvalidArgument("the level set's background (its distance outside the narrow band) is " + std::to_string(background)
                              + ": a level set's must be at least one voxel (" + std::to_string(h) + ") and finite");
    // Interior tiles and inactive interior cells (negative) become full, active density; the
    // output has the same leaves and tiles as the input, or fewer.
    requireMemory(0, double(levelSet.constTree().memUsage()), "converting this level set to density");
    auto out = openvdb::FloatGrid::create(0.0f);
    out->setTransform(levelSet.transform().copy());
    openvdb::tree::ValueAccessor<openvdb::FloatTree> acc(out->tree());
    for (auto it = levelSet.constTree().cbeginValueAll(); it; ++it) {
        const double distance = *it;
        if (!std::isfinite(distance)) {
            std::ostringstream s;
            s << "the level set's distance at " << it.getCoord() << " is " << distance << ": distances must be finite";
            throw InvalidArgument(s.str());
        }
        const float density = float(std::clamp(iso - distance / h, 0.0, 1.0));
        if (density <= 0.0f) continue;
        if (it.isVoxelValue())
            acc.setValue(it.getCoord(), density);
        else
            out->tree().fill(it.getBoundingBox(), density, true);
    }
    openvdb::tools::prune(out->tree());
    return out;
}

double levelSetBytes(const openvdb::FloatGrid& density, double iso)
{
    // Per quad: the mesher's polygons, points and work copies (48 bytes, as meshing the clay),
    // levelSetRebuild's copies of a point and a primitive (28), and the band's 7 cells across
    // about a voxel squared of surface, each a distance and a closest-primitive index with their
    // work copies (24 bytes a cell, as a mesh tool's band).
    constexpr double kBytesPerQuad = 48.0 + 28.0 + 7.0 * 24.0;
    return double(density.tree().memUsage()) + detail::surfaceQuadBound(density.tree(), iso) * kBytesPerQuad;
}

openvdb::FloatGrid::Ptr levelSetFromDensity(const openvdb::FloatGrid& density, double iso)
{
    // levelSetRebuild takes its inside where values lie below the iso value: negate the density.
    auto negated = density.deepCopy();
    for (auto it = negated->tree().beginValueOn(); it; ++it) it.setValue(-*it);
    return openvdb::tools::levelSetRebuild(*negated, float(-iso), 3.0f, 3.0f);
}

} // namespace vdbclay::io_detail
