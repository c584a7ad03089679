// Flat, array-speed access to the 8^3 blocks of a density grid that a local algorithm visits.
//
// Propagations and splats step from a cell to its neighbours millions of times a step. Through
// ValueAccessors that costs a tree descent at every block border and a hash-free but branchy
// lookup at every call; here a cell is a 64-bit id (block index << 9 | offset in the block) and
// its neighbours are found from the block's cached face neighbours. Blocks are discovered on
// first use, so the cost follows the cells visited, never the size of the clay: a leaf block
// reads the leaf's own buffer (no copy), a block inside a tile or outside the clay reads one
// shared constant block.
#pragma once

#include "core/BlockBufferCache.h"
#include "core/TileWalk.h"
#include "vdbclay/core/Blocks.h"

#include <openvdb/openvdb.h>
#include <tbb/scalable_allocator.h>

#include <array>
#include <cstdint>
#include <cstring>
#include <map>
#include <memory>
#include <stdexcept>
#include <unordered_map>
#include <type_traits>
#include <vector>

namespace vdbclay::detail {

// The block size, the leaf layout and the face directions are vdbclay/core/Blocks.h's.
constexpr std::uint32_t kNoBlock = 0xffffffffu;

using CellId = std::uint64_t;
constexpr CellId kNoCell = ~CellId(0);

inline CellId cellId(std::uint32_t block, int offset) { return (CellId(block) << 9) | CellId(offset); }
inline std::uint32_t blockOf(CellId cell) { return std::uint32_t(cell >> 9); }
inline int offsetOf(CellId cell) { return int(cell & (kBlockCells - 1)); }

struct CoordHash {
    std::size_t operator()(const openvdb::Coord& c) const
    {
        return std::size_t(c.x()) * 73856093u ^ std::size_t(c.y()) * 19349663u ^ std::size_t(c.z()) * 83492791u;
    }
};

/// The blocks of a FloatGrid met so far. Block indices are stable; the grid must not change
/// while the map reads it.
class ClayBlocks {
public:
    struct Block {
        openvdb::Coord origin;
        const float* density = nullptr; ///< 512 values in leaf order
        bool isLeaf = false;            ///< density is a leaf's own buffer
        std::array<std::uint32_t, kFaceDirections> next; ///< face neighbours (kNoBlock: not looked up yet)
    };

    explicit ClayBlocks(const openvdb::FloatGrid& grid) : mAcc(grid.getConstAccessor()) {}

    /// The index of the block with this origin, discovered now if it is new.
    std::uint32_t at(const openvdb::Coord& origin)
    {
        const auto found = mIndex.find(origin);
        if (found != mIndex.end()) return found->second;
        if (mSealed) throw std::logic_error("a walk left the sealed blocks of the clay");
        Block b;
        b.origin = origin;
        b.next.fill(kNoBlock);
        if (const auto* leaf = mAcc.probeConstLeaf(origin)) {
            b.density = leaf->buffer().data();
            b.isLeaf = true;
        } else {
            b.density = constant(mAcc.getValue(origin));
        }
        const std::uint32_t index = std::uint32_t(mBlocks.size());
        mBlocks.push_back(b);
        mIndex.emplace(origin, index);
        return index;
    }
    std::uint32_t blockAt(const openvdb::Coord& cell) { return at(blockOrigin(cell)); }
    CellId idOf(const openvdb::Coord& cell) { return cellId(blockAt(cell), blockOffset(cell)); }

    /// Discovers every block of the grid (its leaves, and the blocks inside its active tiles)
    /// and the blocks next to them, links them, and seals the map: from then on a walk through
    /// the cells of the clay never discovers a block, so threads may walk together (a step out
    /// of the sealed blocks throws std::logic_error). Returns false, sealing nothing, when the
    /// tiles would make more than maxBlocks blocks.
    bool discoverAll(const openvdb::FloatGrid& grid, std::size_t maxBlocks)
    {
        std::size_t count = grid.tree().leafCount();
        std::vector<openvdb::CoordBBox> tiles;
        forEachActiveTile(grid.tree(), [&](float, const openvdb::Coord& origin, int dim) {
            tiles.push_back(openvdb::CoordBBox::createCube(origin, dim));
            count += std::size_t(dim / kBlockDim) * std::size_t(dim / kBlockDim) * std::size_t(dim / kBlockDim);
        });
        if (count > maxBlocks) return false;
        for (auto leaf = grid.tree().cbeginLeaf(); leaf; ++leaf) at(leaf->origin());
        for (const openvdb::CoordBBox& box : tiles)
            for (int x = box.min().x(); x <= box.max().x(); x += kBlockDim)
                for (int y = box.min().y(); y <= box.max().y(); y += kBlockDim)
                    for (int z = box.min().z(); z <= box.max().z(); z += kBlockDim) at(openvdb::Coord(x, y, z));
        const std::size_t clay = mBlocks.size();
        for (std::uint32_t b = 0; b < clay; ++b)
            for (int direction = 0; direction < kFaceDirections; ++direction) link(b, direction);
        mSealed = true;
        return true;
    }

    /// Lets the map discover blocks again (after the walks that needed it sealed).
    void unseal() { mSealed = false; }
    /// Stops the map discovering blocks: threads may then look blocks up together (a block not
    /// discovered yet throws std::logic_error).
    void seal() { mSealed = true; }

