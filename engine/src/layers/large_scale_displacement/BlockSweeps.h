// Layer 1 (§3.1), the pseudo-distance field of one source under the paper's rule (no reach),
// computed block by block instead of cell by cell.
//
// The field is the least solution of d(n) = min over the neighbours m of d(m) + 1 / density(n),
// with d = 0 on the source's cells, through the clay cells no source holds. Every step adds a
// positive float, so that solution is unique, in float arithmetic too: any order of relaxation
// that stops when no value can be lowered gives Dijkstra's distances bit for bit (each value is
// the float sum along one path, and no path's sum is lower). So a block is relaxed as a whole,
// by forward and backward passes along each axis (Rosenfeld & Pfaltz) over its 512 cells in
// cache, repeated until a round lowers nothing; then its face cells lower their neighbours in
// the six blocks around it, which are queued by the lowest value they received (blocks in
// roughly Dijkstra's order, so that few are relaxed twice).
#pragma once

#include "layers/large_scale_displacement/Propagation.h"

#include <array>
#include <cstdint>
#include <cstring>
#include <queue>
#include <utility>
#include <vector>

namespace vdbclay::detail::large_scale {

class BlockSweeps {
public:
    BlockSweeps(int source, int sourceCount, Owners& ownerOf, ClayBlocks& blocks, float border)
        : mSource(source), mOwnerOf(ownerOf), mBlocks(blocks), mBorder(border)
    {
        mField.toSource.assign(std::size_t(sourceCount), double(kFar));
    }

    /// The field from the source's cells. The distances at which it meets the other sources
    /// are left to meetSources(), once all fields are known.
    Propagation run(const std::vector<Coord>& seeds)
    {
        for (const Coord& s : seeds) {
            const CellId c = mBlocks.idOf(s);
            mField.distance.touch(blockOf(c))[offsetOf(c)] = 0.0f;
            queue(blockOf(c), 0.0f);
        }
        while (!mQueue.empty()) {
            const std::uint32_t b = mQueue.top().second;
            mQueue.pop();
            if (!mQueued[b]) continue; // queued again at a lower value, and done then
            mQueued[b] = 0;
            relax(b);
            lowerNeighbours(b);
        }
        return std::move(mField);
    }

private:
    /// 1 / density where the propagation may enter a cell (clay no source holds); infinity
    /// elsewhere, so that a step into it never lowers anything.
    void stepCosts(std::uint32_t b)
    {
        const float* density = mBlocks.block(b).density;
        const std::int32_t* attached = mOwnerOf.attachedOf(b);
        for (int i = 0; i < kBlockCells; ++i) {
            const bool open = density[i] > mBorder && (!attached || attached[i] == Attachments::kNone);
            mCost[std::size_t(i)] = open ? 1.0f / density[i] : kFar;
        }
    }

    /// Four lanes of floats (GCC and Clang vector extensions): the passes along x and y lower
    /// four cells of a row at once, with the same float sums and comparisons as one at a time.
    using Lanes = float __attribute__((vector_size(16)));
    using LaneMask = std::int32_t __attribute__((vector_size(16)));
    static constexpr int kLanes = 4;

    /// Cells at..at+3 lowered from the cells at from..from+3; `lowered` keeps which lanes went down.
    void lowerLanes(float* d, int at, int from, LaneMask& lowered) const
    {
        Lanes here, before, cost;
        std::memcpy(&here, d + at, sizeof here);
        std::memcpy(&before, d + from, sizeof before);
        std::memcpy(&cost, mCost.data() + at, sizeof cost);
        const Lanes candidate = before + cost;
        const LaneMask lower = candidate < here;
        lowered |= lower;
        const Lanes next = lower ? candidate : here;
        std::memcpy(d + at, &next, sizeof next);
    }
    static bool any(const LaneMask& m) { return (m[0] | m[1] | m[2] | m[3]) != 0; }

    /// One pass along an axis, in one direction: each cell lowered from the cell before it.
    /// The cells of a block are x-major (blockOffset): a plane of equal x is 64 consecutive
    /// offsets and a row of equal (x, y) 8, so the passes along x and y run over whole rows in
    /// lanes. Each returns whether a value went down.
    bool passX(float* d, bool forward) const
    {
        LaneMask lowered{};
        for (int step = 1; step < kBlockDim; ++step) {
            const int x = forward ? step : kBlockMask - step, from = forward ? x - 1 : x + 1;
            for (int yz = 0; yz < kBlockDim * kBlockDim; yz += kLanes) lowerLanes(d, x * 64 + yz, from * 64 + yz, lowered);
        }
        return any(lowered);
    }
    bool passY(float* d, bool forward) const
    {
        LaneMask lowered{};
        for (int x = 0; x < kBlockDim; ++x)
            for (int step = 1; step < kBlockDim; ++step) {
                const int y = forward ? step : kBlockMask - step, from = forward ? y - 1 : y + 1;
                for (int z = 0; z < kBlockDim; z += kLanes) lowerLanes(d, x * 64 + y * 8 + z, x * 64 + from * 8 + z, lowered);
            }
        return any(lowered);
    }
    /// Along z a row's cells depend on each other: one at a time.
    bool passZ(float* d, bool forward) const
    {
        bool lowered = false;
        for (int row = 0; row < kBlockDim * kBlockDim; ++row)
            for (int step = 1; step < kBlockDim; ++step) {
                const int at = row * 8 + (forward ? step : kBlockMask - step), from = at + (forward ? -1 : 1);
                const float candidate = d[from] + mCost[std::size_t(at)];
                const bool lower = candidate < d[at];
                lowered |= lower;
                d[at] = lower ? candidate : d[at];
            }
        return lowered;
    }
    bool passAlong(float* d, int axis) const
    {
        const auto pass = axis == 0 ? &BlockSweeps::passX : axis == 1 ? &BlockSweeps::passY : &BlockSweeps::passZ;
        const bool forward = (this->*pass)(d, true);
        return (this->*pass)(d, false) || forward;
    }

