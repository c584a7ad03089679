// Layer 1 (§3.1), which source holds each clay cell: the cells a moving tool covers and
// those touching it, and (the immobile set) the fixed cells and those a support covers or
// touches. The propagations stop at the cells another source holds.
#pragma once

#include "core/ClayBlocks.h"

#include <openvdb/openvdb.h>

#include <bitset>
#include <cstdint>
#include <optional>
#include <unordered_map>
#include <utility>
#include <vector>

namespace vdbclay::detail::large_scale {

using openvdb::Coord;

/// Cells of 8^3 blocks as bits (leaf order), by block origin.
using BlockMask = std::bitset<kBlockCells>;
using BlockMasks = std::unordered_map<Coord, BlockMask, CoordHash>;

/// The cells of a block on each of its six faces.
struct FacePlanes {
    BlockMask lowX, highX, lowY, highY, lowZ, highZ;
};

inline const FacePlanes& facePlanes()
{
    static const FacePlanes planes = [] {
        FacePlanes p;
        for (int i = 0; i < kBlockCells; ++i) {
            const Coord c = blockOffsetCoord(i);
            p.lowX[i] = c.x() == 0, p.highX[i] = c.x() == kBlockMask;
            p.lowY[i] = c.y() == 0, p.highY[i] = c.y() == kBlockMask;
            p.lowZ[i] = c.z() == 0, p.highZ[i] = c.z() == kBlockMask;
        }
        return p;
    }();
    return planes;
}

/// The cells of `masks` and their six face neighbours. Offsets are x-major (blockOffset):
/// a step along z shifts a bit by 1, along y by 8, along x by 64; cells on a face step into the
/// neighbouring block.
inline BlockMasks withFaceNeighbours(const BlockMasks& masks)
{
    const FacePlanes& f = facePlanes();
    BlockMasks out;
    const auto spill = [&](const Coord& origin, const BlockMask& bits) {
        if (bits.any()) out[origin] |= bits;
    };
    // A step along an axis moves a bit by that axis's stride; crossing the block's face, from
    // one face plane to the opposite one, moves it by the stride times kBlockMask.
    constexpr int kX = blockOffset(1, 0, 0), kY = blockOffset(0, 1, 0), kZ = blockOffset(0, 0, 1);
    for (const auto& [origin, m] : masks) {
        out[origin] |= m | ((m & ~f.highZ) << kZ) | ((m & ~f.lowZ) >> kZ) | ((m & ~f.highY) << kY)
                       | ((m & ~f.lowY) >> kY) | (m << kX) | (m >> kX);
        spill(origin.offsetBy(kBlockDim, 0, 0), (m & f.highX) >> (kX * kBlockMask));
        spill(origin.offsetBy(-kBlockDim, 0, 0), (m & f.lowX) << (kX * kBlockMask));
        spill(origin.offsetBy(0, kBlockDim, 0), (m & f.highY) >> (kY * kBlockMask));
        spill(origin.offsetBy(0, -kBlockDim, 0), (m & f.lowY) << (kY * kBlockMask));
        spill(origin.offsetBy(0, 0, kBlockDim), (m & f.highZ) >> (kZ * kBlockMask));
        spill(origin.offsetBy(0, 0, -kBlockDim), (m & f.lowZ) << (kZ * kBlockMask));
    }
    return out;
}

/// The active cells of a grid (those with a value > 0 when `positiveOnly`) as block masks,
/// only in blocks that meet `near` when given: leaves bit by bit, tiles block by block.
template<typename GridT>
inline BlockMasks cellMasks(const GridT& grid, bool positiveOnly, const std::optional<openvdb::CoordBBox>& near)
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

} // namespace vdbclay::detail::large_scale
