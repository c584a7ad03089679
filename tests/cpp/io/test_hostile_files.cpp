// Hostile .vdb content: every value the engine relies on is checked on load (value type, version,
// densities, inactive values, index range), and a refused load says which cell or field is wrong.
#include "Fixtures.h"

#include "vdbclay/core/Errors.h"
#include "vdbclay/core/MemoryBudget.h"

#include <gtest/gtest.h>
#include <openvdb/io/Stream.h>

#include <malloc.h>

#include <string>

using namespace vdbclay;
using namespace vdbclay::testing;
using openvdb::Coord;
using openvdb::Vec3d;

namespace {

openvdb::FloatGrid::Ptr densityGrid()
{
    openvdb::initialize();
    auto grid = openvdb::FloatGrid::create(0.0f);
    grid->setName("density");
    grid->setGridClass(openvdb::GRID_FOG_VOLUME);
    grid->tree().setValueOn(Coord(1, 2, 3), 0.8f);
    return grid;
}

/// The .vdb bytes of a grid, written as the clay writes them (no validation on the way).
std::string bytesOf(const openvdb::FloatGrid::Ptr& grid)
{
    std::ostringstream os(std::ios::binary);
    openvdb::io::Stream(os).write(openvdb::GridCPtrVec{grid});
    return os.str();
}

void expectRefused(const openvdb::FloatGrid::Ptr& grid, const std::string& message)
{
    try {
        Clay::fromBytes(bytesOf(grid));
        ADD_FAILURE() << "loaded a grid that should be refused (" << message << ")";
    } catch (const IoError& e) {
        EXPECT_NE(std::string(e.what()).find(message), std::string::npos) << e.what();
    }
}

std::string refusal(const std::string& bytes)
{
    try {
        Clay::fromBytes(bytes);
    } catch (const IoError& e) {
        return e.what();
    }
    return "loaded";
}

/// Bytes the process's allocator has handed out and not had back (every arena, and mapped blocks).
std::size_t bytesInUse()
{
    const struct mallinfo2 m = mallinfo2();
    return m.uordblks + m.hblkhd;
}

} // namespace

TEST(HostileFiles, AnInactiveCellHoldingMatterIsRefused)
{
    auto grid = densityGrid();
    grid->tree().setValueOff(Coord(5, 5, 5), 0.7f);
    expectRefused(grid, "the inactive cell at [5, 5, 5] holds 0.7");
}

TEST(HostileFiles, DensitiesAboveTheMaximumAreRefused)
{
    auto grid = densityGrid();
    grid->tree().setValueOn(Coord(0, 0, 0), 1e30f);
    expectRefused(grid, "densities must be finite and in [0, 16]");
    grid->tree().setValueOn(Coord(0, 0, 0), 16.0f); // the maximum itself is allowed
    EXPECT_NEAR(Clay::fromBytes(bytesOf(grid)).mass(), 16.8, 1e-6);
}

TEST(HostileFiles, CellsBeyondTheIndexRangeAreRefused)
{
    for (const Coord& c : {Coord((1 << 30), 0, 0), Coord(0, std::numeric_limits<int>::max(), 0),
                           Coord(0, 0, std::numeric_limits<int>::min())}) {
        auto grid = densityGrid();
        grid->tree().setValueOn(c, 0.5f);
        expectRefused(grid, "beyond the engine's index range of +-2^30 voxels");
    }
}

TEST(HostileFiles, VoxelSizesOutsideTheSupportedRangeAreRefused)
{
    for (double h : {1e7, 1e30}) { // OpenVDB itself refuses to make a transform much below 1e-4
        auto grid = densityGrid();
        grid->setTransform(openvdb::math::Transform::createLinearTransform(h));
        expectRefused(grid, "the grid's voxel size must be in [1e-4, 1e6]");
    }
}

TEST(HostileFiles, AFileOfANewerFormatOrAnotherTreeIsRefusedBeforeItsDataIsRead)
{
    std::string bytes = bytesOf(densityGrid());
    std::string newer = bytes;
    newer[8] = newer[9] = newer[10] = newer[11] = char(0xFF);
    EXPECT_THROW(Clay::fromBytes(newer), IoError);
    std::string other = bytes;
    const auto at = other.find("Tree_float_5_4_3");
    ASSERT_NE(at, std::string::npos);
    other.replace(at, 16, "Tree_int32_5_4_3");
    try {
        Clay::fromBytes(other);
        ADD_FAILURE() << "loaded an int32 tree";
    } catch (const IoError& e) {
        EXPECT_NE(std::string(e.what()).find("holds the grid \"density\" of type Tree_int32_5_4_3"), std::string::npos) << e.what();
    }
    for (std::size_t cut : {std::size_t(3), std::size_t(20), at + 4})
        EXPECT_THROW(Clay::fromBytes(bytes.substr(0, cut)), IoError) << cut;
}

