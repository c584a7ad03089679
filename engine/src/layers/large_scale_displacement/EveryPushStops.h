// Whether a step's pushes all stop at supports (SupportLines.h), so that layer 1 moves no matter
// and need compute no field: a press straight down into clay resting on its table.
//
// The support lines' rule asked cell by cell: a cell's line along a direction reaches a support
// when the next cell is a support's or is clay whose own line reaches. The clay is finite, so
// every line of the cells a field may reach (those denser than the border) reaches if each such
// cell has, next to it along each pushed direction, a support's cell or another such cell: one
// neighbour per cell, no sweep. Inside a tile of clay every next cell is clay, so a tile is
// asked only along its face on the pushed side. The cost is that of the clay's leaves, not of
// its volume.
#pragma once

#include "core/TileWalk.h"
#include "layers/large_scale_displacement/Attachments.h"
#include "vdbclay/core/Blocks.h"

#include <openvdb/openvdb.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <cstdint>
#include <optional>
#include <set>
#include <vector>

namespace vdbclay::detail::large_scale {

class EveryPushStops {
public:
    /// `directions`: the pushed directions (pushedDirections); `immobile`: the immobile set's
    /// source index in `attached`.
    EveryPushStops(const openvdb::FloatGrid& density, const Attachments& attached, int immobile, float border,
                   int directions)
        : mTree(density.tree()), mAttached(attached), mImmobile(immobile), mBorder(border), mDirections(directions)
    {}

    /// True when no cell's matter can move: every cell a tool's field may reach (denser than the
    /// border: the fields enter no other cell), but the immobile set's own (no tool's field
    /// enters those), has a support's cell or a cell denser than the border next to it along
    /// each pushed direction. Its line of such cells then reaches a support, so the rule (whose
    /// lines run through cells at or above the border) stops its pushes; and a tool holding
    /// such a cell meets the supports along that line (SupportLines.h).
    bool operator()() const
    {
        std::vector<const Leaf*> leaves;
        mTree.getNodes(leaves);
        const std::vector<Tile> tiles = tilesWithMatter();
        std::atomic<bool> every{true};
        tbb::parallel_for(tbb::blocked_range<std::size_t>(0, leaves.size() + tiles.size()), [&](const auto& range) {
            for (std::size_t i = range.begin(); i != range.end() && every.load(std::memory_order_relaxed); ++i) {
                const bool stops = i < leaves.size() ? stopsIn(*leaves[i]) : stopsIn(tiles[i - leaves.size()]);
                if (!stops) every = false;
            }
        });
        return every;
    }

    /// The same of one block (a leaf's, or one inside a tile or outside the clay) alone.
    bool blockStops(const Coord& origin) const
    {
        return visitFailing(origin, [](int, int) { return false; });
    }

    /// Calls `visit(offset, direction)` for each cell of the block that fails (its push along
    /// `direction` may go on), while it returns true; returns whether none failed.
    template<typename Visit>
    bool visitFailing(const Coord& origin, Visit&& visit) const
    {
        const BlockCells own = cellsOf(origin);
        bool none = true;
        for (int direction = 0; direction < kFaceDirections; ++direction) {
            if (!(mDirections & directionBit(direction))) continue;
            const BlockCells next = cellsOf(nextBlock(origin, direction));
            for (int offset = 0; offset < kBlockCells; ++offset) {
                if (!(own.at(offset) > mBorder) || isSupport(own, offset)) continue;
                int there = 0;
                const bool inside = faceNeighbourOffset(offset, direction, there);
                if (leadsOn(inside ? own : next, there)) continue;
                none = false;
                if (!visit(offset, direction)) return false;
            }
        }
        return none;
    }