    /// The cell one face step away (direction as in faceSteps()).
    CellId neighbour(CellId cell, int direction)
    {
        const CellId n = linkedNeighbour(cell, direction);
        if (n != kNoCell) return n;
        link(blockOf(cell), direction);
        return linkedNeighbour(cell, direction);
    }

    /// The block one face step away (direction as in faceSteps()), discovered and linked now
    /// if it is not yet: with the map sealed, only blocks discoverAll linked may be asked.
    std::uint32_t neighbourBlock(std::uint32_t b, int direction)
    {
        link(b, direction);
        return mBlocks[b].next[direction];
    }

    /// The cell one face step away, or kNoCell when it lies in a block not linked to this one
    /// yet. It never discovers a block, so threads may call it together while nothing else
    /// changes the map. A cell a propagation settled has all its neighbours linked.
    CellId linkedNeighbour(CellId cell, int direction) const
    {
        int there = 0;
        if (faceNeighbourOffset(offsetOf(cell), direction, there)) return cellId(blockOf(cell), there);
        const std::uint32_t n = mBlocks[blockOf(cell)].next[direction];
        return n == kNoBlock ? kNoCell : cellId(n, there);
    }

    float density(CellId cell) const { return mBlocks[blockOf(cell)].density[offsetOf(cell)]; }
    openvdb::Coord coord(CellId cell) const { return mBlocks[blockOf(cell)].origin + blockOffsetCoord(offsetOf(cell)); }
    const Block& block(std::uint32_t b) const { return mBlocks[b]; }
    std::size_t size() const { return mBlocks.size(); }

private:
    void link(std::uint32_t b, int direction)
    {
        if (mBlocks[b].next[direction] != kNoBlock) return;
        const openvdb::Coord& s = faceSteps()[direction];
        const std::uint32_t next =
            at(mBlocks[b].origin + openvdb::Coord(s.x() * kBlockDim, s.y() * kBlockDim, s.z() * kBlockDim));
        mBlocks[b].next[direction] = next;
    }

    const float* constant(float value)
    {
        std::uint32_t bits;
        std::memcpy(&bits, &value, sizeof bits);
        auto& block = mConstants[bits];
        if (!block) {
            block = std::make_unique<float[]>(kBlockCells);
            std::fill(block.get(), block.get() + kBlockCells, value);
        }
        return block.get();
    }

    openvdb::FloatGrid::ConstAccessor mAcc;
    std::vector<Block> mBlocks;
    std::unordered_map<openvdb::Coord, std::uint32_t, CoordHash> mIndex;
    std::map<std::uint32_t, std::unique_ptr<float[]>> mConstants; // tile value (bits) -> its block
    bool mSealed = false;
};

/// The 512 values of one block, from TBB's scalable allocator, which keeps small freed blocks
/// for the next step instead of handing them back to the system; larger ones (a Vec3d a cell)
/// go to the block buffer cache (BlockBufferCache.h), so that a step that fills hundreds of
/// megabytes of scratch (layer 1 at 256^3) does not fault in fresh zeroed pages every time.
template<typename T>
struct BlockFree {
    static constexpr std::size_t kBytes = sizeof(T) * kBlockCells;
    void operator()(T* p) const
    {
        if (kBytes >= BlockBufferCache::kCachedFrom && BlockBufferCache::shared().keep(p, kBytes)) return;
        scalable_free(p);
    }
};
template<typename T>
using BlockBuffer = std::unique_ptr<T[], BlockFree<T>>;

/// A block's buffer, its values not set.
template<typename T>
BlockBuffer<T> makeBlockBuffer()
{
    static_assert(std::is_trivially_destructible_v<T> && std::is_trivially_copyable_v<T>);
    constexpr std::size_t bytes = BlockFree<T>::kBytes;
    void* p = bytes >= BlockBufferCache::kCachedFrom ? BlockBufferCache::shared().take(bytes) : nullptr;
    if (!p) p = scalable_malloc(bytes);
    if (!p) throw std::bad_alloc();
    return BlockBuffer<T>(static_cast<T*>(p));
}

/// A value per cell for the blocks that have been given one, `fill` elsewhere. Each block's 512
/// values are allocated on first write and never move.
template<typename T>
class BlockArray {
public:
    explicit BlockArray(T fill) : mFill(fill) {}

    const T* find(std::uint32_t block) const
    {
        return block < mSlots.size() && mSlots[block] ? mSlots[block].get() : nullptr;
    }
    T* find(std::uint32_t block) { return block < mSlots.size() && mSlots[block] ? mSlots[block].get() : nullptr; }
    T* touch(std::uint32_t block)
    {
        if (block >= mSlots.size()) mSlots.resize(std::size_t(block) + 1);
        if (!mSlots[block]) {
            mSlots[block] = makeBlockBuffer<T>();
            std::fill(mSlots[block].get(), mSlots[block].get() + kBlockCells, mFill);
            mTouched.push_back(block);
        }
        return mSlots[block].get();
    }
    T value(CellId cell) const
    {
        const T* values = find(blockOf(cell));
        return values ? values[offsetOf(cell)] : mFill;
    }
    T& operator[](CellId cell) { return touch(blockOf(cell))[offsetOf(cell)]; }
    /// The blocks given values, in the order they were first written.
    const std::vector<std::uint32_t>& blocks() const { return mTouched; }
    T fill() const { return mFill; }

private:
    T mFill;
    std::vector<BlockBuffer<T>> mSlots;
    std::vector<std::uint32_t> mTouched;
};

} // namespace vdbclay::detail
