#include "vdbclay/layers/large_scale_displacement/LargeScaleDisplacement.h"

#include "core/ClayBlocks.h"
#include "vdbclay/core/Errors.h"

#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <bitset>
#include <cmath>
#include <limits>
#include <optional>
#include <queue>
#include <string>
#include <utility>

namespace vdbclay {

using openvdb::Coord;
using namespace detail;

namespace {

constexpr float kFar = std::numeric_limits<float>::infinity();
/// Beyond this many blocks (clay inside huge tiles) the fields are computed one after another,
/// discovering only the blocks they enter.
constexpr std::size_t kMostBlocksToDiscover = std::size_t(1) << 22;

/// Cells of 8^3 blocks as bits (leaf order), by block origin.
using BlockMask = std::bitset<kBlockCells>;
using BlockMasks = std::unordered_map<Coord, BlockMask, CoordHash>;

/// The cells of a block on each of its six faces.
struct FacePlanes {
    BlockMask lowX, highX, lowY, highY, lowZ, highZ;
};

const FacePlanes& facePlanes()
{
    static const FacePlanes planes = [] {
        FacePlanes p;
        for (int i = 0; i < kBlockCells; ++i) {
            const Coord c = offsetCoord(i);
            p.lowX[i] = c.x() == 0, p.highX[i] = c.x() == kBlockMask;
            p.lowY[i] = c.y() == 0, p.highY[i] = c.y() == kBlockMask;
            p.lowZ[i] = c.z() == 0, p.highZ[i] = c.z() == kBlockMask;
        }
        return p;
    }();
    return planes;
}

/// The cells of `masks` and their six face neighbours. Offsets are x-major (x << 6 | y << 3 | z):
/// a step along z shifts a bit by 1, along y by 8, along x by 64; cells on a face step into the
/// neighbouring block.
BlockMasks withFaceNeighbours(const BlockMasks& masks)
{
    const FacePlanes& f = facePlanes();
    BlockMasks out;
    const auto spill = [&](const Coord& origin, const BlockMask& bits) {
        if (bits.any()) out[origin] |= bits;
    };
    for (const auto& [origin, m] : masks) {
        out[origin] |= m | ((m & ~f.highZ) << 1) | ((m & ~f.lowZ) >> 1) | ((m & ~f.highY) << 8)
                       | ((m & ~f.lowY) >> 8) | (m << 64) | (m >> 64);
        spill(origin.offsetBy(kBlockDim, 0, 0), (m & f.highX) >> 448);
        spill(origin.offsetBy(-kBlockDim, 0, 0), (m & f.lowX) << 448);
        spill(origin.offsetBy(0, kBlockDim, 0), (m & f.highY) >> 56);
        spill(origin.offsetBy(0, -kBlockDim, 0), (m & f.lowY) << 56);
        spill(origin.offsetBy(0, 0, kBlockDim), (m & f.highZ) >> 7);
        spill(origin.offsetBy(0, 0, -kBlockDim), (m & f.lowZ) << 7);
    }
    return out;
}

/// The active cells of a grid (those with a value > 0 when `positiveOnly`) as block masks,
/// only in blocks that meet `near` when given: leaves bit by bit, tiles block by block.
template<typename GridT>
BlockMasks cellMasks(const GridT& grid, bool positiveOnly, const std::optional<openvdb::CoordBBox>& near)
{
    BlockMasks masks;
    const auto meets = [&](const Coord& origin) {
        return !near || near->hasOverlap(openvdb::CoordBBox::createCube(origin, kBlockDim));
    };
    for (auto leaf = grid.tree().cbeginLeaf(); leaf; ++leaf) {
        if (!meets(leaf->origin())) continue;
        BlockMask m;
        for (auto v = leaf->cbeginValueOn(); v; ++v)
            if (!positiveOnly || *v > 0) m[v.pos()] = true;
        if (m.any()) masks[leaf->origin()] |= m;
    }
    detail::forEachActiveTile(grid.tree(), [&](auto value, const Coord& origin, int dim) {
        if (positiveOnly && !(value > 0)) return;
        openvdb::CoordBBox box = openvdb::CoordBBox::createCube(origin, dim);
        if (near) box.intersect(*near);
        if (box.empty()) return;
        for (int x = blockOrigin(box.min()).x(); x <= box.max().x(); x += kBlockDim)
            for (int y = blockOrigin(box.min()).y(); y <= box.max().y(); y += kBlockDim)
                for (int z = blockOrigin(box.min()).z(); z <= box.max().z(); z += kBlockDim)
                    masks[Coord(x, y, z)].set();
    });
    return masks;
}

/// Which source (a moving tool, or the immobile set of supports and fixed cells) holds each
/// clay cell: the cells a tool covers and those touching it. Built block by block: a tool's
/// cells and their neighbours as bit masks, then one look at the clay's leaf per block.
class Attachments {
public:
    static constexpr int kNone = -1;

    Attachments() : mOwner(openvdb::Int32Grid::create(kNone)), mAcc(mOwner->tree()) {}

    /// Attaches to `source` the clay cells where `tool` is, and their six neighbours. Cells
    /// already attached keep their first source, so the order of calls decides overlaps. Only
    /// the tool's blocks within one cell of `clayBounds` (the clay's active box) are looked at:
    /// a support or fixed box wider than the clay costs what it shares with the clay (beyond
    /// that box the clay holds nothing to attach).
    void attachTool(int source, const openvdb::FloatGrid& tool, const openvdb::FloatGrid::ConstAccessor& clay,
                    float border, const std::optional<openvdb::CoordBBox>& clayBounds)
    {
        std::optional<openvdb::CoordBBox> near = clayBounds;
        if (near) near->expand(1);
        attach(source, withFaceNeighbours(cellMasks(tool, true, near)), clay, border);
    }

    void attachCells(int source, const openvdb::BoolGrid& cells, const openvdb::FloatGrid::ConstAccessor& clay,
                     float border, const std::optional<openvdb::CoordBBox>& clayBounds)
    {
        attach(source, cellMasks(cells, false, clayBounds), clay, border);
    }

