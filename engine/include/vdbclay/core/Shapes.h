// Solid shapes rasterised as densities (paper §2.1 and §3.2.2): 1 inside, 0 outside, and a
// linear soft edge across the surface so that edits and tools have no aliasing. Tools use an
// edge centred on the surface (the density integrates to the solid's volume); sculpting uses by
// default an edge that puts the clay's iso-surface on the solid's surface (SoftEdge).
#pragma once

#include "vdbclay/core/Blocks.h"
#include "vdbclay/core/VoxelFrame.h"

#include <openvdb/openvdb.h>

#include <algorithm>
#include <memory>
#include <vector>

namespace vdbclay {

/// How a shape's density falls across its surface: clamp(offset - slope * d, 0, 1) of its signed
/// distance d in voxels (negative inside).
/// - centred: offset 0.5, slope 1, one voxel wide: the density integrates to the solid's volume
///   (a box's product of ramps exactly). A tool's occupancy, and the old sculpting edge.
/// - surface of a solid, at iso value c: offset c, slope s = min(c, 1 - c) (0.6 and 0.4 at the
///   paper's iso). Both voxel centres on either side of the surface then lie on the linear part,
///   so the iso-c crossing that marching cubes interpolates between them is the solid's surface
///   (exactly for a plane). The mass is the volume plus (c^2 - (1 - c)^2) / (2 s) voxel times the
///   area (0.25 at c = 0.6), plus a curvature term.
/// - surface of a hole: what removing must take from full clay to leave the surface of the
///   complement there: offset 1 - c, slope s.
class SoftEdge {
public:
    enum class Kind { Centred, SolidSurface, HoleSurface };

    static SoftEdge centred() { return SoftEdge(Kind::Centred, 0.5); }
    static SoftEdge solidSurface(double iso) { return SoftEdge(Kind::SolidSurface, iso); }
    static SoftEdge holeSurface(double iso) { return SoftEdge(Kind::HoleSurface, iso); }

    Kind kind() const { return mKind; }
    /// The density at signed distance d voxels.
    float density(double d) const { return float(std::clamp(mOffset - mSlope * d, 0.0, 1.0)); }
    /// Beyond this many voxels from the surface the density is 0 outside and 1 inside.
    double reach() const { return std::max(mOffset, 1.0 - mOffset) / mSlope; }

private:
    SoftEdge(Kind kind, double iso);
    Kind mKind;
    double mOffset = 0.5;
    double mSlope = 1.0;
};

/// How a cubic region of voxels relates to a shape: it may be conservative (Partial where
/// the region is in fact empty or full), never wrong the other way.
enum class Coverage { Empty, Partial, Full };

// Shapes are classified and filled by leaf blocks (kBlockDim^3 = kBlockCells voxels, Blocks.h),
// the unit of every edit.

/// A solid with a tool density defined at the voxel centres of a grid's frame: index (i, j, k)
/// lies at world position frame.origin + h * (i, j, k), h the frame's voxel size.
class Shape {
public:
    virtual ~Shape() = default;

    /// Inclusive index box outside which the density is 0 (empty box for an empty shape).
    virtual openvdb::CoordBBox indexBounds(const VoxelFrame& frame, const SoftEdge& edge) const = 0;

    /// Classifies the cube of `size`^3 voxels whose lowest voxel is `blockMin`.
    virtual Coverage classify(const VoxelFrame& frame, const openvdb::Coord& blockMin, int size,
                              const SoftEdge& edge) const = 0;

    /// Writes the density of the 8^3 voxels of the block at `blockMin` into `out`, in leaf
    /// buffer order (offset = 64 * dx + 8 * dy + dz).
    virtual void fillBlock(const VoxelFrame& frame, const openvdb::Coord& blockMin, const SoftEdge& edge,
                           float* out) const = 0;
};

/// A shape given by a signed distance in world units (negative inside, 1-Lipschitz), whose
/// density is the edge's profile of distance / h.
///
/// Under a surface edge the distance is taken a little outside a curved surface (by
/// meshingOffset): marching cubes' chords cut inside a convex surface by about
/// 0.19 h^2 (k1 + k2), k1 and k2 its principal curvatures, which for a sphere of radius 5 voxels
/// is 4.5% of its volume. The offset puts the mesh's volume back on the solid's.
class DistanceShape : public Shape {
public:
    virtual double signedDistance(const openvdb::Vec3d& world) const = 0;
    /// World box containing the solid.
    virtual openvdb::BBoxd worldBounds() const = 0;
    /// k1 + k2 (1 / world units, positive where convex) of the surface at the point closest to
    /// `world`. 0 by default: flat faces need no offset.
    virtual double curvatureSum(const openvdb::Vec3d& /*world*/) const { return 0.0; }
    /// The largest curvatureSum anywhere: how far the offset can move the surface.
    virtual double largestCurvatureSum() const { return 0.0; }

