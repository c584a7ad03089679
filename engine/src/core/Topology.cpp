// In a translation unit of its own: LevelSetUtil.h is costly to compile.
#include "vdbclay/core/Topology.h"

#include <openvdb/tools/LevelSetUtil.h>

namespace vdbclay {

std::size_t countComponents(const openvdb::FloatGrid& density, double iso)
{
    openvdb::BoolGrid mask(false);
    {
        auto acc = mask.getAccessor();
        for (auto leaf = density.tree().cbeginLeaf(); leaf; ++leaf)
            for (auto v = leaf->cbeginValueOn(); v; ++v)
                if (*v >= float(iso)) acc.setValueOn(v.getCoord(), true);
    }
    // Tiles after the voxels: filling changes the tree's nodes, which an accessor caches.
    auto it = density.cbeginValueOn();
    it.setMaxDepth(openvdb::FloatTree::ValueOnCIter::LEAF_DEPTH - 1);
    for (; it; ++it) {
        if (!(*it >= float(iso))) continue;
        openvdb::CoordBBox box;
        it.getBoundingBox(box);
        mask.tree().fill(box, true, true);
    }
    if (mask.tree().activeVoxelCount() == 0) return 0;
    std::vector<openvdb::BoolGrid::Ptr> segments;
    openvdb::tools::segmentActiveVoxels(mask, segments);
    return segments.size();
}

} // namespace vdbclay
