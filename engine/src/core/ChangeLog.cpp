#include "vdbclay/core/ChangeLog.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_reduce.h>

#include <cstring>

namespace vdbclay {

namespace {

using openvdb::Coord;
using openvdb::CoordBBox;
using TreeT = openvdb::FloatTree;
using LeafT = TreeT::LeafNodeType;

bool sameLeaf(const LeafT& a, const LeafT& b)
{
    return a.getValueMask() == b.getValueMask()
        && std::memcmp(a.buffer().data(), b.buffer().data(), sizeof(float) * LeafT::SIZE) == 0;
}

/// A leaf of one tree against whatever the other tree holds over the same block (a leaf or
/// a tile, whose value and state is uniform over the block).
bool leafMatches(const LeafT& leaf, const TreeT& other)
{
    if (const LeafT* twin = other.probeConstLeaf(leaf.origin())) return sameLeaf(leaf, *twin);
    float value;
    const bool on = other.probeValue(leaf.origin(), value);
    const float* v = leaf.buffer().data();
    for (openvdb::Index i = 0; i < LeafT::SIZE; ++i)
        if (v[i] != value || leaf.isValueOn(i) != on) return false;
    return true;
}

/// Leaves of `a` that do not match `b`, as boxes; leaves both trees hold are compared once
/// (when `skipShared`).
std::vector<CoordBBox> unmatchedLeaves(const TreeT& a, const TreeT& b, bool skipShared)
{
    std::vector<const LeafT*> leaves;
    leaves.reserve(a.leafCount());
    for (auto it = a.cbeginLeaf(); it; ++it) leaves.push_back(&*it);
    using Boxes = std::vector<CoordBBox>;
    // Each task collects its own boxes; they are joined in range order, so threaded and serial
    // runs list the same boxes in the same order.
    return tbb::parallel_reduce(
        tbb::blocked_range<std::size_t>(0, leaves.size(), 64), Boxes{},
        [&](const tbb::blocked_range<std::size_t>& range, Boxes found) {
            for (std::size_t i = range.begin(); i < range.end(); ++i) {
                const LeafT& leaf = *leaves[i];
                if (skipShared && b.probeConstLeaf(leaf.origin())) continue;
                if (!leafMatches(leaf, b)) found.push_back(CoordBBox::createCube(leaf.origin(), LeafT::DIM));
            }
            return found;
        },
        [](Boxes left, const Boxes& right) {
            left.insert(left.end(), right.begin(), right.end());
            return left;
        });
}

/// Tiles of `a` over which `b` differs. Where `b` holds the tile's box in one node at the same
/// or a coarser level (or leaves it to the background, depth -1), one probe decides. Where `b`
/// is finer there, its own leaves and tiles are compared against `a` from the other side.
void unmatchedTiles(const TreeT& a, const TreeT& b, std::vector<CoordBBox>& out)
{
    for (auto it = a.cbeginValueAll(); it; ++it) {
        if (it.isVoxelValue()) continue;
        const CoordBBox box = it.getBoundingBox();
        if (b.getValueDepth(box.min()) > int(it.getDepth())) continue;
        float value;
        const bool on = b.probeValue(box.min(), value);
        if (value != *it || on != it.isValueOn()) out.push_back(box);
    }
}

} // namespace

std::vector<CoordBBox> differingRegions(const TreeT& before, const TreeT& after)
{
    std::vector<CoordBBox> boxes = unmatchedLeaves(before, after, false);
    const std::vector<CoordBBox> added = unmatchedLeaves(after, before, true);
    boxes.insert(boxes.end(), added.begin(), added.end());
    unmatchedTiles(before, after, boxes);
    unmatchedTiles(after, before, boxes);
    return boxes;
}

} // namespace vdbclay
