// The tiles of a tree, node by node.
//
// A large clay is mostly tiles (the locality scene's block has about 53,000 of them). The tree's
// value iterator walks them one by one through its generic node stack; each internal node's own
// iterator walks its value mask directly, several times faster.
#pragma once

#include <openvdb/openvdb.h>

#include <utility>
#include <vector>

namespace vdbclay::detail {

/// Calls visit(value, origin, dim) for every tile of the tree above the leaf level, active or
/// not (only the active ones when `activeOnly`): the root's tiles, then the upper internal
/// nodes', then the lower ones' (dim: the tile's width in voxels). The order is fixed by the
/// tree alone.
template<typename TreeT, typename Visit>
void forEachTile(const TreeT& tree, bool activeOnly, Visit&& visit)
{
    using Upper = typename TreeT::RootNodeType::ChildNodeType;
    using Lower = typename Upper::ChildNodeType;
    using Leaf = typename Lower::ChildNodeType;
    const auto tilesOf = [&](const auto& node, int dim) {
        if (activeOnly) {
            for (auto tile = node.cbeginValueOn(); tile; ++tile) visit(*tile, tile.getCoord(), dim);
        } else {
            for (auto tile = node.cbeginValueAll(); tile; ++tile) visit(*tile, tile.getCoord(), dim);
        }
    };
    tilesOf(tree.root(), int(Upper::DIM));
    std::vector<const Upper*> uppers;
    std::vector<const Lower*> lowers;
    tree.getNodes(uppers);
    tree.getNodes(lowers);
    for (const Upper* node : uppers) tilesOf(*node, int(Lower::DIM));
    for (const Lower* node : lowers) tilesOf(*node, int(Leaf::DIM));
}

/// forEachTile over the active tiles.
template<typename TreeT, typename Visit>
void forEachActiveTile(const TreeT& tree, Visit&& visit)
{
    forEachTile(tree, true, std::forward<Visit>(visit));
}

} // namespace vdbclay::detail
