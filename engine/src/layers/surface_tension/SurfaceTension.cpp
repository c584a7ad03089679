// Surface tension (§3.3) in two phases.
// Faint cells: a parallel, read-only scan of the raw leaf buffers records per leaf the transfers
// its givers make, decided from the unchanged grid (which is the Jacobi snapshot); a serial pass
// then adds them up per cell in a fixed order. So the result is bit-identical with any number of
// threads, and no leaf is ever created from several threads.
// Crumbs: serial bounded searches through accessors; crumbs are rare and small.
#include "vdbclay/layers/surface_tension/SurfaceTension.h"

#include "core/CellJournal.h"
#include "core/GrowthCheck.h"
#include "core/TileWalk.h"
#include "vdbclay/core/Blocks.h"

#include "vdbclay/core/Errors.h"
#include "vdbclay/core/MemoryBudget.h"

#include <openvdb/tools/Prune.h>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <bitset>
#include <cmath>
#include <deque>
#include <optional>
#include <string>
#include <unordered_map>
#include <unordered_set>
#include <utility>

namespace vdbclay {
namespace {

using openvdb::Coord;
using FloatTree = openvdb::FloatTree;
using FloatLeaf = FloatTree::LeafNodeType;
using CoordSet = std::unordered_set<Coord>;
using detail::CellJournal;

// Bounds the giver's search cube, (2r + 1)^3 marks per thread.
constexpr std::size_t kMaxSearchRadius = 16;

// The six face steps, Blocks.h's, held here once so that the neighbour loops read a plain array.
const std::array<Coord, kFaceDirections> kFaces = faceSteps();

/// What the layer's working memory is charged against the budget by, before each part is made
/// (a part's bytes are not given back within the call, so the sum bounds what it holds at once).
/// Held meanwhile: the clay and the step's snapshot of it. Thread-safe: the scans charge in parallel.
class Scratch {
public:
    explicit Scratch(const FloatTree& tree) : mHeld(2 * tree.memUsage()) {}

    void charge(double bytes)
    {
        double before = mCharged.load();
        while (!mCharged.compare_exchange_weak(before, before + bytes)) {
        }
        requireMemory(mHeld, before + bytes, "layer 3's scratch for this step (surface_tension)");
    }

    /// The clay, its snapshot and what was charged so far: held while the crumb search runs.
    std::size_t heldSoFar() const { return mHeld + std::size_t(mCharged.load()); }

private:
    std::size_t mHeld;
    std::atomic<double> mCharged{0.0};
};

// A leaf made where a tile or nothing was, and the internal nodes a tile of theirs splits into.
constexpr double kLeafBytes = sizeof(FloatLeaf) + FloatLeaf::SIZE * sizeof(float);
using LowerNode = FloatTree::RootNodeType::ChildNodeType::ChildNodeType;
using UpperNode = FloatTree::RootNodeType::ChildNodeType;

void validate(const SurfaceTensionParams& p)
{
    const auto requireOpenUnit = [](double value, const char* name) {
        if (!std::isfinite(value) || value <= 0.0 || value >= 1.0)
            throw InvalidArgument(std::string(name) + " must be in (0, 1), got " + std::to_string(value));
    };
    requireOpenUnit(p.lowDensity, "lowDensity");
    requireOpenUnit(p.iso, "iso");
    if (!std::isfinite(p.targetGradient) || p.targetGradient < 0.0)
        throw InvalidArgument("targetGradient must be a finite number >= 0, got " + std::to_string(p.targetGradient));
    if (p.crumbMaxCells == 0) throw InvalidArgument("crumbMaxCells must be >= 1, got 0");
    if (p.searchRadius == 0 || p.searchRadius > kMaxSearchRadius)
        throw InvalidArgument("searchRadius must be in [1, " + std::to_string(kMaxSearchRadius) + "], got "
                              + std::to_string(p.searchRadius));
    if (p.returnRadius == 0) throw InvalidArgument("returnRadius must be >= 1, got 0");
}

/// Whether a cell lies under a tool. One per thread.
class ToolLookup {
public:
    explicit ToolLookup(const openvdb::FloatGrid* tool)
    {
        if (tool) mAcc.emplace(tool->constTree());
    }
    bool covers(const Coord& c) { return mAcc && mAcc->getValue(c) > 0.0f; }

private:
    std::optional<openvdb::FloatGrid::ConstAccessor> mAcc;
};

/// Splits active tiles below lowDensity into leaves, so that the leaf scan sees every faint cell.
/// Sculpted clay has only full tiles; a grid adopted from elsewhere may have any. The leaves and
/// the internal nodes a tile splits into are charged before the first is made, and each tile is
/// journaled before it is split.
void splitFaintTiles(FloatTree& tree, double lowDensity, Scratch& scratch, CellJournal& journal)
{
    std::vector<openvdb::CoordBBox> boxes;
    double bytes = 0.0;
    detail::forEachActiveTile(tree, [&](float value, const Coord& origin, int dim) {
        if (double(value) >= lowDensity) return;
        boxes.push_back(openvdb::CoordBBox::createCube(origin, dim));
        const double cells = double(dim) * dim * dim;
        bytes += cells / FloatLeaf::SIZE * kLeafBytes;
        if (dim >= int(LowerNode::DIM)) bytes += cells / double(LowerNode::NUM_VOXELS) * sizeof(LowerNode);
        if (dim >= int(UpperNode::DIM)) bytes += sizeof(UpperNode);
    });
    // A faint tile of 4096^3 cells (one root entry in a file) is 134 M leaves.
    scratch.charge(bytes + journal.bytesWith(boxes.size()) - journal.bytes());
    journal.reserve(boxes.size());
    openvdb::FloatGrid::Accessor acc(tree);
    for (const openvdb::CoordBBox& box : boxes) journal.record(acc, box.min());
    for (const openvdb::CoordBBox& box : boxes)
        for (int x = box.min().x(); x <= box.max().x(); x += kBlockDim)
            for (int y = box.min().y(); y <= box.max().y(); y += kBlockDim)
                for (int z = box.min().z(); z <= box.max().z(); z += kBlockDim) acc.touchLeaf(Coord(x, y, z));
}

/// Matter added to (> 0) or taken from (< 0) a cell.
struct Transfer {
    Coord cell;
    double amount;
};

/// The faint-cell decisions of one thread: reads the grid, never writes it.
class FaintCellScan {
public:
    FaintCellScan(const FloatTree& tree, const openvdb::FloatGrid* tool, const SurfaceTensionParams& params)
        : mParams(params)
        , mAcc(tree)
        , mTool(tool)
        , mRadius(int(params.searchRadius))
        , mSide(2 * mRadius + 1)
        , mMarks(std::size_t(mSide) * mSide * mSide, 0)
    {
    }

