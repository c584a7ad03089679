#include "vdbclay/core/Clay.h"

#include "vdbclay/core/Errors.h"
#include "vdbclay/core/MemoryBudget.h"

#include "core/SurfaceQuads.h"
#include "core/TileWalk.h"
#include "core/Validate.h"

#include <openvdb/tools/Dense.h>
#include <openvdb/tools/Interpolation.h>
#include <openvdb/tools/Prune.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <numeric>

namespace vdbclay {

using openvdb::Coord;
using openvdb::CoordBBox;
using openvdb::Index;
using TreeT = openvdb::FloatTree;
using LeafT = TreeT::LeafNodeType;

namespace {

// Side, in voxels, of the region a tile covers at each tree level (1: leaf, 2 and 3: the
// internal nodes of OpenVDB's default 5-4-3 tree).
constexpr int kRegionDim[4] = {1, 8, 128, 4096};
constexpr Index kTopLevel = 3;

/// Where an edit writes: uniform regions set to one tile value, and leaf blocks edited voxel by
/// voxel. The regions are disjoint and listed in a fixed order, so an edit is deterministic.
struct EditPlan {
    std::vector<Region> tiles;
    float tileValue = 0.0f;
    std::vector<Coord> blocks;
    std::vector<Coverage> blockCoverage;

    std::vector<Region> regions() const
    {
        std::vector<Region> all = tiles;
        for (const Coord& origin : blocks) all.push_back(Region{origin, 1});
        return all;
    }
};

/// Calls visit(origin) for each region of `level` that overlaps `bounds`, inside `within`.
template<typename Visit>
void forEachRegion(const CoordBBox& bounds, const CoordBBox& within, Index level, Visit&& visit)
{
    CoordBBox box = bounds;
    box.intersect(within);
    if (box.empty()) return;
    const int dim = kRegionDim[level];
    const Coord lo(box.min().x() & ~(dim - 1), box.min().y() & ~(dim - 1), box.min().z() & ~(dim - 1));
    for (int x = lo.x(); x <= box.max().x(); x += dim)
        for (int y = lo.y(); y <= box.max().y(); y += dim)
            for (int z = lo.z(); z <= box.max().z(); z += dim) visit(Coord(x, y, z));
}

/// True when the region of `level` at `origin` holds one value: that value lives in a tile at
/// a shallower depth (or in the background).
bool regionIsUniform(const TreeT& tree, const Coord& origin, Index level)
{
    return tree.getValueDepth(origin) <= int(TreeT::DEPTH) - 1 - int(level);
}

// What an edit allocates, for the memory budget: a leaf block costs its leaf and the copy the
// undo step keeps; a region whose node does not exist yet costs that node; a tile costs its
// entry in the root (above the internal nodes) or its saved state in the undo step.
using Internal1 = TreeT::RootNodeType::ChildNodeType::ChildNodeType;
using Internal2 = TreeT::RootNodeType::ChildNodeType;
constexpr double kBlockBytes = 2.0 * sizeof(LeafT) + sizeof(Coord) + sizeof(Coverage);
constexpr double kNodeBytes[4] = {0.0, 0.0, double(sizeof(Internal1)), double(sizeof(Internal2))};
constexpr double kTileBytes = 96.0 + sizeof(RegionState);

/// Plans a shape edit top-down: a region the shape covers fully becomes one tile when the
/// edit's result there is a constant (fillValue) and the region holds no leaves. Above the
/// tree's top level the index space is split as an octree, so that the plan visits what the
/// shape's surface crosses, not its bounding box. What the plan will allocate is counted as it
/// grows, and the plan stops with BudgetExceeded as soon as it would pass the memory budget.
class ShapePlanner {
public:
    ShapePlanner(const Shape& shape, const SoftEdge& edge, const VoxelFrame& frame, const TreeT& tree,
                 std::optional<float> fillValue, EditPlan& plan, std::string what)
        : mShape(shape), mEdge(edge), mFrame(frame), mTree(tree), mFill(fillValue), mPlan(plan), mWhat(std::move(what))
    {
        mPlan.tileValue = fillValue.value_or(0.0f);
    }

