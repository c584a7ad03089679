// Undo and redo: sparse deltas, bit-exact in both directions, bounded by a budget.
#include "Fixtures.h"

using namespace vdbclay;
using namespace vdbclay::testing;
using openvdb::Vec3d;

TEST(History, UndoAndRedoAreBitExactOverARandomEditSequence)
{
    Clay clay;
    clay.addSphere(Vec3d(0.0), 20.0);
    std::mt19937 rng(11);
    std::vector<openvdb::FloatGrid::Ptr> snapshots{clay.grid().deepCopy()};
    std::vector<double> masses{clay.mass()};
    for (int i = 0; i < 40; ++i) {
        randomEdit(clay, rng, 30.0);
        snapshots.push_back(clay.grid().deepCopy());
        masses.push_back(clay.mass());
    }
    ASSERT_EQ(clay.history().undoDepth(), 41u);
    for (int i = 40; i >= 0; --i) {
        ASSERT_TRUE(clay.undo());
        if (i > 0) {
            expectSameDensity(clay.grid(), *snapshots[i - 1]);
            EXPECT_EQ(clay.mass(), masses[i - 1]);
        }
    }
    EXPECT_EQ(clay.activeVoxelCount(), 0u);
    EXPECT_FALSE(clay.undo());
    for (int i = 0; i <= 40; ++i) {
        ASSERT_TRUE(clay.redo());
        expectSameDensity(clay.grid(), *snapshots[i]);
    }
    EXPECT_FALSE(clay.redo());
}

TEST(History, ANewEditClearsTheRedoStack)
{
    Clay clay;
    clay.addSphere(Vec3d(0.0), 5.0);
    clay.addSphere(Vec3d(8.0, 0, 0), 5.0);
    ASSERT_TRUE(clay.undo());
    EXPECT_EQ(clay.history().redoDepth(), 1u);
    clay.addBox(Vec3d(-2.0), Vec3d(2.0));
    EXPECT_EQ(clay.history().redoDepth(), 0u);
    EXPECT_FALSE(clay.redo());
}

TEST(History, MemoryFollowsWhatChanged)
{
    Clay clay = makeSphere(100.0);
    const std::size_t afterBigEdit = clay.history().memoryBytes();
    clay.addSphere(Vec3d(100.0, 0.0, 0.0), 3.0);
    const std::size_t smallEdit = clay.history().memoryBytes() - afterBigEdit;
    std::cout << "[ figures  ] grid " << clay.memoryBytes() << " B, small edit delta " << smallEdit << " B\n";
    EXPECT_GT(smallEdit, 0u);
    EXPECT_LT(smallEdit, clay.memoryBytes() / 100);
    // An edit that changes nothing stores no leaf.
    const std::size_t before = clay.history().memoryBytes();
    clay.addSphere(Vec3d(0.0), 30.0); // deep inside the full interior
    EXPECT_LT(clay.history().memoryBytes() - before, 4096u);
}

TEST(History, BudgetForgetsTheOldestEdits)
{
    Clay clay;
    clay.setUndoBudgetBytes(200 * 1024);
    for (int i = 0; i < 50; ++i) clay.addSphere(Vec3d(30.0 * i, 0.0, 0.0), 6.0);
    EXPECT_LE(clay.history().memoryBytes(), 200u * 1024u);
    EXPECT_GT(clay.history().undoDepth(), 2u);
    EXPECT_LT(clay.history().undoDepth(), 50u);
    // Each edit was counted for both directions when pushed: every promised undo happens and
    // the budget holds throughout.
    const std::size_t promised = clay.history().undoDepth();
    std::size_t undone = 0;
    while (clay.undo()) {
        ++undone;
        ASSERT_LE(clay.history().memoryBytes(), 200u * 1024u);
    }
    EXPECT_EQ(undone, promised);
    EXPECT_LT(undone, 50u);
    EXPECT_EQ(clay.history().redoDepth(), promised);
    // The spheres whose edits were forgotten remain, each whole (the centres are whole voxels
    // apart, so every sphere has the same lattice sum).
    expectRelativelyNear(clay.mass(), double(50 - undone) * makeSphere(6.0).mass(), 1e-9);
}

TEST(History, LoweringTheBudgetKeepsWhatItPromises)
{
    Clay clay;
    for (int i = 0; i < 5; ++i) clay.addSphere(Vec3d(30.0 * i, 0.0, 0.0), 6.0);
    clay.setUndoBudgetBytes(clay.history().memoryBytes() / 2);
    const std::size_t promised = clay.history().undoDepth();
    EXPECT_GE(promised, 1u);
    EXPECT_LT(promised, 5u);
    for (std::size_t i = 0; i < promised; ++i) EXPECT_TRUE(clay.undo());
    EXPECT_FALSE(clay.undo());
    for (std::size_t i = 0; i < promised; ++i) EXPECT_TRUE(clay.redo());
    EXPECT_FALSE(clay.redo());
}