TEST(HostileFiles, AClayOfLargeRootTilesMeshesOrIsRefusedAgainstTheBudget)
{
    auto grid = densityGrid();
    grid->tree().clear();
    grid->tree().addTile(3, Coord(0), 1.0f, true);  // 4096^3 full cells
    grid->tree().addTile(3, Coord(8192, 0, 0), 1.0f, true);
    Clay clay = Clay::fromBytes(bytesOf(grid));
    const std::size_t previous = memoryBudget();
    setMemoryBudget(std::size_t(1) << 30);
    try {
        const TriangleMesh mesh = clay.mesh();
        // Two cubes of 4096 voxels: their faces, at most one quad per boundary cell each.
        EXPECT_GT(mesh.triangles.size(), 0u);
        EXPECT_LE(mesh.triangles.size(), 2u * 6u * 2u * 4098u * 4098u);
    } catch (const BudgetExceeded& e) {
        EXPECT_NE(std::string(e.what()).find("memory budget of 1073741824 bytes"), std::string::npos) << e.what();
    }
    setMemoryBudget(previous);
    EXPECT_EQ(clay.activeVoxelCount(), 2ull * 4096ull * 4096ull * 4096ull);
}

TEST(HostileFiles, AMetadataValueOfAnotherSizeThanItsTypeReadsIsRefused)
{
    // OpenVDB reads a registered type's value by the type (an int32: 4 bytes), whatever size the
    // entry gives; the entries after it would then be read out of step.
    auto grid = densityGrid();
    grid->insertMeta("probe", openvdb::Int32Metadata(7));
    std::string bytes = bytesOf(grid);
    const std::string entry = std::string("\x05\0\0\0", 4) + "probe" + std::string("\x05\0\0\0", 4) + "int32";
    const auto at = bytes.find(entry);
    ASSERT_NE(at, std::string::npos);
    ASSERT_EQ(bytes[at + entry.size()], '\x04');
    EXPECT_EQ(refusal(bytes).find("the .vdb bytes"), std::string::npos) << "the unpatched file is refused";
    bytes[at + entry.size()] = '\x08';
    EXPECT_NE(refusal(bytes).find("its metadata \"probe\" of type int32 gives a value of 8 bytes, which OpenVDB reads as 4 bytes"),
              std::string::npos)
        << refusal(bytes);
}

TEST(HostileFiles, ARootTileOffItsGridIsRefusedBeforeItIsFilledAsLeaves)
{
    // OpenVDB keeps a root tile at the coordinate the file gives. One at x = 5 instead of 0 spans
    // parts of eight root cells: converting it (a level set's tile) filled it as 970 k leaves,
    // 2 GB from a 16 KB file (found by the fuzz target; its input is in the seed corpus).
    auto grid = openvdb::FloatGrid::create(0.0f);
    grid->setName("density");
    grid->setGridClass(openvdb::GRID_FOG_VOLUME);
    grid->tree().addTile(3, openvdb::Coord(0), 1.0f, true); // a 4096^3 root tile
    std::string bytes = bytesOf(grid);
    EXPECT_EQ(refusal(bytes).find("the .vdb bytes"), std::string::npos) << "the unpatched file is refused";
    const float one = 1.0f;
    std::string tile(12, '\0');
    tile.append(reinterpret_cast<const char*>(&one), sizeof(one));
    tile.push_back('\x01');
    const auto at = bytes.find(tile);
    ASSERT_NE(at, std::string::npos);
    bytes[at] = '\x05';
    const std::string message = refusal(bytes);
    EXPECT_NE(message.find("its root holds a tile at [5, 0, 0], which is not a multiple of 4096"), std::string::npos)
        << message;
}

TEST(HostileFiles, AFileCutInsideItsTreeIsRefusedWithoutLeakingItsNodes)
{
    // OpenVDB 10.0 leaks the root's child (264 KB, with the nodes under it) whose read throws; the
    // reader walks the topology first. 63 cuts through a sphere's file, topology and buffers alike.
    const std::string bytes = makeSphere(20.0).toBytes();
    refusal(bytes.substr(0, bytes.size() / 2)); // OpenVDB's first use makes its registries
    const std::size_t before = bytesInUse();
    int refused = 0;
    for (int k = 1; k < 64; ++k)
        refused += refusal(bytes.substr(0, bytes.size() * k / 64)).find("the .vdb bytes") != std::string::npos;
    EXPECT_EQ(refused, 63);
    const std::size_t after = bytesInUse();
    EXPECT_LT(double(after) - double(before), 64.0 * 1024.0) << before << " -> " << after << " bytes in use";
}
