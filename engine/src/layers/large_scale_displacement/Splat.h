// Layer 1 (§3.1.2), the splat: every moved cell gives all its matter, and the cells around its
// destination receive it, each summing its shares in one fixed order with any number of
// threads; then the new densities go into the grid.
#pragma once

#include "core/ClayBlocks.h"
#include "vdbclay/layers/large_scale_displacement/LargeScaleDisplacement.h"

#include <openvdb/openvdb.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>
#include <vector>

namespace vdbclay::detail::large_scale {

using openvdb::Coord;
using openvdb::Index;

/// Splat::Cell along one axis: the fraction of the box [centre - length / 2, centre + length / 2]
/// that falls in each cell (cell i spans [i - 1/2, i + 1/2]). Returns how many cells, from
/// `first` on; a box of length at most 3 meets at most 4 cells.
inline int boxShares(double centre, double length, int& first, std::array<double, 4>& share)
{
    const double lo = centre - 0.5 * length, hi = centre + 0.5 * length;
    first = int(std::floor(lo + 0.5));
    const int last = int(std::floor(hi + 0.5));
    int count = 0;
    for (int i = first; i <= last && count < 4; ++i)
        share[count++] = (std::min(hi, i + 0.5) - std::max(lo, i - 0.5)) / length;
    return count;
}

/// Where the matter of each moved cell of one block goes (§3.1.2).
struct BlockMoves {
    std::uint32_t block = 0;
    BlockBuffer<openvdb::Vec3d> displacement; // valid where `displaced`
    BlockBuffer<openvdb::Vec3f> length;       // Splat::Cell: the box's length per axis
    std::array<bool, kBlockCells> displaced{};      // a cell of matter some tool reached
    std::array<bool, kBlockCells> moved{};          // its matter is splatted
    std::size_t reached = 0, movedCount = 0;
};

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
    /// The copy of a block's densities and its flags, for adding to (nullptr: no copy).
    float* valuesOf(std::uint32_t b) { return mValues.find(b); }
    std::uint8_t* writtenOf(std::uint32_t b) { return mWritten.find(b); }

    /// The blocks copied, in the order they were first written.
    const std::vector<std::uint32_t>& blocks() const { return mValues.blocks(); }
    const float* values(std::uint32_t b) const { return mValues.find(b); }
    const std::uint8_t* written(std::uint32_t b) const { return mWritten.find(b); }

private:
    const ClayBlocks& mBlocks;
    BlockArray<float> mValues{0.0f};
    BlockArray<std::uint8_t> mWritten{0}; // kGave, kReceived
};

/// The indices of the 27 blocks around a block ((i * 3 + j) * 3 + k for the steps i - 1, j - 1,
/// k - 1 along x, y, z) that its matter may land in; kNoBlock for the others.
using NearBlocks = std::array<std::uint32_t, 27>;

/// The copies of the 27 blocks around one block, looked up once each: a splat lands within a
/// cell or two of its source, so nearly every share is added without a block lookup.
class NearCopies {
public:
    NearCopies(ClayBlocks& blocks, NewDensities& densities) : mBlocks(blocks), mDensities(densities) {}
    /// Centres the copies on `block`, whose near blocks are `near` (found beforehand, so that
    /// moving from block to block along a row costs no hash lookup).
    void centre(std::uint32_t block, const NearBlocks& near)
    {
        if (block == mCentre) return;
        mCentre = block;
        mOrigin = mBlocks.block(block).origin;
        mNear = &near;
        mValues.fill(nullptr);
    }
    /// Which of the three blocks along `axis` (0 below the centre block, 1 it, 2 above) holds
    /// coordinate c; outside 0..2 beyond them.
    int nearIndex(int axis, int c) const { return ((c - mOrigin[axis]) >> 3) + 1; }
    /// Whether the cells first[axis] .. first[axis] + count[axis] - 1 all lie in the 27 blocks.
    bool holds(const int* first, const int* count) const
    {
        for (int axis = 0; axis < 3; ++axis)
            if (nearIndex(axis, first[axis]) < 0 || nearIndex(axis, first[axis] + count[axis] - 1) > 2) return false;
        return true;
    }
    /// The copy of near block n ((i * 3 + j) * 3 + k, by nearIndex along x, y, z) and its flags.
    float* copyOf(int n, std::uint8_t*& flags)
    {
        if (!mValues[std::size_t(n)]) load(n);
        flags = mFlags[std::size_t(n)];
        return mValues[std::size_t(n)];
    }