    /// Appends the transfers of the leaf's givers to `out`; returns the number of givers.
    std::size_t scan(const FloatLeaf& leaf, std::vector<Transfer>& out)
    {
        const float* values = leaf.buffer().data();
        if (!anyFaint(values)) return 0; // most leaves of a large clay: full, or empty and clay
        const double targetSq = mParams.targetGradient * mParams.targetGradient;
        std::size_t givers = 0;
        for (openvdb::Index i = 0; i < FloatLeaf::SIZE; ++i) {
            const float d = values[i];
            if (!(d > 0.0f) || !(double(d) < mParams.lowDensity) || !leaf.isValueOn(i)) continue;
            const Coord c = leaf.offsetToGlobalCoord(i);
            if (mTool.covers(c)) continue;
            if (!(gradientSq(leaf, values, i) < targetSq)) continue;
            findClosestDenser(c, d);
            if (mFound.empty()) continue;
            double total = 0.0;
            for (const auto& f : mFound) total += f.second;
            out.push_back({c, -double(d)});
            for (const auto& f : mFound) out.push_back({f.first, double(d) * f.second / total});
            ++givers;
        }
        return givers;
    }

private:
    /// Whether some value of the leaf lies in (0, lowDensity), active or not: one branchless
    /// pass the compiler vectorises, so that a leaf with no faint cell costs a read of its buffer.
    bool anyFaint(const float* values) const
    {
        int faint = 0;
        for (openvdb::Index i = 0; i < FloatLeaf::SIZE; ++i)
            faint |= int(values[i] > 0.0f) & int(double(values[i]) < mParams.lowDensity);
        return faint != 0;
    }

    /// |grad d|^2 by central differences; neighbours inside the leaf are read from its buffer.
    double gradientSq(const FloatLeaf& leaf, const float* values, openvdb::Index offset)
    {
        static constexpr openvdb::Index kStride[3] = {FloatLeaf::DIM * FloatLeaf::DIM, FloatLeaf::DIM, 1};
        const Coord local = FloatLeaf::offsetToLocalCoord(offset);
        double sum = 0.0;
        for (int axis = 0; axis < 3; ++axis) {
            double side[2];
            for (int s = 0; s < 2; ++s) {
                const int step = s ? 1 : -1;
                const int l = local[axis] + step;
                if (l >= 0 && l < int(FloatLeaf::DIM)) {
                    side[s] = values[step > 0 ? offset + kStride[axis] : offset - kStride[axis]];
                } else {
                    Coord n = leaf.offsetToGlobalCoord(offset);
                    n[axis] += step;
                    side[s] = mAcc.getValue(n);
                }
            }
            const double g = 0.5 * (side[1] - side[0]);
            sum += g * g;
        }
        return sum;
    }

    /// Fills mFound with the cells of the clay (density >= iso) at the closest level of a
    /// breadth-first search from c that does not enter tool cells, each weighted by its density
    /// times hollowWeight. With none within the radius, the cells denser than d at the closest
    /// level holding any, weighted by density (a haze far from the clay gathers on its own
    /// densest cells); empty if there are none either. Giving to any denser cell first grew
    /// spikes: a faint cell a little denser than its faint neighbours gathers theirs, crosses
    /// the iso value, and gathers more (the bend example's side bristled).
    void findClosestDenser(const Coord& c, float d)
    {
        mFound.clear();
        mDenser.clear();
        mFrontier.assign(1, c);
        mark(c, c);
        for (int level = 1; level <= mRadius && mFound.empty() && !mFrontier.empty(); ++level) {
            mNext.clear();
            const bool denserFound = !mDenser.empty();
            for (const Coord& p : mFrontier) {
                for (const Coord& f : kFaces) {
                    const Coord n = p + f;
                    if (!mark(c, n) || mTool.covers(n)) continue;
                    const float v = mAcc.getValue(n);
                    if (double(v) >= mParams.iso) {
                        mFound.emplace_back(n, double(v) * hollowWeight(n));
                    } else {
                        if (v > d && !denserFound) mDenser.emplace_back(n, double(v));
                        mNext.push_back(n);
                    }
                }
            }
            std::swap(mFrontier, mNext);
        }
        if (mFound.empty()) std::swap(mFound, mDenser);
        for (std::size_t m : mMarked) mMarks[m] = 0;
        mMarked.clear();
    }

