// Volumes from other tools: a grid chosen by name, a level set made density, a translation kept
// as the clay's origin, other transforms refused; a level set written beside the density; every
// grid's type checked before its data is read.
#include "Fixtures.h"

#include "vdbclay/core/Errors.h"

#include <gtest/gtest.h>
#include <openvdb/io/File.h>
#include <openvdb/io/Stream.h>
#include <openvdb/tools/Interpolation.h>
#include <openvdb/tools/LevelSetSphere.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>

using namespace vdbclay;
using namespace vdbclay::testing;
using openvdb::Coord;
using openvdb::Vec3d;
namespace fs = std::filesystem;

namespace {

fs::path scratchFile(const std::string& name)
{
    const fs::path dir = fs::temp_directory_path() / ("vdbclay_volumes_" + std::to_string(::getpid()));
    fs::create_directories(dir);
    return dir / name;
}

/// Writes the grids as OpenVDB's io::File does (with grid offsets), as other tools write them.
std::string writeFile(const std::string& name, const openvdb::GridPtrVec& grids)
{
    const std::string path = scratchFile(name).string();
    openvdb::io::File file(path);
    file.write(grids);
    file.close();
    return path;
}

/// The bytes of the grids as io::Stream (and vdbclay) writes them: no grid offsets.
std::string streamBytes(const openvdb::GridPtrVec& grids)
{
    std::ostringstream os(std::ios::binary);
    openvdb::io::Stream(os).write(grids);
    return os.str();
}

openvdb::FloatGrid::Ptr fog(const std::string& name, float value, Coord at = Coord(1, 2, 3))
{
    openvdb::initialize();
    auto grid = openvdb::FloatGrid::create(0.0f);
    grid->setName(name);
    grid->setGridClass(openvdb::GRID_FOG_VOLUME);
    grid->tree().setValueOn(at, value);
    return grid;
}

std::string messageOf(const std::function<void()>& call)
{
    try {
        call();
    } catch (const Error& e) {
        return e.what();
    }
    return "(no error)";
}

float densityAt(const Clay& clay, Coord ijk) { return clay.grid().tree().getValue(ijk); }

} // namespace

TEST(VolumesIn, ALevelSetBecomesDensityWithItsZeroCrossingAtTheIso)
{
    openvdb::initialize();
    const double radius = 6.0, h = 0.5;
    auto sphere = openvdb::tools::createLevelSetSphere<openvdb::FloatGrid>(float(radius), openvdb::Vec3f(1.0f, 0.5f, -2.0f),
                                                                           float(h), 3.0f);
    sphere->setName("ls");
    const Clay clay = Clay::load(writeFile("sphere_ls.vdb", {sphere}));
    EXPECT_DOUBLE_EQ(clay.voxelSize(), h);
    const Vec3d center(1.0, 0.5, -2.0);
    std::vector<Vec3d> onSurface, inside, outside;
    for (const Vec3d dir : {Vec3d(1, 0, 0), Vec3d(0, -1, 0), Vec3d(0, 0, 1), Vec3d(1, 1, 1).unit()}) {
        onSurface.push_back(center + dir * radius);
        inside.push_back(center + dir * (radius - 2 * h));
        outside.push_back(center + dir * (radius + 2 * h));
    }
    for (const float d : clay.sample(onSurface)) EXPECT_NEAR(d, 0.6f, 0.03f);
    for (const float d : clay.sample(inside)) EXPECT_FLOAT_EQ(d, 1.0f);
    for (const float d : clay.sample(outside)) EXPECT_FLOAT_EQ(d, 0.0f);
    // The interior (inactive tiles and cells of the level set, negative) is full, active clay.
    EXPECT_FLOAT_EQ(clay.sample({center})[0], 1.0f);
    EXPECT_TRUE(clay.grid().tree().isValueOn(Coord(2, 1, -4)));
    // Marching cubes meets the ramp's clamp inside the surface: -1.4 % for a sphere of radius 12
    // voxels (a sculpted sphere, 0.5 on its surface, loses more: its iso surface lies 0.1 voxel in).
    const double volume = enclosedVolume(clay.mesh());
    EXPECT_NEAR(volume / (4.0 / 3.0 * kPi * radius * radius * radius), 1.0, 0.02);
}