    /// The attachment of each cell of the block at `origin`, in leaf order (nullptr: none).
    const std::int32_t* block(const Coord& origin) const
    {
        const auto* leaf = mOwner->tree().probeConstLeaf(origin);
        return leaf ? leaf->buffer().data() : nullptr;
    }
    /// Cells of `source`, in the owner grid's order (deterministic; the grid has leaves only).
    std::vector<Coord> cellsOf(int source) const
    {
        std::vector<Coord> cells;
        for (auto leaf = mOwner->tree().cbeginLeaf(); leaf; ++leaf)
            for (auto v = leaf->cbeginValueOn(); v; ++v)
                if (*v == source) cells.push_back(v.getCoord());
        return cells;
    }

private:
    /// The cells of `masks` where the clay is denser than `border` and no source holds yet.
    void attach(int source, const BlockMasks& masks, const openvdb::FloatGrid::ConstAccessor& clay, float border)
    {
        for (const auto& [origin, m] : masks) {
            const auto* leaf = clay.probeConstLeaf(origin);
            const float tile = leaf ? 0.0f : clay.getValue(origin);
            if (!leaf && !(tile > border)) continue;
            openvdb::Int32Tree::LeafNodeType* owner = nullptr;
            for (int i = 0; i < kBlockCells; ++i) {
                if (!m[i] || !((leaf ? leaf->getValue(i) : tile) > border)) continue;
                if (!owner) owner = mAcc.touchLeaf(origin);
                if (owner->getValue(i) == kNone) owner->setValueOn(i, source);
            }
        }
    }

    openvdb::Int32Grid::Ptr mOwner;
    openvdb::Int32Grid::Accessor mAcc;
};

/// Whether a clay cell belongs to the immobile set: a fixed cell, or a cell a support covers
/// or touches (the same rule as Attachments, asked cell by cell so that a finite reach never
/// visits the whole of a large support).
class ImmobileProbe {
public:
    ImmobileProbe(const openvdb::FloatGrid* staticDensity, const openvdb::BoolGrid* fixedCells)
    {
        if (staticDensity) mStatic.emplace(staticDensity->getConstAccessor());
        if (fixedCells) mFixed.emplace(fixedCells->getConstAccessor());
    }
    bool operator()(const Coord& c) const
    {
        if (mFixed && mFixed->isValueOn(c)) return true;
        if (!mStatic) return false;
        if (mStatic->getValue(c) > 0.0f) return true;
        for (const Coord& step : faceSteps())
            if (mStatic->getValue(c + step) > 0.0f) return true;
        return false;
    }

private:
    std::optional<openvdb::FloatGrid::ConstAccessor> mStatic;
    std::optional<openvdb::BoolGrid::ConstAccessor> mFixed;
};

/// The owner of each cell: the attachments, and (under a finite reach) the immobile set probed
/// cell by cell, each cell once.
class Owners {
public:
    Owners(ClayBlocks& blocks, const Attachments& attached, const ImmobileProbe* probe, int immobile)
        : mBlocks(blocks), mAttached(attached), mProbe(probe), mImmobile(immobile)
    {}

    /// The attachments of a block, in leaf order (nullptr: none).
    const std::int32_t* attachedOf(std::uint32_t b)
    {
        if (b >= mAttachedBlock.size()) mAttachedBlock.resize(mBlocks.size());
        auto& [read, attached] = mAttachedBlock[b];
        if (!read) {
            attached = mAttached.block(mBlocks.block(b).origin);
            read = true;
        }
        return attached;
    }

    /// The owner of a cell no attachment holds: the immobile set if the probe says so.
    int probed(CellId cell)
    {
        if (!mProbe) return Attachments::kNone;
        std::int8_t& found = mProbed[cell];
        if (found < 0) found = (*mProbe)(mBlocks.coord(cell)) ? 1 : 0;
        return found ? mImmobile : Attachments::kNone;
    }

private:
    ClayBlocks& mBlocks;
    const Attachments& mAttached;
    const ImmobileProbe* mProbe;
    int mImmobile;
    std::vector<std::pair<bool, const std::int32_t*>> mAttachedBlock; // (looked up, attachments)
    BlockArray<std::int8_t> mProbed{-1};
};

/// The pseudo-distance field of one source (§3.1) and the distances at which it met the others.
struct Propagation {
    BlockArray<float> distance{kFar};
    std::vector<double> toSource;   // pseudo-distance to each other source's cells
    std::vector<Coord> metImmobile; // cells of the immobile set met (finite reach only)
};

/// Limits of one propagation: how far it may go, and (for the immobile set under a finite
/// reach) which cells it may enter.
struct PropagationLimits {
    float maxDistance = kFar;
    const std::vector<Propagation>* within = nullptr; // enter only cells these reach
    std::size_t withinCount = 0;
    bool recordImmobile = false;
};

/// Dijkstra's order, with buckets instead of a heap (Dinitz): every step into a cell adds
/// 1 / density >= `width`, so no cell of a bucket can lower another cell of the same bucket
/// and a bucket's cells may settle in any order. The distances are those of a binary heap,
/// bit for bit (each is the least of the same float sums), at the cost of a vector push per
/// cell instead of a heap operation. Buckets beyond a ring's horizon wait in a small heap.
class BucketQueue {
public:
    explicit BucketQueue(double width) : mScale(1.0 / width), mRing(kRing) {}

    std::uint64_t bucketOf(float distance) const { return std::uint64_t(double(distance) * mScale); }
    void push(float distance, CellId cell)
    {
        const std::uint64_t b = bucketOf(distance);
        if (b - mCurrent < kRing) {
            mRing[b & (kRing - 1)].push_back(cell);
            ++mInRing;
        } else {
            mFar.emplace(b, cell);
        }
    }
    /// The next bucket's cells, or false when none is left.
    bool next(std::vector<CellId>& out, std::uint64_t& bucket)
    {
        out.clear();
        while (true) {
            if (mInRing == 0) {
                if (mFar.empty()) return false;
                mCurrent = mFar.top().first;
            }
            while (!mFar.empty() && mFar.top().first - mCurrent < kRing) {
                mRing[mFar.top().first & (kRing - 1)].push_back(mFar.top().second);
                ++mInRing;
                mFar.pop();
            }
            auto& cells = mRing[mCurrent & (kRing - 1)];
            bucket = mCurrent++;
            if (cells.empty()) continue;
            mInRing -= cells.size();
            out.swap(cells);
            return true;
        }
    }

private:
    static constexpr std::uint64_t kRing = 1024;
    double mScale;
    std::uint64_t mCurrent = 0;
    std::size_t mInRing = 0;
    std::vector<std::vector<CellId>> mRing;
    using Far = std::pair<std::uint64_t, CellId>;
    std::priority_queue<Far, std::vector<Far>, std::greater<Far>> mFar;
};

/// One propagation with a bucket width (§3.1): from a source's cells, through the clay in
/// Dijkstra's order, each step into a cell adding 1 / density, stopping at the clay's border, at
/// the cells of the other sources (recording the distance met) and at the limits. A class so
/// that the hot loop's state (the queue, the two block views) is shared by its small steps
/// without a call through a pointer.
class Propagator {
public:
    Propagator(int source, int sourceCount, int immobile, Owners& ownerOf, ClayBlocks& blocks, float border,
               const PropagationLimits& limits, float width)
        : mSource(source), mImmobile(immobile), mOwnerOf(ownerOf), mBlocks(blocks), mBorder(border),
          mLimits(limits), mWidth(width), mQueue(width)
    {
        mField.toSource.assign(sourceCount, double(kFar));
    }

