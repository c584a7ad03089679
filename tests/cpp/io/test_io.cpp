// The .vdb file and byte round trips, and validation of what is loaded.
#include "Fixtures.h"

#include "vdbclay/core/Errors.h"

#include <openvdb/io/File.h>

#include <filesystem>
#include <fstream>

using namespace vdbclay;
using namespace vdbclay::testing;
using openvdb::Vec3d;
namespace fs = std::filesystem;

namespace {

fs::path scratchDir(const std::string& name)
{
    const fs::path dir = fs::temp_directory_path() / ("vdbclay_test_" + name + "_" + std::to_string(::getpid()));
    fs::remove_all(dir);
    fs::create_directories(dir);
    return dir;
}

void writeGrid(const fs::path& path, openvdb::GridBase::Ptr grid)
{
    openvdb::io::File file(path.string());
    file.write({grid});
    file.close();
}

Clay sculpted()
{
    Clay clay(0.5, 0.55);
    clay.addSphere(Vec3d(1.0, 2.0, 3.0), 6.0);
    clay.removeBox(Vec3d(0.0), Vec3d(4.0), 0.6);
    return clay;
}

} // namespace

TEST(Io, VdbFileRoundTripIsExact)
{
    const fs::path dir = scratchDir("roundtrip");
    const Clay clay = sculpted();
    clay.save((dir / "clay.vdb").string());
    const Clay back = Clay::load((dir / "clay.vdb").string());
    expectSameDensity(back.grid(), clay.grid());
    EXPECT_EQ(back.voxelSize(), 0.5);
    EXPECT_EQ(back.iso(), 0.55);
    EXPECT_EQ(back.mass(), clay.mass());
    fs::remove_all(dir);
}

TEST(Io, BytesRoundTripIsExact)
{
    const Clay clay = sculpted();
    const Clay back = Clay::fromBytes(clay.toBytes());
    expectSameDensity(back.grid(), clay.grid());
    EXPECT_EQ(back.iso(), clay.iso());
}

TEST(Io, FileHoldsAFogVolumeNamedDensity)
{
    const fs::path dir = scratchDir("format");
    sculpted().save((dir / "clay.vdb").string());
    openvdb::io::File file((dir / "clay.vdb").string());
    file.open();
    auto grids = file.getGrids();
    ASSERT_EQ(grids->size(), 1u);
    const auto& g = grids->front();
    EXPECT_EQ(g->getName(), "density");
    EXPECT_EQ(g->getGridClass(), openvdb::GRID_FOG_VOLUME);
    EXPECT_TRUE(g->isType<openvdb::FloatGrid>());
    EXPECT_DOUBLE_EQ(g->voxelSize()[0], 0.5);
    fs::remove_all(dir);
}

TEST(Io, SaveReplacesAtomicallyAndLeavesNoTemporaryFiles)
{
    const fs::path dir = scratchDir("atomic");
    const std::string path = (dir / "clay.vdb").string();
    makeSphere(3.0).save(path);
    sculpted().save(path);
    EXPECT_EQ(std::distance(fs::directory_iterator(dir), fs::directory_iterator()), 1);
    expectSameDensity(Clay::load(path).grid(), sculpted().grid());
    // A save that cannot happen leaves the previous file as it was.
    EXPECT_THROW(makeSphere(3.0).save((dir / "missing" / "clay.vdb").string()), IoError);
    EXPECT_THROW(makeSphere(3.0).save(dir.string()), IoError);
    expectSameDensity(Clay::load(path).grid(), sculpted().grid());
    fs::remove_all(dir);
}

TEST(Io, LoadRejectsWhatIsNotAClay)
{
    const fs::path dir = scratchDir("invalid");
    std::ofstream(dir / "garbage.vdb") << "this is not a vdb file at all";
    auto named = openvdb::Int32Grid::create(0);
    named->setName("temperature");
    writeGrid(dir / "noname.vdb", named);
    auto vec = openvdb::Vec3SGrid::create();
    vec->setName("density");
    writeGrid(dir / "vector.vdb", vec);
    auto negative = openvdb::FloatGrid::create(0.0f);
    negative->setName("density");
    negative->tree().setValue(openvdb::Coord(1, 2, 3), -0.5f);
    writeGrid(dir / "negative.vdb", negative);
    auto nan = openvdb::FloatGrid::create(0.0f);
    nan->setName("density");
    nan->tree().setValue(openvdb::Coord(1, 2, 3), std::numeric_limits<float>::quiet_NaN());
    writeGrid(dir / "nan.vdb", nan);
    auto skew = openvdb::FloatGrid::create(0.0f);
    skew->setName("density");
    skew->setTransform(openvdb::math::Transform::createLinearTransform(openvdb::math::Mat4d(
        2, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1)));
    writeGrid(dir / "skew.vdb", skew);
    for (const char* name : {"absent.vdb", "garbage.vdb", "noname.vdb", "vector.vdb", "negative.vdb", "nan.vdb",
                             "skew.vdb"}) {
        SCOPED_TRACE(name);
        EXPECT_THROW(Clay::load((dir / name).string()), IoError);
    }
    EXPECT_THROW(Clay::fromBytes("not a vdb"), IoError);
    // Files cut short near their end (an interrupted copy) are refused, not read as garbage.
    const std::string bytes = sculpted().toBytes();
    for (std::size_t cut : {1, 7, 64, 200}) {
        SCOPED_TRACE(cut);
        EXPECT_THROW(Clay::fromBytes(bytes.substr(0, bytes.size() - cut)), IoError);
    }
    fs::remove_all(dir);
}