TEST(VolumesIn, ALevelSetWithoutAnOutsideOrWithNonFiniteDistancesIsRefused)
{
    auto sphere = openvdb::tools::createLevelSetSphere<openvdb::FloatGrid>(4.0f, openvdb::Vec3f(0.0f), 1.0f, 3.0f);
    auto thin = sphere->deepCopy();
    thin->tree().root().setBackground(0.5f, true);
    EXPECT_NE(messageOf([&] { Clay::fromGrid(thin); }).find("at least one voxel"), std::string::npos);
    auto nan = sphere->deepCopy();
    nan->tree().setValueOn(Coord(4, 0, 0), std::nanf(""));
    EXPECT_NE(messageOf([&] { Clay::fromGrid(nan); }).find("distances must be finite"), std::string::npos);
}

TEST(VolumesIn, AGridIsChosenByNameOrAsTheOnlyFloatGridAndAnAmbiguousFileListsItsGrids)
{
    const std::string two = writeFile("two.vdb", {fog("a", 0.25f), fog("b", 0.75f)});
    const std::string ambiguous = messageOf([&] { Clay::load(two); });
    EXPECT_NE(ambiguous.find("\"a\" (float, fog volume), \"b\" (float, fog volume)"), std::string::npos) << ambiguous;
    EXPECT_NE(ambiguous.find("grid="), std::string::npos) << ambiguous;
    EXPECT_FLOAT_EQ(densityAt(Clay::load(two, "b"), Coord(1, 2, 3)), 0.75f);
    EXPECT_FLOAT_EQ(densityAt(Clay::load(two, "a"), Coord(1, 2, 3)), 0.25f);
    const std::string missing = messageOf([&] { Clay::load(two, "density"); });
    EXPECT_NE(missing.find("no grid named \"density\": its grids are \"a\""), std::string::npos) << missing;
    // "density" is the default among several; a single float grid needs no name.
    const std::string three = writeFile("three.vdb", {fog("a", 0.25f), fog("density", 0.5f), fog("c", 0.125f)});
    EXPECT_FLOAT_EQ(densityAt(Clay::load(three), Coord(1, 2, 3)), 0.5f);
    EXPECT_FLOAT_EQ(densityAt(Clay::load(writeFile("one.vdb", {fog("temperature", 0.375f)})), Coord(1, 2, 3)), 0.375f);
}

TEST(VolumesIn, OtherGridsAreSkippedThroughTheirOffsetsAndRefusedInAStreamWithout)
{
    auto velocity = openvdb::Vec3SGrid::create();
    velocity->setName("v");
    velocity->tree().setValueOn(Coord(0), openvdb::Vec3s(1.0f, 2.0f, 3.0f));
    const openvdb::GridPtrVec grids{velocity, fog("density", 0.5f)};
    EXPECT_FLOAT_EQ(densityAt(Clay::load(writeFile("mixed.vdb", grids)), Coord(1, 2, 3)), 0.5f);
    const std::string named = messageOf([&] { Clay::load(writeFile("mixed.vdb", grids), "v"); });
    EXPECT_NE(named.find("the grid \"v\" is of type Tree_vec3s_5_4_3, not a float grid"), std::string::npos) << named;
    const std::string streamed = messageOf([&] { Clay::fromBytes(streamBytes(grids)); });
    EXPECT_NE(streamed.find("holds the grid \"v\" of type Tree_vec3s_5_4_3 and no grid offsets"), std::string::npos) << streamed;
}

