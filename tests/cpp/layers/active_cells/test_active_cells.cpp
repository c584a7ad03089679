#include "SceneFixtures.h"

namespace vdbclay::testing {

TEST(ActiveCells, TheLayerReportsTheClaysActiveCellsAndIsSetByName)
{
    Clay clay;
    clay.addBox(openvdb::Vec3d(-3.5), openvdb::Vec3d(3.5));
    Scene scene(clay);
    EXPECT_EQ(scene.step().counter("active_cells"), double(clay.grid().activeVoxelCount()));
    setLayerParam(scene, "active_cells", "counting", false);
    EXPECT_EQ(scene.step().counter("active_cells"), 0.0);
}

} // namespace vdbclay::testing