    /// The field from `seeds`; empty when a step into some cell was shorter than the width (a
    /// density above 1 / width), so the caller retries with a finer width.
    std::optional<Propagation> run(const std::vector<Coord>& seeds)
    {
        for (const Coord& s : seeds) {
            const CellId c = mBlocks.idOf(s);
            mField.distance[c] = 0.0f;
            mQueue.push(0.0f, c);
        }
        std::vector<CellId> bucket;
        std::uint64_t current;
        while (mQueue.next(bucket, current))
            for (const CellId c : bucket)
                if (!settle(c, current)) return std::nullopt;
        return std::move(mField);
    }

private:
    // Most neighbours lie in the cell's own block: its arrays are looked up once per cell, and
    // those of the last other block met are kept too.
    struct BlockView {
        std::uint32_t block = kNoBlock;
        const float* density = nullptr;
        const std::int32_t* attached = nullptr;
        float* distance = nullptr; // nullptr: no distance in this block yet
    };

    void look(std::uint32_t b, BlockView& view)
    {
        if (view.block == b) return;
        view.block = b;
        view.density = mBlocks.block(b).density;
        view.attached = mOwnerOf.attachedOf(b);
        view.distance = mField.distance.find(b);
    }

    /// Steps from a cell of the bucket `current` into its six neighbours; false: a step was
    /// shorter than the width.
    bool settle(CellId c, std::uint64_t current)
    {
        const std::uint32_t cb = blockOf(c);
        look(cb, mCentre);
        const float d = mCentre.distance[offsetOf(c)]; // queued, so it has a distance
        // An entry left behind when the cell came nearer, into a bucket already done. (A
        // cell lowered within its bucket settles twice, the second time changing nothing.)
        if (mQueue.bucketOf(d) != current) return true;
        for (int dir = 0; dir < 6; ++dir)
            if (!stepInto(mBlocks.neighbour(c, dir), cb, d)) return false;
        return true;
    }

    /// The step from a cell of block `cb` at distance `d` into its neighbour `n`; false: the
    /// step was shorter than the width.
    bool stepInto(CellId n, std::uint32_t cb, float d)
    {
        const std::uint32_t nb = blockOf(n);
        BlockView& view = nb == cb ? mCentre : mOther;
        look(nb, view);
        const int at = offsetOf(n);
        const float density = view.density[at];
        if (!(density > mBorder)) return true; // the clay's border
        const float step = 1.0f / density;
        if (step < mWidth) return false;
        const float nd = d + step;
        if (heldBySource(view, n, at, nd)) return true;
        if (nd > mLimits.maxDistance || !withinLimits(n)) return true;
        if (!(nd < (view.distance ? view.distance[at] : kFar))) return true;
        if (!view.distance) {
            view.distance = mField.distance.touch(nb);
            for (BlockView* v : {&mCentre, &mOther})
                if (v->block == nb) v->distance = view.distance;
        }
        view.distance[at] = nd;
        mQueue.push(nd, n);
        return true;
    }

    /// Whether a source holds the cell `n`, met at distance `nd`: the propagation stops there.
    /// Another source's cell records the distance at which it was met.
    bool heldBySource(const BlockView& view, CellId n, int at, float nd)
    {
        int owner = view.attached ? view.attached[at] : Attachments::kNone;
        if (owner == Attachments::kNone) owner = mOwnerOf.probed(n);
        if (owner == mSource) return true;
        if (owner == Attachments::kNone) return false;
        // Another tool, or the immobile set.
        mField.toSource[owner] = std::min(mField.toSource[owner], double(nd));
        if (mLimits.recordImmobile && owner == mImmobile) mField.metImmobile.push_back(mBlocks.coord(n));
        return true;
    }

    /// Whether the cell lies where the limits let the propagation enter.
    bool withinLimits(CellId c) const
    {
        if (!mLimits.within) return true;
        for (std::size_t f = 0; f < mLimits.withinCount; ++f)
            if ((*mLimits.within)[f].distance.value(c) < kFar) return true;
        return false;
    }

