// The mesh tool in a translation unit of its own: MeshToVolume.h is costly to compile.
#include "vdbclay/core/Errors.h"
#include "vdbclay/core/MemoryBudget.h"
#include "vdbclay/core/Mesh.h"
#include "vdbclay/core/Shapes.h"

#include "core/Validate.h"

#include <openvdb/tools/MeshToVolume.h>

#include <algorithm>
#include <string>

namespace vdbclay {

namespace {

constexpr float kHalfBandVoxels = 3.0f;

/// What meshToLevelSet allocates, estimated from the mesh's area before it runs: the narrow band
/// (2 * kHalfBandVoxels + 1 cells across the surface, at least a leaf block per triangle) as a
/// distance and a closest-triangle index per cell, in 8^3 leaves, with their working copies.
double bandBytes(const std::vector<openvdb::Vec3s>& vertices, const std::vector<openvdb::Vec3I>& triangles,
                 double voxelSize)
{
    double area = 0.0; // in voxels squared
    for (const openvdb::Vec3I& t : triangles) {
        const openvdb::Vec3d a = vertices[t[0]], b = vertices[t[1]], c = vertices[t[2]];
        area += 0.5 * (b - a).cross(c - a).length() / (voxelSize * voxelSize);
    }
    const double cells = area * (2.0 * kHalfBandVoxels + 1.0) + double(triangles.size()) * kBlockCells;
    constexpr double kBytesPerCell = 3.0 * (sizeof(float) + sizeof(openvdb::Int32));
    return cells * kBytesPerCell;
}

} // namespace

MeshShape::MeshShape(const std::vector<openvdb::Vec3s>& vertices,
                     const std::vector<openvdb::Vec3I>& triangles, double voxelSize)
    : mVoxelSize(voxelSize)
{
    detail::requirePositive(voxelSize, "voxel_size");
    TriangleMesh mesh{vertices, triangles};
    validateMesh(mesh);
    for (const openvdb::Vec3s& v : vertices) detail::requireIndexRange(v, voxelSize, "a mesh vertex");
    if (triangles.empty()) throw InvalidArgument("the mesh has no triangles: give at least one closed surface");
    // A sign flood fill of an open mesh would leak the inside to the whole band.
    if (!isClosed(mesh))
        throw InvalidArgument("the mesh is not closed (some edge is not shared by exactly two triangles): "
                              "a tool mesh must bound a solid");
    requireMemory(0, bandBytes(vertices, triangles, voxelSize), "rasterising this mesh");
    const auto transform = openvdb::math::Transform::createLinearTransform(voxelSize);
    std::vector<openvdb::Vec4I> noQuads;
    mDistance = openvdb::tools::meshToLevelSet<openvdb::FloatGrid>(*transform, vertices, triangles, noQuads,
                                                                  kHalfBandVoxels);
    mBounds = mDistance->evalActiveVoxelBoundingBox();
}

void MeshShape::requireVoxelSize(double voxelSize) const
{
    if (voxelSize != mVoxelSize)
        throw InvalidArgument("this mesh shape was rasterised at voxel size " + std::to_string(mVoxelSize)
                              + ", not " + std::to_string(voxelSize) + ": build it for the clay it edits");
}

openvdb::CoordBBox MeshShape::indexBounds(double voxelSize, const SoftEdge&) const
{
    requireVoxelSize(voxelSize);
    return mBounds;
}

// The narrow band (kHalfBandVoxels) is wider than any edge's reach, so beyond it every edge gives
// 0 or 1 and the band's bounds hold every partial cell.
Coverage MeshShape::classify(double voxelSize, const openvdb::Coord& origin, int size, const SoftEdge&) const
{
    requireVoxelSize(voxelSize);
    const openvdb::CoordBBox cube(origin, origin.offsetBy(size - 1));
    if (!cube.hasOverlap(mBounds)) return Coverage::Empty;
    if (size > kBlockDim) return Coverage::Partial;
    const auto& tree = mDistance->tree();
    if (tree.probeConstLeaf(origin)) return Coverage::Partial;
    // Outside the narrow band the level set holds +-background: wholly outside or inside.
    return tree.getValue(origin) < 0.0f ? Coverage::Full : Coverage::Empty;
}

void MeshShape::fillBlock(double voxelSize, const openvdb::Coord& origin, const SoftEdge& edge, float* out) const
{
    requireVoxelSize(voxelSize);
    const auto& tree = mDistance->tree();
    if (const auto* leaf = tree.probeConstLeaf(origin)) {
        const float* distance = leaf->buffer().data();
        for (int i = 0; i < kBlockCells; ++i) out[i] = edge.density(double(distance[i]) / voxelSize);
    } else {
        std::fill(out, out + kBlockCells, edge.density(double(tree.getValue(origin)) / voxelSize));
    }
}

} // namespace vdbclay