    /// How much a cell of the clay is preferred as a taker: 1 + k^4, k its 6-neighbours in the
    /// clay (the 1 so that a lone clay cell still takes). The closest clay cells of a faint cell are often a tip's: a tip is the closest cell for a
    /// wide cone of the space around it, so taking in proportion to density alone fed the tips,
    /// and each step they reached further (the folds example bristled with spikes). Clay fills
    /// hollows, not points: a cell with 5 clay neighbours takes 313 times what a tip with one does.
    double hollowWeight(const Coord& n)
    {
        int k = 0;
        for (const Coord& f : kFaces) k += double(mAcc.getValue(n + f)) >= mParams.iso ? 1 : 0;
        return double(1 + k * k * k * k);
    }

    /// Marks n (within the search radius of c); false if it was marked already.
    bool mark(const Coord& c, const Coord& n)
    {
        const std::size_t m = (std::size_t(n.x() - c.x() + mRadius) * mSide + std::size_t(n.y() - c.y() + mRadius))
                                  * mSide
                              + std::size_t(n.z() - c.z() + mRadius);
        if (mMarks[m]) return false;
        mMarks[m] = 1;
        mMarked.push_back(m);
        return true;
    }

    const SurfaceTensionParams& mParams;
    openvdb::FloatGrid::ConstAccessor mAcc;
    ToolLookup mTool;
    int mRadius, mSide;
    std::vector<unsigned char> mMarks;
    std::vector<std::size_t> mMarked;
    std::vector<Coord> mFrontier, mNext;
    std::vector<std::pair<Coord, double>> mFound, mDenser;
};

/// A leaf origin's place in the tree's leaf order: the root's children (4096^3) by origin, then
/// the children of each internal node in their offset order (x slowest, then y, then z); the
/// offsets in the upper node (5 bits an axis) and the lower node (4 bits) packed in that order.
std::array<int, 4> leafOrderKey(const Coord& o)
{
    static_assert(FloatTree::RootNodeType::ChildNodeType::DIM == 4096 && FloatLeaf::DIM == 8, "a 5-4-3 tree");
    const int upper = ((o.x() & 4095) >> 7) << 10 | ((o.y() & 4095) >> 7) << 5 | ((o.z() & 4095) >> 7);
    const int lower = ((o.x() & 127) >> 3) << 8 | ((o.y() & 127) >> 3) << 4 | ((o.z() & 127) >> 3);
    return {o.x() & ~4095, o.y() & ~4095, o.z() & ~4095, upper << 12 | lower};
}

void sortUnique(std::vector<Coord>& cells)
{
    std::sort(cells.begin(), cells.end());
    cells.erase(std::unique(cells.begin(), cells.end()), cells.end());
}

/// The blocks (in block coordinates, origin / 8) within `d` blocks of `blocks` along every axis,
/// dilated one axis at a time: overlapping neighbourhoods are then not listed (2d + 1)^3 times
/// over, as listing each block's whole neighbourhood did.
std::vector<Coord> dilateBlocks(std::vector<Coord> blocks, int d)
{
    sortUnique(blocks);
    for (int axis = 2; axis >= 0; --axis) {
        std::vector<Coord> wider;
        wider.reserve(blocks.size() * std::size_t(2 * d + 1));
        for (const Coord& b : blocks)
            for (int k = -d; k <= d; ++k) {
                Coord n = b;
                n[axis] += k;
                wider.push_back(n);
            }
        sortUnique(wider);
        blocks.swap(wider);
    }
    return blocks;
}

/// The leaves within `reach` cells of the boxes, in the tree's leaf order. Each box is first
/// widened to whole leaves: the changed cells come by thousands from a few leaves.
std::vector<const FloatLeaf*> leavesNear(const FloatTree& tree, const std::vector<openvdb::CoordBBox>& boxes, int reach,
                                         Scratch& scratch)
{
    std::vector<std::pair<Coord, Coord>> leafBoxes;
    leafBoxes.reserve(boxes.size());
    for (const openvdb::CoordBBox& box : boxes)
        leafBoxes.emplace_back(box.min() & ~kBlockMask, box.max() & ~kBlockMask);
    std::sort(leafBoxes.begin(), leafBoxes.end());
    leafBoxes.erase(std::unique(leafBoxes.begin(), leafBoxes.end()), leafBoxes.end());
    double candidates = 0.0;
    for (const auto& [low, high] : leafBoxes) {
        double blocks = 1.0;
        for (int a = 0; a < 3; ++a)
            blocks *= double(high[a] - low[a]) / kBlockDim + 2.0 * std::ceil(double(reach) / kBlockDim) + 1.0;
        candidates += blocks;
    }
    scratch.charge(candidates * (sizeof(Coord) + sizeof(const FloatLeaf*)));
    // A box of whole leaves widened by `reach` cells reaches ceil(reach / 8) blocks beyond it on
    // either side.
    std::vector<Coord> blocks;
    for (const auto& [low, high] : leafBoxes)
        for (int x = low.x() >> 3; x <= high.x() >> 3; ++x)
            for (int y = low.y() >> 3; y <= high.y() >> 3; ++y)
                for (int z = low.z() >> 3; z <= high.z() >> 3; ++z) blocks.emplace_back(x, y, z);
    blocks = dilateBlocks(std::move(blocks), (reach + kBlockDim - 1) / kBlockDim);
    std::vector<std::pair<std::array<int, 4>, Coord>> origins;
    origins.reserve(blocks.size());
    for (const Coord& b : blocks) {
        const Coord origin(b.x() * kBlockDim, b.y() * kBlockDim, b.z() * kBlockDim);
        origins.emplace_back(leafOrderKey(origin), origin);
    }
    std::sort(origins.begin(), origins.end());
    std::vector<const FloatLeaf*> leaves;
    for (const auto& entry : origins)
        if (const FloatLeaf* leaf = tree.probeConstLeaf(entry.second)) leaves.push_back(leaf);
    return leaves;
}

/// Charges the nodes that writing `transfers` makes: a receiver in a tile (a full tile of the
/// clay, or a denser tile of haze) splits it into a leaf, and a tile above a leaf's level into an
/// internal node too. The cells of one leaf are counted once.
void chargeSplitTiles(const FloatTree& tree, const std::vector<Transfer>& transfers, Scratch& scratch)
{
    openvdb::tree::ValueAccessor<const FloatTree> acc(tree);
    std::unordered_set<Coord> split;
    double bytes = 0.0;
    for (const Transfer& t : transfers) {
        if (acc.probeConstLeaf(t.cell) || !split.insert(t.cell & ~kBlockMask).second) continue;
        const int depth = acc.getValueDepth(t.cell); // 0: a root tile, 1 and 2: the internal nodes' values
        // -1: no node holds the cell (the root's background): an upper and a lower node besides.
        bytes += kLeafBytes + (depth <= 1 ? double(sizeof(LowerNode)) : 0.0)
               + (depth <= 0 ? double(sizeof(UpperNode)) : 0.0);
    }
    scratch.charge(bytes);
}

/// Moves the matter of the flat faint cells of the leaves near `faintNear` (nullptr: of every
/// leaf); appends the cells it changed to `changed`, and counts the leaves scanned. Each cell is
/// journaled before it is written.
std::size_t moveFaintCells(FloatTree& tree, const openvdb::FloatGrid* tool, const SurfaceTensionParams& params,
                           std::vector<Coord>& changed, const std::vector<openvdb::CoordBBox>* faintNear,
                           std::size_t& scanned, Scratch& scratch, CellJournal& journal)
{
    std::vector<const FloatLeaf*> leaves;
    if (faintNear) {
        leaves = leavesNear(tree, *faintNear, int(params.searchRadius) + 1, scratch);
    } else {
        scratch.charge(double(tree.leafCount()) * sizeof(const FloatLeaf*));
        for (auto leaf = tree.cbeginLeaf(); leaf; ++leaf) leaves.push_back(&*leaf);
    }
    scanned = leaves.size();
    scratch.charge(double(leaves.size()) * (sizeof(std::vector<Transfer>) + sizeof(std::size_t)));
    std::vector<std::vector<Transfer>> transfers(leaves.size());
    std::vector<std::size_t> givers(leaves.size(), 0);
    const FloatTree& snapshot = tree;
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, leaves.size()), [&](const tbb::blocked_range<std::size_t>& r) {
        FaintCellScan scan(snapshot, tool, params);
        std::vector<Transfer> found; // one leaf's, charged before they are kept
        for (std::size_t i = r.begin(); i != r.end(); ++i) {
            found.clear();
            givers[i] = scan.scan(*leaves[i], found);
            if (found.empty()) continue;
            scratch.charge(double(found.size()) * sizeof(Transfer));
            transfers[i] = found;
        }
    });

