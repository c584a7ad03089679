// The cells where a tool and the clay overlap, block by block.
//
// A support is often far larger than the clay it holds (a table under a block), and most of a
// tool's cells hold no matter. A layer that looks for matter under the tools need only see the
// cells both cover: walking the tool's leaves and tiles and probing the clay once per 8^3 block
// costs what the tool covers over 512, plus what the two share, instead of a tree look-up per
// tool cell.
#pragma once

#include "core/TileWalk.h"
#include "vdbclay/core/Blocks.h"

#include <openvdb/openvdb.h>

namespace vdbclay::detail {

/// Calls visit(cell, clayValue) for every cell where the tool's value is > 0 (active) and the
/// clay's value is > 0 (the clay's tiles included), in no particular order, until a call
/// returns true; returns whether one did.
template<typename Visit>
bool findClayCellUnderTool(const openvdb::FloatTree& tool, const openvdb::FloatTree& clay, Visit&& visit)
{
    using Leaf = openvdb::FloatTree::LeafNodeType;
    openvdb::tree::ValueAccessor<const openvdb::FloatTree> clayAcc(clay);
    bool found = false;
    // toolAt(offset): the tool's value at a cell of the block, <= 0 where it is not there.
    const auto block = [&](const openvdb::Coord& origin, const auto& toolAt) {
        if (const Leaf* leaf = clayAcc.probeConstLeaf(origin)) {
            const float* values = leaf->buffer().data();
            for (openvdb::Index i = 0; i < Leaf::SIZE && !found; ++i)
                if (values[i] > 0.0f && toolAt(i) > 0.0f) found = visit(leaf->offsetToGlobalCoord(i), values[i]);
            return;
        }
        const float value = clayAcc.getValue(origin);
        if (!(value > 0.0f)) return;
        for (openvdb::Index i = 0; i < Leaf::SIZE && !found; ++i)
            if (toolAt(i) > 0.0f) found = visit(origin + Leaf::offsetToLocalCoord(i), value);
    };
    for (auto leaf = tool.cbeginLeaf(); leaf && !found; ++leaf) {
        const float* values = leaf->buffer().data();
        block(leaf->origin(), [&](openvdb::Index i) { return leaf->isValueOn(i) ? values[i] : 0.0f; });
    }
    if (!found)
        forEachActiveTile(tool, [&](float value, const openvdb::Coord& origin, int dim) {
            if (found || !(value > 0.0f)) return;
            for (int x = 0; x < dim && !found; x += kBlockDim)
                for (int y = 0; y < dim && !found; y += kBlockDim)
                    for (int z = 0; z < dim && !found; z += kBlockDim)
                        block(origin.offsetBy(x, y, z), [value](openvdb::Index) { return value; });
        });
    return found;
}

/// Calls visit(cell, clayValue) for every cell where the tool's value is > 0 (active) and the
/// clay's value is > 0 (the clay's tiles included), in no particular order.
template<typename Visit>
void forEachClayCellUnderTool(const openvdb::FloatTree& tool, const openvdb::FloatTree& clay, Visit&& visit)
{
    findClayCellUnderTool(tool, clay, [&](const openvdb::Coord& c, float v) {
        visit(c, v);
        return false;
    });
}

} // namespace vdbclay::detail
