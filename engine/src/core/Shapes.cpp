#include "vdbclay/core/Shapes.h"

#include "core/Validate.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace vdbclay {
namespace {

/// Marching cubes' chords lie inside a convex surface by about this many h^2 (k1 + k2): spheres
/// of radius 5 to 40 voxels meshed from their exact distance, at random sub-voxel offsets, miss
/// their volume by -1.14% x (10 / r)^2 (r in voxels), which is 3 x 0.19 x (2 / r) / r.
constexpr double kChordDepth = 0.19;
/// A cap on the offset, in voxels: below a radius of about 1.5 voxels no offset meshes a solid
/// at its size.
constexpr double kMostMeshingOffset = 0.25;

/// How far outside the solid's surface (voxels) a surface edge puts the density's iso value,
/// where the surface's k1 + k2 is `curvatureSum` (1 / world units): 0 under the centred edge.
double meshingOffset(const SoftEdge& edge, double curvatureSum, double voxelSize)
{
    if (edge.kind() == SoftEdge::Kind::Centred) return 0.0;
    return std::min(kChordDepth * curvatureSum * voxelSize, kMostMeshingOffset);
}

} // namespace

SoftEdge::SoftEdge(Kind kind, double iso) : mKind(kind)
{
    if (kind == Kind::Centred) return;
    // The steepest slope that keeps the density linear between the two voxel centres on either
    // side of the surface: iso - slope >= 0 one voxel outside, iso + slope <= 1 one voxel inside.
    mSlope = std::min(iso, 1.0 - iso);
    // Full clay less a hole's density leaves iso + slope * d: the complement's solid surface at -d.
    mOffset = kind == Kind::SolidSurface ? iso : 1.0 - iso;
}

openvdb::CoordBBox DistanceShape::indexBounds(const VoxelFrame& frame, const SoftEdge& edge) const
{
    const openvdb::BBoxd box = worldBounds();
    detail::requireIndexRange(box.min(), frame, "the shape's lower corner");
    detail::requireIndexRange(box.max(), frame, "the shape's upper corner");
    // The soft edge beyond the surface, then the cells whose centres fall inside.
    const double h = frame.voxelSize;
    const double pad = (edge.reach() + meshingOffset(edge, largestCurvatureSum(), h)) * h;
    openvdb::Coord lo, hi;
    for (int a = 0; a < 3; ++a) {
        lo[a] = int(std::ceil(frame.index(box.min()[a] - pad, a)));
        hi[a] = int(std::floor(frame.index(box.max()[a] + pad, a)));
    }
    return openvdb::CoordBBox(lo, hi);
}

Coverage DistanceShape::classify(const VoxelFrame& frame, const openvdb::Coord& blockMin, int size,
                                 const SoftEdge& edge) const
{
    // A 1-Lipschitz distance changes by at most the half diagonal between the cube's centre and
    // any of its voxel centres.
    const double half = 0.5 * (size - 1);
    const openvdb::Vec3d centre = frame.world(blockMin.asVec3d() + openvdb::Vec3d(half));
    const double offset = meshingOffset(edge, largestCurvatureSum(), frame.voxelSize);
    const double reach = (std::sqrt(3.0) * half + edge.reach() + offset) * frame.voxelSize;
    const double d = signedDistance(centre);
    if (d >= reach) return Coverage::Empty;
    if (d <= -reach) return Coverage::Full;
    return Coverage::Partial;
}

void DistanceShape::fillBlock(const VoxelFrame& frame, const openvdb::Coord& blockMin, const SoftEdge& edge,
                              float* out) const
{
    const bool surface = edge.kind() != SoftEdge::Kind::Centred;
    for (int dx = 0; dx < kBlockDim; ++dx)
        for (int dy = 0; dy < kBlockDim; ++dy)
            for (int dz = 0; dz < kBlockDim; ++dz) {
                const openvdb::Vec3d p(frame.world(blockMin.x() + dx, 0), frame.world(blockMin.y() + dy, 1),
                                       frame.world(blockMin.z() + dz, 2));
                // The curvature is asked only under a surface edge: the centred one takes no offset.
                const double offset = surface ? meshingOffset(edge, curvatureSum(p), frame.voxelSize) : 0.0;
                out[blockOffset(dx, dy, dz)] = edge.density(signedDistance(p) / frame.voxelSize - offset);
            }
}

SphereShape::SphereShape(const openvdb::Vec3d& center, double radius)
    : mCenter(center), mRadius(radius)
{
    detail::requireFinite(center, "center");
    detail::requirePositive(radius, "radius");
}

double SphereShape::signedDistance(const openvdb::Vec3d& p) const
{
    return (p - mCenter).length() - mRadius;
}