TEST(VolumesIn, TheSecondGridsTypeIsCheckedBeforeItsDataIsRead)
{
    std::string bytes = streamBytes({fog("density", 0.5f), fog("other", 0.25f)});
    const auto first = bytes.find("Tree_float_5_4_3");
    const auto second = bytes.find("Tree_float_5_4_3", first + 1);
    ASSERT_NE(second, std::string::npos);
    bytes.replace(second, 16, "Tree_int32_5_4_3");
    const std::string message = messageOf([&] { Clay::fromBytes(bytes); });
    EXPECT_NE(message.find("holds the grid \"other\" of type Tree_int32_5_4_3"), std::string::npos) << message;
    // In a file with offsets the patched grid is skipped unread and the density loads.
    const std::string path = writeFile("patched.vdb", {fog("density", 0.5f), fog("other", 0.25f)});
    std::string file;
    {
        std::ifstream in(path, std::ios::binary);
        file.assign(std::istreambuf_iterator<char>(in), {});
    }
    const auto at = file.find("Tree_float_5_4_3", file.find("Tree_float_5_4_3") + 1);
    ASSERT_NE(at, std::string::npos);
    file.replace(at, 16, "Tree_int32_5_4_3");
    const Clay clay = Clay::fromBytes(file);
    EXPECT_FLOAT_EQ(densityAt(clay, Coord(1, 2, 3)), 0.5f);
    EXPECT_NE(messageOf([&] { Clay::fromBytes(file, "other"); }).find("of type Tree_int32_5_4_3"), std::string::npos);
}

TEST(VolumesIn, AnEndOffsetThatLeadsBackIsRefusedNotLoopedOn)
{
    const std::string path = writeFile("loop.vdb", {openvdb::Vec3SGrid::create(), fog("density", 0.5f)});
    std::string file;
    {
        std::ifstream in(path, std::ios::binary);
        file.assign(std::istreambuf_iterator<char>(in), {});
    }
    // The first descriptor: name, type, parent (strings), then grid, block and end offsets.
    const auto type = file.find("Tree_vec3s_5_4_3");
    ASSERT_NE(type, std::string::npos);
    const std::size_t offsets = type + 16 + 4; // past the type and the empty parent name's length
    const std::int64_t back = 8;
    std::memcpy(&file[offsets + 16], &back, sizeof(back));
    const std::string message = messageOf([&] { Clay::fromBytes(file); });
    EXPECT_NE(message.find("offsets that do not lead past it"), std::string::npos) << message;
}

TEST(VolumesIn, ATranslationIsKeptAsTheOriginWithEveryCellAtItsIndexAndWorldPosition)
{
    // 2.2, -3.4 and 5.1 voxels: whole voxels and fractions alike stay in the origin.
    const Vec3d translation(1.1, -1.7, 2.55);
    auto grid = fog("density", 0.5f);
    grid->setTransform(openvdb::math::Transform::createLinearTransform(0.5));
    grid->transform().postTranslate(translation);
    const Clay clay = Clay::fromGrid(grid);
    EXPECT_EQ(clay.origin(), translation);
    EXPECT_FLOAT_EQ(densityAt(clay, Coord(1, 2, 3)), 0.5f);
    EXPECT_EQ(clay.activeVoxelCount(), 1u);
    // The cell's world centre is where the file put it, and sampling there reads it.
    const Vec3d centre = grid->transform().indexToWorld(Vec3d(1, 2, 3));
    const auto bounds = clay.worldBounds();
    ASSERT_TRUE(bounds.has_value());
    EXPECT_NEAR((bounds->getCenter() - centre).length(), 0.0, 1e-12);
    EXPECT_FLOAT_EQ(clay.sample({centre})[0], 0.5f);
    EXPECT_FLOAT_EQ(clay.sample({centre + Vec3d(0.125, 0.0, 0.0)})[0], 0.375f) << "a quarter voxel off: trilinear";
    // Saved and read back, the file's transform is the same.
    const Clay back = Clay::fromBytes(clay.toBytes());
    EXPECT_EQ(back.origin(), translation);
    expectSameDensity(back.grid(), clay.grid());
    // A tile stays a tile: nothing is moved, so nothing is split.
    auto tiled = openvdb::FloatGrid::create(0.0f);
    tiled->tree().addTile(2, Coord(0), 1.0f, true); // 128^3 cells
    tiled->transform().postTranslate(Vec3d(3.25, 0.0, 0.0));
    const Clay kept = Clay::fromGrid(tiled);
    EXPECT_EQ(kept.activeVoxelCount(), 128u * 128u * 128u);
    EXPECT_EQ(kept.statistics().leafCount, 0u);
    EXPECT_EQ(kept.statistics().tileCount, 1u);
    EXPECT_NEAR(kept.worldBounds()->min().x(), 3.25 - 0.5, 1e-12);
}