    // Concatenated in leaf order and sorted stably, each cell's transfers are summed in an order
    // fixed by the grid alone.
    std::size_t moved = 0, count = 0;
    for (std::size_t i = 0; i < leaves.size(); ++i) {
        count += transfers[i].size();
        moved += givers[i];
    }
    scratch.charge(double(count) * sizeof(Transfer));
    std::vector<Transfer> all;
    all.reserve(count);
    for (const std::vector<Transfer>& leafTransfers : transfers)
        all.insert(all.end(), leafTransfers.begin(), leafTransfers.end());
    std::stable_sort(all.begin(), all.end(), [](const Transfer& a, const Transfer& b) { return a.cell < b.cell; });
    chargeSplitTiles(tree, all, scratch);
    scratch.charge(journal.bytesWith(all.size()) - journal.bytes());
    journal.reserve(all.size());
    openvdb::FloatGrid::Accessor acc(tree);
    for (std::size_t i = 0; i < all.size();) {
        const Coord c = all[i].cell;
        journal.record(acc, c);
        double sum = 0.0;
        for (; i < all.size() && all[i].cell == c; ++i) sum += all[i].amount;
        // A giver that received nothing comes to d - d, exactly 0.
        const float value = float(double(acc.getValue(c)) + sum);
        if (value > 0.0f) {
            acc.setValueOn(c, value);
        } else {
            acc.setValueOff(c, 0.0f);
        }
        changed.push_back(c);
    }
    return moved;
}

