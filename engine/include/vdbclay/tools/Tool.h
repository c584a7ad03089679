// Rigid tools (paper §3.1 and §3.2.2): a density field in the tool's own frame, placed into
// the clay's grid at a pose, with the outward directions along which the mass-conservation
// layer may push matter out of each tool cell.
//
// "Rather than using purely rigid tools, we limit aliasing artifacts by defining them using a
// density function" (§3.2.2): a tool cell of density t leaves room for 1 - t of clay. The
// density is 1 inside, 0 outside, with the soft edge about one voxel wide of Shapes.h.
//
// "Clay inside tools can only move outwards" (§3.2.2): for each tool cell, the allowed moves
// among the six axis directions are those within 60 degrees of the outward direction, read
// from the gradient of a second, unclamped field (the inward distance) "precomputed when we
// design a tool" by "a propagation scheme starting from the edges of the tool, and going
// inside" -- the propagation of §3.1 without its 1/density term.
//
// Frames: the tool is rasterised once, in its own frame, at the voxel size h of the clay it
// will press: local index (i, j, k) is the point h * (i, j, k) of the tool's frame. A pose maps
// that frame into the clay's world, where index (i, j, k) is the point h * (i, j, k).
#pragma once

#include "vdbclay/core/Blocks.h"
#include "vdbclay/core/Mesh.h"
#include "vdbclay/core/VoxelFrame.h"

#include <openvdb/openvdb.h>

#include <memory>
#include <vector>

namespace vdbclay {

namespace detail {
struct ToolFields;
}

/// A rigid pose: world = rotation * local + translation (translation in world units).
/// rotation must be orthonormal (within 1e-6) with determinant +1; both must be finite.
struct Pose {
    openvdb::Mat3d rotation = openvdb::Mat3d::identity();
    openvdb::Vec3d translation = openvdb::Vec3d(0.0);
};

/// Throws InvalidArgument unless the pose is finite and its rotation orthonormal with det +1.
void requireValidPose(const Pose& pose);

/// The quantum of a pose's translation in index space: 2^-24 voxel.
constexpr double kIndexTranslationQuantum = 1.0 / double(1 << 24);

/// A world pose in the clay's index space (its frame: voxel size h and origin o): the same
/// rotation, the translation less o divided by h and rounded to the nearest multiple of kIndexTranslationQuantum. The engine
/// converts the caller's pose once, here, and does all its pose and displacement arithmetic in
/// voxels. The rounding makes the result independent of h: a caller's x * h comes back from the
/// division as x within a few ulps of x (2e-15 for 10.5 at h = 1e-4), which the quantum absorbs
/// up to 2^27 voxels from the origin, while the quantum itself is below what the float fields
/// resolve (a float near 1 has an ulp of 2^-23). A whole number of voxels thus comes back whole
/// (0.3 world units at h = 0.1 is exactly 3 voxels). Throws InvalidArgument for a bad pose.
Pose toIndexPose(const Pose& world, const VoxelFrame& frame);

// PlacedTool::directions holds direction masks (Blocks.h): bit d allows matter to leave a tool
// cell towards its neighbour along face direction d; cells outside the tool allow all six.

/// A tool rasterised into a clay's index space at one pose.
struct PlacedTool {
    /// Tool density in [0, 1] at the clay's cell centres; active exactly where it is > 0,
    /// background 0, transform the clay's (a scale by the voxel size). Leaves only, no tiles.
    openvdb::FloatGrid::Ptr density;
    /// For each active cell of `density`, the bits of its allowed outward directions; no entry
    /// (background kAllDirections) elsewhere.
    openvdb::Int32Grid::Ptr directions;
    /// The tight inclusive index box of the active cells of `density` (empty if there are none).
    openvdb::CoordBBox bounds;
};

/// Several placed tools as one room for the mass-conservation layer (§3.2.2 with more than one
/// tool). `density` is the tools' densities summed in order, clamped to 1; `bounds` is left
/// empty. The allowed directions of a cell:
/// - covered by one tool: that tool's;
/// - covered by several: those that every one of them allows (the directions leading out of
///   all of them), so that matter pushed out of one tool is never pushed into another;
/// - when no direction is allowed by all (the tools push against each other, as two faces that
///   meet): the cell is blocked. A tool forbids the mirror of its allowed set (the directions
///   within 60 degrees of its inward direction; a cell where it allows all six forbids nothing).
///   A blocked cell allows the directions that no covering tool forbids and that lead, through
///   blocked cells, by the fewest steps to a cell that is not blocked: matter caught where tools
///   meet flows along the contact to its rim, and from there out of the tools. A blocked cell
///   with no such path allows every direction no tool forbids, or all six if none is left, so
///   that matter is never trapped (it may then stay, as excess, never lost).
/// - the first `supports` tools are supports, the others move: a moving tool's directions into a
///   full cell of the supports lead nowhere (no clay fits there, ever) and are forbidden too, so
///   that a finger pressed down to its table squeezes the clay under it out along the contact.
/// Computed serially in tree order: the same tools give the same grids.
PlacedTool overlayTools(const std::vector<const PlacedTool*>& tools, std::size_t supports = 0);

/// A rigid tool: its density and inward distance in its own frame, made once, placed at any
/// number of poses. Cheap to copy (its fields are shared, never modified after creation).
/// Besides the sparse grids it keeps both fields as dense arrays over its bounds, which place()
/// samples without tree look-ups: a tool is a compact object, and placing it runs every step.
class Tool {
public:
    // --- Making a tool (voxel size h: finite and > 0, the voxel size of the clay) ---------
    /// A ball of `radius` (world units, > 0) centred on the frame's origin.
    static Tool sphere(double radius, double voxelSize);
    /// The axis-aligned box [minCorner, maxCorner] of the frame (min <= max on every axis).
    static Tool box(const openvdb::Vec3d& minCorner, const openvdb::Vec3d& maxCorner, double voxelSize);
    /// All points within `radius` (> 0) of the segment a-b (round ends).
    static Tool capsule(const openvdb::Vec3d& a, const openvdb::Vec3d& b, double radius, double voxelSize);
    /// The cylinder of `radius` (> 0) around the segment a-b (a != b), with flat caps at a and b.
    static Tool cylinder(const openvdb::Vec3d& a, const openvdb::Vec3d& b, double radius, double voxelSize);
    /// The interior of a closed triangle mesh (frame coordinates), via MeshShape.
    static Tool fromMesh(const TriangleMesh& mesh, double voxelSize);
    /// "A previously sculpted piece of clay as a tool" (§3.2.2), e.g. Clay::grid(): a density
    /// grid with uniform voxels, whose index space becomes the tool's frame (index (i, j, k) at
    /// h * (i, j, k), any translation of its transform ignored). Active values must be finite
    /// and >= 0; they are clamped to 1 (a cell cannot be more than full of tool). Throws
    /// InvalidArgument when no active value is > 0.
    static Tool fromDensity(const openvdb::FloatGrid& density);