    const int mSource, mImmobile;
    Owners& mOwnerOf;
    ClayBlocks& mBlocks;
    const float mBorder;
    const PropagationLimits& mLimits;
    const float mWidth;
    BucketQueue mQueue;
    Propagation mField;
    BlockView mCentre, mOther;
};

Propagation propagate(int source, int sourceCount, int immobile, const std::vector<Coord>& seeds, Owners& ownerOf,
                      ClayBlocks& blocks, float border, const PropagationLimits& limits)
{
    // Widths are powers of two, so a distance's bucket is computed exactly; 1/4 suits any
    // density up to 4, and over-full clay beyond that only costs a retry.
    for (float width = 0.25f;; width *= 0.5f) {
        if (auto p = Propagator(source, sourceCount, immobile, ownerOf, blocks, border, limits, width).run(seeds))
            return std::move(*p);
        if (width < 1e-30f) throw std::logic_error("large-scale displacement: a density beyond float range");
    }
}

/// 1 at pseudo-distance 0, fading smoothly to 0 at `reach` (1 everywhere for an infinite reach).
double fade(double d, double reach)
{
    if (!std::isfinite(reach)) return 1.0;
    const double s = std::clamp(d / reach, 0.0, 1.0);
    return 1.0 - s * s * (3.0 - 2.0 * s);
}

void requireParams(const LargeScaleParams& params)
{
    if (!std::isfinite(params.fluidity) || params.fluidity < 0.0 || params.fluidity > 1.0)
        throw InvalidArgument("fluidity must be in [0, 1] (1 dry, 0 fluid), got " + std::to_string(params.fluidity));
    if (!std::isfinite(params.distanceOffset) || params.distanceOffset < 0.0)
        throw InvalidArgument("distance_offset must be finite and >= 0, got " + std::to_string(params.distanceOffset));
    if (!std::isfinite(params.borderDensity) || params.borderDensity < 0.0 || params.borderDensity >= 1.0)
        throw InvalidArgument("border_density must be in [0, 1), got " + std::to_string(params.borderDensity));
    if (std::isnan(params.reach) || !(params.reach > 0.0))
        throw InvalidArgument("reach must be > 0 (infinity: no fading), got " + std::to_string(params.reach));
}

/// The 27 blocks around one block, looked up once each: a splat lands within a cell of its
/// source, so nearly every destination is found without a hash lookup.
class NearBlocks {
public:
    explicit NearBlocks(ClayBlocks& blocks) : mBlocks(blocks) {}
    void centre(std::uint32_t block)
    {
        if (block == mCentre) return;
        mCentre = block;
        mOrigin = mBlocks.block(block).origin;
        mNear.fill(kNoBlock);
    }
    std::uint32_t blockAt(const Coord& cell)
    {
        const Coord o = blockOrigin(cell) - mOrigin;
        const int i = o.x() / kBlockDim + 1, j = o.y() / kBlockDim + 1, k = o.z() / kBlockDim + 1;
        if (i < 0 || j < 0 || k < 0 || i > 2 || j > 2 || k > 2) return mBlocks.blockAt(cell);
        std::uint32_t& n = mNear[(i * 3 + j) * 3 + k];
        if (n == kNoBlock) n = mBlocks.blockAt(cell);
        return n;
    }

private:
    ClayBlocks& mBlocks;
    std::uint32_t mCentre = kNoBlock;
    Coord mOrigin;
    std::array<std::uint32_t, 27> mNear{};
};

/// Splat::Cell along one axis: the fraction of the box [centre - length / 2, centre + length / 2]
/// that falls in each cell (cell i spans [i - 1/2, i + 1/2]). Returns how many cells, from
/// `first` on; a box of length at most 3 meets at most 4 cells.
int boxShares(double centre, double length, int& first, std::array<double, 4>& share)
{
    const double lo = centre - 0.5 * length, hi = centre + 0.5 * length;
    first = int(std::floor(lo + 0.5));
    const int last = int(std::floor(hi + 0.5));
    int count = 0;
    for (int i = first; i <= last && count < 4; ++i)
        share[count++] = (std::min(hi, i + 0.5) - std::max(lo, i - 0.5)) / length;
    return count;
}

constexpr double kShortestBox = 0.25, kLongestBox = 3.0;

/// Where the matter of each moved cell of one block goes (§3.1.2).
struct BlockMoves {
    std::uint32_t block = 0;
    std::unique_ptr<openvdb::Vec3d[]> displacement; // valid where `displaced`
    std::unique_ptr<openvdb::Vec3f[]> length;       // Splat::Cell: the box's length per axis
    std::array<bool, kBlockCells> displaced{};      // a cell of matter some tool reached
    std::array<bool, kBlockCells> moved{};          // its matter is splatted
    std::size_t reached = 0, movedCount = 0;
};

void requireTools(const std::vector<MovingToolField>& tools)
{
    for (std::size_t i = 0; i < tools.size(); ++i)
        if (!tools[i].density || !tools[i].displacement)
            throw InvalidArgument("moving tool " + std::to_string(i) + " has no density or displacement");
}

/// What the stages of one call share: the sources and the rules.
struct StepRules {
    StepRules(const std::vector<MovingToolField>& tools, const LargeScaleParams& params)
        : tools(tools), params(params), border(float(params.borderDensity)), moving(int(tools.size())),
          immobile(moving), local(std::isfinite(params.reach)), cellSplat(params.splat == Splat::Cell)
    {}

    const std::vector<MovingToolField>& tools;
    const LargeScaleParams& params;
    const float border;
    const int moving;   // the moving tools are the sources 0 .. moving - 1
    const int immobile; // the index of the set of supports and fixed cells
    const bool local;   // a finite reach: the propagations stop there
    const bool cellSplat;
};

/// The cells each source holds. Under a finite reach the immobile set is not attached: the
/// propagations probe it cell by cell, so that a support wider than the reach is never walked
/// as a whole (and the clay's box, a pass over its tree, is not needed).
void attachSources(Attachments& attached, const openvdb::FloatGrid& density, const openvdb::FloatGrid* staticDensity,
                   const openvdb::BoolGrid* fixedCells, const StepRules& rules)
{
    auto clay = density.getConstAccessor();
    const std::optional<openvdb::CoordBBox> clayBounds =
        rules.local ? std::nullopt : std::optional<openvdb::CoordBBox>(density.evalActiveVoxelBoundingBox());
    for (int i = 0; i < rules.moving; ++i) attached.attachTool(i, *rules.tools[i].density, clay, rules.border, clayBounds);
    if (rules.local) return;
    if (fixedCells) attached.attachCells(rules.immobile, *fixedCells, clay, rules.border, clayBounds);
    if (staticDensity) attached.attachTool(rules.immobile, *staticDensity, clay, rules.border, clayBounds);
}

/// The pseudo-distance field of every source, by source index.
struct Fields {
    std::vector<Propagation> of;
    bool hasImmobile = false; // the immobile set is a source (the last)