    /// The leaf blocks that fail, in coordinate order; nullopt when a tile fails too (its face
    /// is asked as a whole, not block by block).
    std::optional<std::vector<Coord>> failingBlocks() const
    {
        std::vector<const Leaf*> leaves;
        mTree.getNodes(leaves);
        for (const Tile& tile : tilesWithMatter())
            if (!stopsIn(tile)) return std::nullopt;
        std::vector<char> fails(leaves.size(), 0);
        tbb::parallel_for(std::size_t(0), leaves.size(), [&](std::size_t i) { fails[i] = !stopsIn(*leaves[i]); });
        std::vector<Coord> failing;
        for (std::size_t i = 0; i < leaves.size(); ++i)
            if (fails[i]) failing.push_back(leaves[i]->origin());
        std::sort(failing.begin(), failing.end());
        return failing;
    }

private:
    using Leaf = openvdb::FloatTree::LeafNodeType;
    struct Tile {
        Coord origin;
        int dim;
        float value;
    };

    /// A block's densities and its cells the immobile set holds (nullptr: none).
    struct BlockCells {
        const float* density = nullptr;
        float value = 0.0f; // where no leaf: the tile's or the background's
        const std::int32_t* owner = nullptr;
        float at(int offset) const { return density ? density[offset] : value; }
    };

    /// Every tile denser than the border, active or not: the fields read a block's values
    /// whatever its state.
    std::vector<Tile> tilesWithMatter() const
    {
        std::vector<Tile> tiles;
        forEachTile(mTree, false, [&](float value, const Coord& origin, int dim) {
            if (value > mBorder) tiles.push_back({origin, dim, value});
        });
        return tiles;
    }

    /// The origin of the block next to the one at `origin` along `direction`.
    static Coord nextBlock(const Coord& origin, int direction)
    {
        const Coord s = faceStep(direction);
        return origin.offsetBy(s.x() * int(kBlockDim), s.y() * int(kBlockDim), s.z() * int(kBlockDim));
    }

    BlockCells cellsOf(const Coord& origin) const
    {
        BlockCells cells;
        if (const Leaf* leaf = mTree.probeConstLeaf(origin)) cells.density = leaf->buffer().data();
        else cells.value = mTree.getValue(origin);
        cells.owner = mAttached.block(origin);
        return cells;
    }
    bool isSupport(const BlockCells& cells, int offset) const { return cells.owner && cells.owner[offset] == mImmobile; }
    /// Whether the line of a cell whose next cell along the push is `offset` of `cells` goes on
    /// to a support.
    bool leadsOn(const BlockCells& cells, int offset) const
    {
        return isSupport(cells, offset) || cells.at(offset) > mBorder;
    }

    bool stopsIn(const Leaf& leaf) const { return blockStops(leaf.origin()); }

    bool stopsIn(const Tile& tile) const
    {
        if (!(tile.value > mBorder)) return true; // no field enters it
        for (int direction = 0; direction < kFaceDirections; ++direction)
            if ((mDirections & directionBit(direction)) && !faceLeadsOn(tile, direction)) return false;
        return true;
    }

    /// Whether every cell of the tile's face on the `direction` side, but the immobile set's, has a
    /// support's cell or clay beyond it: block by block along the face.
    bool faceLeadsOn(const Tile& tile, int direction) const
    {
        const int axis = directionAxis(direction);
        const int u = (axis + 1) % 3, v = (axis + 2) % 3;
        Coord block = tile.origin;
        if (isPositiveDirection(direction)) block[axis] += tile.dim - int(kBlockDim);
        const int first = isPositiveDirection(direction) ? int(kBlockMask) : 0; // the face's cells in a block
        for (int i = 0; i < tile.dim; i += int(kBlockDim))
            for (int j = 0; j < tile.dim; j += int(kBlockDim)) {
                Coord own = block;
                own[u] += i;
                own[v] += j;
                const BlockCells next = cellsOf(nextBlock(own, direction));
                if (!next.density && next.value > mBorder) continue; // clay beyond the whole patch
                const std::int32_t* owner = mAttached.block(own);
                for (int a = 0; a < int(kBlockDim); ++a)
                    for (int b = 0; b < int(kBlockDim); ++b) {
                        Coord c(0, 0, 0);
                        c[axis] = first;
                        c[u] = a;
                        c[v] = b;
                        const int offset = blockOffset(c);
                        if (owner && owner[offset] == mImmobile) continue;
                        int there = 0;
                        faceNeighbourOffset(offset, direction, there);
                        if (!leadsOn(next, there)) return false;
                    }
            }
        return true;
    }

