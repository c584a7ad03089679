// Builders and measures for deformation scenes: the paper's experiments (§5) at test size.
#pragma once

#include "Fixtures.h"

#include "vdbclay/scene/LayerRegistry.h"
#include "vdbclay/scene/Scene.h"
#include "vdbclay/core/Topology.h"

#include <algorithm>
#include <limits>
#include <numeric>
#include <set>
#include <stdexcept>
#include <string>

namespace vdbclay::testing {

/// The default of a built-in layer's parameter, as the layer describes it (of type T: double,
/// std::int64_t, bool or std::string).
template<typename T>
T defaultParam(const std::string& layer, const std::string& name)
{
    for (const ParamSpec& spec : createBuiltinLayer(layer)->parameters())
        if (spec.name == name) return std::get<T>(spec.defaultValue);
    throw std::invalid_argument("no parameter " + name + " in layer " + layer);
}

/// Sets a parameter of the scene's layer called `layer`, by name (Layer::setParam).
inline void setLayerParam(Scene& scene, const std::string& layer, const std::string& name, ParamValue value)
{
    scene.layer(scene.layerIndex(layer)).setParam(name, value);
}

inline Pose at(double x, double y, double z)
{
    Pose p;
    p.translation = openvdb::Vec3d(x, y, z);
    return p;
}

/// Surface height along -z at column (x, y): the highest z where the density crosses iso,
/// linearly interpolated; -inf when the column holds no clay. Scans [zLo, zHi].
inline double surfaceHeight(const Clay& clay, int x, int y, int zLo, int zHi)
{
    const auto column = clay.toDense(openvdb::Coord(x, y, zLo), openvdb::Coord(x, y, zHi));
    const float iso = float(clay.iso());
    for (int k = int(column.size()) - 1; k > 0; --k) {
        if (column[k - 1] >= iso && column[k] < iso)
            return zLo + (k - 1) + (column[k - 1] - iso) / (column[k - 1] - column[k]);
    }
    return -std::numeric_limits<double>::infinity();
}

/// Centre of mass of the clay inside an index box (voxel size 1).
inline openvdb::Vec3d centroid(const Clay& clay, const openvdb::Coord& lo, const openvdb::Coord& hi)
{
    const auto d = clay.toDense(lo, hi);
    const openvdb::Coord n = hi - lo + openvdb::Coord(1);
    openvdb::Vec3d sum(0.0);
    double mass = 0.0;
    for (int x = 0; x < n.x(); ++x)
        for (int y = 0; y < n.y(); ++y)
            for (int z = 0; z < n.z(); ++z) {
                const double v = d[(std::size_t(x) * n.y() + y) * n.z() + z];
                sum += v * openvdb::Vec3d(lo.x() + x, lo.y() + y, lo.z() + z);
                mass += v;
            }
    return mass > 0.0 ? sum / mass : openvdb::Vec3d(0.0);
}

/// Euler characteristic V - E + F of a triangle mesh (2 for a sphere, 0 for a torus).
inline long eulerCharacteristic(const TriangleMesh& mesh)
{
    std::set<std::pair<unsigned, unsigned>> edges;
    for (const auto& t : mesh.triangles)
        for (int e = 0; e < 3; ++e) {
            unsigned a = t[e], b = t[(e + 1) % 3];
            edges.emplace(std::min(a, b), std::max(a, b));
        }
    return long(mesh.vertices.size()) - long(edges.size()) + long(mesh.triangles.size());
}

/// The connected piece of the mesh with the most vertices.
inline TriangleMesh largestPiece(const TriangleMesh& mesh)
{
    std::vector<unsigned> parent(mesh.vertices.size());
    std::iota(parent.begin(), parent.end(), 0u);
    auto find = [&](unsigned v) {
        while (parent[v] != v) v = parent[v] = parent[parent[v]];
        return v;
    };
    for (const auto& t : mesh.triangles) {
        parent[find(t[1])] = find(t[0]);
        parent[find(t[2])] = find(t[0]);
    }
    std::vector<std::size_t> size(mesh.vertices.size(), 0);
    for (unsigned v = 0; v < parent.size(); ++v) ++size[find(v)];
    const unsigned root = unsigned(std::max_element(size.begin(), size.end()) - size.begin());
    TriangleMesh piece;
    std::vector<unsigned> index(mesh.vertices.size(), ~0u);
    for (unsigned v = 0; v < parent.size(); ++v)
        if (find(v) == root) {
            index[v] = unsigned(piece.vertices.size());
            piece.vertices.push_back(mesh.vertices[v]);
        }
    for (const auto& t : mesh.triangles)
        if (find(t[0]) == root) piece.triangles.emplace_back(index[t[0]], index[t[1]], index[t[2]]);
    return piece;
}

/// Runs `steps` calls and checks the mass after each against the first, to `relative`.
template<typename Step>
void expectMassKeptOver(Clay& clay, int steps, double relative, Step&& step)
{
    const double mass = clay.mass();
    double worst = 0.0;
    for (int i = 0; i < steps; ++i) {
        step(i);
        worst = std::max(worst, std::abs(clay.mass() - mass) / mass);
    }
    EXPECT_LT(worst, relative) << "worst relative mass drift over " << steps << " steps";
}

} // namespace vdbclay::testing
