// Change tracking: every change of density lands in each watcher's log, and the logged boxes
// cover every voxel whose value or active state changed.
#include "SceneFixtures.h"

#include "vdbclay/core/ChangeLog.h"

namespace vdbclay::testing {
namespace {

using openvdb::Coord;
using openvdb::CoordBBox;
using openvdb::Vec3d;

/// Voxels whose value or active state differ between a and b, brute force over both trees'
/// active voxels (tiles included).
std::vector<Coord> changedVoxels(const openvdb::FloatGrid& a, const openvdb::FloatGrid& b)
{
    std::vector<Coord> changed;
    auto scan = [&](const openvdb::FloatGrid& x, const openvdb::FloatGrid& y) {
        auto acc = y.getConstAccessor();
        for (auto it = x.cbeginValueOn(); it; ++it) {
            const CoordBBox box = it.getBoundingBox();
            for (auto c = box.beginXYZ(); c; ++c)
                if (acc.getValue(*c) != *it || !acc.isValueOn(*c)) changed.push_back(*c);
        }
    };
    scan(a, b);
    scan(b, a);
    return changed;
}

/// How many of the changed voxels no logged box covers (0 when the log is complete).
std::size_t uncovered(const std::vector<Coord>& changed, const ChangeLog& log)
{
    if (log.everything()) return 0;
    std::size_t missing = 0;
    for (const Coord& c : changed) {
        const bool covered =
            std::any_of(log.boxes().begin(), log.boxes().end(), [&](const CoordBBox& b) { return b.isInside(c); });
        if (!covered) ++missing;
    }
    return missing;
}

std::size_t loggedVoxels(const ChangeLog& log)
{
    std::size_t n = 0;
    for (const CoordBBox& b : log.boxes()) n += b.volume();
    return n;
}

TEST(ChangeLog, IdenticalTreesDifferNowhere)
{
    Clay clay = makeSphere(20.0);
    auto copy = clay.grid().deepCopy();
    EXPECT_TRUE(differingRegions(clay.grid().tree(), copy->tree()).empty());
}

TEST(ChangeLog, OneChangedVoxelGivesOneLeafBox)
{
    Clay clay = makeSphere(20.0);
    auto after = clay.grid().deepCopy();
    after->tree().setValue(Coord(3, -5, 19), 0.25f);
    const auto boxes = differingRegions(clay.grid().tree(), after->tree());
    ASSERT_EQ(boxes.size(), 1u);
    EXPECT_TRUE(boxes[0].isInside(Coord(3, -5, 19)));
    EXPECT_EQ(boxes[0].volume(), 512u);
}

TEST(ChangeLog, SameValuesInAnotherStructureDifferNowhere)
{
    // A leaf holding one value against the tile of that value: the densities are equal.
    Clay clay = makeSphere(40.0);
    auto voxelised = clay.grid().deepCopy();
    voxelised->tree().voxelizeActiveTiles();
    EXPECT_GT(clay.statistics().tileCount, 0u);
    EXPECT_TRUE(differingRegions(clay.grid().tree(), voxelised->tree()).empty());
    // ... and a changed tile voxel is found from either side.
    voxelised->tree().setValue(Coord(0, 0, 0), 0.5f);
    const auto boxes = differingRegions(clay.grid().tree(), voxelised->tree());
    ASSERT_FALSE(boxes.empty());
    EXPECT_TRUE(std::any_of(boxes.begin(), boxes.end(), [](const CoordBBox& b) { return b.isInside(Coord(0)); }));
}

TEST(ChangeLog, EditsUndoAndRedoAreLoggedAndCoverEveryChange)
{
    Clay clay = makeSphere(24.0);
    auto log = clay.watchChanges();
    EXPECT_TRUE(log->empty());
    std::mt19937 random(7);
    std::uniform_real_distribution<double> u(-20.0, 20.0);
    for (int i = 0; i < 12; ++i) {
        auto before = clay.grid().deepCopy();
        const Vec3d c(u(random), u(random), u(random));
        switch (i % 4) {
        case 0: clay.addSphere(c, 5.0, 0.7); break;
        case 1: clay.removeSphere(c, 6.0); break;
        case 2: clay.smoothSphere(c, 6.0); break;
        default: clay.undo(); break;
        }
        const auto changed = changedVoxels(*before, clay.grid());
        EXPECT_EQ(uncovered(changed, *log), 0u) << "operation " << i;
        // Local edits log local boxes, not the whole clay.
        EXPECT_LT(loggedVoxels(*log), std::size_t(64 * 64 * 64)) << "operation " << i;
        log->clear();
    }
    auto before = clay.grid().deepCopy();
    ASSERT_TRUE(clay.redo());
    EXPECT_FALSE(log->empty());
    EXPECT_EQ(uncovered(changedVoxels(*before, clay.grid()), *log), 0u);
}

TEST(ChangeLog, EachWatcherHasItsOwnLogAndDroppedOnesAreForgotten)
{
    Clay clay = makeSphere(10.0);
    auto first = clay.watchChanges();
    {
        auto second = clay.watchChanges();
        clay.addSphere(Vec3d(10, 0, 0), 3.0);
        EXPECT_FALSE(first->empty());
        EXPECT_FALSE(second->empty());
        first->clear();
        EXPECT_FALSE(second->empty()); // clearing one log leaves the other
    }
    clay.addSphere(Vec3d(-10, 0, 0), 3.0); // the dropped watcher is not written to
    EXPECT_FALSE(first->empty());
}

TEST(ChangeLog, MovingAClayIntoAWatchedOneMarksEverything)
{
    Clay clay = makeSphere(10.0);
    auto log = clay.watchChanges();
    clay = makeSphere(5.0);
    EXPECT_TRUE(log->everything());
}

TEST(ChangeLog, DeformationStepsCoverEveryChange)
{
    Clay clay(1.0);
    clay.addBox(Vec3d(-12, -12, 0), Vec3d(12, 12, 10));
    Scene scene(clay);
    scene.fixBox(Vec3d(-12, -12, 0), Vec3d(12, 12, 1));
    const ToolId finger = scene.addTool(Tool::sphere(4.0, 1.0), at(0, 0, 14.2));
    auto log = clay.watchChanges();
    std::size_t loggedSteps = 0;
    for (int s = 1; s <= 16; ++s) {
        auto before = clay.grid().deepCopy();
        scene.moveTool(finger, at(0, 0, 14.2 - 0.25 * s));
        const auto changed = changedVoxels(*before, clay.grid());
        EXPECT_EQ(uncovered(changed, *log), 0u) << "step " << s;
        if (!changed.empty()) ++loggedSteps;
        EXPECT_EQ(changed.empty(), log->empty()) << "step " << s; // exact to the leaf: nothing logged when nothing changed
        log->clear();
    }
    EXPECT_GT(loggedSteps, 4u);
}

} // namespace
} // namespace vdbclay::testing