/// Whether every cell of the leaf is active and >= iso.
bool isFull(const FloatLeaf& leaf, double iso)
{
    if (!leaf.isDense()) return false;
    const float* values = leaf.buffer().data();
    for (openvdb::Index i = 0; i < FloatLeaf::SIZE; ++i)
        if (!(double(values[i]) >= iso)) return false;
    return true;
}

/// The cells of a leaf (>= iso, active) that lie in a 6-connected component of more than `most`
/// such cells within the leaf alone, found by a flood fill over its buffer.
std::bitset<FloatLeaf::SIZE> largeWithinLeaf(const FloatLeaf& leaf, double iso, std::size_t most)
{
    const float* values = leaf.buffer().data();
    std::bitset<FloatLeaf::SIZE> dense, seen, large;
    for (openvdb::Index i = 0; i < FloatLeaf::SIZE; ++i) dense[i] = double(values[i]) >= iso && leaf.isValueOn(i);
    std::array<int, FloatLeaf::SIZE> component;
    for (int first = 0; first < int(FloatLeaf::SIZE); ++first) {
        if (!dense[first] || seen[first]) continue;
        std::size_t size = 0;
        component[size++] = first;
        seen[first] = true;
        for (std::size_t k = 0; k < size; ++k) {
            const int i = component[k], x = i >> 6, y = (i >> 3) & kBlockMask, z = i & kBlockMask;
            const int next[kFaceDirections] = {x + 1 < kBlockDim ? i + 64 : -1, x > 0 ? i - 64 : -1,
                                               y + 1 < kBlockDim ? i + 8 : -1,  y > 0 ? i - 8 : -1,
                                               z + 1 < kBlockDim ? i + 1 : -1,  z > 0 ? i - 1 : -1};
            for (const int n : next)
                if (n >= 0 && dense[n] && !seen[n]) {
                    seen[n] = true;
                    component[size++] = n;
                }
        }
        if (size > most)
            for (std::size_t k = 0; k < size; ++k) large[component[k]] = true;
    }
    return large;
}

/// Whether a cell >= iso is known to lie in a component larger than a crumb without a search:
/// a cell of an active tile (a tile holds 512 connected cells or more), or a cell of a component
/// larger than a crumb within its leaf alone (in a full leaf, every cell). When crumbs may be as
/// large as a leaf, only the search tells. Crumb removal never changes what this says of a
/// cell >= iso: it empties crumbs (in no such component) and faint cells, and only adds to
/// cells >= iso already, so each leaf's answer is computed once, when first asked.
class KnownLarge {
public:
    KnownLarge(const FloatTree& tree, const SurfaceTensionParams& params)
        : mAcc(tree), mParams(params), mEnabled(params.crumbMaxCells < FloatLeaf::SIZE)
    {
    }

    /// c must be >= iso.
    bool holds(const Coord& c)
    {
        if (!mEnabled) return false;
        const FloatLeaf* leaf = mAcc.probeConstLeaf(c);
        if (!leaf) return true; // a tile, >= iso since c is
        if (leaf != mLast) {
            auto [entry, fresh] = mLarge.try_emplace(leaf);
            if (fresh) entry->second = largeWithinLeaf(*leaf, mParams.iso, mParams.crumbMaxCells);
            mLast = leaf;
            mLastLarge = &entry->second;
        }
        return (*mLastLarge)[FloatLeaf::coordToOffset(c)];
    }

    /// The answers kept, a leaf's bits each.
    double bytes() const
    {
        return detail::hashedBytes(mLarge.size(), mLarge.bucket_count(),
                                   sizeof(const FloatLeaf*) + sizeof(std::bitset<FloatLeaf::SIZE>));
    }

private:
    openvdb::tree::ValueAccessor<const FloatTree> mAcc;
    const SurfaceTensionParams& mParams;
    bool mEnabled;
    std::unordered_map<const FloatLeaf*, std::bitset<FloatLeaf::SIZE>> mLarge;
    const FloatLeaf* mLast = nullptr;
    const std::bitset<FloatLeaf::SIZE>* mLastLarge = nullptr;
};

/// Points `slot` at `value` for the guard's scope: the sets and lists of a search under way,
/// which the budget's check counts.
template<typename T>
class Watched {
public:
    Watched(const T*& slot, const T& value) : mSlot(slot) { slot = &value; }
    ~Watched() { mSlot = nullptr; }
    Watched(const Watched&) = delete;
    Watched& operator=(const Watched&) = delete;

private:
    const T*& mSlot;
};

/// Finds and removes crumbs, serially. What the searches grow (the explored marks, KnownLarge's
/// answers, the crumbs waiting, a search's sets and lists), the journal and the leaves a removal
/// makes in tiles are charged against the budget as they grow, every kCellsPerCheck cells (a
/// cell of a search costs a set insertion, so a check, which counts the explored tree's nodes,
/// adds little); a removal journals the cells it writes and is charged before it writes any.
class CrumbRemoval {
    static constexpr unsigned kCellsPerCheck = 1024;

public:
    CrumbRemoval(FloatTree& tree, const openvdb::FloatGrid* tool, const SurfaceTensionParams& params,
                 SurfaceTensionStats& stats, std::vector<Coord>& changed, CellJournal& journal, const Scratch& scratch)
        : mParams(params)
        , mStats(stats)
        , mChanged(changed)
        , mAcc(tree)
        , mTool(tool)
        , mKnownLarge(tree, params)
        , mExplored(false)
        , mExploredAcc(mExplored)
        , mJournal(journal)
        , mJournalBytesBefore(journal.bytes())
        , mGrowth(scratch.heldSoFar(), "layer 3's crumb search for this step (surface_tension)", kCellsPerCheck)
    {
    }