openvdb::BBoxd SphereShape::worldBounds() const
{
    return openvdb::BBoxd(mCenter - openvdb::Vec3d(mRadius), mCenter + openvdb::Vec3d(mRadius));
}

BoxShape::BoxShape(const openvdb::Vec3d& minCorner, const openvdb::Vec3d& maxCorner)
{
    detail::requireFinite(minCorner, "min_corner");
    detail::requireFinite(maxCorner, "max_corner");
    detail::requireOrdered(minCorner, maxCorner, "min_corner", "max_corner");
    mCenter = 0.5 * (minCorner + maxCorner);
    mHalf = 0.5 * (maxCorner - minCorner);
}

double BoxShape::signedDistance(const openvdb::Vec3d& p) const
{
    const openvdb::Vec3d q = openvdb::Vec3d(std::abs(p[0] - mCenter[0]), std::abs(p[1] - mCenter[1]),
                                            std::abs(p[2] - mCenter[2]))
                             - mHalf;
    const openvdb::Vec3d outside(std::max(q[0], 0.0), std::max(q[1], 0.0), std::max(q[2], 0.0));
    return outside.length() + std::min(std::max(q[0], std::max(q[1], q[2])), 0.0);
}

openvdb::BBoxd BoxShape::worldBounds() const
{
    return openvdb::BBoxd(mCenter - mHalf, mCenter + mHalf);
}

Coverage BoxShape::classify(const VoxelFrame& frame, const openvdb::Coord& blockMin, int size,
                            const SoftEdge& edge) const
{
    // Under either edge the density is 0 where some axis is the edge's reach outside, 1 where
    // every axis is that far inside: the per-axis (Chebyshev) distance decides.
    const double half = 0.5 * (size - 1), h = frame.voxelSize;
    double farthest = -std::numeric_limits<double>::infinity(), nearest = farthest;
    for (int a = 0; a < 3; ++a) {
        const double centre = frame.world(blockMin[a] + half, a);
        const double q = std::abs(centre - mCenter[a]) - mHalf[a];
        farthest = std::max(farthest, q + half * h); // the cube's worst voxel on this axis
        nearest = std::max(nearest, q - half * h);
    }
    const double reach = edge.reach() * h;
    if (nearest >= reach) return Coverage::Empty;
    if (farthest <= -reach) return Coverage::Full;
    return Coverage::Partial;
}

void BoxShape::fillBlock(const VoxelFrame& frame, const openvdb::Coord& blockMin, const SoftEdge& edge,
                         float* out) const
{
    double q[3][kBlockDim]; // per-axis signed distance in voxels
    for (int a = 0; a < 3; ++a)
        for (int i = 0; i < kBlockDim; ++i)
            q[a][i] = (std::abs(frame.world(blockMin[a] + i, a) - mCenter[a]) - mHalf[a]) / frame.voxelSize;
    const bool centred = edge.kind() == SoftEdge::Kind::Centred;
    for (int dx = 0; dx < kBlockDim; ++dx)
        for (int dy = 0; dy < kBlockDim; ++dy)
            for (int dz = 0; dz < kBlockDim; ++dz) {
                const double qx = q[0][dx], qy = q[1][dy], qz = q[2][dz];
                out[blockOffset(dx, dy, dz)] =
                    centred ? float(double(edge.density(qx)) * edge.density(qy) * edge.density(qz))
                            : edge.density(std::max(qx, std::max(qy, qz)));
            }
}

CapsuleShape::CapsuleShape(const openvdb::Vec3d& a, const openvdb::Vec3d& b, double radius)
    : mA(a), mB(b), mRadius(radius)
{
    detail::requireFinite(a, "a");
    detail::requireFinite(b, "b");
    detail::requirePositive(radius, "radius");
}

double CapsuleShape::signedDistance(const openvdb::Vec3d& p) const
{
    const openvdb::Vec3d ab = mB - mA;
    const double len2 = ab.lengthSqr();
    const double t = len2 > 0.0 ? std::clamp((p - mA).dot(ab) / len2, 0.0, 1.0) : 0.0;
    return (p - (mA + t * ab)).length() - mRadius;
}

double CapsuleShape::curvatureSum(const openvdb::Vec3d& p) const
{
    const openvdb::Vec3d ab = mB - mA;
    const double len2 = ab.lengthSqr();
    const double t = len2 > 0.0 ? (p - mA).dot(ab) / len2 : 0.0;
    return (t > 0.0 && t < 1.0 ? 1.0 : 2.0) / mRadius;
}

openvdb::BBoxd CapsuleShape::worldBounds() const
{
    openvdb::BBoxd box(mA, mA);
    box.expand(mB);
    box.expand(mRadius);
    return box;
}

} // namespace vdbclay