    /// d_ij: the lowest pseudo-distance between the cells of two sources, from either side.
    double between(int i, int j, double offset) const
    {
        return std::min(of[i].toSource[j], of[j].toSource[i]) + 2.0 * offset;
    }
};

/// Under a finite reach: the moving tools first, each stopping at its reach; then the immobile
/// set from the supporting cells they met, only where they reached.
Fields propagateLocally(const Attachments& attached, Owners& ownerOf, ClayBlocks& blocks, const StepRules& rules)
{
    Fields fields;
    PropagationLimits limits;
    limits.maxDistance = float(rules.params.reach);
    limits.recordImmobile = true;
    std::vector<Coord> met;
    for (int i = 0; i < rules.moving; ++i) {
        fields.of.push_back(propagate(i, rules.moving + 1, rules.immobile, attached.cellsOf(i), ownerOf, blocks,
                                      rules.border, limits));
        met.insert(met.end(), fields.of.back().metImmobile.begin(), fields.of.back().metImmobile.end());
    }
    std::sort(met.begin(), met.end());
    met.erase(std::unique(met.begin(), met.end()), met.end());
    fields.hasImmobile = !met.empty();
    if (!fields.hasImmobile) {
        for (Propagation& f : fields.of) f.toSource.resize(rules.moving);
        return fields;
    }
    PropagationLimits within;
    within.within = &fields.of;
    within.withinCount = fields.of.size();
    fields.of.push_back(
        propagate(rules.immobile, rules.moving + 1, rules.immobile, met, ownerOf, blocks, rules.border, within));
    return fields;
}

/// The paper's rule: the sources' fields are independent. With the blocks of the clay
/// discovered beforehand they are computed side by side, each with its own owner cache; each
/// field is the same as computed alone.
Fields propagateEverywhere(const openvdb::FloatGrid& density, const Attachments& attached, Owners& ownerOf,
                           ClayBlocks& blocks, const StepRules& rules)
{
    Fields fields;
    const std::vector<Coord> immobileCells = attached.cellsOf(rules.immobile);
    fields.hasImmobile = !immobileCells.empty();
    const int sources = rules.moving + (fields.hasImmobile ? 1 : 0);
    fields.of.resize(sources);
    const auto field = [&](int s, Owners& owners) {
        fields.of[s] = propagate(s, sources, rules.immobile, s == rules.immobile ? immobileCells : attached.cellsOf(s),
                                 owners, blocks, rules.border, PropagationLimits{});
    };
    if (sources > 1 && blocks.discoverAll(density, kMostBlocksToDiscover)) {
        tbb::parallel_for(0, sources, [&](int s) {
            Owners owners(blocks, attached, nullptr, rules.immobile);
            field(s, owners);
        });
        blocks.unseal(); // the splat may land in blocks beyond the clay's face neighbours
    } else {
        for (int s = 0; s < sources; ++s) field(s, ownerOf);
    }
    return fields;
}

/// The blocks some moving tool reached, in coordinate order: the order the splat adds matter
/// in, whatever the order the propagations met them.
std::vector<std::uint32_t> reachedBlocks(const Fields& fields, const ClayBlocks& blocks, const StepRules& rules)
{
    std::vector<std::uint32_t> reached;
    std::vector<char> seen(blocks.size(), 0);
    for (int i = 0; i < rules.moving; ++i)
        for (std::uint32_t b : fields.of[i].distance.blocks())
            if (!seen[b]) {
                seen[b] = 1;
                reached.push_back(b);
            }
    std::sort(reached.begin(), reached.end(),
              [&](std::uint32_t a, std::uint32_t b) { return blocks.block(a).origin < blocks.block(b).origin; });
    return reached;
}

/// Each reached cell's displacement (§3.1.1) for the blocks one thread is given: the k-rule's
/// weights over the sources that reach the cell. Its scratch vectors are kept from cell to cell.
class BlockDisplacer {
public:
    BlockDisplacer(const Fields& fields, const StepRules& rules)
        : mFields(fields), mRules(rules), mSources(int(fields.of.size())), mDistance(mSources)
    {}

    void displace(BlockMoves& out, std::uint32_t b, const ClayBlocks::Block& block)
    {
        out.block = b;
        for (int s = 0; s < mSources; ++s) mDistance[s] = mFields.of[s].distance.find(b);
        for (int offset = 0; offset < kBlockCells; ++offset) {
            if (!reachedByTool(offset)) continue;
            ++out.reached;
            gatherReaching(offset);
            openvdb::Vec3d delta = weightedDisplacement((block.origin + offsetCoord(offset)).asVec3d());
            delta *= mRules.params.fluidity;
            keep(out, offset, delta, block.density[offset]);
        }
    }

private:
    bool reachedByTool(int offset) const
    {
        bool reached = false;
        for (int s = 0; s < mRules.moving; ++s) reached = reached || (mDistance[s] && mDistance[s][offset] < kFar);
        return reached;
    }

    /// The sources that reach the cell, with their pseudo-distances with and without the
    /// constant offset (§3.1.3).
    void gatherReaching(int offset)
    {
        mReaching.clear();
        mD.clear();
        mRaw.clear();
        for (int s = 0; s < mSources; ++s) {
            const float ds = mDistance[s] ? mDistance[s][offset] : kFar;
            if (ds < kFar) {
                mReaching.push_back(s);
                mRaw.push_back(ds);
                mD.push_back(ds + (ds > 0.0f ? mRules.params.distanceOffset : 0.0));
            }
        }
    }

    /// sum_i w_i delta_i over the reaching moving tools, each faded by its reach.
    openvdb::Vec3d weightedDisplacement(const openvdb::Vec3d& p) const
    {
        openvdb::Vec3d delta(0.0);
        for (std::size_t a = 0; a < mReaching.size(); ++a) {
            if (mReaching[a] == mRules.immobile && mFields.hasImmobile) continue; // the immobile set moves by 0
            const double w = weight(a);
            delta += w * fade(mRaw[a], mRules.params.reach) * mRules.tools[mReaching[a]].displacement(p);
        }
        return delta;
    }

    /// w_a = 2 / (|R| (|R| - 1)) * sum_{b != a} (1 - k_ab) / 2; 1 for a cell one source reaches.
    double weight(std::size_t a) const
    {
        const std::size_t r = mReaching.size();
        if (r <= 1) return 1.0;
        double w = 0.0;
        for (std::size_t b = 0; b < r; ++b) {
            if (b == a) continue;
            const double dab = mFields.between(mReaching[a], mReaching[b], mRules.params.distanceOffset);
            const double k = dab > 0.0 && dab < double(kFar) ? std::clamp((mD[a] - mD[b]) / dab, -1.0, 1.0)
                                                             : (mD[a] < mD[b] ? -1.0 : 1.0);
            w += 0.5 * (1.0 - k);
        }
        w *= 2.0 / double(r * (r - 1));
        return w;
    }

    /// A cell that does not move may still be stretched (where a pulled bar's flow stands
    /// still): under the cell splat its displacement is kept for its box.
    void keep(BlockMoves& out, int offset, const openvdb::Vec3d& delta, float density) const
    {
        const bool shifts = delta.lengthSqr() > 1e-14;
        if (!(density > 0.0f && (shifts || mRules.cellSplat))) return;
        if (!out.displacement) out.displacement = std::make_unique<openvdb::Vec3d[]>(kBlockCells);
        out.displacement[offset] = delta;
        out.displaced[offset] = true;
        out.moved[offset] = shifts;
        out.movedCount += shifts;
    }