    /// The block relaxed until no value in it can be lowered from within. A forward and a
    /// backward pass along an axis leave every row along it with its exact 1-D distances, so
    /// the axes are swept in turn until the two after the last one that lowered anything
    /// lower nothing either.
    void relax(std::uint32_t b)
    {
        stepCosts(b);
        float* d = mField.distance.find(b);
        for (int axis = 2, quiet = 0; quiet < 3; axis = (axis + 2) % 3)
            quiet = passAlong(d, axis) ? 1 : quiet + 1;
    }

    /// The block's face cells lower the cells beyond them, in the six blocks around.
    void lowerNeighbours(std::uint32_t b)
    {
        const float* d = mField.distance.find(b);
        for (int dir = 0; dir < kFaceDirections; ++dir) {
            const std::uint32_t nb = mBlocks.neighbourBlock(b, dir);
            const float* density = mBlocks.block(nb).density;
            const std::int32_t* attached = mOwnerOf.attachedOf(nb);
            const int axis = directionAxis(dir), shift = 6 - 3 * axis;
            const bool up = isPositiveDirection(dir);
            float* nd = nullptr;
            float lowest = kFar;
            for (int f = 0; f < kBlockDim * kBlockDim; ++f) {
                const int from = faceCell(axis, f) | ((up ? kBlockMask : 0) << shift);
                const int to = faceCell(axis, f) | ((up ? 0 : kBlockMask) << shift);
                if (!(d[from] < kFar) || !(density[to] > mBorder)) continue;
                if (attached && attached[to] != Attachments::kNone) continue; // a source's cell
                const float candidate = d[from] + 1.0f / density[to];
                if (!nd) nd = mField.distance.find(nb);
                if (nd && !(candidate < nd[to])) continue;
                if (!nd) nd = mField.distance.touch(nb);
                nd[to] = candidate;
                lowest = std::min(lowest, candidate);
            }
            if (lowest < kFar) queue(nb, lowest);
        }
    }

    /// The offset of face cell f (the two other axes' coordinates, in leaf order) on the
    /// plane 0 of `axis`.
    static int faceCell(int axis, int f)
    {
        const int hi = f >> 3, lo = f & kBlockMask;
        return axis == 0 ? blockOffset(0, hi, lo) : axis == 1 ? blockOffset(hi, 0, lo) : blockOffset(hi, lo, 0);
    }

    void queue(std::uint32_t b, float key)
    {
        if (b >= mQueued.size()) mQueued.resize(std::max<std::size_t>(mBlocks.size(), std::size_t(b) + 1), 0);
        mQueued[b] = 1;
        mQueue.emplace(key, b);
    }

    const int mSource;
    Owners& mOwnerOf;
    ClayBlocks& mBlocks;
    const float mBorder;
    Propagation mField;
    std::array<float, kBlockCells> mCost;
    std::vector<char> mQueued; // by block: waiting in the queue
    using Entry = std::pair<float, std::uint32_t>;
    std::priority_queue<Entry, std::vector<Entry>, std::greater<Entry>> mQueue;
};

/// The distance at which each field meets each other source (d_ij, §3.1.1): the lowest
/// d(m) + 1 / density(o) over a cell o of the other source and a neighbour m that the field
/// reached, which is what a propagation records when it steps into o.
inline void meetSources(std::vector<Propagation>& fields, const std::vector<std::vector<Coord>>& cellsOf,
                        ClayBlocks& blocks)
{
    for (std::size_t t = 0; t < cellsOf.size(); ++t)
        for (const Coord& o : cellsOf[t]) {
            const CellId cell = blocks.idOf(o);
            const float step = 1.0f / blocks.density(cell);
            for (int dir = 0; dir < kFaceDirections; ++dir) {
                const CellId m = blocks.neighbour(cell, dir);
                for (std::size_t s = 0; s < fields.size(); ++s) {
                    const float dm = s == t ? kFar : fields[s].distance.value(m);
                    if (dm < kFar) fields[s].toSource[t] = std::min(fields[s].toSource[t], double(dm + step));
                }
            }
        }
}

} // namespace vdbclay::detail::large_scale