    /// The copy holding `cell` and the cell's offset in it; `flags` receives its flags.
    float* copyAt(const Coord& cell, std::uint8_t*& flags, int& offset)
    {
        offset = blockOffset(cell);
        const int i = ((cell.x() - mOrigin.x()) >> 3) + 1, j = ((cell.y() - mOrigin.y()) >> 3) + 1,
                  k = ((cell.z() - mOrigin.z()) >> 3) + 1;
        if (i < 0 || j < 0 || k < 0 || i > 2 || j > 2 || k > 2) {
            const std::uint32_t b = mBlocks.blockAt(cell);
            flags = mDensities.writtenOf(b);
            return mDensities.valuesOf(b);
        }
        const int n = (i * 3 + j) * 3 + k;
        if (!mValues[std::size_t(n)]) load(n);
        flags = mFlags[std::size_t(n)];
        return mValues[std::size_t(n)];
    }

private:
    void load(int n)
    {
        std::uint32_t b = (*mNear)[std::size_t(n)];
        if (b == kNoBlock) {
            const int i = n / 9, j = (n / 3) % 3, k = n % 3;
            b = mBlocks.at(mOrigin.offsetBy((i - 1) * kBlockDim, (j - 1) * kBlockDim, (k - 1) * kBlockDim));
        }
        mValues[std::size_t(n)] = mDensities.valuesOf(b);
        mFlags[std::size_t(n)] = mDensities.writtenOf(b);
    }

    ClayBlocks& mBlocks;
    NewDensities& mDensities;
    std::uint32_t mCentre = kNoBlock;
    Coord mOrigin;
    const NearBlocks* mNear = nullptr;
    std::array<float*, 27> mValues{};
    std::array<std::uint8_t*, 27> mFlags{};
};

/// Where a block's matter may land: the block's box widened, along each axis, by the lowest
/// and highest reach of its moved cells' boxes (displacement -/+ half the box's length), and a
/// cell more for the rounding of c + d against d. It holds every cell either splat may give
/// matter to: a cell at c gives to the cells from floor(c + d - half) to floor(c + d + half) + 1,
/// and c is within the block.
struct BlockLanding {
    openvdb::Vec3d low{std::numeric_limits<double>::infinity()}, high{-std::numeric_limits<double>::infinity()};

    void add(const openvdb::Vec3d& displacement, const openvdb::Vec3f* length)
    {
        for (int axis = 0; axis < 3; ++axis) {
            const double half = 0.5 * (length ? double((*length)[axis]) : 1.0);
            low[axis] = std::min(low[axis], displacement[axis] - half);
            high[axis] = std::max(high[axis], displacement[axis] + half);
        }
    }
    openvdb::CoordBBox box(const Coord& origin) const
    {
        Coord lo, hi;
        for (int axis = 0; axis < 3; ++axis) {
            lo[axis] = origin[axis] + int(std::floor(low[axis])) - 1;
            hi[axis] = origin[axis] + kBlockMask + int(std::floor(high[axis])) + 2;
        }
        return openvdb::CoordBBox(lo, hi);
    }
    /// The farthest any cell's matter lands along x from the cell.
    int reachX() const { return std::max(-int(std::floor(low[0])), int(std::floor(high[0])) + 1) + 1; }
};

/// The block at `target` (an origin), found from block b at `origin` through the blocks' face
/// links when it is one of the 26 around b (a landing nearly always is): a few array reads
/// instead of a hash lookup.
inline std::uint32_t nearBlock(ClayBlocks& blocks, std::uint32_t b, const Coord& origin, const Coord& target)
{
    const Coord step = target - origin;
    for (int axis = 0; axis < 3; ++axis)
        if (step[axis] < -kBlockDim || step[axis] > kBlockDim) return blocks.at(target);
    for (int axis = 0; axis < 3; ++axis)
        if (step[axis] != 0) b = blocks.neighbourBlock(b, directionAlong(axis, step[axis] > 0));
    return b;
}

