#include "core/CellJournal.h"

#include <openvdb/math/Math.h>

namespace vdbclay::detail {

CellJournal::CellJournal(openvdb::FloatTree& tree) : mTree(tree)
{
    for (auto tile = tree.root().cbeginValueOff(); tile; ++tile)
        if (openvdb::math::isApproxEqual(*tile, tree.background())) mBackgroundTiles.push_back(tile.getCoord());
}

int CellJournal::record(const openvdb::FloatGrid::Accessor& acc, const openvdb::Coord& c)
{
    const int depth = acc.getValueDepth(c);
    mEntries.push_back({c, acc.getValue(c), std::int8_t(depth), acc.isValueOn(c)});
    return depth;
}

void CellJournal::restore()
{
    constexpr int kRootLevel = int(openvdb::FloatTree::DEPTH) - 1; // a tile of the root's
    openvdb::FloatGrid::Accessor acc(mTree);
    bool backgroundPutBack = false;
    for (auto e = mEntries.rbegin(); e != mEntries.rend(); ++e) {
        if (e->depth == kInLeaf) {
            if (e->active) acc.setValueOn(e->cell, e->value);
            else acc.setValueOff(e->cell, e->value);
            continue;
        }
        // A tile of the node at that depth (level = kRootLevel - depth) replaces the nodes made
        // below it; the background becomes an inactive root tile, erased below.
        const bool background = e->depth < 0;
        mTree.addTile(openvdb::Index(background ? kRootLevel : kRootLevel - e->depth), e->cell,
                      background ? mTree.background() : e->value, background ? false : e->active);
        backgroundPutBack |= background;
        acc.clear(); // it may cache a node addTile deleted
    }
    if (backgroundPutBack) {
        mTree.root().eraseBackgroundTiles();
        for (const openvdb::Coord& c : mBackgroundTiles)
            mTree.addTile(openvdb::Index(kRootLevel), c, mTree.background(), false);
    }
    mTree.clearAllAccessors();
    mEntries.clear();
}

} // namespace vdbclay::detail
