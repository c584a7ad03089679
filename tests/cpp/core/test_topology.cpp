// Counting pieces of clay (countComponents) against OpenVDB's own segmentation of the same cells.
#include "vdbclay/core/Clay.h"
#include "vdbclay/core/Topology.h"

#include <gtest/gtest.h>
#include <openvdb/tools/LevelSetUtil.h>

#include <random>

namespace {

using namespace vdbclay;
using openvdb::Coord;
using openvdb::FloatGrid;

/// The count the engine used to make: the active cells >= iso (tiles included) as a mask, split
/// by OpenVDB into its 6-connected segments.
std::size_t segmentCount(const FloatGrid& density, float iso)
{
    openvdb::BoolGrid mask(false);
    for (auto it = density.cbeginValueOn(); it; ++it) {
        if (!(*it >= iso)) continue;
        openvdb::CoordBBox box;
        it.getBoundingBox(box);
        mask.tree().fill(box, true, true);
    }
    if (mask.tree().activeVoxelCount() == 0) return 0;
    std::vector<openvdb::BoolGrid::Ptr> segments;
    openvdb::tools::segmentActiveVoxels(mask, segments);
    return segments.size();
}

TEST(Topology, CountsThePiecesOfRandomBlobsAsOpenVDBsSegmentationDoes)
{
    std::mt19937 random(7);
    std::uniform_real_distribution<double> at(-30.0, 30.0), radius(0.8, 11.0); // large ones hold full leaves
    std::size_t most = 0;
    for (int scene = 0; scene < 12; ++scene) {
        Clay clay(1.0);
        for (int blob = 0; blob < 40; ++blob) {
            const openvdb::Vec3d centre(at(random), at(random), at(random));
            if (blob % 5 == 4) clay.removeSphere(centre, radius(random));
            else clay.addSphere(centre, radius(random));
        }
        const std::size_t expected = segmentCount(clay.grid(), float(clay.iso()));
        EXPECT_EQ(countComponents(clay.grid(), clay.iso()), expected) << "scene " << scene;
        most = std::max(most, expected);
    }
    EXPECT_GE(most, 10u) << "the scenes should hold many pieces, some of them touching";
}

TEST(Topology, TilesJoinLeavesAndOtherTilesAcrossTheirFacesOnly)
{
    FloatGrid density(0.0f);
    openvdb::FloatTree& tree = density.tree();
    tree.addTile(2, Coord(0, 0, 0), 1.0f, true);   // a 128^3 tile
    tree.addTile(1, Coord(128, 0, 0), 1.0f, true); // an 8^3 tile on its +x face
    tree.addTile(1, Coord(128, 8, 0), 0.5f, true); // beside that, below the iso: no matter
    tree.addTile(1, Coord(136, 8, 0), 1.0f, true); // joined to the first 8^3 tile by its edge only
    tree.setValueOn(Coord(-1, 5, 5), 0.9f);        // a leaf's cell on the 128 tile's -x face
    tree.setValueOn(Coord(-1, -1, 5), 0.9f);       // diagonal to it and to the tile: its own piece
    tree.setValueOff(Coord(-1, 9, 9), 0.9f);       // inactive: no matter
    // Pieces: the 128 tile with its 8^3 tile and the cell on its face; the edge-joined tile; the
    // diagonal cell.
    EXPECT_EQ(segmentCount(density, 0.6f), 3u);
    EXPECT_EQ(countComponents(density, 0.6), 3u);
    tree.setValueOn(Coord(-1, 0, 5), 0.9f);        // joins the diagonal cell to the face cell
    tree.addTile(1, Coord(136, 0, 0), 1.0f, true); // joins the edge tile to the 8^3 tile
    tree.addTile(2, Coord(128, 128, 0), 1.0f, true); // a 128 tile touching the others by an edge only
    EXPECT_EQ(segmentCount(density, 0.6f), 2u);
    EXPECT_EQ(countComponents(density, 0.6), 2u);
    // Root tiles (4096^3; too large for the segmentation): one active and one inactive, then
    // a 128 tile and two cells on the active one's -x face.
    tree.addTile(3, Coord(4096, 0, 0), 1.0f, true);
    tree.addTile(3, Coord(-8192, 0, 0), 1.0f, false);
    EXPECT_EQ(countComponents(density, 0.6), 3u);
    tree.addTile(2, Coord(3968, 256, 0), 1.0f, true);
    tree.setValueOn(Coord(4095, 200, 9), 0.7f);
    tree.setValueOn(Coord(4094, 200, 9), 0.7f);
    EXPECT_EQ(countComponents(density, 0.6), 3u);
    tree.setValueOn(Coord(4094, 200, 10), 0.7f); // not on the face: still one piece with it
    tree.setValueOn(Coord(4000, 9, 9), 0.7f);    // far from the face: a piece of its own
    EXPECT_EQ(countComponents(density, 0.6), 4u);
}

TEST(Topology, ALeafOfCheckeredCellsHoldsHalfItsCellsAsPiecesAndTheNextLeafJoinsThem)
{
    FloatGrid density(0.0f);
    for (int x = 0; x < 8; ++x)
        for (int y = 0; y < 8; ++y)
            for (int z = 0; z < 8; ++z)
                if ((x + y + z) % 2 == 0) density.tree().setValueOn(Coord(x, y, z), 1.0f);
    EXPECT_EQ(countComponents(density, 0.6), 256u);
    // A full slab in the next leaf along +z touches the 32 cells of the face z = 7 that are set.
    for (int x = 0; x < 8; ++x)
        for (int y = 0; y < 8; ++y) density.tree().setValueOn(Coord(x, y, 8), 1.0f);
    EXPECT_EQ(countComponents(density, 0.6), 256u - 32u + 1u);
    EXPECT_EQ(countComponents(density, 0.6), segmentCount(density, 0.6f));
    // Cells below the iso are not matter: lowering the slab leaves the 256 pieces.
    for (int x = 0; x < 8; ++x)
        for (int y = 0; y < 8; ++y) density.tree().setValueOn(Coord(x, y, 8), 0.59f);
    EXPECT_EQ(countComponents(density, 0.6), 256u);
    EXPECT_EQ(countComponents(FloatGrid(0.0f), 0.6), 0u);
}

} // namespace