    const Fields& mFields;
    const StepRules& mRules;
    const int mSources;
    std::vector<const float*> mDistance; // each source's distances in the block (nullptr: none)
    std::vector<int> mReaching;
    std::vector<double> mD, mRaw; // pseudo-distances with and without the constant offset
};

/// Each reached cell's displacement, block by block in parallel: all reads.
std::vector<BlockMoves> computeDisplacements(const std::vector<std::uint32_t>& reached, const ClayBlocks& blocks,
                                             const Fields& fields, const StepRules& rules)
{
    std::vector<BlockMoves> moves(reached.size());
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, reached.size()), [&](const auto& range) {
        BlockDisplacer displacer(fields, rules);
        for (std::size_t i = range.begin(); i != range.end(); ++i)
            displacer.displace(moves[i], reached[i], blocks.block(reached[i]));
    });
    return moves;
}

/// The displacement of any clay cell, for the boxes' derivatives: 0 where no tool reached.
class ClayDisplacements {
public:
    ClayDisplacements(const std::vector<BlockMoves>& moves, const ClayBlocks& blocks, float border)
        : mMoves(moves), mBlocks(blocks), mBorder(border), mMovesOf(blocks.size(), -1)
    {
        for (std::size_t i = 0; i < moves.size(); ++i) mMovesOf[moves[i].block] = std::int32_t(i);
    }
    /// False where the cell is not clay (outside the grid's blocks, or at or below the border).
    bool operator()(CellId cell, openvdb::Vec3d& u) const
    {
        if (cell == kNoCell) return false;
        const std::uint32_t b = blockOf(cell);
        const int offset = offsetOf(cell);
        const auto& block = mBlocks.block(b);
        if (!(block.density[offset] > mBorder)) return false;
        const BlockMoves* m = mMovesOf[b] >= 0 ? &mMoves[mMovesOf[b]] : nullptr;
        u = m && m->displaced[offset] ? m->displacement[offset] : openvdb::Vec3d(0.0);
        return true;
    }

private:
    const std::vector<BlockMoves>& mMoves;
    const ClayBlocks& mBlocks;
    const float mBorder;
    std::vector<std::int32_t> mMovesOf; // by block: its index in mMoves, -1 if none
};

/// A cell's box length along `axis`, 1 + the derivative of the displacement's component there.
/// Neighbours outside the clay have no displacement of their own: the difference is taken on
/// the other side.
float boxLength(const ClayDisplacements& displacementOf, const ClayBlocks& blocks, CellId cell,
                const openvdb::Vec3d& own, int axis)
{
    openvdb::Vec3d up, down;
    const bool hasUp = displacementOf(blocks.linkedNeighbour(cell, 2 * axis), up);
    const bool hasDown = displacementOf(blocks.linkedNeighbour(cell, 2 * axis + 1), down);
    const double gradient = hasUp && hasDown ? 0.5 * (up[axis] - down[axis])
                            : hasUp          ? up[axis] - own[axis]
                            : hasDown        ? own[axis] - down[axis]
                                             : 0.0;
    return float(std::clamp(1.0 + gradient, kShortestBox, kLongestBox));
}

/// Splat::Cell: each displaced cell's box, and a cell moves if its box is not the unit box,
/// even where its displacement is 0. Each block writes only its own lengths and moves, and
/// reads its neighbours' displacements, so the blocks are done in parallel.
void stretchBoxes(std::vector<BlockMoves>& moves, const ClayBlocks& blocks, float border)
{
    const ClayDisplacements displacementOf(moves, blocks, border);
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, moves.size()), [&](const auto& range) {
        for (std::size_t i = range.begin(); i != range.end(); ++i) {
            BlockMoves& m = moves[i];
            if (!m.displacement) continue;
            m.length = std::make_unique<openvdb::Vec3f[]>(kBlockCells);
            for (int offset = 0; offset < kBlockCells; ++offset) {
                if (!m.displaced[offset]) continue;
                const CellId cell = cellId(m.block, offset);
                for (int axis = 0; axis < 3; ++axis)
                    m.length[offset][axis] = boxLength(displacementOf, blocks, cell, m.displacement[offset], axis);
                if (!m.moved[offset] && m.length[offset] != openvdb::Vec3f(1.0f)) {
                    m.moved[offset] = true;
                    ++m.movedCount;
                }
            }
        }
    });
}

LargeScaleStats countCells(const std::vector<BlockMoves>& moves)
{
    LargeScaleStats stats;
    for (const BlockMoves& m : moves) {
        stats.cellsReached += m.reached;
        stats.cellsMoved += m.movedCount;
    }
    return stats;
}

/// The new densities, built up in a copy of each block written to, and what was written.
class NewDensities {
public:
    static constexpr std::uint8_t kGave = 1, kReceived = 2;

    explicit NewDensities(const ClayBlocks& blocks) : mBlocks(blocks) {}

    /// The copy of a block's densities, made on first use.
    float* copyOf(std::uint32_t b)
    {
        const bool fresh = !mValues.find(b);
        float* values = mValues.touch(b);
        if (fresh) std::copy(mBlocks.block(b).density, mBlocks.block(b).density + kBlockCells, values);
        mWritten.touch(b);
        return values;
    }
    /// Every moved cell gives all its matter.
    void emptyMovedCells(const std::vector<BlockMoves>& moves)
    {
        for (const BlockMoves& m : moves) {
            if (!m.movedCount) continue;
            float* values = copyOf(m.block);
            std::uint8_t* flags = mWritten.find(m.block);
            for (int offset = 0; offset < kBlockCells; ++offset)
                if (m.moved[offset]) {
                    values[offset] = 0.0f;
                    flags[offset] = kGave;
                }
        }
    }
    /// Adds to a cell whose block has its copy (threads may add to different cells together).
    void add(std::uint32_t b, int at, float amount)
    {
        float* values = mValues.find(b);
        values[at] = values[at] + amount;
        mWritten.find(b)[at] |= kReceived;
    }

    /// The blocks copied, in the order they were first written.
    const std::vector<std::uint32_t>& blocks() const { return mValues.blocks(); }
    const float* values(std::uint32_t b) const { return mValues.find(b); }
    const std::uint8_t* written(std::uint32_t b) const { return mWritten.find(b); }

private:
    const ClayBlocks& mBlocks;
    BlockArray<float> mValues{0.0f};
    BlockArray<std::uint8_t> mWritten{0}; // kGave, kReceived
};