/// Where each block's matter may land, and the farthest any lands along x from its cell, in
/// parallel; then every block that may receive is found and given its copy here, so that the
/// splat creates nothing, and noted in `near` (by move). Returns that farthest reach along x.
inline int prepareLandings(const std::vector<BlockMoves>& moves, ClayBlocks& blocks, NewDensities& densities,
                           std::vector<NearBlocks>& near)
{
    NearBlocks none;
    none.fill(kNoBlock);
    near.assign(moves.size(), none);
    std::vector<BlockLanding> landing(moves.size());
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, moves.size()), [&](const auto& range) {
        for (std::size_t i = range.begin(); i != range.end(); ++i) {
            const BlockMoves& m = moves[i];
            if (!m.movedCount) continue;
            for (int offset = 0; offset < kBlockCells; ++offset)
                if (m.moved[offset]) landing[i].add(m.displacement[offset], m.length ? &m.length[offset] : nullptr);
        }
    });
    int reach = 0;
    for (std::size_t i = 0; i < moves.size(); ++i) {
        if (!moves[i].movedCount) continue;
        reach = std::max(reach, landing[i].reachX());
        const std::uint32_t b = moves[i].block;
        const Coord origin = blocks.block(b).origin;
        const openvdb::CoordBBox box = landing[i].box(origin);
        for (int x = blockOrigin(box.min()).x(); x <= box.max().x(); x += kBlockDim)
            for (int y = blockOrigin(box.min()).y(); y <= box.max().y(); y += kBlockDim)
                for (int z = blockOrigin(box.min()).z(); z <= box.max().z(); z += kBlockDim) {
                    const Coord target(x, y, z);
                    const std::uint32_t t = nearBlock(blocks, b, origin, target);
                    densities.copyOf(t);
                    const Coord step = (target - origin) >> 3;
                    if (std::abs(step.x()) <= 1 && std::abs(step.y()) <= 1 && std::abs(step.z()) <= 1)
                        near[i][std::size_t(((step.x() + 1) * 3 + step.y() + 1) * 3 + step.z() + 1)] = t;
                }
    }
    return reach;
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
    float* values;
    std::uint8_t* flags;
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
    GroupSplat(const std::vector<BlockMoves>& moves, const std::vector<NearBlocks>& near, ClayBlocks& blocks,
               NewDensities& densities, std::vector<Share>& aside, long long asideBelow)
        : mMoves(moves), mNearBlocks(near), mBlocks(blocks), mAside(aside), mAsideBelow(asideBelow),
          mNear(blocks, densities)
    {}

    void run(std::size_t begin, std::size_t end)
    {
        for (std::size_t slabBegin = begin; slabBegin < end;) {
            const std::size_t slabEnd = runEnd(slabBegin, end, 0);
            for (int x = 0; x < kBlockDim; ++x)
                for (std::size_t rowBegin = slabBegin; rowBegin < slabEnd;) {
                    const std::size_t rowEnd = runEnd(rowBegin, slabEnd, 1);
                    for (int y = 0; y < kBlockDim; ++y)
                        for (std::size_t i = rowBegin; i < rowEnd; ++i) splatLine(i, x, y);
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
    void splatLine(std::size_t move, int x, int y)
    {
        const BlockMoves& m = mMoves[move];
        if (!m.movedCount) return;
        const float* source = mBlocks.block(m.block).density;
        const Coord origin = mBlocks.block(m.block).origin;
        mNear.centre(m.block, mNearBlocks[move]);
        for (int z = 0; z < kBlockDim; ++z) {
            const int offset = blockOffset(x, y, z);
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
        for (int axis = 0; axis < 3; ++axis)
            count[axis] = boxShares(q[axis], double(length[axis]), first[axis], share[axis]);
        if (mNear.holds(first, count)) return splatBoxNear(matter, share, first, count);
        for (int a = 0; a < count[0]; ++a)
            for (int b = 0; b < count[1]; ++b)
                for (int c = 0; c < count[2]; ++c) {
                    const double w = share[0][a] * share[1][b] * share[2][c];
                    if (w > 0.0) give(matter, Coord(first[0] + a, first[1] + b, first[2] + c), w);
                }
    }

    /// splatBox when every cell the box meets lies in the 27 blocks around the centre block
    /// (nearly always: a box reaches a cell or two from its own): the same shares added in the
    /// same order, with each axis's block and offset in the block worked out once instead of
    /// once per share.
    void splatBoxNear(float matter, const std::array<std::array<double, 4>, 3>& share, const int* first,
                      const int* count)
    {
        int block[3][4], offset[3][4];
        for (int axis = 0; axis < 3; ++axis)
            for (int i = 0; i < count[axis]; ++i) {
                const int c = first[axis] + i;
                block[axis][i] = mNear.nearIndex(axis, c);
                offset[axis][i] = (c & kBlockMask) << (6 - 3 * axis);
            }
        for (int a = 0; a < count[0]; ++a) {
            const bool aside = first[0] + a < mAsideBelow;
            for (int b = 0; b < count[1]; ++b) {
                const double wab = share[0][a] * share[1][b];
                const int blockAB = (block[0][a] * 3 + block[1][b]) * 3, offsetAB = offset[0][a] | offset[1][b];
                for (int c = 0; c < count[2]; ++c) {
                    const double w = wab * share[2][c];
                    if (!(w > 0.0)) continue;
                    std::uint8_t* flags;
                    float* values = mNear.copyOf(blockAB + block[2][c], flags);
                    addShare(values, flags, offsetAB | offset[2][c], float(matter * w), aside);
                }
            }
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
        std::uint8_t* flags;
        int at;
        float* values = mNear.copyAt(n, flags, at);
        addShare(values, flags, at, float(matter * w), n.x() < mAsideBelow);
    }

    void addShare(float* values, std::uint8_t* flags, int at, float amount, bool aside)
    {
        if (aside) {
            mAside.push_back({values, flags, at, amount});
        } else {
            values[at] = values[at] + amount;
            flags[at] |= NewDensities::kReceived;
        }
    }

    const std::vector<BlockMoves>& mMoves;
    const std::vector<NearBlocks>& mNearBlocks; // by move
    ClayBlocks& mBlocks;
    std::vector<Share>& mAside;
    const long long mAsideBelow;
    NearCopies mNear;
};

/// §3.1.2: every moved cell gives all its matter and the cells around its destination receive
/// it. The groups of slabs are splatted side by side; the shares each set aside are added after
/// all groups, group by group. Every cell thus sums its shares in the serial order, with any
/// number of threads.
inline void splatMatter(const std::vector<BlockMoves>& moves, ClayBlocks& blocks, NewDensities& densities)
{
    densities.emptyMovedCells(moves);
    std::vector<NearBlocks> near;
    const int zone = prepareLandings(moves, blocks, densities, near);
    const SplatGroups groups(moves, blocks);
    std::vector<std::vector<Share>> aside(groups.count());
    blocks.seal(); // every block the splat may reach is known: a lookup outside them throws
    tbb::parallel_for(std::size_t(0), groups.count(), [&](std::size_t g) {
        const std::size_t begin = groups.begin(g), end = groups.end(g);
        if (begin == end) return; // no block moved at all
        const int firstX = blocks.block(moves[begin].block).origin.x();
        const long long asideBelow = g == 0 ? std::numeric_limits<long long>::min() : (long long)firstX + zone;
        GroupSplat(moves, near, blocks, densities, aside[g], asideBelow).run(begin, end);
    });
    blocks.unseal();
    for (const std::vector<Share>& shares : aside)
        for (const Share& s : shares) {
            s.values[s.at] = s.values[s.at] + s.amount;
            s.flags[s.at] |= NewDensities::kReceived;
        }
}

/// Into the grid: moved cells that received nothing become empty (inactive, 0), receivers
/// active. Leaves are created serially (tiles and empty space get a leaf where written), then
/// written through their buffers and masks, block by block in parallel. Every cell written is
/// reported to `touched`, when given, in the blocks' order (the same with any thread count), or
/// the written blocks' origins, in that order, when `blocksInstead` finds the cells too many.
inline void writeDensities(openvdb::FloatGrid& density, const ClayBlocks& blocks, const NewDensities& densities,
                           std::vector<Coord>* touched, const BlocksInstead* blocksInstead = nullptr)
{
    const auto written = [](std::uint8_t f) { return f != 0; };
    const std::vector<std::uint32_t>& copied = densities.blocks();
    std::vector<openvdb::FloatTree::LeafNodeType*> leaves(copied.size(), nullptr);
    std::vector<std::size_t> firstTouched(copied.size() + 1, 0); // where each block's cells go in `touched`
    auto acc = density.getAccessor();
    for (std::size_t i = 0; i < copied.size(); ++i) {
        const std::uint8_t* flags = densities.written(copied[i]);
        const std::size_t count = std::size_t(std::count_if(flags, flags + kBlockCells, written));
        firstTouched[i + 1] = firstTouched[i] + count;
        if (count) leaves[i] = acc.touchLeaf(blocks.block(copied[i]).origin);
    }
    if (touched && blocksInstead && blocksInstead->blocks && blocksInstead->tooManyCells
        && blocksInstead->tooManyCells(firstTouched.back())) {
        for (std::size_t i = 0; i < copied.size(); ++i)
            if (leaves[i]) blocksInstead->blocks->push_back(blocks.block(copied[i]).origin);
        touched = nullptr;
    }
    const std::size_t before = touched ? touched->size() : 0;
    if (touched) touched->resize(before + firstTouched.back());
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, copied.size()), [&](const auto& range) {
        for (std::size_t i = range.begin(); i != range.end(); ++i) {
            if (!leaves[i]) continue;
            const std::uint32_t b = copied[i];
            const std::uint8_t* flags = densities.written(b);
            const Coord origin = blocks.block(b).origin;
            float* data = leaves[i]->buffer().data();
            auto mask = leaves[i]->getValueMask();
            const float* values = densities.values(b);
            std::size_t next = before + firstTouched[i];
            for (int offset = 0; offset < kBlockCells; ++offset) {
                if (!flags[offset]) continue;
                const bool received = flags[offset] & NewDensities::kReceived;
                data[offset] = received ? values[offset] : 0.0f;
                mask.set(Index(offset), received);
                if (touched) (*touched)[next++] = origin + blockOffsetCoord(offset);
            }
            leaves[i]->setValueMask(mask);
        }
    });
}

} // namespace vdbclay::detail::large_scale
