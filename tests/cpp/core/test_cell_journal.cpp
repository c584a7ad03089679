// The journal a refused operation puts the clay back from: every value, active state and node as
// before, whatever the writes made of leaves, tiles and the background.
#include "Fixtures.h"

#include "core/CellJournal.h"

#include <gtest/gtest.h>

using namespace vdbclay::testing;
using vdbclay::detail::CellJournal;
using openvdb::Coord;

namespace {

/// A tree with a bit of everything: a leaf of varied values (some inactive), a tile of each
/// internal level, an active root tile, an inactive background root tile, and the background.
openvdb::FloatGrid::Ptr mixedTree()
{
    auto grid = openvdb::FloatGrid::create(0.0f);
    openvdb::FloatTree& tree = grid->tree();
    for (int i = 0; i < 8; ++i) tree.setValueOn(Coord(i, 1, 2), 0.1f * float(i + 1));
    tree.setValueOff(Coord(3, 3, 3), 0.25f); // an inactive value that is not the background
    tree.addTile(1, Coord(16, 0, 0), 0.5f, true);     // 8^3
    tree.addTile(2, Coord(128, 0, 0), 1.0f, true);    // 128^3
    tree.addTile(3, Coord(4096, 0, 0), 0.75f, true);  // 4096^3, a root tile
    tree.addTile(3, Coord(-8192, 0, 0), 0.0f, false); // a background tile the root keeps
    return grid;
}

} // namespace

TEST(CellJournal, PutsBackEveryValueStateAndNodeTheWritesChanged)
{
    const openvdb::FloatGrid::Ptr grid = mixedTree(), before = grid->deepCopy();
    CellJournal journal(grid->tree());
    openvdb::FloatGrid::Accessor acc(grid->tree());
    const auto write = [&](const Coord& c, float value) {
        journal.record(acc, c);
        acc.touchLeaf(c)->setValueOn(c, value);
    };
    write(Coord(2, 1, 2), 9.0f);           // in a leaf
    write(Coord(3, 3, 3), 0.0f);           // an inactive voxel of it
    write(Coord(17, 3, 4), 0.125f);        // splits the 8^3 tile
    write(Coord(130, 5, 6), 2.0f);         // splits the 128^3 tile into a lower node and a leaf
    write(Coord(200, 100, 64), 3.0f);      // the same 128^3 region, now a tile of the lower node
    write(Coord(4100, 7, 7), 0.0f);        // splits the root tile
    write(Coord(-3000, 5000, 20), 4.0f);   // in the background: a new branch of the root
    write(Coord(-3000, 5000, 20), 5.0f);   // written twice: put back to its first record
    write(Coord(2, 1, 2), 6.0f);
    // What the writes did, that the journal undoes.
    EXPECT_GT(grid->tree().leafCount(), before->tree().leafCount() + 4);
    EXPECT_GT(grid->tree().root().getTableSize(), before->tree().root().getTableSize());
    EXPECT_EQ(journal.size(), 9u);
    journal.restore();
    EXPECT_EQ(journal.size(), 0u);
    expectIdentical(*grid, *before);
    EXPECT_EQ(grid->tree().getValueDepth(Coord(-8192, 0, 0)), 0); // the background tile kept
}

TEST(CellJournal, RecordsOfTouchesThatWroteNothingPutTheTreeBackToo)
{
    const openvdb::FloatGrid::Ptr grid = mixedTree(), before = grid->deepCopy();
    CellJournal journal(grid->tree());
    openvdb::FloatGrid::Accessor acc(grid->tree());
    // A relaxation records a neighbour before touching its leaf, then may not write it.
    for (const Coord& c : {Coord(20, 20, 20), Coord(500, 9, 9), Coord(9000, 9000, 9000), Coord(129, 1, 1)}) {
        journal.record(acc, c);
        acc.touchLeaf(c);
    }
    EXPECT_EQ(journal.record(acc, Coord(129, 1, 1)), CellJournal::kInLeaf); // its leaf is made now
    journal.restore();
    expectIdentical(*grid, *before);
}
