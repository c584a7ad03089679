// The cells an operation writes in a tree, each as it was before the operation first wrote it,
// so that an operation refused half-way (the memory budget, Python's MemoryError) puts the tree
// back as it was: every value and active state, and the tree's nodes too: a leaf the operation
// made where a tile was becomes the tile again, one made where nothing was is removed.
//
// An undo log: restore() replays the entries backwards. A cell recorded twice (recorded before
// each write, or before a touch that wrote nothing) is put back to its first record; a region
// recorded as a tile and later as the leaf made from it ends as the tile.
#pragma once

#include <openvdb/openvdb.h>

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <vector>

namespace vdbclay::detail {

class CellJournal {
public:
    explicit CellJournal(openvdb::FloatTree& tree);

    /// Records c as `acc` (an accessor of the tree) sees it now: its value, active state and the
    /// depth of the node holding it (a leaf, a tile at some level, or the background). Call it
    /// before the first write of c and before touching its leaf.
    /// Returns that depth (kInLeaf for a leaf).
    int record(const openvdb::FloatGrid::Accessor& acc, const openvdb::Coord& c);

    static constexpr int kInLeaf = int(openvdb::FloatTree::DEPTH) - 1;

    std::size_t size() const { return mEntries.size(); }
    std::size_t capacity() const { return mEntries.capacity(); }
    /// The records' bytes once room for `more` records beyond those held is reserved.
    double bytesWith(std::size_t more) const { return double(grownCapacity(more)) * sizeof(Entry); }
    /// Reserves room for `more` records beyond those held (at least doubling the room when it
    /// grows, so that many small reserves cost what one does): the records' bytes are then
    /// bytesWith(more) until more are recorded.
    void reserve(std::size_t more) { mEntries.reserve(grownCapacity(more)); }
    double bytes() const { return double(mEntries.capacity()) * sizeof(Entry); }

    /// Puts every recorded cell back, last record first, and forgets the records. Clears the
    /// tree's accessors, whose cached nodes may be gone.
    void restore();

private:
    std::size_t grownCapacity(std::size_t more) const
    {
        const std::size_t needed = mEntries.size() + more;
        return needed <= mEntries.capacity() ? mEntries.capacity() : std::max(needed, 2 * mEntries.capacity());
    }

    struct Entry {
        openvdb::Coord cell;
        float value;
        std::int8_t depth; // of the node holding the value: 0 the root, kInLeaf a leaf, -1 the background
        bool active;
    };

    openvdb::FloatTree& mTree;
    std::vector<Entry> mEntries;
    /// The root's inactive background tiles before the call: putting back a region that was the
    /// background leaves such a tile, and the root keeps only these.
    std::vector<openvdb::Coord> mBackgroundTiles;
};

} // namespace vdbclay::detail