TEST(VolumesIn, RotationsUnevenScalesAndFarTranslationsAreRefusedSayingWhich)
{
    auto rotated = fog("density", 0.5f);
    rotated->transform().postRotate(0.3, openvdb::math::Z_AXIS);
    EXPECT_NE(messageOf([&] { Clay::fromGrid(rotated); }).find("rotated or sheared"), std::string::npos);
    auto uneven = fog("density", 0.5f);
    uneven->setTransform(openvdb::math::Transform::createLinearTransform(openvdb::Mat4d(
        1, 0, 0, 0, 0, 2, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1)));
    EXPECT_NE(messageOf([&] { Clay::fromGrid(uneven); }).find("scales the axes unevenly (voxel size (1, 2, 1))"),
              std::string::npos);
    auto far = fog("density", 0.5f);
    far->transform().postTranslate(Vec3d(double(1 << 30), 0.0, 0.0));
    EXPECT_THROW(Clay::fromGrid(far), InvalidArgument);
}

TEST(VolumesIn, ALevelSetSavedBesideTheDensityHasItsZeroCrossingOnTheIsoSurfaceAndLoadsBack)
{
    const Clay clay = makeSphere(5.0, 0.5, Vec3d(0.25, 0.0, 1.0));
    const std::string path = scratchFile("with_surface.vdb").string();
    clay.save(path, /*withLevelSet=*/true);
    openvdb::io::File file(path);
    file.open();
    const auto grids = file.getGrids();
    ASSERT_EQ(grids->size(), 2u);
    EXPECT_EQ((*grids)[0]->getName(), "density");
    EXPECT_EQ((*grids)[1]->getName(), "surface");
    auto surface = openvdb::gridPtrCast<openvdb::FloatGrid>((*grids)[1]);
    ASSERT_TRUE(surface);
    EXPECT_EQ(surface->getGridClass(), openvdb::GRID_LEVEL_SET);
    EXPECT_DOUBLE_EQ(surface->voxelSize()[0], 0.5);
    // Every vertex of the clay's iso surface lies on the level set's zero crossing.
    const TriangleMesh mesh = clay.mesh();
    openvdb::tools::GridSampler<openvdb::FloatGrid, openvdb::tools::BoxSampler> sampler(*surface);
    double worst = 0.0;
    for (const auto& v : mesh.vertices) worst = std::max(worst, std::abs(double(sampler.wsSample(Vec3d(v)))));
    EXPECT_LT(worst, 0.1 * 0.5); // a tenth of a voxel: the level set's trilinear interpolation of a curved surface
    // The default load takes the density, bit for bit; the level set loads as the same surface.
    expectSameDensity(Clay::load(path).grid(), clay.grid());
    const Clay back = Clay::load(path, "surface");
    // The same surface, meshed from the ramp the level set becomes: within 1.5 % (radius 10 voxels).
    EXPECT_NEAR(enclosedVolume(back.mesh()) / enclosedVolume(mesh), 1.0, 0.015);
}

TEST(VolumesIn, ARootAnnouncingBillionsOfChildrenInAFewBytesIsRefusedAtItsFirstMissingRead)
{
    // One root tile: the topology is the buffer count (1), the background (0), the tile count (1),
    // the child count (0), then the tile. OpenVDB's RootNode::readTopology makes a node of 262 KB
    // for each child it is told of, before reading it: the first missing read must end it.
    auto grid = fog("density", 0.5f);
    grid->tree().clear();
    grid->tree().addTile(3, Coord(0), 1.0f, true);
    std::string bytes = streamBytes({grid});
    const char counts[] = {1, 0, 0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0};
    const auto at = bytes.find(std::string(counts, sizeof(counts)));
    ASSERT_NE(at, std::string::npos);
    EXPECT_NO_THROW(Clay::fromBytes(bytes).activeVoxelCount());
    std::memset(&bytes[at + 12], 0xFF, 4);
    const std::string message = messageOf([&] { Clay::fromBytes(bytes); });
    EXPECT_NE(message.find("the grid \"density\" announces more data than the file holds"), std::string::npos) << message;
}
