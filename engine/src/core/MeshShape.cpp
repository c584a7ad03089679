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
                     const std::vector<openvdb::Vec3I>& triangles, const VoxelFrame& frame)
    : mFrame(frame)
{
    detail::requirePositive(frame.voxelSize, "voxel_size");
    detail::requireFinite(frame.origin, "the clay's origin");
    TriangleMesh mesh{vertices, triangles};
    validateMesh(mesh);
    for (const openvdb::Vec3s& v : vertices) detail::requireIndexRange(v, frame, "a mesh vertex");
    if (triangles.empty()) throw InvalidArgument("the mesh has no triangles: give at least one closed surface");
    // A sign flood fill of an open mesh would leak the inside to the whole band.
    if (!isClosed(mesh))
        throw InvalidArgument("the mesh is not closed (some edge is not shared by exactly two triangles): "
                              "a tool mesh must bound a solid");
    requireMemory(0, bandBytes(vertices, triangles, frame.voxelSize), "rasterising this mesh");
    // The level set's index space is the clay's: its transform carries the frame's origin.
    const auto transform = openvdb::math::Transform::createLinearTransform(frame.voxelSize);
    if (frame.origin != openvdb::Vec3d(0.0)) transform->postTranslate(frame.origin);
    std::vector<openvdb::Vec4I> noQuads;
    mDistance = openvdb::tools::meshToLevelSet<openvdb::FloatGrid>(*transform, vertices, triangles, noQuads,
                                                                  kHalfBandVoxels);
    mBounds = mDistance->evalActiveVoxelBoundingBox();
}

void MeshShape::requireFrame(const VoxelFrame& frame) const
{
    if (frame != mFrame)
        throw InvalidArgument("this mesh shape was rasterised at voxel size " + std::to_string(mFrame.voxelSize)
                              + " and origin " + detail::describe(mFrame.origin) + ", not "
                              + std::to_string(frame.voxelSize) + " and " + detail::describe(frame.origin)
                              + ": build it for the clay it edits");
}

openvdb::CoordBBox MeshShape::indexBounds(const VoxelFrame& frame, const SoftEdge&) const
{
    requireFrame(frame);
    return mBounds;
}

// The narrow band (kHalfBandVoxels) is wider than any edge's reach, so beyond it every edge gives
// 0 or 1 and the band's bounds hold every partial cell.
Coverage MeshShape::classify(const VoxelFrame& frame, const openvdb::Coord& blockMin, int size, const SoftEdge&) const
{
    requireFrame(frame);
    const openvdb::CoordBBox cube(blockMin, blockMin.offsetBy(size - 1));
    if (!cube.hasOverlap(mBounds)) return Coverage::Empty;
    if (size > kBlockDim) return Coverage::Partial;
    const auto& tree = mDistance->tree();
    if (tree.probeConstLeaf(blockMin)) return Coverage::Partial;
    // Outside the narrow band the level set holds +-background: wholly outside or inside.
    return tree.getValue(blockMin) < 0.0f ? Coverage::Full : Coverage::Empty;
}

void MeshShape::fillBlock(const VoxelFrame& frame, const openvdb::Coord& blockMin, const SoftEdge& edge,
                          float* out) const
{
    requireFrame(frame);
    const double h = frame.voxelSize;
    const auto& tree = mDistance->tree();
    if (const auto* leaf = tree.probeConstLeaf(blockMin)) {
        const float* distance = leaf->buffer().data();
        for (int i = 0; i < kBlockCells; ++i) out[i] = edge.density(double(distance[i]) / h);
    } else {
        std::fill(out, out + kBlockCells, edge.density(double(tree.getValue(blockMin)) / h));
    }
}

} // namespace vdbclay
