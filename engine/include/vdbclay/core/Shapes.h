// Solid shapes rasterised as tool densities (paper §2.1 and §3.2.2): 1 inside, 0 outside, and
// a linear ramp one voxel wide centred on the surface, so edits and tools have no aliasing and
// the density integrates to the shape's volume.
#pragma once

#include "vdbclay/core/Blocks.h"

#include <openvdb/openvdb.h>

#include <memory>
#include <vector>

namespace vdbclay {

/// How a cubic region of voxels relates to a shape: it may be conservative (Partial where
/// the region is in fact empty or full), never wrong the other way.
enum class Coverage { Empty, Partial, Full };

// Shapes are classified and filled by leaf blocks (kBlockDim^3 = kBlockCells voxels, Blocks.h),
// the unit of every edit.

/// A solid with a tool density defined at voxel centres of a grid of voxel size h, index
/// (i, j, k) lying at world position h * (i, j, k).
class Shape {
public:
    virtual ~Shape() = default;

    /// Inclusive index box outside which the density is 0 (empty box for an empty shape).
    virtual openvdb::CoordBBox indexBounds(double voxelSize) const = 0;

    /// Classifies the cube of `size`^3 voxels whose lowest voxel is `origin`.
    virtual Coverage classify(double voxelSize, const openvdb::Coord& origin, int size) const = 0;

    /// Writes the density of the 8^3 voxels of the block at `origin` into `out`, in leaf
    /// buffer order (offset = 64 * dx + 8 * dy + dz).
    virtual void fillBlock(double voxelSize, const openvdb::Coord& origin, float* out) const = 0;
};

/// A shape given by a signed distance in world units (negative inside, 1-Lipschitz), whose
/// density is clamp(0.5 - distance / h, 0, 1).
class DistanceShape : public Shape {
public:
    virtual double signedDistance(const openvdb::Vec3d& world) const = 0;
    /// World box containing the solid.
    virtual openvdb::BBoxd worldBounds() const = 0;

    openvdb::CoordBBox indexBounds(double voxelSize) const override;
    Coverage classify(double voxelSize, const openvdb::Coord& origin, int size) const override;
    void fillBlock(double voxelSize, const openvdb::Coord& origin, float* out) const override;
};

class SphereShape final : public DistanceShape {
public:
    SphereShape(const openvdb::Vec3d& center, double radius);
    double signedDistance(const openvdb::Vec3d& p) const override;
    openvdb::BBoxd worldBounds() const override;

private:
    openvdb::Vec3d mCenter;
    double mRadius;
};

/// An axis-aligned box between two corners (min <= max on every axis). Its density is the
/// product of one ramp per axis (the box convolved with one voxel), so that its sum over the
/// grid is the box's volume exactly, edges and corners included.
class BoxShape final : public DistanceShape {
public:
    BoxShape(const openvdb::Vec3d& minCorner, const openvdb::Vec3d& maxCorner);
    double signedDistance(const openvdb::Vec3d& p) const override;
    openvdb::BBoxd worldBounds() const override;
    Coverage classify(double voxelSize, const openvdb::Coord& origin, int size) const override;
    void fillBlock(double voxelSize, const openvdb::Coord& origin, float* out) const override;

private:
    openvdb::Vec3d mCenter, mHalf;
};

/// All points within `radius` of the segment a-b.
class CapsuleShape final : public DistanceShape {
public:
    CapsuleShape(const openvdb::Vec3d& a, const openvdb::Vec3d& b, double radius);
    double signedDistance(const openvdb::Vec3d& p) const override;
    openvdb::BBoxd worldBounds() const override;

private:
    openvdb::Vec3d mA, mB;
    double mRadius;
};

/// The interior of a closed triangle mesh, rasterised once through OpenVDB's mesh-to-volume
/// at the voxel size of the clay it will edit.
class MeshShape final : public Shape {
public:
    /// vertices: #V world points; triangles: #F index triples into vertices. Throws
    /// InvalidArgument for non-finite vertices, out-of-range indices or an open mesh.
    MeshShape(const std::vector<openvdb::Vec3s>& vertices,
              const std::vector<openvdb::Vec3I>& triangles, double voxelSize);

    openvdb::CoordBBox indexBounds(double voxelSize) const override;
    Coverage classify(double voxelSize, const openvdb::Coord& origin, int size) const override;
    void fillBlock(double voxelSize, const openvdb::Coord& origin, float* out) const override;

private:
    void requireVoxelSize(double voxelSize) const;
    double mVoxelSize;
    openvdb::FloatGrid::Ptr mDistance; // signed distance in world units, interior filled
    openvdb::CoordBBox mBounds;
};

} // namespace vdbclay