    const openvdb::FloatTree& mTree;
    const Attachments& mAttached;
    const int mImmobile;
    const float mBorder;
    const int mDirections;
};

/// What layer 1 keeps of the check between steps (beyond the paper, like the check): which
/// blocks fail it, exact for the clay, tools and supports it last saw, so that a step asks only
/// the blocks where something changed. It knows nothing until a whole check found every push
/// stopped or listed the leaf blocks where some go on (no tile's face failing), and forgets when
/// the directions, the border or the fixed cells change.
class PushStopMemory {
public:
    /// The key a memory holds for: the pushed directions, the border, and the fixed cells (a
    /// grid and its count of active cells: fixing cells only adds some, clearing makes a new grid).
    struct Key {
        int directions = 0;
        float border = 0.0f;
        const void* fixedCells = nullptr;
        openvdb::Index64 fixedCount = 0;
        bool operator==(const Key& o) const
        {
            return directions == o.directions && border == o.border && fixedCells == o.fixedCells
                   && fixedCount == o.fixedCount;
        }
    };

    void forget()
    {
        mKnown = false;
        mFailing.clear();
        mChanged.clear();
    }
    /// Blocks (origins) where the clay's cells or what holds them may have changed since the
    /// last step: the cells the layers changed, and the blocks around where the tools were and are.
    void changed(const Coord& blockOrigin)
    {
        if (mChanged.empty() || mChanged.back() != blockOrigin) mChanged.push_back(blockOrigin);
    }
    bool knows(const Key& key) const { return mKnown && key == mKey; }
    const Key& key() const { return mKey; }

    /// After a whole check: remembered only when every push stopped.
    void rememberWhole(const Key& key, bool everyStops)
    {
        forget();
        mKnown = everyStops;
        mKey = key;
    }
    /// After a whole check that listed the blocks that fail (EveryPushStops::failingBlocks).
    void rememberFailing(const Key& key, const std::vector<Coord>& failing)
    {
        forget();
        mKnown = true;
        mKey = key;
        mFailing.insert(failing.begin(), failing.end());
    }
    /// The blocks that fail, in coordinate order (what a memory that knows holds).
    std::vector<Coord> failingBlocks() const { return {mFailing.begin(), mFailing.end()}; }

    /// The blocks whose answer may differ since the last step: the changed ones and those just
    /// before them along each pushed direction (whose face cells look into them). Empty box: none.
    openvdb::CoordBBox blocksToAsk(std::vector<Coord>& blocks) const
    {
        openvdb::CoordBBox box;
        for (const Coord& b : mChanged) {
            blocks.push_back(b);
            for (int direction = 0; direction < kFaceDirections; ++direction)
                if (mKey.directions & directionBit(direction)) {
                    const Coord s = faceStep(direction);
                    blocks.push_back(b.offsetBy(-s.x() * int(kBlockDim), -s.y() * int(kBlockDim), -s.z() * int(kBlockDim)));
                }
        }
        std::sort(blocks.begin(), blocks.end());
        blocks.erase(std::unique(blocks.begin(), blocks.end()), blocks.end());
        for (const Coord& b : blocks) box.expand(openvdb::CoordBBox::createCube(b, kBlockDim));
        return box;
    }

    /// Asks `check` the blocks again and returns whether every push stops now.
    bool askAgain(const EveryPushStops& check, const std::vector<Coord>& blocks)
    {
        std::vector<char> stops(blocks.size());
        tbb::parallel_for(std::size_t(0), blocks.size(), [&](std::size_t i) { stops[i] = check.blockStops(blocks[i]); });
        for (std::size_t i = 0; i < blocks.size(); ++i) {
            if (stops[i]) mFailing.erase(blocks[i]);
            else mFailing.insert(blocks[i]);
        }
        mChanged.clear();
        return mFailing.empty();
    }

private:
    bool mKnown = false;
    Key mKey;
    std::set<Coord> mFailing;     // the blocks some cell of which has a push that goes on
    std::vector<Coord> mChanged;  // since the last step
};

} // namespace vdbclay::detail::large_scale