    /// Explores the components of the given cells >= iso (each at most once) and removes crumbs.
    void run(const std::vector<Coord>& starts)
    {
        for (const Coord& s : starts) {
            if (!dense(s) || mExploredAcc.isValueOn(s)) continue;
            std::vector<Coord> component;
            if (!explore(s, component)) queueCrumb(std::move(component));
            // Searching a crumb's surroundings may find more crumbs; they are handled here too.
            while (!mCrumbs.empty()) {
                const std::vector<Coord> crumb = std::move(mCrumbs.front());
                mCrumbs.pop_front();
                remove(crumb);
                mCrumbCells -= crumb.size();
            }
        }
    }

private:
    bool dense(const Coord& c) { return double(mAcc.getValue(c)) >= mParams.iso; }

    /// The 6-connected component of cells >= iso holding `start` (not explored yet), searched
    /// until it exceeds crumbMaxCells. Marks the cells seen as explored, their value telling
    /// whether the component is larger; returns that. `component` gets the cells seen.
    bool explore(const Coord& start, std::vector<Coord>& component)
    {
        const Watched<std::vector<Coord>> watched(mLive.component, component);
        component.assign(1, start);
        bool large = mKnownLarge.holds(start);
        for (std::size_t i = 0; i < component.size() && !large; ++i) {
            for (const Coord& f : kFaces) {
                const Coord n = component[i] + f;
                // The component seen so far is at most crumbMaxCells cells: a scan beats a set.
                if (std::find(component.begin(), component.end(), n) != component.end() || !dense(n)) continue;
                // An explored neighbour lies in this very component; had that been found small,
                // it would have been explored whole, `start` included. So it was found larger.
                if (mExploredAcc.isValueOn(n) || component.size() == mParams.crumbMaxCells
                    || mKnownLarge.holds(n)) {
                    large = true;
                    break;
                }
                component.push_back(n);
                grew();
            }
        }
        for (const Coord& c : component) {
            mExploredAcc.setValueOn(c, large);
            grew();
        }
        return large;
    }

    /// Whether the cell >= iso belongs to a component larger than a crumb.
    bool inLargeComponent(const Coord& c)
    {
        if (mExploredAcc.isValueOn(c)) return mExploredAcc.getValue(c);
        std::vector<Coord> component;
        if (explore(c, component)) return true;
        queueCrumb(std::move(component));
        return false;
    }

    void queueCrumb(std::vector<Coord>&& crumb)
    {
        mCrumbCells += crumb.size();
        mCrumbs.push_back(std::move(crumb));
        grew();
    }

    /// The cells >= iso of larger components at the closest level of a breadth-first search from
    /// the crumb through cells under no tool, up to returnRadius steps, with their densities.
    std::vector<std::pair<Coord, double>> findEaters(const std::vector<Coord>& crumb, const CoordSet& inCrumb)
    {
        std::vector<std::pair<Coord, double>> eaters;
        CoordSet seen(inCrumb);
        std::vector<Coord> frontier(crumb), next;
        const Watched<CoordSet> watchSeen(mLive.seen, seen);
        const Watched<std::vector<Coord>> watchFrontier(mLive.frontier, frontier), watchNext(mLive.next, next);
        for (std::size_t level = 1; level <= mParams.returnRadius && eaters.empty() && !frontier.empty(); ++level) {
            next.clear();
            for (const Coord& p : frontier) {
                for (const Coord& f : kFaces) {
                    const Coord n = p + f;
                    if (!seen.insert(n).second) continue;
                    grew();
                    if (mTool.covers(n)) continue;
                    if (dense(n) && inLargeComponent(n)) {
                        eaters.emplace_back(n, double(mAcc.getValue(n)));
                    } else {
                        next.push_back(n);
                    }
                }
            }
            std::swap(frontier, next);
        }
        return eaters;
    }

    void remove(const std::vector<Coord>& crumb)
    {
        for (const Coord& c : crumb)
            if (mTool.covers(c)) return;
        // The crumb's set, and findEaters' copy of it.
        mGrowth.require(bytes() + 2.0 * detail::hashedBytes(crumb.size(), crumb.size(), sizeof(Coord)));
        const CoordSet inCrumb(crumb.begin(), crumb.end());
        const Watched<CoordSet> watchCrumb(mLive.inCrumb, inCrumb);
        const std::vector<std::pair<Coord, double>> eaters = findEaters(crumb, inCrumb);
        if (eaters.empty()) return;

        // The halo: faint neighbours of the crumb that no other dense cell holds.
        std::vector<Coord> matter(crumb);
        CoordSet inHalo;
        const Watched<std::vector<Coord>> watchMatter(mLive.matter, matter);
        const Watched<CoordSet> watchHalo(mLive.inHalo, inHalo);
        for (const Coord& c : crumb) {
            for (const Coord& f : kFaces) {
                const Coord n = c + f;
                if (inCrumb.count(n) || inHalo.count(n) || !(mAcc.getValue(n) > 0.0f) || dense(n)
                    || mTool.covers(n))
                    continue;
                bool heldElsewhere = false;
                for (const Coord& g : kFaces) {
                    const Coord m = n + g;
                    if (!inCrumb.count(m) && dense(m)) heldElsewhere = true;
                }
                if (heldElsewhere) continue;
                inHalo.insert(n);
                matter.push_back(n);
                grew();
            }
        }
        journalWrites(matter, eaters);

        double mass = 0.0;
        for (const Coord& c : matter) {
            mass += mAcc.getValue(c);
            mAcc.setValueOff(c, 0.0f);
            mChanged.push_back(c);
        }
        ++mStats.crumbsRemoved;
        if (!mParams.returnCrumbs) {
            mStats.crumbMassDropped += mass;
            return;
        }
        double total = 0.0;
        for (const auto& e : eaters) total += e.second;
        for (const auto& e : eaters) {
            mAcc.setValueOn(e.first, float(double(mAcc.getValue(e.first)) + mass * e.second / total));
            mChanged.push_back(e.first);
        }
        mStats.crumbMassReturned += mass;
    }

