// The active tiles of a tree, node by node.
//
// A large clay is mostly tiles (the locality scene's block has about 53,000 of them). The tree's
// value iterator walks them one by one through its generic node stack; each internal node's own
// iterator walks its value mask directly, several times faster.
#pragma once

#include <openvdb/openvdb.h>

#include <vector>

namespace vdbclay::detail {

/// Calls visit(value, origin, dim) for every active tile of the tree above the leaf level: the
/// root's tiles, then the upper internal nodes', then the lower ones' (dim: the tile's width in
/// voxels). The order is fixed by the tree alone.
template<typename TreeT, typename Visit>
void forEachActiveTile(const TreeT& tree, Visit&& visit)
{
    using Upper = typename TreeT::RootNodeType::ChildNodeType;
    using Lower = typename Upper::ChildNodeType;
    using Leaf = typename Lower::ChildNodeType;
    for (auto tile = tree.root().cbeginValueOn(); tile; ++tile) visit(*tile, tile.getCoord(), int(Upper::DIM));
    std::vector<const Upper*> uppers;
    std::vector<const Lower*> lowers;
    tree.getNodes(uppers);
    tree.getNodes(lowers);
    for (const Upper* node : uppers)
        for (auto tile = node->cbeginValueOn(); tile; ++tile) visit(*tile, tile.getCoord(), int(Lower::DIM));
    for (const Lower* node : lowers)
        for (auto tile = node->cbeginValueOn(); tile; ++tile) visit(*tile, tile.getCoord(), int(Leaf::DIM));
}

} // namespace vdbclay::detail
