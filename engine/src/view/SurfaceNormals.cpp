// Normals of the clay's surface from its density (see densityNormals in Render.h).
//
// Why not the mesh's own normals: marching cubes cuts a sphere into triangles whose pattern
// changes from cell to cell, and area-weighted vertex normals inherit those changes, which the
// lighting turns into rings on every curved surface. The density is smooth across the cells: the
// central difference, one voxel apart, of its trilinear interpolant (which is the trilinear
// interpolant of the grid's central differences) varies continuously along the surface.
#include "vdbclay/view/Render.h"

#include <openvdb/tools/Interpolation.h>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

namespace vdbclay {

namespace {

using Sampler = openvdb::tools::GridSampler<openvdb::FloatGrid::ConstAccessor, openvdb::tools::BoxSampler>;

/// Minus the density gradient at index-space point p: the 3D Sobel operator on the trilinear
/// density sampled at the 3 x 3 x 3 points one voxel apart around p, i.e. central differences
/// averaged across the difference with binomial weights (1, 2, 1).
openvdb::Vec3d outwardGradient(const Sampler& sampler, const openvdb::Vec3d& p)
{
    double v[3][3][3];
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j)
            for (int k = 0; k < 3; ++k) v[i][j][k] = sampler.isSample(p + openvdb::Vec3d(i - 1, j - 1, k - 1));
    constexpr double w[3] = {0.25, 0.5, 0.25};
    openvdb::Vec3d g(0.0);
    for (int a = 0; a < 3; ++a)
        for (int b = 0; b < 3; ++b) {
            const double weight = 0.5 * w[a] * w[b];
            g[0] += weight * (v[0][a][b] - v[2][a][b]);
            g[1] += weight * (v[a][0][b] - v[a][2][b]);
            g[2] += weight * (v[a][b][0] - v[a][b][2]);
        }
    return g;
}

} // namespace

std::vector<openvdb::Vec3s> densityNormals(const openvdb::FloatGrid& density, const std::vector<openvdb::Vec3s>& points,
                                           bool threaded)
{
    std::vector<openvdb::Vec3s> normals(points.size());
    const openvdb::math::Transform& transform = density.transform();
    const auto body = [&](const tbb::blocked_range<std::size_t>& range) {
        // One accessor and sampler per task: each caches the nodes it visited.
        const openvdb::FloatGrid::ConstAccessor accessor = density.getConstAccessor();
        const Sampler sampler(accessor, transform);
        for (std::size_t i = range.begin(); i < range.end(); ++i) {
            const openvdb::Vec3d g = outwardGradient(sampler, transform.worldToIndex(openvdb::Vec3d(points[i])));
            const double length = g.length();
            normals[i] = length > 1e-12 ? openvdb::Vec3s(g / length) : openvdb::Vec3s(0.f);
        }
    };
    const tbb::blocked_range<std::size_t> all(0, points.size(), 4096);
    if (threaded)
        tbb::parallel_for(all, body);
    else
        body(all);
    return normals;
}

} // namespace vdbclay