/// A moved cell's landing box: the cells either splat may give its matter to.
openvdb::CoordBBox landingBox(const BlockMoves& m, int offset, const Coord& cell)
{
    const openvdb::Vec3d q = cell.asVec3d() + m.displacement[offset];
    Coord lo, hi;
    for (int axis = 0; axis < 3; ++axis) {
        const double half = 0.5 * (m.length ? double(m.length[offset][axis]) : 1.0);
        lo[axis] = int(std::floor(q[axis] - half));
        hi[axis] = int(std::floor(q[axis] + half)) + 1;
    }
    return openvdb::CoordBBox(lo, hi);
}

/// Where each block's matter may land, and the farthest any lands along x from its cell, in
/// parallel; then every block that may receive is found and given its copy here, so that the
/// splat creates nothing. Returns that farthest reach along x.
int prepareLandings(const std::vector<BlockMoves>& moves, ClayBlocks& blocks, NewDensities& densities)
{
    std::vector<openvdb::CoordBBox> landing(moves.size());
    std::vector<int> reachX(moves.size(), 0);
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, moves.size()), [&](const auto& range) {
        for (std::size_t i = range.begin(); i != range.end(); ++i) {
            const BlockMoves& m = moves[i];
            if (!m.movedCount) continue;
            const Coord origin = blocks.block(m.block).origin;
            for (int offset = 0; offset < kBlockCells; ++offset) {
                if (!m.moved[offset]) continue;
                const Coord cell = origin + offsetCoord(offset);
                const openvdb::CoordBBox box = landingBox(m, offset, cell);
                landing[i].expand(box);
                reachX[i] = std::max({reachX[i], cell.x() - box.min().x(), box.max().x() - cell.x()});
            }
        }
    });
    for (std::size_t i = 0; i < moves.size(); ++i) {
        if (!moves[i].movedCount) continue;
        const openvdb::CoordBBox& box = landing[i];
        for (int x = blockOrigin(box.min()).x(); x <= box.max().x(); x += kBlockDim)
            for (int y = blockOrigin(box.min()).y(); y <= box.max().y(); y += kBlockDim)
                for (int z = blockOrigin(box.min()).z(); z <= box.max().z(); z += kBlockDim)
                    densities.copyOf(blocks.at(Coord(x, y, z)));
    }
    return moves.empty() ? 0 : *std::max_element(reachX.begin(), reachX.end());
}

/// The moves (sorted by block origin) cut into slabs of equal x and the slabs into groups,
/// each about an equal share of the moved cells: the groups are splatted side by side.
struct SplatGroups {
    std::vector<std::size_t> slabStarts;  // indices into the moves, and their end
    std::vector<std::size_t> groupStarts; // indices into slabStarts, and the slab count

    SplatGroups(const std::vector<BlockMoves>& moves, const ClayBlocks& blocks)
    {
        for (std::size_t i = 0; i < moves.size(); ++i)
            if (i == 0 || blocks.block(moves[i].block).origin.x() != blocks.block(moves[i - 1].block).origin.x())
                slabStarts.push_back(i);
        slabStarts.push_back(moves.size());
        const std::size_t slabCount = slabStarts.size() - 1;
        // A few groups per thread balance the load; more would set more shares aside.
        const std::size_t groupCount =
            std::min<std::size_t>(slabCount, 2 * std::size_t(std::max(1, tbb::this_task_arena::max_concurrency())));
        groupStarts.push_back(0);
        std::size_t total = 0, sum = 0;
        for (const BlockMoves& m : moves) total += m.movedCount;
        for (std::size_t s = 0; s < slabCount; ++s) {
            if (groupStarts.size() < groupCount && sum * groupCount >= total * groupStarts.size()
                && s > groupStarts.back())
                groupStarts.push_back(s);
            for (std::size_t i = slabStarts[s]; i < slabStarts[s + 1]; ++i) sum += moves[i].movedCount;
        }
        groupStarts.push_back(slabCount);
    }
    std::size_t count() const { return groupStarts.size() - 1; }
    std::size_t begin(std::size_t g) const { return slabStarts[groupStarts[g]]; }
    std::size_t end(std::size_t g) const { return slabStarts[groupStarts[g + 1]]; }
};

/// A share of matter set aside, to be added after all groups.
struct Share {
    std::uint32_t block;
    int at;
    float amount;
};

/// One group's splat (§3.1.2): every moved cell of its blocks gives its matter to the cells
/// around its destination (trilinear weights of the 8 closest, or the shares of its box), cell
/// by cell in coordinate order (x, then y, then z), so that each destination sums its shares in
/// the order a plain scan would. Blocks are sorted by origin: a slab of equal x holds rows of
/// equal y, each sorted by z. The matter lands within `zone` cells along x of where it was, so
/// only cells below the group's first slab + `zone` can also receive from the groups before it:
/// those shares are kept aside, in order.
class GroupSplat {
public:
    GroupSplat(const std::vector<BlockMoves>& moves, ClayBlocks& blocks, NewDensities& densities,
               std::vector<Share>& aside, long long asideBelow)
        : mMoves(moves), mBlocks(blocks), mDensities(densities), mAside(aside), mAsideBelow(asideBelow), mNear(blocks)
    {}

    void run(std::size_t begin, std::size_t end)
    {
        for (std::size_t slabBegin = begin; slabBegin < end;) {
            const std::size_t slabEnd = runEnd(slabBegin, end, 0);
            for (int x = 0; x < kBlockDim; ++x)
                for (std::size_t rowBegin = slabBegin; rowBegin < slabEnd;) {
                    const std::size_t rowEnd = runEnd(rowBegin, slabEnd, 1);
                    for (int y = 0; y < kBlockDim; ++y)
                        for (std::size_t i = rowBegin; i < rowEnd; ++i) splatLine(mMoves[i], x, y);
                    rowBegin = rowEnd;
                }
            slabBegin = slabEnd;
        }
    }

private:
    /// The end of the run of moves from `begin` whose blocks share their origin's `axis`.
    std::size_t runEnd(std::size_t begin, std::size_t end, int axis) const
    {
        const int at = mBlocks.block(mMoves[begin].block).origin[axis];
        std::size_t i = begin;
        while (i < end && mBlocks.block(mMoves[i].block).origin[axis] == at) ++i;
        return i;
    }