    openvdb::CoordBBox indexBounds(const VoxelFrame& frame, const SoftEdge& edge) const override;
    Coverage classify(const VoxelFrame& frame, const openvdb::Coord& blockMin, int size, const SoftEdge& edge) const override;
    void fillBlock(const VoxelFrame& frame, const openvdb::Coord& blockMin, const SoftEdge& edge, float* out) const override;
};

class SphereShape final : public DistanceShape {
public:
    SphereShape(const openvdb::Vec3d& center, double radius);
    double signedDistance(const openvdb::Vec3d& p) const override;
    openvdb::BBoxd worldBounds() const override;
    double curvatureSum(const openvdb::Vec3d&) const override { return 2.0 / mRadius; }
    double largestCurvatureSum() const override { return 2.0 / mRadius; }

private:
    openvdb::Vec3d mCenter;
    double mRadius;
};

/// An axis-aligned box between two corners (min <= max on every axis). Under the centred edge its
/// density is the product of one ramp per axis (the box convolved with one voxel), so that its
/// sum over the grid is the box's volume exactly, edges and corners included; under a surface
/// edge it is the edge of the per-axis (Chebyshev) distance, whose iso-surface keeps the box's
/// sharp edges and corners (a product would round them: 0.6 x 0.6 at an edge).
class BoxShape final : public DistanceShape {
public:
    BoxShape(const openvdb::Vec3d& minCorner, const openvdb::Vec3d& maxCorner);
    double signedDistance(const openvdb::Vec3d& p) const override;
    openvdb::BBoxd worldBounds() const override;
    Coverage classify(const VoxelFrame& frame, const openvdb::Coord& blockMin, int size, const SoftEdge& edge) const override;
    void fillBlock(const VoxelFrame& frame, const openvdb::Coord& blockMin, const SoftEdge& edge, float* out) const override;

private:
    openvdb::Vec3d mCenter, mHalf;
};

/// All points within `radius` of the segment a-b.
class CapsuleShape final : public DistanceShape {
public:
    CapsuleShape(const openvdb::Vec3d& a, const openvdb::Vec3d& b, double radius);
    double signedDistance(const openvdb::Vec3d& p) const override;
    openvdb::BBoxd worldBounds() const override;
    /// 1 / radius on the cylinder, 2 / radius on the caps.
    double curvatureSum(const openvdb::Vec3d& p) const override;
    double largestCurvatureSum() const override { return 2.0 / mRadius; }

private:
    openvdb::Vec3d mA, mB;
    double mRadius;
};

/// The interior of a closed triangle mesh, rasterised once through OpenVDB's mesh-to-volume
/// in the frame (voxel size and origin) of the clay it will edit.
class MeshShape final : public Shape {
public:
    /// vertices: #V world points; triangles: #F index triples into vertices. Throws
    /// InvalidArgument for non-finite vertices, out-of-range indices or an open mesh.
    MeshShape(const std::vector<openvdb::Vec3s>& vertices,
              const std::vector<openvdb::Vec3I>& triangles, const VoxelFrame& frame);

    openvdb::CoordBBox indexBounds(const VoxelFrame& frame, const SoftEdge& edge) const override;
    Coverage classify(const VoxelFrame& frame, const openvdb::Coord& blockMin, int size, const SoftEdge& edge) const override;
    void fillBlock(const VoxelFrame& frame, const openvdb::Coord& blockMin, const SoftEdge& edge, float* out) const override;

private:
    void requireFrame(const VoxelFrame& frame) const;
    VoxelFrame mFrame;
    openvdb::FloatGrid::Ptr mDistance; // signed distance in world units, interior filled
    openvdb::CoordBBox mBounds;
};

} // namespace vdbclay
