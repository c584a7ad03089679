// Where a grid's cells lie in the world. A clay loaded from a translated file keeps the
// translation as its origin; every world point the engine is given or gives back
// (shapes, tool poses, fixed boxes, samples, bounds, meshes, views) goes through this one map.
#pragma once

#include <openvdb/openvdb.h>

namespace vdbclay {

/// Cell (i, j, k) is centred at world position origin + voxelSize * (i, j, k).
struct VoxelFrame {
    double voxelSize = 1.0;
    openvdb::Vec3d origin{0.0};

    /// A frame whose cell (0, 0, 0) is centred at the world origin: tools are rasterised in one,
    /// and a bare voxel size reads as one.
    VoxelFrame(double size = 1.0) : voxelSize(size) {} // NOLINT: implicit on purpose (see above)
    VoxelFrame(double size, const openvdb::Vec3d& at) : voxelSize(size), origin(at) {}

    /// World position of a (fractional) index; the inverse of index(). Adding a zero origin is
    /// exact, so a frame at the world origin gives the same values as voxelSize * index.
    openvdb::Vec3d world(const openvdb::Vec3d& index) const { return origin + index * voxelSize; }
    double world(double index, int axis) const { return origin[axis] + index * voxelSize; }
    openvdb::Vec3d index(const openvdb::Vec3d& world) const { return (world - origin) / voxelSize; }
    double index(double world, int axis) const { return (world - origin[axis]) / voxelSize; }

    /// The grid transform of this frame. Only a frame with an origin has a translation, so the
    /// files of clays without one are written as before.
    openvdb::math::Transform::Ptr transform() const
    {
        auto t = openvdb::math::Transform::createLinearTransform(voxelSize);
        if (origin != openvdb::Vec3d(0.0)) t->postTranslate(origin);
        return t;
    }

    bool operator==(const VoxelFrame& other) const { return voxelSize == other.voxelSize && origin == other.origin; }
    bool operator!=(const VoxelFrame& other) const { return !(*this == other); }
};

} // namespace vdbclay