    void run(const CoordBBox& bounds)
    {
        mBounds = bounds;
        if (bounds.empty()) return;
        mHeld = mTree.memUsage();
        constexpr int kOctant = 1 << 30; // bounds lie within +-2^30 (Validate.h)
        for (int x : {-kOctant, 0})
            for (int y : {-kOctant, 0})
                for (int z : {-kOctant, 0}) descend(Coord(x, y, z), kOctant);
    }

private:
    /// A cube of `size` voxels above the top level (size a power of two > 4096).
    void descend(const Coord& origin, int size)
    {
        if (!CoordBBox(origin, origin.offsetBy(size - 1)).hasOverlap(mBounds)) return;
        if (size == kRegionDim[kTopLevel]) return visit(origin, kTopLevel);
        const Coverage coverage = mShape.classify(mFrame, origin, size, mEdge);
        if (coverage == Coverage::Empty) return;
        if (coverage == Coverage::Full && mFill && *mFill > 0.0f) {
            const double tiles = std::pow(double(size) / kRegionDim[kTopLevel], 3.0);
            requireMemory(mHeld, mBytes + tiles * kTileBytes, mWhat); // before visiting them one by one
        }
        const int half = size / 2;
        for (int c = 0; c < 8; ++c)
            descend(origin.offsetBy(c & 1 ? half : 0, c & 2 ? half : 0, c & 4 ? half : 0), half);
    }

    void charge(double bytes)
    {
        mBytes += bytes;
        requireMemory(mHeld, mBytes, mWhat);
    }

    void visit(const Coord& origin, Index level)
    {
        const int dim = kRegionDim[level];
        const Coverage coverage = mShape.classify(mFrame, origin, dim, mEdge);
        if (coverage == Coverage::Empty) return;
        const bool uniform = regionIsUniform(mTree, origin, level);
        if (coverage == Coverage::Full && mFill && uniform) {
            const float current = mTree.getValue(origin);
            const bool unchanged = current == *mFill && mTree.isValueOn(origin) == (*mFill > 0.0f);
            // Adding never lowers a density (it may exceed 1 while a deformation settles).
            const bool wouldLower = *mFill > 0.0f && current > *mFill;
            if (!unchanged && !wouldLower) {
                charge(kTileBytes);
                mPlan.tiles.push_back(Region{origin, level});
            }
            return;
        }
        if (level == 1) {
            charge(kBlockBytes);
            mPlan.blocks.push_back(origin);
            mPlan.blockCoverage.push_back(coverage);
            return;
        }
        if (uniform) charge(kNodeBytes[level]); // the node this region's blocks will need
        const CoordBBox region(origin, origin.offsetBy(dim - 1));
        forEachRegion(mBounds, region, level - 1, [&](const Coord& o) { visit(o, level - 1); });
    }

