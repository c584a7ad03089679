// The clay (paper §2.1): a density of matter in a sparse OpenVDB fog volume. 1 is a full cell,
// 0 void (inactive, background); the surface is the iso-surface at `iso` (0.6 by default).
// Only blocks holding matter are stored and a uniformly full interior is kept as tiles, so
// memory follows the surface, not the volume. There are no domain bounds.
//
// Index (i, j, k) is the cell centred at world position origin + voxelSize * (i, j, k) (the
// clay's VoxelFrame; the origin is (0, 0, 0) unless given, or a loaded file's translation); a
// cell holds density * voxelSize^3 of matter.
#pragma once

#include "vdbclay/core/ChangeLog.h"
#include "vdbclay/core/EditHistory.h"
#include "vdbclay/core/Errors.h"
#include "vdbclay/core/Mesh.h"
#include "vdbclay/core/Shapes.h"
#include "vdbclay/core/VoxelFrame.h"

#include <openvdb/openvdb.h>

#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace vdbclay {

/// Where sculpting puts a shape's surface (SoftEdge in Shapes.h).
enum class SculptEdge {
    /// On the clay's iso-surface: the mesh of a sculpted solid has the solid's size, for any
    /// sub-voxel placement (curved solids within 0.1% from a radius of 5 voxels; a box's edges
    /// are chamfered by marching cubes); the mass is the volume plus about 0.25 voxel times the
    /// area. Not yet
    /// the default: surface tension gathers the edge's faint outer cells at the first step, and a
    /// dry bend then swells (docs/design.md, "Tool densities").
    Surface,
    /// Centred on the surface (the default): the density integrates to the solid's volume, and the
    /// iso-surface lies inside the solid (a sphere of radius 10 voxels meshed 4.6% small).
    Centred,
};

/// Sizes of the clay's sparse storage.
struct ClayStatistics {
    std::uint64_t activeVoxels = 0; ///< voxels holding matter, tiles counted voxel by voxel
    std::uint64_t leafCount = 0;    ///< 8^3 leaf blocks
    std::uint64_t tileCount = 0;    ///< active tiles, of any level
    std::uint64_t memoryBytes = 0;  ///< the tree's memory
};

class Clay {
public:
    /// An empty clay. voxelSize: in [1e-4, 1e6] (world units); iso: in (0, 1); origin: the world
    /// position of cell (0, 0, 0)'s centre, finite.
    explicit Clay(double voxelSize = 1.0, double iso = 0.6, const openvdb::Vec3d& origin = openvdb::Vec3d(0.0));
    /// Adopts a density grid (validated as a load is: a fog volume, or a level set converted to
    /// density; cubic, axis-aligned voxels; a translation becomes the clay's origin, the cells
    /// keeping their indices; finite values in [0, 16]).
    static Clay fromGrid(openvdb::FloatGrid::Ptr grid, double iso = 0.6);

    /// Moving keeps each clay's change watchers with the object they watch: the watchers of
    /// both sides see every cell as changed.
    Clay(Clay&& other) noexcept;
    Clay& operator=(Clay&& other) noexcept;
    Clay(const Clay&) = delete;
    Clay& operator=(const Clay&) = delete;
    /// A deep copy of the density and settings, with an empty edit history.
    Clay copy() const;

    double voxelSize() const { return mFrame.voxelSize; }
    /// The world position of cell (0, 0, 0)'s centre.
    const openvdb::Vec3d& origin() const { return mFrame.origin; }
    /// Where the cells lie in the world: every world point given to or read from the clay maps
    /// through it.
    const VoxelFrame& frame() const { return mFrame; }
    double iso() const { return mIso; }
    const openvdb::FloatGrid& grid() const { return *mGrid; }

    // --- Sculpting (every edit can be undone) -------------------------------------------
    // strength in (0, 1]: add raises a density d to min(1, d + strength * t), remove lowers
    // it to max(0, d - strength * t), t being the shape's density; densities stay in [0, 1].
    // The soft edge is the clay's sculptEdge(): under Surface an addition leaves the iso-surface
    // on the shape's surface, and a removal leaves it on the hole's.
    void add(const Shape& shape, double strength = 1.0);
    void remove(const Shape& shape, double strength = 1.0);
    SculptEdge sculptEdge() const { return mSculptEdge; }
    void setSculptEdge(SculptEdge edge) { mSculptEdge = edge; }
    void addSphere(const openvdb::Vec3d& center, double radius, double strength = 1.0);
    void removeSphere(const openvdb::Vec3d& center, double radius, double strength = 1.0);
    void addBox(const openvdb::Vec3d& minCorner, const openvdb::Vec3d& maxCorner, double strength = 1.0);
    void removeBox(const openvdb::Vec3d& minCorner, const openvdb::Vec3d& maxCorner, double strength = 1.0);
    void addCapsule(const openvdb::Vec3d& a, const openvdb::Vec3d& b, double radius, double strength = 1.0);
    void removeCapsule(const openvdb::Vec3d& a, const openvdb::Vec3d& b, double radius, double strength = 1.0);
    /// A closed triangle mesh as the tool (world units).
    void addMesh(const TriangleMesh& mesh, double strength = 1.0);
    void removeMesh(const TriangleMesh& mesh, double strength = 1.0);