    /// Journals the cells a removal writes and charges the journal and the leaves the writes
    /// make in tiles, before any cell is written.
    void journalWrites(const std::vector<Coord>& matter, const std::vector<std::pair<Coord, double>>& eaters)
    {
        const std::size_t writes = matter.size() + (mParams.returnCrumbs ? eaters.size() : 0);
        mGrowth.require(bytes() + mJournal.bytesWith(writes) - mJournal.bytes());
        mJournal.reserve(writes);
        std::vector<Coord> split; // the leaf blocks made, each charged once
        const auto record = [&](const Coord& c) {
            const int depth = mJournal.record(mAcc, c);
            const Coord block = c & ~kBlockMask;
            if (depth == CellJournal::kInLeaf || std::find(split.begin(), split.end(), block) != split.end()) return;
            split.push_back(block);
            mSplitBytes += kLeafBytes + (depth <= 1 ? double(sizeof(LowerNode)) : 0.0)
                         + (depth <= 0 ? double(sizeof(UpperNode)) : 0.0);
        };
        for (const Coord& c : matter) record(c);
        if (mParams.returnCrumbs)
            for (const auto& e : eaters) record(e.first);
        mGrowth.require(bytes());
    }

    void grew()
    {
        mGrowth.grew([this] { return bytes(); });
    }

    /// What the crumb search holds beyond the scratch charged before it.
    double bytes() const
    {
        double lists = double(mCrumbCells);
        for (const std::vector<Coord>* list : {mLive.component, mLive.frontier, mLive.next, mLive.matter})
            if (list) lists += double(list->capacity());
        double sets = 0.0;
        for (const CoordSet* set : {mLive.seen, mLive.inCrumb, mLive.inHalo})
            if (set) sets += detail::hashedBytes(set->size(), set->bucket_count(), sizeof(Coord));
        return detail::nodeBytes(mExplored) + mKnownLarge.bytes() + lists * sizeof(Coord)
             + double(mCrumbs.size()) * sizeof(std::vector<Coord>) + sets + mJournal.bytes() - mJournalBytesBefore
             + mSplitBytes;
    }

    const SurfaceTensionParams& mParams;
    SurfaceTensionStats& mStats;
    std::vector<Coord>& mChanged;
    openvdb::FloatGrid::Accessor mAcc;
    ToolLookup mTool;
    KnownLarge mKnownLarge;
    // Active: explored; value: the cell's component is larger than a crumb.
    openvdb::BoolTree mExplored;
    openvdb::tree::ValueAccessor<openvdb::BoolTree> mExploredAcc;
    std::deque<std::vector<Coord>> mCrumbs;
    std::size_t mCrumbCells = 0; // in mCrumbs and the crumb being removed
    CellJournal& mJournal;
    double mJournalBytesBefore;
    double mSplitBytes = 0.0;
    detail::GrowthCheck mGrowth;
    /// The sets and lists of the search and the removal under way (nullptr: none).
    struct {
        const std::vector<Coord>* component = nullptr; // explore's
        const CoordSet* seen = nullptr;                // findEaters'
        const std::vector<Coord>* frontier = nullptr;
        const std::vector<Coord>* next = nullptr;
        const CoordSet* inCrumb = nullptr; // remove's
        const CoordSet* inHalo = nullptr;
        const std::vector<Coord>* matter = nullptr;
    } mLive;
};