    const Shape& mShape;
    SoftEdge mEdge;
    VoxelFrame mFrame;
    const TreeT& mTree;
    std::optional<float> mFill;
    EditPlan& mPlan;
    std::string mWhat;
    CoordBBox mBounds;
    std::size_t mHeld = 0;
    double mBytes = 0.0;
};

/// Sets the active state of every voxel of a leaf from its value (matter <=> active) and
/// tells whether the leaf holds one value, so it can become a tile.
bool normaliseLeaf(LeafT& leaf)
{
    float* v = leaf.buffer().data();
    auto& mask = leaf.getValueMask();
    bool uniform = true;
    for (Index i = 0; i < LeafT::SIZE; ++i) {
        if (!(v[i] > 0.0f)) v[i] = 0.0f;
        mask.set(i, v[i] > 0.0f);
        uniform = uniform && v[i] == v[0];
    }
    return uniform;
}

/// Runs an edit: saves the regions it touches, writes the tiles, then applies `op` to the 512
/// densities of every planned block in parallel (each block independently, so threaded and
/// serial runs agree), and collapses uniform blocks into tiles. On failure the tree is
/// restored; on success the saved state becomes an undo step, and the regions that changed
/// are returned.
std::vector<Region> runEdit(TreeT& tree, EditHistory& history, const EditPlan& plan,
                            const std::function<void(std::size_t block, float* values)>& op)
{
    Delta before = Delta::capture(tree, plan.regions());
    try {
        for (const Region& r : plan.tiles) tree.addTile(r.level, r.origin, plan.tileValue, plan.tileValue > 0.0f);
        // Leaves are created serially: OpenVDB's topology is not safe to grow from several threads.
        std::vector<LeafT*> leaves(plan.blocks.size());
        for (std::size_t i = 0; i < plan.blocks.size(); ++i) leaves[i] = tree.touchLeaf(plan.blocks[i]);
        std::vector<char> uniform(leaves.size(), 0);
        tbb::parallel_for(tbb::blocked_range<std::size_t>(0, leaves.size()), [&](const auto& range) {
            for (std::size_t i = range.begin(); i < range.end(); ++i) {
                op(i, leaves[i]->buffer().data());
                uniform[i] = normaliseLeaf(*leaves[i]);
            }
        });
        for (std::size_t i = 0; i < leaves.size(); ++i) {
            if (!uniform[i]) continue;
            const float value = leaves[i]->getFirstValue();
            tree.addTile(1, plan.blocks[i], value, value > 0.0f);
        }
    } catch (...) {
        before.restore(tree);
        throw;
    }
    // Every edit is one undo step, even one that changed nothing (it then stores nothing).
    before.dropUnchanged(tree);
    before.reserveFor(tree);
    std::vector<Region> changed;
    for (const RegionState& state : before.states()) changed.push_back(state.region);
    history.push(std::move(before));
    return changed;
}

openvdb::FloatGrid::Ptr makeDensityGrid(const VoxelFrame& frame)
{
    openvdb::initialize();
    auto grid = openvdb::FloatGrid::create(0.0f);
    grid->setTransform(frame.transform());
    grid->setGridClass(openvdb::GRID_FOG_VOLUME);
    grid->setName("density");
    return grid;
}

/// Bytes of a float array over the inclusive box [lo, hi], in double so no extent overflows.
std::size_t denseBytes(const Coord& lo, const Coord& hi)
{
    double bytes = sizeof(float);
    for (int a = 0; a < 3; ++a) bytes *= double(hi[a]) - double(lo[a]) + 1.0;
    return bytes >= double(std::numeric_limits<std::size_t>::max()) ? std::numeric_limits<std::size_t>::max()
                                                                    : std::size_t(bytes);
}

void requireWithinBudget(std::size_t bytes, std::size_t budget, const char* what)
{
    if (bytes > budget)
        throw BudgetExceeded(std::string(what) + " needs " + std::to_string(bytes) + " bytes, above the budget of "
                             + std::to_string(budget) + " bytes: use a smaller box or raise dense_budget_bytes");
}

} // namespace

Clay::Clay(double voxelSize, double iso, const openvdb::Vec3d& origin) : mFrame(voxelSize, origin), mIso(iso)
{
    detail::requireVoxelSize(voxelSize);
    detail::requireIso(iso);
    detail::requireOrigin(origin, voxelSize);
    mGrid = makeDensityGrid(mFrame);
}

Clay::Clay(openvdb::FloatGrid::Ptr grid, double iso)
    : mGrid(std::move(grid)), mFrame(mGrid->voxelSize()[0], mGrid->transform().indexToWorld(openvdb::Vec3d(0.0))),
      mIso(iso)
{
}

Clay::Clay(Clay&& other) noexcept
    : mGrid(std::move(other.mGrid)), mFrame(other.mFrame), mIso(other.mIso),
      mHistory(std::move(other.mHistory)), mDenseBudget(other.mDenseBudget), mSculptEdge(other.mSculptEdge)
{
    other.mGrid = makeDensityGrid(mFrame); // a moved-from clay is empty, not broken
    other.noteEverythingChanged();
}

Clay& Clay::operator=(Clay&& other) noexcept
{
    if (this == &other) return *this;
    mGrid = std::move(other.mGrid);
    mFrame = other.mFrame;
    mIso = other.mIso;
    mHistory = std::move(other.mHistory);
    mDenseBudget = other.mDenseBudget;
    mSculptEdge = other.mSculptEdge;
    other.mGrid = makeDensityGrid(mFrame);
    other.noteEverythingChanged();
    noteEverythingChanged();
    return *this;
}

Clay Clay::copy() const
{
    Clay c(mGrid->deepCopy(), mIso);
    c.mDenseBudget = mDenseBudget;
    c.mSculptEdge = mSculptEdge;
    c.mHistory.setBudgetBytes(mHistory.budgetBytes());
    return c;
}

// --- Sculpting -------------------------------------------------------------------------

void Clay::requireIdle(const char* what) const
{
    if (mDeforming)
        throw StateError(std::string("cannot ") + what + " while a scene step deforms the clay (a layer of the step "
                         + "called it): a layer may read its clay but not edit it, undo or redo; do it between steps");
}

void Clay::applyShape(const Shape& shape, EditMode mode, double strength)
{
    requireIdle(mode == EditMode::Add ? "add to the clay" : "remove from the clay");
    detail::requireStrength(strength);
    const SoftEdge edge = mSculptEdge == SculptEdge::Centred ? SoftEdge::centred()
                          : mode == EditMode::Add           ? SoftEdge::solidSurface(mIso)
                                                            : SoftEdge::holeSurface(mIso);
    const CoordBBox bounds = shape.indexBounds(mFrame, edge);
    // At full strength a fully covered region ends up constant: 1 for add, 0 for remove.
    std::optional<float> fill;
    if (strength == 1.0) fill = mode == EditMode::Add ? 1.0f : 0.0f;
    CoordBBox reach = bounds;
    if (mode == EditMode::Remove) { // removing from empty space changes nothing: only where matter is
        CoordBBox matter;
        if (mGrid->tree().evalActiveVoxelBoundingBox(matter)) reach.intersect(matter);
        else reach = CoordBBox();
    }
    EditPlan plan;
    ShapePlanner(shape, edge, mFrame, mGrid->tree(), fill, plan,
                 mode == EditMode::Add ? "this addition" : "this removal")
        .run(reach);

    const float s = float(strength);
    noteChanged(runEdit(mGrid->tree(), mHistory, plan, [&](std::size_t i, float* values) {
        float tool[kBlockCells];
        if (plan.blockCoverage[i] == Coverage::Full) std::fill(tool, tool + kBlockCells, 1.0f);
        else shape.fillBlock(mFrame, plan.blocks[i], edge, tool);
        if (mode == EditMode::Add) {
            for (int j = 0; j < kBlockCells; ++j)
                if (values[j] < 1.0f) values[j] = std::min(1.0f, values[j] + s * tool[j]);
        } else {
            for (int j = 0; j < kBlockCells; ++j) values[j] = std::max(0.0f, values[j] - s * tool[j]);
        }
    }));
}

void Clay::add(const Shape& shape, double strength) { applyShape(shape, EditMode::Add, strength); }
void Clay::remove(const Shape& shape, double strength) { applyShape(shape, EditMode::Remove, strength); }

void Clay::addSphere(const openvdb::Vec3d& c, double r, double s) { add(SphereShape(c, r), s); }
void Clay::removeSphere(const openvdb::Vec3d& c, double r, double s) { remove(SphereShape(c, r), s); }
void Clay::addBox(const openvdb::Vec3d& lo, const openvdb::Vec3d& hi, double s) { add(BoxShape(lo, hi), s); }
void Clay::removeBox(const openvdb::Vec3d& lo, const openvdb::Vec3d& hi, double s) { remove(BoxShape(lo, hi), s); }
void Clay::addCapsule(const openvdb::Vec3d& a, const openvdb::Vec3d& b, double r, double s)
{
    add(CapsuleShape(a, b, r), s);
}
void Clay::removeCapsule(const openvdb::Vec3d& a, const openvdb::Vec3d& b, double r, double s)
{
    remove(CapsuleShape(a, b, r), s);
}
void Clay::addMesh(const TriangleMesh& m, double s)
{
    detail::requireStrength(s);
    add(MeshShape(m.vertices, m.triangles, mFrame), s);
}
void Clay::removeMesh(const TriangleMesh& m, double s)
{
    detail::requireStrength(s);
    remove(MeshShape(m.vertices, m.triangles, mFrame), s);
}

void Clay::smoothSphere(const openvdb::Vec3d& center, double radius, double strength)
{
    requireIdle("smooth the clay");
    const SphereShape sphere(center, radius);
    detail::requireStrength(strength);
    const CoordBBox box = sphere.indexBounds(mFrame, SoftEdge::centred()); // the weights' own ramp
    if (box.empty()) { // a sphere smaller than a voxel between cell centres: nothing to smooth
        runEdit(mGrid->tree(), mHistory, EditPlan{}, {});
        return;
    }
    const Coord dims = box.dim();
    // Three arrays of the box: densities, their next iterate and the weights.
    requireWithinBudget(3 * std::min(denseBytes(box.min(), box.max()), std::numeric_limits<std::size_t>::max() / 3),
                        mDenseBudget, "smoothing this sphere");

    const std::size_t nx = dims.x(), ny = dims.y(), nz = dims.z(), count = nx * ny * nz;
    std::vector<float> density(count), next(count), weight(count);
    openvdb::tools::Dense<float, openvdb::tools::LayoutZYX> dense(box, density.data());
    openvdb::tools::copyToDense(*mGrid, dense);
    const auto at = [&](std::size_t x, std::size_t y, std::size_t z) { return (x * ny + y) * nz + z; };
    tbb::parallel_for(std::size_t(0), nx, [&](std::size_t x) {
        for (std::size_t y = 0; y < ny; ++y)
            for (std::size_t z = 0; z < nz; ++z) {
                const openvdb::Vec3d p = mFrame.world((box.min() + Coord(int(x), int(y), int(z))).asVec3d());
                weight[at(x, y, z)] =
                    float(std::clamp(0.5 - sphere.signedDistance(p) / mFrame.voxelSize, 0.0, 1.0));
            }
    });

    // Jacobi diffusion: the flux between two neighbours is computed from both sides with the
    // same symmetric weight and opposite sign, so matter only moves and the mass is kept.
    // Coefficient 1/7 < 1/6 keeps every update a convex combination: densities stay in range.
    constexpr float kRate = 1.0f / 7.0f;
    const int iterations = int(std::ceil(12.0 * strength));
    const std::ptrdiff_t stride[3] = {std::ptrdiff_t(ny * nz), std::ptrdiff_t(nz), 1};
    const std::size_t extent[3] = {nx, ny, nz};
    for (int it = 0; it < iterations; ++it) {
        tbb::parallel_for(std::size_t(0), nx, [&](std::size_t x) {
            for (std::size_t y = 0; y < ny; ++y)
                for (std::size_t z = 0; z < nz; ++z) {
                    const std::size_t i = at(x, y, z);
                    const std::size_t pos[3] = {x, y, z};
                    float change = 0.0f;
                    if (weight[i] > 0.0f) {
                        for (int a = 0; a < 3; ++a) {
                            if (pos[a] > 0) {
                                const std::size_t j = i - stride[a];
                                change += kRate * std::min(weight[i], weight[j]) * (density[j] - density[i]);
                            }
                            if (pos[a] + 1 < extent[a]) {
                                const std::size_t j = i + stride[a];
                                change += kRate * std::min(weight[i], weight[j]) * (density[j] - density[i]);
                            }
                        }
                    }
                    next[i] = density[i] + change;
                }
        });
        density.swap(next);
    }

    EditPlan plan;
    forEachRegion(box, box, 1, [&](const Coord& o) { plan.blocks.push_back(o); });
    plan.blockCoverage.assign(plan.blocks.size(), Coverage::Partial);
    noteChanged(runEdit(mGrid->tree(), mHistory, plan, [&](std::size_t b, float* values) {
        const CoordBBox block(plan.blocks[b], plan.blocks[b].offsetBy(kBlockDim - 1));
        CoordBBox inside = block;
        inside.intersect(box);
        for (int x = inside.min().x(); x <= inside.max().x(); ++x)
            for (int y = inside.min().y(); y <= inside.max().y(); ++y)
                for (int z = inside.min().z(); z <= inside.max().z(); ++z)
                    values[LeafT::coordToOffset(Coord(x, y, z))] =
                        density[at(x - box.min().x(), y - box.min().y(), z - box.min().z())];
    }));
}

bool Clay::undo()
{
    requireIdle("undo");
    std::vector<Region> changed;
    const bool done = mHistory.undo(mGrid->tree(), &changed);
    noteChanged(changed);
    return done;
}

bool Clay::redo()
{
    requireIdle("redo");
    std::vector<Region> changed;
    const bool done = mHistory.redo(mGrid->tree(), &changed);
    noteChanged(changed);
    return done;
}

// --- Change tracking -------------------------------------------------------------------

std::shared_ptr<ChangeLog> Clay::watchChanges() const
{
    auto log = std::make_shared<ChangeLog>();
    mWatchers.push_back(log);
    return log;
}

void Clay::noteChanged(const std::vector<CoordBBox>& boxes) const
{
    if (boxes.empty()) return;
    dropExpiredWatchers();
    for (const auto& w : mWatchers)
        if (auto log = w.lock())
            for (const CoordBBox& b : boxes) log->markBox(b);
}

void Clay::noteChanged(const std::vector<Region>& regions)
{
    ++mEditRevision;
    std::vector<CoordBBox> boxes;
    boxes.reserve(regions.size());
    for (const Region& r : regions) boxes.push_back(CoordBBox::createCube(r.origin, kRegionDim[r.level]));
    noteChanged(boxes);
}

void Clay::noteEverythingChanged()
{
    ++mEditRevision;
    dropExpiredWatchers();
    for (const auto& w : mWatchers)
        if (auto log = w.lock()) log->markEverything();
}

bool Clay::watched() const
{
    dropExpiredWatchers();
    return !mWatchers.empty();
}

void Clay::dropExpiredWatchers() const
{
    mWatchers.erase(std::remove_if(mWatchers.begin(), mWatchers.end(), [](const auto& w) { return w.expired(); }),
                    mWatchers.end());
}

// --- Measures --------------------------------------------------------------------------

double Clay::mass() const
{
    const TreeT& tree = mGrid->tree();
    std::vector<const LeafT*> leaves;
    leaves.reserve(tree.leafCount());
    for (auto it = tree.cbeginLeaf(); it; ++it) leaves.push_back(it.getLeaf());
    // Per-leaf sums in parallel, added in leaf order: the result does not depend on threads.
    std::vector<double> sums(leaves.size(), 0.0);
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, leaves.size()), [&](const auto& range) {
        for (std::size_t i = range.begin(); i < range.end(); ++i) {
            const float* v = leaves[i]->buffer().data();
            const auto& mask = leaves[i]->getValueMask();
            double s = 0.0;
            if (mask.isOn()) { // a full leaf (most of a large clay's): no test per cell
                for (Index j = 0; j < LeafT::SIZE; ++j) s += double(v[j]);
            } else {
                for (Index j = 0; j < LeafT::SIZE; ++j) s += mask.isOn(j) ? double(v[j]) : 0.0;
            }
            sums[i] = s;
        }
    });
    double total = std::accumulate(sums.begin(), sums.end(), 0.0);
    // Tiles above the leaf level: LeafManager and leaf iterators miss them.
    detail::forEachActiveTile(tree, [&](float value, const Coord&, int dim) {
        total += double(value) * (double(dim) * double(dim) * double(dim));
    });
    const double h = mFrame.voxelSize;
    return total * h * h * h;
}

