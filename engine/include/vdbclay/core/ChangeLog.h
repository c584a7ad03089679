// Where the clay changed (paper §4.1: "each modification of the density marks the cells it
// touched"). A consumer that keeps something derived from the density -- a mesh, a
// heightfield's row cache -- asks the clay for a ChangeLog and, when it updates, reads the
// boxes collected since its last update and clears them. Each consumer has its own log, so
// two consumers never steal each other's changes.
#pragma once

#include <openvdb/openvdb.h>

#include <vector>

namespace vdbclay {

class ChangeLog {
public:
    /// Index boxes (inclusive) that may have changed since the last clear(). A box may cover
    /// more than what changed, never less.
    const std::vector<openvdb::CoordBBox>& boxes() const { return mBoxes; }
    /// True when the whole clay must be treated as changed (it was replaced or moved into).
    bool everything() const { return mEverything; }
    bool empty() const { return !mEverything && mBoxes.empty(); }

    void markBox(const openvdb::CoordBBox& box)
    {
        if (!mEverything && !box.empty()) mBoxes.push_back(box);
    }
    void markEverything()
    {
        mEverything = true;
        mBoxes.clear();
    }
    void clear()
    {
        mEverything = false;
        mBoxes.clear();
    }

private:
    std::vector<openvdb::CoordBBox> mBoxes;
    bool mEverything = false;
};

/// The index boxes of the leaf blocks and tiles whose values or active states differ between
/// two density trees: what a step that rewrote the tree changed. Costs one pass over the
/// leaves of both trees (compared buffer against buffer) and a probe per tile.
std::vector<openvdb::CoordBBox> differingRegions(const openvdb::FloatTree& before, const openvdb::FloatTree& after);

} // namespace vdbclay
