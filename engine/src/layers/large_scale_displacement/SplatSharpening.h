// The sharpening of the splat (Sharpening.h) on the splat's copies of the blocks it wrote: two
// passes over their written cells, each block in parallel, each cell reading only the first
// pass's results of its neighbours, so that the result is the same with any number of threads.
#pragma once

#include "layers/large_scale_displacement/Sharpening.h"
#include "layers/large_scale_displacement/Splat.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <cstdint>
#include <utility>
#include <vector>

namespace vdbclay::detail::large_scale {

class SplatSharpening {
public:
    /// tools: the moving tools' and the supports' densities; their cells take no part (the
    /// tools push matter out of them, and it must not be drawn back).
    SplatSharpening(const std::vector<BlockMoves>& moves, ClayBlocks& blocks, NewDensities& densities,
                    std::vector<const openvdb::FloatGrid*> tools)
        : mTools(std::move(tools))
    {
        const std::vector<std::uint32_t>& copied = densities.blocks();
        std::vector<int> copyOf(blocks.size(), -1);
        for (std::size_t i = 0; i < copied.size(); ++i) copyOf[copied[i]] = int(i);
        mCopies.resize(copied.size());
        mOrigins.resize(copied.size());
        for (std::size_t i = 0; i < copied.size(); ++i) {
            Copy& c = mCopies[i];
            c.block = copied[i];
            c.now = densities.valuesOf(copied[i]);
            c.flags = densities.writtenOf(copied[i]);
            c.before = blocks.block(copied[i]).density;
            mOrigins[i] = blocks.block(copied[i]).origin;
        }
        for (const BlockMoves& m : moves)
            if (m.displacement && copyOf[m.block] >= 0) mCopies[std::size_t(copyOf[m.block])].moves = &m;
        // Face neighbours found here, serially: a lookup may discover a block. A block beyond
        // the copies was not written, and its cells are nobody's written neighbour.
        for (Copy& c : mCopies)
            for (int d = 0; d < kFaceDirections; ++d) {
                const std::uint32_t nb = blocks.neighbourBlock(c.block, d);
                c.next[std::size_t(d)] = nb < copyOf.size() ? copyOf[nb] : -1;
            }
    }

    void run()
    {
        // Only the blocks that are not level get working arrays: under the paper's rule the splat
        // writes every block of the clay, and most lie inside it.
        findLevelBlocks();
        std::size_t slots = 0;
        for (Copy& c : mCopies) c.slot = c.level ? -1 : int(slots++);
        const std::size_t cells = slots * kBlockCells;
        mCovered.assign(mCopies.size() * kBlockCells, 0);
        tbb::parallel_for(std::size_t(0), mCopies.size(), [&](std::size_t i) { findCovered(i); });
        mRaise.assign(cells, 0.0);
        mLower.assign(cells, 0.0);
        std::vector<float> sharpened(cells, 0.0f);
        std::vector<std::uint8_t> crossed(cells, 0); // a flux may cross a face of the cell
        tbb::parallel_for(std::size_t(0), mCopies.size(), [&](std::size_t i) {
            if (mCopies[i].level) return;
            SharpeningStencil s;
            for (int offset = 0; offset < kBlockCells; ++offset) {
                const std::size_t at = std::size_t(mCopies[i].slot) * kBlockCells + std::size_t(offset);
                if (!load(i, offset, false, s)) continue;
                crossed[at] = 1;
                sharpeningLimits(s, mRaise[at], mLower[at]);
            }
        });
        tbb::parallel_for(std::size_t(0), mCopies.size(), [&](std::size_t i) {
            if (mCopies[i].level) return;
            SharpeningStencil s;
            for (int offset = 0; offset < kBlockCells; ++offset) {
                const std::size_t at = std::size_t(mCopies[i].slot) * kBlockCells + std::size_t(offset);
                sharpened[at] = crossed[at] && load(i, offset, true, s) ? sharpenedDensity(s, mRaise[at], mLower[at])
                                                                        : mCopies[i].now[offset];
            }
        });
        for (const Copy& c : mCopies)
            if (!c.level) store(c, &sharpened[std::size_t(c.slot) * kBlockCells]);
    }

private:
    /// A block the splat wrote: its new densities and flags (the splat's copy), its densities
    /// before, its moves (nullptr: no cell displaced) and its face neighbours among the copies.
    struct Copy {
        std::uint32_t block = 0;
        float* now = nullptr;
        std::uint8_t* flags = nullptr;
        const float* before = nullptr;
        const BlockMoves* moves = nullptr;
        std::array<int, kFaceDirections> next{};
        float lowest = 0.0f, highest = 0.0f; // of its new densities
        bool level = false; // every face of its cells is level: the pass leaves it as it is
        int slot = -1;      // its place in the working arrays, if not level
    };

    /// The blocks whose densities and their face neighbours' lie within kLevelDifference of each
    /// other: under the paper's rule the splat writes every block of the clay, and inside it they
    /// differ by float rounding and the boxes' stretch. Their cells' faces are all level.
    void findLevelBlocks()
    {
        tbb::parallel_for(std::size_t(0), mCopies.size(), [&](std::size_t i) {
            Copy& c = mCopies[i];
            const auto [low, high] = std::minmax_element(c.now, c.now + kBlockCells);
            c.lowest = *low;
            c.highest = *high;
        });
        tbb::parallel_for(std::size_t(0), mCopies.size(), [&](std::size_t i) {
            Copy& c = mCopies[i];
            float lowest = c.lowest, highest = c.highest;
            for (const int next : c.next)
                if (next >= 0) {
                    lowest = std::min(lowest, mCopies[std::size_t(next)].lowest);
                    highest = std::max(highest, mCopies[std::size_t(next)].highest);
                }
            c.level = double(highest) - double(lowest) <= kLevelDifference;
        });
    }