ClayStatistics Clay::statistics() const
{
    const TreeT& tree = mGrid->tree();
    ClayStatistics s;
    s.activeVoxels = tree.activeVoxelCount();
    s.leafCount = tree.leafCount();
    s.tileCount = tree.activeTileCount();
    s.memoryBytes = tree.memUsage();
    return s;
}

std::uint64_t Clay::activeVoxelCount() const { return mGrid->tree().activeVoxelCount(); }
std::uint64_t Clay::memoryBytes() const { return mGrid->tree().memUsage(); }

std::optional<openvdb::BBoxd> Clay::worldBounds() const
{
    CoordBBox box;
    if (!mGrid->tree().evalActiveVoxelBoundingBox(box)) return std::nullopt;
    // Cells are centred on their index: the box reaches half a voxel beyond the extreme centres.
    return openvdb::BBoxd(mFrame.world(box.min().asVec3d() - 0.5), mFrame.world(box.max().asVec3d() + 0.5));
}

std::vector<float> Clay::sample(const std::vector<openvdb::Vec3d>& points) const
{
    for (std::size_t i = 0; i < points.size(); ++i) {
        const std::string name = "points[" + std::to_string(i) + "]";
        detail::requireFinite(points[i], name.c_str());
        detail::requireIndexRange(points[i], mFrame, name.c_str());
    }
    std::vector<float> out(points.size());
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, points.size(), 1024), [&](const auto& range) {
        auto acc = mGrid->getConstAccessor(); // one accessor per task: they are not thread-safe
        for (std::size_t i = range.begin(); i < range.end(); ++i)
            out[i] = openvdb::tools::BoxSampler::sample(acc, mFrame.index(points[i]));
    });
    return out;
}

