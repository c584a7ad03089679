// Writes the fuzz target's seed corpus (corpus/load): small .vdb files of each kind the loader
// meets, valid and not: clays as vdbclay writes them (with and without the level set), a level
// set, a translated grid and a file with another grid as other tools write them (io::File, with
// grid offsets), and copies cut short or with a patched header field. Run by
// scripts/fuzz.sh --make-corpus; the files are kept in the repository.
#include "vdbclay/core/Clay.h"

#include <openvdb/io/File.h>
#include <openvdb/io/Stream.h>
#include <openvdb/tools/LevelSetSphere.h>

#include <cstdio>
#include <cstring>
#include <fstream>
#include <iterator>
#include <string>

namespace {

std::string gDir;

void put(const std::string& name, const std::string& bytes)
{
    std::ofstream((gDir + "/" + name).c_str(), std::ios::binary) << bytes;
    std::printf("%-28s %6zu bytes\n", name.c_str(), bytes.size());
}

/// The bytes io::File writes (with grid offsets), as other tools write .vdb files.
std::string fileBytes(const openvdb::GridPtrVec& grids)
{
    const std::string path = gDir + "/.scratch.vdb";
    openvdb::io::File file(path);
    file.write(grids);
    file.close();
    std::ifstream in(path, std::ios::binary);
    std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    std::remove(path.c_str());
    return bytes;
}

std::string patched(std::string bytes, const std::string& from, const std::string& to, int occurrence = 0)
{
    std::size_t at = bytes.find(from);
    for (int i = 0; i < occurrence && at != std::string::npos; ++i) at = bytes.find(from, at + 1);
    if (at != std::string::npos) bytes.replace(at, from.size(), to);
    return bytes;
}

void writeVdbclayFiles()
{
    // Away from the origin, so that one node of each level holds it: a grid straddling the origin
    // writes the masks of eight 4096^3 nodes (76 KB for these few cells).
    vdbclay::Clay clay(0.5);
    clay.addSphere(openvdb::Vec3d(8.25, 8.0, 8.5), 1.5);
    clay.removeBox(openvdb::Vec3d(8.0), openvdb::Vec3d(10.0), 0.5);
    const std::string valid = clay.toBytes();
    put("clay.vdb", valid);
    clay.save(gDir + "/clay_with_surface.vdb", /*withLevelSet=*/true);
    std::ifstream in(gDir + "/clay_with_surface.vdb", std::ios::binary);
    const std::string both((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    put("clay_with_surface.vdb", both);
    put("truncated_half.vdb", valid.substr(0, valid.size() / 2));
    put("truncated_header.vdb", valid.substr(0, 60));
    std::string newer = valid;
    std::memset(&newer[8], 0xFF, 4);
    put("version_patched.vdb", newer);
    std::string offsets = valid;
    offsets[20] = 1; // claims grid offsets it does not have
    put("offsets_claimed.vdb", offsets);
    put("type_patched.vdb", patched(valid, "Tree_float_5_4_3", "Tree_int32_5_4_3"));
    put("second_type_patched.vdb", patched(both, "Tree_float_5_4_3", "Tree_int32_5_4_3", 1));
    put("class_patched.vdb", patched(both, "fog volume", "level set "));
}

void writeOtherToolsFiles()
{
    auto sphere = openvdb::tools::createLevelSetSphere<openvdb::FloatGrid>(1.5f, openvdb::Vec3f(4.0f), 0.5f, 2.0f);
    sphere->setName("ls");
    put("level_set.vdb", fileBytes({sphere}));
    auto moved = openvdb::FloatGrid::create(0.0f);
    moved->setName("density");
    moved->tree().setValueOn(openvdb::Coord(9, 10, 11), 0.75f);
    moved->tree().addTile(1, openvdb::Coord(128, 8, 8), 0.5f, true);
    moved->transform().postTranslate(openvdb::Vec3d(2.0, -1.0, 3.0));
    put("translated_with_tile.vdb", fileBytes({moved}));
    auto velocity = openvdb::Vec3SGrid::create();
    velocity->setName("v");
    velocity->tree().setValueOn(openvdb::Coord(8), openvdb::Vec3s(1.0f));
    put("vector_then_density.vdb", fileBytes({velocity, moved}));
    auto tile = openvdb::FloatGrid::create(0.0f);
    tile->setName("density");
    tile->tree().addTile(3, openvdb::Coord(0), 1.0f, true); // one root tile: a few hundred bytes
    put("root_tile.vdb", fileBytes({tile}));
}

} // namespace

int main(int argc, char** argv)
{
    if (argc != 2) {
        std::fprintf(stderr, "usage: %s <corpus directory>\n", argv[0]);
        return 2;
    }
    gDir = argv[1];
    openvdb::initialize();
    writeVdbclayFiles();
    writeOtherToolsFiles();
    return 0;
}