    /// Cell `offset` of copy i and its written neighbours into s; false when the splat did not
    /// write it, or when every face to a written neighbour is level (kLevelDifference): no flux
    /// crosses them then, and its density stays. withLimits: the neighbours' limiter fractions too.
    bool load(std::size_t i, int offset, bool withLimits, SharpeningStencil& s) const
    {
        const Copy& c = mCopies[i];
        if (!takesPart(c, offset)) return false;
        s.now = c.now[offset];
        std::array<const Copy*, kFaceDirections> copies;
        std::array<int, kFaceDirections> at;
        bool level = true;
        for (int d = 0; d < kFaceDirections; ++d) {
            at[std::size_t(d)] = neighbour(c, offset, d, copies[std::size_t(d)]);
            const Copy* nc = copies[std::size_t(d)];
            SharpeningFace& n = s.face[std::size_t(d)];
            n.written = nc && takesPart(*nc, at[std::size_t(d)]);
            if (!n.written) continue;
            n.now = nc->now[at[std::size_t(d)]];
            level = level && levelFace(s, d);
        }
        if (level) return false;
        s.before = c.before[offset];
        s.displaced = displaced(c, offset);
        for (int axis = 0; axis < 3; ++axis) s.displacement[axis] = along(c, offset, axis);
        for (int d = 0; d < kFaceDirections; ++d) {
            SharpeningFace& n = s.face[std::size_t(d)];
            if (!n.written) continue;
            const Copy& nc = *copies[std::size_t(d)];
            const int k = at[std::size_t(d)];
            n.before = nc.before[k];
            n.displaced = displaced(nc, k);
            n.along = along(nc, k, directionAxis(d));
            if (withLimits) { // a level block's cells take no flux: their fractions are 0
                const std::size_t cell = std::size_t(nc.slot) * kBlockCells + std::size_t(k);
                n.raise = nc.level ? 0.0 : mRaise[cell];
                n.lower = nc.level ? 0.0 : mLower[cell];
            }
        }
        return true;
    }

    /// The face neighbour of cell `offset` of c along direction d: its offset, and its copy in
    /// nc (nullptr: not a copy).
    int neighbour(const Copy& c, int offset, int d, const Copy*& nc) const
    {
        int there = 0;
        if (faceNeighbourOffset(offset, d, there)) {
            nc = &c;
        } else {
            const int next = c.next[std::size_t(d)];
            nc = next < 0 ? nullptr : &mCopies[std::size_t(next)];
        }
        return there;
    }
    /// Whether the splat wrote the cell and no tool covers it.
    bool takesPart(const Copy& c, int offset) const
    {
        return c.flags[offset] && !mCovered[std::size_t(&c - mCopies.data()) * kBlockCells + std::size_t(offset)];
    }
    /// The cells of copy i under some tool (density > 0): one probe per tool.
    void findCovered(std::size_t i)
    {
        std::uint8_t* covered = &mCovered[i * kBlockCells];
        const openvdb::Coord origin = mOrigins[i];
        for (const openvdb::FloatGrid* tool : mTools) {
            if (const auto* leaf = tool->tree().probeConstLeaf(origin)) {
                const float* values = leaf->buffer().data();
                for (int offset = 0; offset < kBlockCells; ++offset) covered[offset] |= values[offset] > 0.0f;
            } else if (tool->tree().getValue(origin) > 0.0f) { // a tile, or outside the tool
                std::fill(covered, covered + kBlockCells, std::uint8_t(1));
            }
        }
    }

    /// Whether the cell's matter moved: it gave it all to the splat.
    static bool displaced(const Copy& c, int offset)
    {
        return c.moves && (c.flags[offset] & NewDensities::kGave);
    }
    /// A cell's displacement along `axis`, 0 if its matter did not move.
    static double along(const Copy& c, int offset, int axis)
    {
        return displaced(c, offset) ? c.moves->displacement[offset][axis] : 0.0;
    }

    /// The sharpened densities into the copy: a written cell left with matter received some,
    /// one left with none is emptied.
    static void store(const Copy& c, const float* sharpened)
    {
        for (int offset = 0; offset < kBlockCells; ++offset) {
            if (!c.flags[offset]) continue;
            c.now[offset] = sharpened[offset];
            c.flags[offset] = sharpened[offset] > 0.0f ? std::uint8_t(c.flags[offset] | NewDensities::kReceived)
                                                       : NewDensities::kGave;
        }
    }

    std::vector<const openvdb::FloatGrid*> mTools;
    std::vector<Copy> mCopies;
    std::vector<openvdb::Coord> mOrigins;        // by copy: its block's origin
    std::vector<double> mRaise, mLower;          // by slot and cell: Zalesak's fractions
    std::vector<std::uint8_t> mCovered;          // by copy and cell: under a tool
};

} // namespace vdbclay::detail::large_scale