// --- Dense exchange --------------------------------------------------------------------

std::vector<float> Clay::toDense(const Coord& minIndex, const Coord& maxIndex) const
{
    detail::requireIndexBox(minIndex, maxIndex, "the index box [min_index, max_index]");
    requireWithinBudget(denseBytes(minIndex, maxIndex), mDenseBudget, "this dense array");
    const CoordBBox box(minIndex, maxIndex);
    std::vector<float> values(box.volume());
    openvdb::tools::Dense<float, openvdb::tools::LayoutZYX> dense(box, values.data());
    openvdb::tools::copyToDense(*mGrid, dense);
    return values;
}

Clay Clay::fromDense(const float* values, const Coord& dims, double voxelSize, const Coord& originIndex,
                     double iso)
{
    detail::requireVoxelSize(voxelSize);
    detail::requireIso(iso);
    if (dims.x() <= 0 || dims.y() <= 0 || dims.z() <= 0)
        throw InvalidArgument("the dense array must have three positive dimensions");
    for (int a = 0; a < 3; ++a)
        if (!(std::abs(double(originIndex[a])) < detail::kIndexLimit)
            || !(double(originIndex[a]) + dims[a] - 1.0 < detail::kIndexLimit))
            throw InvalidArgument("the dense array placed at origin_index must lie within +-2^30 voxels of the origin");
    const Coord last = originIndex + dims - Coord(1);
    const std::size_t count = std::size_t(dims.x()) * dims.y() * dims.z();
    for (std::size_t i = 0; i < count; ++i)
        if (!std::isfinite(values[i]) || values[i] < 0.0f || values[i] > 16.0f)
            throw InvalidArgument("dense densities must be finite and in [0, 16] (1 is a full cell); value "
                                  + std::to_string(i) + " (C order) is " + std::to_string(values[i]));
    Clay clay(voxelSize, iso);
    const CoordBBox box(originIndex, last);
    // Dense's interface is not const, but copyFromDense only reads.
    openvdb::tools::Dense<float, openvdb::tools::LayoutZYX> dense(box, const_cast<float*>(values));
    openvdb::tools::copyFromDense(dense, clay.mGrid->tree(), 0.0f);
    openvdb::tools::prune(clay.mGrid->tree());
    return clay;
}

namespace {

/// What extracting the surface allocates, estimated before volumeToMesh runs from the quads the
/// surface can have (core/SurfaceQuads.h); a quad costs two triangles, a vertex and
/// volumeToMesh's work copies.
double surfaceBytes(const TreeT& tree, double iso)
{
    constexpr double kBytesPerQuad = 48.0;
    return detail::surfaceQuadBound(tree, iso) * kBytesPerQuad;
}

} // namespace

TriangleMesh Clay::mesh(std::optional<double> iso, double adaptivity) const
{
    if (iso) detail::requireIso(*iso);
    requireMemory(memoryBytes(), surfaceBytes(mGrid->tree(), iso.value_or(mIso)), "meshing this clay");
    return extractIsoSurface(*mGrid, iso.value_or(mIso), adaptivity);
}

} // namespace vdbclay