    // --- The tool in its own frame ----------------------------------------------------
    double voxelSize() const { return mVoxelSize; }
    /// Density in [0, 1], active exactly where > 0, at the local index positions.
    const openvdb::FloatGrid& localDensity() const { return *mDensity; }
    /// The unclamped field of §3.2.2, in voxels, on the active cells of localDensity() (0
    /// elsewhere). In a soft-edge cell (density in (0, 1)) it is the density itself, which for
    /// the linear ramp is the distance inwards from the outer edge of the ramp; in a full cell
    /// (density 1) it is 1 + the least value among its six neighbours, so it grows by 1 per
    /// 6-neighbour step through the full cells (a Manhattan distance measured inside the tool,
    /// exact in a box: 0.5 + the distance of the cell centre to the nearest face).
    const openvdb::FloatGrid& inwardDistance() const { return *mInwardDistance; }
    /// Inclusive index box of the active cells of localDensity().
    const openvdb::CoordBBox& localBounds() const { return mBounds; }

    // --- Placing it ---------------------------------------------------------------------
    /// Density and allowed directions in the clay's index space at `pose`: both fields are
    /// sampled trilinearly at the inverse-posed clay cell centres, so a pose that only
    /// translates by whole voxels reproduces the local density bit for bit. The outward
    /// direction of a cell is minus the central-difference gradient of the placed inward
    /// distance; +axis is allowed when its normalised component is > 0.5, -axis when < -0.5
    /// (the 60 degree rule of §3.2.2). A unit vector always has a component beyond 1/sqrt(3),
    /// so every cell allows at least one direction. Where the gradient vanishes (the centre
    /// or a ridge of a symmetric tool) there is no outward direction, and all six are allowed
    /// so that matter is never trapped inside the tool. Throws InvalidArgument for a bad pose.
    PlacedTool place(const Pose& pose) const;
    /// place(pose) is placeInIndexSpace(toIndexPose(pose, voxelSize())): the tool at a pose in
    /// index space (translation in voxels), as the scene places it.
    PlacedTool placeInIndexSpace(const Pose& indexPose) const;

private:
    explicit Tool(openvdb::FloatGrid::Ptr density);

    double mVoxelSize;
    openvdb::FloatGrid::Ptr mDensity;
    openvdb::FloatGrid::Ptr mInwardDistance;
    openvdb::CoordBBox mBounds;
    std::shared_ptr<const detail::ToolFields> mFields;
};

} // namespace vdbclay
