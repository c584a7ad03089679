// A clay with an origin (cell (0, 0, 0) centred at a world point other than (0, 0, 0), as a file
// translated by a fraction of a voxel gives one): every world point the engine takes or gives
// goes through the same frame, so a scene built at the origin o is the scene built at (0, 0, 0)
// with every world position less o. The offsets are dyadic so that both sides round alike and
// agree bit for bit.
#include "SceneFixtures.h"

#include "vdbclay/core/Errors.h"
#include "vdbclay/view/HeightfieldView.h"

#include <gtest/gtest.h>

#include <functional>

using namespace vdbclay;
using namespace vdbclay::testing;
using openvdb::Coord;
using openvdb::Vec3d;

namespace {

const Vec3d kOrigin(0.375, -0.25, 0.125); // voxels of 0.5: (0.75, -0.5, 0.25) voxel
constexpr double kVoxel = 0.5;

/// The same edits, given in world units relative to `o`, on a clay whose origin is `o`.
void sculpt(Clay& clay, const Vec3d& o)
{
    clay.addSphere(o + Vec3d(1.0, 2.0, 0.5), 3.25);
    clay.addBox(o + Vec3d(-4.0, -3.0, -2.5), o + Vec3d(3.5, 1.25, -0.75));
    clay.removeCapsule(o + Vec3d(-3.0, 0.0, 1.0), o + Vec3d(3.0, 0.5, 1.5), 0.875);
    const openvdb::Vec3s lo(o + Vec3d(2.0, -3.0, -1.0)), hi(o + Vec3d(4.5, -1.0, 1.0));
    clay.addMesh(makeBoxMesh(lo, hi));
    clay.smoothSphere(o + Vec3d(0.0, 0.0, 0.0), 2.0);
}

} // namespace

TEST(ClayOrigin, SculptingAtAnOriginGivesTheCellsOfTheSameEditsMadeAtZero)
{
    Clay moved(kVoxel, 0.6, kOrigin), plain(kVoxel);
    sculpt(moved, kOrigin);
    sculpt(plain, Vec3d(0.0));
    EXPECT_GT(plain.activeVoxelCount(), 2000u);
    expectSameDensity(moved.grid(), plain.grid());
    EXPECT_EQ(moved.origin(), kOrigin);
    // Measures in world units carry the origin; the mass does not depend on it.
    EXPECT_EQ(moved.mass(), plain.mass());
    const auto a = moved.worldBounds(), b = plain.worldBounds();
    ASSERT_TRUE(a && b);
    EXPECT_EQ(a->min(), b->min() + kOrigin);
    EXPECT_EQ(a->max(), b->max() + kOrigin);
    const std::vector<Vec3d> points{Vec3d(1.0, 2.0, 0.5), Vec3d(2.6, 0.3, -1.1), Vec3d(-3.3, -2.2, -1.7)};
    std::vector<Vec3d> shifted;
    for (const Vec3d& p : points) shifted.push_back(p + kOrigin);
    EXPECT_EQ(moved.sample(shifted), plain.sample(points));
}

TEST(ClayOrigin, TheMeshAndTheHeightfieldLieAtTheOrigin)
{
    Clay moved(kVoxel, 0.6, kOrigin), plain(kVoxel);
    sculpt(moved, kOrigin);
    sculpt(plain, Vec3d(0.0));
    const TriangleMesh m = moved.mesh(), p = plain.mesh();
    ASSERT_EQ(m.vertices.size(), p.vertices.size());
    ASSERT_GT(m.vertices.size(), 100u);
    double worst = 0.0;
    for (std::size_t i = 0; i < m.vertices.size(); ++i)
        worst = std::max(worst, (Vec3d(m.vertices[i]) - (Vec3d(p.vertices[i]) + kOrigin)).length());
    EXPECT_LT(worst, 1e-5) << "the mesh of the clay at the origin is the other mesh moved by it";
    HeightfieldView top(moved, ViewAxis::PositiveZ), plainTop(plain, ViewAxis::PositiveZ);
    top.update();
    plainTop.update();
    ASSERT_EQ(top.depth().size(), plainTop.depth().size());
    std::size_t hits = 0;
    for (std::size_t i = 0; i < top.depth().size(); ++i) {
        if (std::isnan(plainTop.depth()[i])) continue;
        ++hits;
        EXPECT_NEAR(top.depth()[i], plainTop.depth()[i] + kOrigin.z(), 1e-5) << "row " << i;
    }
    EXPECT_GT(hits, 50u);
    const TriangleMesh h = top.mesh(), hp = plainTop.mesh();
    ASSERT_EQ(h.vertices.size(), hp.vertices.size());
    for (std::size_t i = 0; i < h.vertices.size(); i += 7)
        EXPECT_LT((Vec3d(h.vertices[i]) - (Vec3d(hp.vertices[i]) + kOrigin)).length(), 1e-5);
}

TEST(ClayOrigin, AScenesToolsAndFixedCellsAtAnOriginDeformAsAtZero)
{
    auto run = [](Clay& clay, const Vec3d& o) {
        clay.addBox(o + Vec3d(-6.0, -6.0, -3.0), o + Vec3d(6.0, 6.0, 2.0));
        Scene scene(clay);
        scene.fixBox(o + Vec3d(-6.0, -6.0, -3.0), o + Vec3d(6.0, 6.0, -2.0));
        const ToolId finger = scene.addTool(Tool::sphere(1.5, kVoxel), at(o.x() + 0.5, o.y(), o.z() + 3.75));
        for (int i = 1; i <= 6; ++i) scene.moveTool(finger, at(o.x() + 0.5, o.y(), o.z() + 3.75 - 0.375 * i));
    };
    Clay moved(kVoxel, 0.6, kOrigin), plain(kVoxel);
    const double start = [&] { Clay c(kVoxel); c.addBox(Vec3d(-6, -6, -3), Vec3d(6, 6, 2)); return c.mass(); }();
    run(moved, kOrigin);
    run(plain, Vec3d(0.0));
    expectSameDensity(moved.grid(), plain.grid());
    // The press moved matter and kept it: the dent under the finger is the pressed depth (the
    // top at z = 2 pressed to the finger's bottom at z = 0).
    EXPECT_NEAR(plain.mass(), start, 1e-6 * start);
    const double top = surfaceHeight(plain, 1, 0, -6, 12) * kVoxel;
    EXPECT_NEAR(top, 0.0, 0.25) << "the surface under the finger";
}

TEST(ClayOrigin, AnOriginOutOfRangeOrAMeshShapeOfAnotherFrameIsRefused)
{
    EXPECT_THROW(Clay(1.0, 0.6, Vec3d(std::nan(""), 0.0, 0.0)), InvalidArgument);
    EXPECT_THROW(Clay(1.0, 0.6, Vec3d(0.0, 2.0e9, 0.0)), InvalidArgument);
    Clay moved(kVoxel, 0.6, kOrigin);
    const TriangleMesh box = makeBoxMesh(openvdb::Vec3s(0.0f), openvdb::Vec3s(2.0f));
    const MeshShape atZero(box.vertices, box.triangles, VoxelFrame(kVoxel));
    try {
        moved.add(atZero);
        FAIL() << "a mesh shape rasterised in another frame was taken";
    } catch (const InvalidArgument& e) {
        EXPECT_NE(std::string(e.what()).find("origin"), std::string::npos) << e.what();
    }
    EXPECT_EQ(moved.activeVoxelCount(), 0u);
    EXPECT_EQ(moved.history().undoDepth(), 0u);
}
