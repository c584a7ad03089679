// Which cells' matter a push cannot move towards a support: the line of clay from the cell, one
// face step at a time along an axis, reaches a support (a fixed cell or a cell a static tool
// holds) before it leaves the clay.
//
// Clay is incompressible: matter pushed towards a support through clay that rests on it has
// nowhere to go but around the tool, so the push moves it only across that axis. Under the
// paper's k-rule alone a finger pressed into a slab on a table moves every cell of the slab down
// by a share of the finger's motion and squashes the slab against the table (the dry press's
// rim then held 0.01 of the dent's volume); with the pushes stopped, the cells the finger holds
// are emptied outwards by mass conservation and rise beside it as a rim.
//
// Computed per direction with one sweep along each line of blocks: a block's bits follow from
// those of its neighbour one block further along the direction, so the blocks of a line are
// visited from its far end; lines are independent and run in parallel.
#pragma once

#include "core/ClayBlocks.h"
#include "vdbclay/core/Blocks.h"
#include "vdbclay/tools/MovingTool.h"

#include <openvdb/openvdb.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <cstdint>
#include <vector>

namespace vdbclay::detail {

/// The directions a push can take (a mask of directionBit): for a translating tool the sign of
/// its motion along each axis it moves along, for any other tool all six. A displacement's
/// component along a direction outside the mask is left as it is.
inline int pushedDirections(const std::vector<MovingToolField>& tools)
{
    int mask = 0;
    for (const MovingToolField& tool : tools) {
        if (!tool.translation) return kAllDirections;
        const openvdb::Vec3d motion = tool.translation->to - tool.translation->from;
        for (int axis = 0; axis < 3; ++axis)
            if (motion[axis] != 0.0) mask |= directionBit(directionAlong(axis, motion[axis] > 0.0));
    }
    return mask;
}

class SupportLines {
public:
    /// `toSupports`: the immobile set's pseudo-distances (0 on the supports' own cells).
    SupportLines(const ClayBlocks& blocks, const BlockArray<float>& toSupports, float border, int directions)
        : mDirections(directions)
    {
        for (int direction = 0; direction < kFaceDirections; ++direction)
            if (directions & directionBit(direction)) sweep(blocks, toSupports, border, direction);
    }

    /// Whether the cell's line of clay along `direction` reaches a support; false for a
    /// direction outside the mask.
    bool reaches(std::uint32_t block, int offset, int direction) const
    {
        // A block discovered after the sweep (none is, while the displacements are computed)
        // has no line of its own: false.
        if (!(mDirections & directionBit(direction)) || block >= mBits[direction].size()) return false;
        return bit(mBits[direction][block], offset);
    }

    /// Zeroes each component of `delta` that pushes the cell's matter towards a support its
    /// line reaches.
    void stopPushes(openvdb::Vec3d& delta, std::uint32_t block, int offset) const
    {
        for (int axis = 0; axis < 3; ++axis)
            if (delta[axis] != 0.0 && reaches(block, offset, directionAlong(axis, delta[axis] > 0.0))) delta[axis] = 0.0;
    }

private:
    using Bits = std::array<std::uint64_t, kBlockCells / 64>;

    static bool bit(const Bits& bits, int offset) { return (bits[std::size_t(offset >> 6)] >> (offset & 63)) & 1u; }
    static void set(Bits& bits, int offset) { bits[std::size_t(offset >> 6)] |= std::uint64_t(1) << (offset & 63); }