    /// The moved cells of one block at (x, y), along z.
    void splatLine(const BlockMoves& m, int x, int y)
    {
        if (!m.movedCount) return;
        const float* source = mBlocks.block(m.block).density;
        const Coord origin = mBlocks.block(m.block).origin;
        mNear.centre(m.block);
        for (int z = 0; z < kBlockDim; ++z) {
            const int offset = (x << 6) | (y << 3) | z;
            if (!m.moved[offset]) continue;
            const float matter = source[offset];
            const openvdb::Vec3d q = (origin + Coord(x, y, z)).asVec3d() + m.displacement[offset];
            if (m.length) splatBox(matter, q, m.length[offset]);
            else splatPoint(matter, q);
        }
    }

    /// Splat::Cell: the shares of the cell's box.
    void splatBox(float matter, const openvdb::Vec3d& q, const openvdb::Vec3f& length)
    {
        std::array<std::array<double, 4>, 3> share;
        int first[3], count[3];
        for (int axis = 0; axis < 3; ++axis) count[axis] = boxShares(q[axis], double(length[axis]), first[axis], share[axis]);
        for (int a = 0; a < count[0]; ++a)
            for (int b = 0; b < count[1]; ++b)
                for (int c = 0; c < count[2]; ++c) {
                    const double w = share[0][a] * share[1][b] * share[2][c];
                    if (w > 0.0) give(matter, Coord(first[0] + a, first[1] + b, first[2] + c), w);
                }
    }

    /// Splat::Point: the trilinear weights of the 8 closest cells.
    void splatPoint(float matter, const openvdb::Vec3d& q)
    {
        const Coord base(int(std::floor(q[0])), int(std::floor(q[1])), int(std::floor(q[2])));
        const openvdb::Vec3d f = q - base.asVec3d();
        for (int corner = 0; corner < 8; ++corner) {
            const double w = (corner & 1 ? f[0] : 1.0 - f[0]) * ((corner >> 1) & 1 ? f[1] : 1.0 - f[1])
                             * ((corner >> 2) & 1 ? f[2] : 1.0 - f[2]);
            if (w > 0.0) give(matter, base + Coord(corner & 1, (corner >> 1) & 1, (corner >> 2) & 1), w);
        }
    }

    void give(float matter, const Coord& n, double w)
    {
        const std::uint32_t target = mNear.blockAt(n);
        const int at = offsetOf(n);
        const float amount = float(matter * w);
        if (n.x() < mAsideBelow) mAside.push_back({target, at, amount});
        else mDensities.add(target, at, amount);
    }

    const std::vector<BlockMoves>& mMoves;
    ClayBlocks& mBlocks;
    NewDensities& mDensities;
    std::vector<Share>& mAside;
    const long long mAsideBelow;
    NearBlocks mNear;
};

/// §3.1.2: every moved cell gives all its matter and the cells around its destination receive
/// it. The groups of slabs are splatted side by side; the shares each set aside are added after
/// all groups, group by group. Every cell thus sums its shares in the serial order, with any
/// number of threads.
void splatMatter(const std::vector<BlockMoves>& moves, ClayBlocks& blocks, NewDensities& densities)
{
    densities.emptyMovedCells(moves);
    const int zone = prepareLandings(moves, blocks, densities);
    const SplatGroups groups(moves, blocks);
    std::vector<std::vector<Share>> aside(groups.count());
    blocks.seal(); // every block the splat may reach is known: a lookup outside them throws
    tbb::parallel_for(std::size_t(0), groups.count(), [&](std::size_t g) {
        const std::size_t begin = groups.begin(g), end = groups.end(g);
        if (begin == end) return; // no block moved at all
        const int firstX = blocks.block(moves[begin].block).origin.x();
        const long long asideBelow = g == 0 ? std::numeric_limits<long long>::min() : (long long)firstX + zone;
        GroupSplat(moves, blocks, densities, aside[g], asideBelow).run(begin, end);
    });
    blocks.unseal();
    for (const std::vector<Share>& shares : aside)
        for (const Share& s : shares) densities.add(s.block, s.at, s.amount);
}

/// Into the grid: moved cells that received nothing become empty (inactive, 0), receivers
/// active. Leaves are created serially (tiles and empty space get a leaf where written). Every
/// cell written is reported to `touched`, when given.
void writeDensities(openvdb::FloatGrid& density, const ClayBlocks& blocks, const NewDensities& densities,
                    std::vector<Coord>* touched)
{
    auto acc = density.getAccessor();
    for (const std::uint32_t b : densities.blocks()) {
        const std::uint8_t* flags = densities.written(b);
        if (std::none_of(flags, flags + kBlockCells, [](std::uint8_t f) { return f != 0; })) continue;
        const Coord origin = blocks.block(b).origin;
        auto* leaf = acc.touchLeaf(origin);
        const float* values = densities.values(b);
        for (int offset = 0; offset < kBlockCells; ++offset) {
            if (!flags[offset]) continue;
            if (flags[offset] & NewDensities::kReceived) leaf->setValueOn(offset, values[offset]);
            else leaf->setValueOff(offset, 0.0f);
            if (touched) touched->push_back(origin + offsetCoord(offset));
        }
    }
}

} // namespace

LargeScaleStats displaceLargeScale(openvdb::FloatGrid& density, const std::vector<MovingToolField>& tools,
                                   const openvdb::FloatGrid* staticDensity, const openvdb::BoolGrid* fixedCells,
                                   const LargeScaleParams& params, std::vector<Coord>* touched)
{
    requireParams(params);
    requireTools(tools);
    if (tools.empty() || params.fluidity == 0.0) return LargeScaleStats{};
    const StepRules rules(tools, params);

    Attachments attached;
    attachSources(attached, density, staticDensity, fixedCells, rules);
    ClayBlocks blocks(density);
    const ImmobileProbe probe(staticDensity, fixedCells);
    Owners ownerOf(blocks, attached, rules.local ? &probe : nullptr, rules.immobile);
    const Fields fields = rules.local ? propagateLocally(attached, ownerOf, blocks, rules)
                                      : propagateEverywhere(density, attached, ownerOf, blocks, rules);

    std::vector<BlockMoves> moves = computeDisplacements(reachedBlocks(fields, blocks, rules), blocks, fields, rules);
    if (rules.cellSplat) stretchBoxes(moves, blocks, rules.border);
    NewDensities densities(blocks);
    splatMatter(moves, blocks, densities);
    writeDensities(density, blocks, densities, touched);
    return countCells(moves);
}

} // namespace vdbclay