/// The crumb search's starts over the whole clay: every cell >= iso not known to be in a large
/// component, and one cell per tile >= iso when crumbs may be as large as a leaf. Each leaf's
/// starts are counted and charged before they are kept.
std::vector<Coord> startsInEveryLeaf(const FloatTree& tree, const SurfaceTensionParams& params, Scratch& scratch)
{
    const double iso = params.iso;
    // When crumbs are smaller than a leaf, no search starts in a cell known to be in a large
    // component: a full leaf has none to offer, a tile neither.
    // Leaves are read in parallel, their starts joined in leaf order.
    const bool knownLarge = params.crumbMaxCells < FloatLeaf::SIZE;
    scratch.charge(double(tree.leafCount()) * (sizeof(const FloatLeaf*) + sizeof(std::vector<Coord>)));
    std::vector<const FloatLeaf*> leaves;
    for (auto leaf = tree.cbeginLeaf(); leaf; ++leaf) leaves.push_back(&*leaf);
    std::vector<std::vector<Coord>> perLeaf(leaves.size());
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, leaves.size()), [&](const auto& range) {
        for (std::size_t l = range.begin(); l != range.end(); ++l) {
            const FloatLeaf& leaf = *leaves[l];
            if (knownLarge && isFull(leaf, iso)) continue;
            const std::bitset<FloatLeaf::SIZE> large =
                knownLarge ? largeWithinLeaf(leaf, iso, params.crumbMaxCells) : std::bitset<FloatLeaf::SIZE>();
            const float* values = leaf.buffer().data();
            std::bitset<FloatLeaf::SIZE> start;
            for (openvdb::Index i = 0; i < FloatLeaf::SIZE; ++i)
                start[i] = double(values[i]) >= iso && leaf.isValueOn(i);
            start &= ~large;
            if (start.none()) continue;
            scratch.charge(double(start.count()) * sizeof(Coord));
            perLeaf[l].reserve(start.count());
            for (openvdb::Index i = 0; i < FloatLeaf::SIZE; ++i)
                if (start[i]) perLeaf[l].push_back(leaf.offsetToGlobalCoord(i));
        }
    });
    std::size_t count = 0;
    for (const std::vector<Coord>& cells : perLeaf) count += cells.size();
    scratch.charge(double(count) * sizeof(Coord));
    std::vector<Coord> starts;
    starts.reserve(count);
    for (const std::vector<Coord>& cells : perLeaf) starts.insert(starts.end(), cells.begin(), cells.end());
    // A tile is connected: one of its cells stands for all.
    if (!knownLarge)
        detail::forEachActiveTile(tree, [&](float value, const Coord& origin, int) {
            if (double(value) >= iso) starts.push_back(origin);
        });
    return starts;
}

/// Where the crumb search starts: every cell >= iso (one per tile) not known to be in a large
/// component, or those around the seeds.
std::vector<Coord> crumbStarts(const FloatTree& tree, const std::vector<Coord>* seeds,
                               const std::vector<Coord>& changed, const SurfaceTensionParams& params, Scratch& scratch)
{
    if (!seeds) return startsInEveryLeaf(tree, params, scratch);
    const double iso = params.iso;
    KnownLarge knownLarge(tree, params);
    std::vector<Coord> starts;
    openvdb::FloatGrid::ConstAccessor acc(tree);
    // The seeds and changed cells, and the starts among them and their face neighbours (seven a cell).
    scratch.charge(double(seeds->size() + changed.size()) * (1.0 + kFaceDirections + 1.0) * sizeof(Coord));
    // The seeds come from several layers and repeat cells: each is expanded once.
    std::vector<Coord> near(seeds->begin(), seeds->end());
    near.insert(near.end(), changed.begin(), changed.end());
    std::sort(near.begin(), near.end());
    near.erase(std::unique(near.begin(), near.end()), near.end());
    // A piece that became a crumb holds a changed cell, or lost one: then, pieces being
    // 6-connected, one of its cells is a face neighbour of a cell that changed. So the changed
    // cells and their six face neighbours reach every new crumb.
    // A start known to be in a large component is in no crumb: it is left out, and so is the
    // sort's cost.
    const auto start = [&](const Coord& c) {
        if (double(acc.getValue(c)) >= iso && !knownLarge.holds(c)) starts.push_back(c);
    };
    for (const Coord& c : near) {
        start(c);
        for (const Coord& f : kFaces) start(c + f);
    }
    // Sorted, the result does not depend on the seeds' order.
    std::sort(starts.begin(), starts.end());
    starts.erase(std::unique(starts.begin(), starts.end()), starts.end());
    return starts;
}

} // namespace

SurfaceTensionStats applySurfaceTension(openvdb::FloatGrid& density, const openvdb::FloatGrid* toolDensity,
                                        const SurfaceTensionParams& params, const std::vector<Coord>* seeds,
                                        std::vector<Coord>* changedOut, const std::vector<openvdb::CoordBBox>* faintNear)
{
    validate(params);
    SurfaceTensionStats stats;
    FloatTree& tree = density.tree();
    Scratch scratch(tree);
    std::vector<Coord> changed, crumbed;
    // Refused by the budget half-way, the call puts back every cell it wrote: the clay is as it
    // was, bit for bit, its nodes included (CellJournal.h).
    CellJournal journal(tree);
    try {
        // Faint tiles come only from edits and files (the layers write leaves): near the changes
        // of a step there are none to split, and the tiles of a large clay are not walked.
        if (!faintNear) splitFaintTiles(tree, params.lowDensity, scratch, journal);
        stats.cellsMoved = moveFaintCells(tree, toolDensity, params, changed, faintNear, stats.faintLeavesScanned,
                                          scratch, journal);
        // Cells known to be in large components (KnownLarge) start no search, and a search that
        // meets one stops. The starts are charged to the scratch, held while the search runs.
        const std::vector<Coord> starts = crumbStarts(tree, seeds, changed, params, scratch);
        CrumbRemoval crumbs(tree, toolDensity, params, stats, crumbed, journal, scratch);
        crumbs.run(starts);
    } catch (...) {
        journal.restore();
        throw;
    }
    if (changedOut) {
        changedOut->insert(changedOut->end(), changed.begin(), changed.end());
        changedOut->insert(changedOut->end(), crumbed.begin(), crumbed.end());
    }
    // Leaves emptied by the pass would otherwise stay allocated.
    if (stats.cellsMoved > 0 || stats.crumbsRemoved > 0) openvdb::tools::pruneInactive(tree);
    return stats;
}

} // namespace vdbclay