    /// The blocks grouped in lines along the direction's axis, each line ordered from its far
    /// end (the block furthest along the direction) back.
    static std::vector<std::vector<std::uint32_t>> linesOfBlocks(const ClayBlocks& blocks, int direction)
    {
        const int axis = directionAxis(direction);
        const bool positive = isPositiveDirection(direction);
        std::vector<std::uint32_t> order(blocks.size());
        for (std::uint32_t b = 0; b < order.size(); ++b) order[b] = b;
        const auto across = [axis](openvdb::Coord c) {
            c[axis] = 0;
            return c;
        };
        std::sort(order.begin(), order.end(), [&](std::uint32_t a, std::uint32_t b) {
            const openvdb::Coord &oa = blocks.block(a).origin, &ob = blocks.block(b).origin;
            const openvdb::Coord ca = across(oa), cb = across(ob);
            if (ca != cb) return ca < cb;
            return positive ? oa[axis] > ob[axis] : oa[axis] < ob[axis];
        });
        std::vector<std::vector<std::uint32_t>> lines;
        for (std::size_t i = 0; i < order.size(); ++i) {
            if (i == 0 || across(blocks.block(order[i]).origin) != across(blocks.block(order[i - 1]).origin))
                lines.emplace_back();
            lines.back().push_back(order[i]);
        }
        return lines;
    }

    void sweep(const ClayBlocks& blocks, const BlockArray<float>& toSupports, float border, int direction)
    {
        std::vector<Bits> bits(blocks.size(), Bits{});
        const std::vector<std::vector<std::uint32_t>> lines = linesOfBlocks(blocks, direction);
        const int axis = directionAxis(direction);
        const int step = isPositiveDirection(direction) ? 1 : -1;
        tbb::parallel_for(tbb::blocked_range<std::size_t>(0, lines.size()), [&](const auto& range) {
            for (std::size_t l = range.begin(); l != range.end(); ++l) {
                const std::vector<std::uint32_t>& line = lines[l];
                for (std::size_t i = 0; i < line.size(); ++i) {
                    // The block before it in the line is its neighbour only if they touch.
                    const bool touches = i > 0 && blocks.block(line[i - 1]).origin[axis]
                                                      == blocks.block(line[i]).origin[axis] + step * int(kBlockDim);
                    sweepBlock(blocks, toSupports, border, line[i], touches ? &bits[line[i - 1]] : nullptr,
                               touches ? line[i - 1] : kNoBlock, axis, step, bits[line[i]]);
                }
            }
        });
        mBits[direction] = std::move(bits);
    }

    /// One block's bits, from the cells of the block itself and the bits of the one after it
    /// along the direction (`after`, nullptr where the line of blocks stops).
    static void sweepBlock(const ClayBlocks& blocks, const BlockArray<float>& toSupports, float border, std::uint32_t b,
                           const Bits* after, std::uint32_t afterBlock, int axis, int step, Bits& out)
    {
        const float* density = blocks.block(b).density;
        const float* support = toSupports.find(b);
        const float* afterDensity = after ? blocks.block(afterBlock).density : nullptr;
        const float* afterSupport = after ? toSupports.find(afterBlock) : nullptr;
        const int first = step > 0 ? int(kBlockDim) - 1 : 0; // the cell nearest the next block
        for (int i = 0; i < int(kBlockDim); ++i)
            for (int j = 0; j < int(kBlockDim); ++j) {
                openvdb::Coord c(i, j, 0);
                // (i, j) run over the two axes across the line; the third is the line's own.
                if (axis == 0) c = openvdb::Coord(first, i, j);
                if (axis == 1) c = openvdb::Coord(i, first, j);
                if (axis == 2) c = openvdb::Coord(i, j, first);
                bool reaching = false;
                if (after) {
                    openvdb::Coord entry = c;
                    entry[axis] = step > 0 ? 0 : int(kBlockDim) - 1;
                    const int e = blockOffset(entry);
                    reaching = (afterSupport && afterSupport[e] == 0.0f) || (afterDensity[e] >= border && bit(*after, e));
                }
                for (int t = 0; t < int(kBlockDim); ++t, c[axis] -= step) {
                    const int at = blockOffset(c);
                    if (reaching) set(out, at);
                    reaching = (support && support[at] == 0.0f) || (density[at] >= border && reaching);
                }
            }
    }

    int mDirections;
    std::array<std::vector<Bits>, kFaceDirections> mBits;
};

} // namespace vdbclay::detail