    /// Low-pass filter of the density inside a sphere that keeps the mass: a diffusion whose
    /// flux between neighbours is antisymmetric, weighted by the sphere's soft density, for
    /// ceil(12 * strength) iterations (a Gaussian of about 2 voxels at strength 1).
    void smoothSphere(const openvdb::Vec3d& center, double radius, double strength = 0.5);

    bool undo();
    bool redo();
    const EditHistory& history() const { return mHistory; }
    /// Memory the undo history may use; the oldest edits are forgotten beyond it.
    void setUndoBudgetBytes(std::size_t bytes) { mHistory.setBudgetBytes(bytes); }

    // --- Change tracking (for incremental meshing and the heightfield's row cache) ---------
    /// A log that from now on receives every region whose densities change: edits, undo,
    /// redo and deformation steps. The clay keeps only a weak reference: the log lives as long
    /// as its consumer holds it.
    std::shared_ptr<ChangeLog> watchChanges() const;

    // --- Measures ------------------------------------------------------------------------
    /// Sum of density * voxelSize^3, accumulated in double, tiles included.
    double mass() const;
    ClayStatistics statistics() const;
    std::uint64_t activeVoxelCount() const;
    std::uint64_t memoryBytes() const;
    /// World box covering every cell holding matter; empty optional for empty clay.
    std::optional<openvdb::BBoxd> worldBounds() const;
    /// Trilinear density at world points.
    std::vector<float> sample(const std::vector<openvdb::Vec3d>& points) const;

    // --- Dense exchange ----------------------------------------------------------------
    /// Densities of the inclusive index box [minIndex, maxIndex], C order with x slowest
    /// and z fastest: value (i, j, k) is at ((i - min.x) * ny + (j - min.y)) * nz + (k - min.z).
    /// Throws BudgetExceeded when the array would exceed denseBudgetBytes().
    std::vector<float> toDense(const openvdb::Coord& minIndex, const openvdb::Coord& maxIndex) const;
    /// A clay from a dense array of shape dims (x, y, z), laid out as toDense returns it,
    /// whose first value is the cell originIndex. Values must be finite and >= 0.
    static Clay fromDense(const float* values, const openvdb::Coord& dims, double voxelSize = 1.0,
                          const openvdb::Coord& originIndex = openvdb::Coord(0), double iso = 0.6);
    std::size_t denseBudgetBytes() const { return mDenseBudget; }
    void setDenseBudgetBytes(std::size_t bytes) { mDenseBudget = bytes; }

    // --- Surface and files -------------------------------------------------------------
    /// The iso-surface (at iso() unless given), closed and oriented outward.
    TriangleMesh mesh(std::optional<double> iso = std::nullopt, double adaptivity = 0.0) const;
    /// Saves a .vdb with one fog-volume grid named "density" (voxel size and origin in its transform,
    /// iso in its metadata), atomically; withLevelSet adds a level-set grid "surface" whose zero
    /// crossing is the iso surface (narrow band of 3 voxels each side).
    void save(const std::string& path, bool withLevelSet = false) const;
    /// Reads a .vdb: the float grid named gridName; when empty, "density", else the file's only
    /// float grid. A level set (its class) becomes density with the tools' soft edge, the iso
    /// surface on its zero crossing; a translation is kept as the origin (the cells keep their
    /// indices and the world positions the file gives them).
    static Clay load(const std::string& path, const std::string& gridName = "");
    /// The same .vdb content as bytes (used for pickling).
    std::string toBytes() const;
    static Clay fromBytes(const std::string& bytes, const std::string& gridName = "");

private:
    friend class Scene; // deforms the density in place, outside the sculpting history
    Clay(openvdb::FloatGrid::Ptr grid, double iso);
    enum class EditMode { Add, Remove };
    void applyShape(const Shape& shape, EditMode mode, double strength);
    void noteChanged(const std::vector<openvdb::CoordBBox>& boxes) const;
    void noteChanged(const std::vector<Region>& regions); ///< an edit, undo or redo
    void noteEverythingChanged();
    bool watched() const; ///< some consumer holds a change log
    void dropExpiredWatchers() const;
    /// Throws StateError while a scene step deforms the clay: `what` names the refused call.
    void requireIdle(const char* what) const;

    openvdb::FloatGrid::Ptr mGrid;
    VoxelFrame mFrame; // the grid's transform is mFrame.transform()
    double mIso;
    EditHistory mHistory;
    std::size_t mDenseBudget = std::size_t(1) << 30;
    SculptEdge mSculptEdge = SculptEdge::Centred;
    mutable std::vector<std::weak_ptr<ChangeLog>> mWatchers;
    /// Counts the changes made outside deformation steps (edits, undo, redo, replacement), so
    /// that a scene knows when its incremental layers must look at the whole clay again.
    std::uint64_t mEditRevision = 0;
    /// Counts the deformation steps (of any scene): with mEditRevision, it tells a scene whether
    /// the mass it measured after its last step still holds.
    std::uint64_t mDeformRevision = 0;
    /// Set by a scene while its step runs: the layers hold the grid, so edits, undo and redo wait.
    bool mDeforming = false;
};

} // namespace vdbclay
