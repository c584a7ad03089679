// Mesh extraction, CGAL measures, the four export formats (read back with minimal parsers; their
// axes, scale, names and normals) and atomic file writes.
#include "vdbclay/io/AtomicFile.h"
#include "vdbclay/core/Errors.h"
#include "vdbclay/core/Mesh.h"
#include "vdbclay/core/Version.h"

#include <openvdb/openvdb.h>
#include <openvdb/tools/Prune.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include <unistd.h>

namespace fs = std::filesystem;
using openvdb::Vec3d;
using openvdb::Vec3I;
using openvdb::Vec3s;
using vdbclay::TriangleMesh;

namespace {

constexpr double kPi = 3.14159265358979323846;

/// A fog sphere of radius r voxels centred on the origin: density clamp(0.5 - (|p| - r), 0, 1)
/// at voxel centres, so its iso-0.6 surface lies at radius r - 0.1 voxels. Pruned, so the
/// interior is made of tiles.
openvdb::FloatGrid::Ptr fogSphere(double radiusVoxels, double voxelSize)
{
    auto grid = openvdb::FloatGrid::create(0.f);
    grid->setTransform(openvdb::math::Transform::createLinearTransform(voxelSize));
    grid->setGridClass(openvdb::GRID_FOG_VOLUME);
    auto accessor = grid->getAccessor();
    const int n = static_cast<int>(std::ceil(radiusVoxels)) + 1;
    for (int i = -n; i <= n; ++i) {
        for (int j = -n; j <= n; ++j) {
            for (int k = -n; k <= n; ++k) {
                const double d = std::sqrt(double(i * i + j * j + k * k));
                const double density = std::clamp(0.5 - (d - radiusVoxels), 0.0, 1.0);
                if (density > 0.0) accessor.setValue(openvdb::Coord(i, j, k), static_cast<float>(density));
            }
        }
    }
    openvdb::tools::prune(grid->tree());
    return grid;
}

/// The unit cube [0, 1]^3 moved by `offset`, 12 triangles wound counter-clockwise seen from
/// outside. Vertex i has coordinates (i & 1, i >> 1 & 1, i >> 2 & 1).
TriangleMesh cube(const Vec3s& offset = Vec3s(0.f))
{
    TriangleMesh mesh;
    for (unsigned i = 0; i < 8; ++i) mesh.vertices.push_back(offset + Vec3s(i & 1, i >> 1 & 1, i >> 2 & 1));
    mesh.triangles = {{0, 2, 1}, {1, 2, 3}, {4, 5, 6}, {5, 7, 6}, {0, 1, 4}, {1, 5, 4},
                      {2, 6, 3}, {3, 6, 7}, {0, 4, 2}, {2, 4, 6}, {1, 3, 5}, {3, 7, 5}};
    return mesh;
}

TriangleMesh reversed(TriangleMesh mesh)
{
    for (Vec3I& t : mesh.triangles) std::swap(t[1], t[2]);
    return mesh;
}

template <typename Exception, typename Function>
std::string messageOf(Function&& function)
{
    try {
        function();
    } catch (const Exception& e) {
        return e.what();
    }
    ADD_FAILURE() << "no exception thrown";
    return {};
}

std::string readFile(const fs::path& path)
{
    std::ifstream in(path, std::ios::binary);
    EXPECT_TRUE(in.good()) << "cannot open " << path;
    std::ostringstream content;
    content << in.rdbuf();
    return content.str();
}

void writeFile(const fs::path& path, const std::string& content)
{
    std::ofstream out(path, std::ios::binary);
    out << content;
    ASSERT_TRUE(out.good());
}

std::vector<std::string> directoryEntries(const fs::path& directory)
{
    std::vector<std::string> names;
    for (const auto& entry : fs::directory_iterator(directory)) names.push_back(entry.path().filename().string());
    std::sort(names.begin(), names.end());
    return names;
}

std::uint32_t readU32(const std::string& bytes, std::size_t offset)
{
    std::uint32_t value = 0;
    for (int b = 3; b >= 0; --b) value = value << 8 | static_cast<unsigned char>(bytes.at(offset + b));
    return value;
}

std::uint16_t readU16(const std::string& bytes, std::size_t offset)
{
    return static_cast<std::uint16_t>(static_cast<unsigned char>(bytes.at(offset))
                                      | static_cast<unsigned char>(bytes.at(offset + 1)) << 8);
}

float readF32(const std::string& bytes, std::size_t offset)
{
    const std::uint32_t bits = readU32(bytes, offset);
    float value;
    std::memcpy(&value, &bits, sizeof(value));
    return value;
}

Vec3s readVec3s(const std::string& bytes, std::size_t offset)
{
    return Vec3s(readF32(bytes, offset), readF32(bytes, offset + 4), readF32(bytes, offset + 8));
}

Vec3d centroid(const TriangleMesh& mesh)
{
    Vec3d sum(0.0);
    for (const Vec3s& v : mesh.vertices) sum += Vec3d(v);
    return sum / double(mesh.vertices.size());
}

// --- A minimal reader for the JSON that saveMesh writes ---------------------------------------

/// The objects of the array `"key":[{...},{...}]`, as text.
std::vector<std::string> jsonObjects(const std::string& json, const std::string& key)
{
    const std::string start = "\"" + key + "\":[";
    std::size_t at = json.find(start);
    EXPECT_NE(at, std::string::npos) << "no " << start << " in " << json;
    std::vector<std::string> objects;
    if (at == std::string::npos) return objects;
    at += start.size();
    int depth = 0;
    std::size_t objectStart = 0;
    for (; at < json.size(); ++at) {
        const char c = json[at];
        if (c == '{' || c == '[') {
            if (depth++ == 0) objectStart = at;
        } else if (c == '}' || c == ']') {
            if (depth == 0) break; // end of the array
            if (--depth == 0) objects.push_back(json.substr(objectStart, at + 1 - objectStart));
        }
    }
    return objects;
}

std::vector<double> jsonNumbers(const std::string& json, const std::string& key)
{
    const std::string start = "\"" + key + "\":[";
    const std::size_t at = json.find(start);
    EXPECT_NE(at, std::string::npos) << "no " << start << " in " << json;
    std::vector<double> numbers;
    if (at == std::string::npos) return numbers;
    const char* p = json.c_str() + at + start.size();
    while (*p != ']') {
        char* end;
        numbers.push_back(std::strtod(p, &end));
        EXPECT_NE(end, p) << "not a number at " << p;
        if (end == p) break;
        p = *end == ',' ? end + 1 : end;
    }
    return numbers;
}

std::uint64_t jsonInteger(const std::string& json, const std::string& key)
{
    const std::string start = "\"" + key + "\":";
    const std::size_t at = json.find(start);
    EXPECT_NE(at, std::string::npos) << "no " << start << " in " << json;
    return at == std::string::npos ? 0 : std::strtoull(json.c_str() + at + start.size(), nullptr, 10);
}

/// The bytes of the BIN chunk that an accessor's bufferView covers.
std::string accessorBytes(const std::string& json, const std::string& bin, std::size_t accessor)
{
    const std::vector<std::string> accessors = jsonObjects(json, "accessors");
    const std::vector<std::string> views = jsonObjects(json, "bufferViews");
    if (accessor >= accessors.size()) {
        ADD_FAILURE() << "no accessor " << accessor;
        return {};
    }
    const std::size_t view = jsonInteger(accessors[accessor], "bufferView");
    if (view >= views.size()) {
        ADD_FAILURE() << "no bufferView " << view;
        return {};
    }
    const std::uint64_t offset = jsonInteger(views[view], "byteOffset");
    const std::uint64_t length = jsonInteger(views[view], "byteLength");
    EXPECT_LE(offset + length, bin.size());
    return bin.substr(offset, length);
}

// --- Fixture: a fresh directory per test -------------------------------------------------------

class MeshFiles : public ::testing::Test {
protected:
    void SetUp() override
    {
        const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
        mDir = fs::temp_directory_path()
               / ("vdbclay_test_mesh_" + std::to_string(::getpid()) + "_" + info->name());
        fs::remove_all(mDir);
        fs::create_directories(mDir);
    }
    void TearDown() override { fs::remove_all(mDir); }

    std::string file(const std::string& name) const { return (mDir / name).string(); }

    fs::path mDir;
};

} // namespace

// --- Extraction ---------------------------------------------------------------------------------

TEST(Meshing, FogSphereIsClosedWithTheAnalyticVolumeAndArea)
{
    const double r = 20.0;
    const auto grid = fogSphere(r, 1.0);
    ASSERT_GT(grid->tree().activeTileCount(), 0u) << "the interior should be tiles after prune";

    const TriangleMesh mesh = vdbclay::extractIsoSurface(*grid, 0.6, 0.0);
    ASSERT_GT(mesh.triangles.size(), 1000u);
    EXPECT_NO_THROW(vdbclay::validateMesh(mesh));
    EXPECT_TRUE(vdbclay::isClosed(mesh));

    const double isoRadius = r - 0.1;
    for (const Vec3s& v : mesh.vertices) ASSERT_NEAR(Vec3d(v).length(), isoRadius, 0.3) << v;

    const double analyticVolume = 4.0 / 3.0 * kPi * std::pow(isoRadius, 3);
    const double volume = vdbclay::enclosedVolume(mesh);
    EXPECT_GT(volume, 0.0);
    EXPECT_NEAR(volume / analyticVolume, 1.0, 0.015) << "volume " << volume << ", analytic " << analyticVolume;

    const double area = vdbclay::surfaceArea(mesh);
    EXPECT_NEAR(area / (4.0 * kPi * r * r), 1.0, 0.02) << "area " << area;
}

TEST(Meshing, VerticesAreInWorldUnits)
{
    // The same sphere in voxels at half the voxel size: half the radius in world units.
    const TriangleMesh unit = vdbclay::extractIsoSurface(*fogSphere(20.0, 1.0), 0.6, 0.0);
    const TriangleMesh half = vdbclay::extractIsoSurface(*fogSphere(20.0, 0.5), 0.6, 0.0);
    ASSERT_EQ(unit.triangles.size(), half.triangles.size());
    for (const Vec3s& v : half.vertices) ASSERT_NEAR(Vec3d(v).length(), 0.5 * 19.9, 0.15) << v;
    const double unitVolume = vdbclay::enclosedVolume(unit);
    EXPECT_GT(unitVolume, 0.0);
    EXPECT_NEAR(vdbclay::enclosedVolume(half), 0.125 * unitVolume, 1e-6 * unitVolume);
}

TEST(Meshing, AdaptiveMeshIsCoarserAndStillClosed)
{
    // Adaptive meshing emits triangles besides quads: both must come out outward.
    const auto grid = fogSphere(20.0, 1.0);
    const TriangleMesh fine = vdbclay::extractIsoSurface(*grid, 0.6, 0.0);
    const TriangleMesh coarse = vdbclay::extractIsoSurface(*grid, 0.6, 0.25);
    EXPECT_LT(coarse.triangles.size(), fine.triangles.size() / 2);
    EXPECT_TRUE(vdbclay::isClosed(coarse));
    const double analyticVolume = 4.0 / 3.0 * kPi * std::pow(19.9, 3);
    EXPECT_NEAR(vdbclay::enclosedVolume(coarse) / analyticVolume, 1.0, 0.025);
}

TEST(Meshing, EmptyGridGivesAnEmptyMesh)
{
    const auto grid = openvdb::FloatGrid::create(0.f);
    const TriangleMesh mesh = vdbclay::extractIsoSurface(*grid, 0.6, 0.0);
    EXPECT_TRUE(mesh.vertices.empty());
    EXPECT_TRUE(mesh.triangles.empty());
}

TEST(Meshing, RejectsBadIsoAndAdaptivity)
{
    const auto grid = fogSphere(4.0, 1.0);
    for (const double iso : {0.0, -0.5, std::nan(""), std::numeric_limits<double>::infinity()}) {
        const std::string message =
            messageOf<vdbclay::InvalidArgument>([&] { vdbclay::extractIsoSurface(*grid, iso, 0.0); });
        EXPECT_NE(message.find("iso must be a finite number > 0"), std::string::npos) << message;
    }
    for (const double adaptivity : {-0.1, 1.5, std::nan("")}) {
        const std::string message =
            messageOf<vdbclay::InvalidArgument>([&] { vdbclay::extractIsoSurface(*grid, 0.6, adaptivity); });
        EXPECT_NE(message.find("adaptivity must be in [0, 1]"), std::string::npos) << message;
    }
    EXPECT_NO_THROW(vdbclay::extractIsoSurface(*grid, 0.6, 1.0));

    grid->setGridClass(openvdb::GRID_LEVEL_SET);
    EXPECT_THROW(vdbclay::extractIsoSurface(*grid, 0.6, 0.0), vdbclay::InvalidArgument);
}

// --- Validation and measures --------------------------------------------------------------------

TEST(MeshMeasures, UnitCubeHasVolumeOneAndAreaSix)
{
    const TriangleMesh mesh = cube();
    EXPECT_TRUE(vdbclay::isClosed(mesh));
    EXPECT_NEAR(vdbclay::enclosedVolume(mesh), 1.0, 1e-9);
    EXPECT_NEAR(vdbclay::surfaceArea(mesh), 6.0, 1e-9);
}

TEST(MeshMeasures, ReversedWindingGivesNegativeVolume)
{
    EXPECT_NEAR(vdbclay::enclosedVolume(reversed(cube())), -1.0, 1e-9);

    const TriangleMesh sphere = vdbclay::extractIsoSurface(*fogSphere(20.0, 1.0), 0.6, 0.0);
    const TriangleMesh inverted = reversed(sphere);
    EXPECT_TRUE(vdbclay::isClosed(inverted));
    const double volume = vdbclay::enclosedVolume(sphere);
    EXPECT_LT(vdbclay::enclosedVolume(inverted), 0.0);
    EXPECT_NEAR(vdbclay::enclosedVolume(inverted), -volume, 1e-9 * volume);
}

TEST(MeshMeasures, OpenCubeIsNotClosed)
{
    TriangleMesh mesh = cube();
    mesh.triangles.erase(mesh.triangles.begin(), mesh.triangles.begin() + 2); // the z = 0 face
    EXPECT_FALSE(vdbclay::isClosed(mesh));
    const std::string message = messageOf<vdbclay::InvalidArgument>([&] { vdbclay::enclosedVolume(mesh); });
    EXPECT_NE(message.find("mesh is not closed"), std::string::npos) << message;
    EXPECT_NE(message.find("4 edges"), std::string::npos) << message;
    EXPECT_NEAR(vdbclay::surfaceArea(mesh), 5.0, 1e-9);
}

TEST(MeshMeasures, NonManifoldSoupIsNotClosed)
{
    TriangleMesh mesh = cube();
    mesh.triangles.push_back(mesh.triangles.front()); // three triangles on one edge
    EXPECT_FALSE(vdbclay::isClosed(mesh));
    const std::string message = messageOf<vdbclay::InvalidArgument>([&] { vdbclay::enclosedVolume(mesh); });
    EXPECT_NE(message.find("mesh is not closed"), std::string::npos) << message;
    EXPECT_NEAR(vdbclay::surfaceArea(mesh), 6.5, 1e-9);
}

TEST(MeshMeasures, TwoDisjointCubesAddUp)
{
    TriangleMesh mesh = cube();
    const TriangleMesh other = cube(Vec3s(3.f, 0.f, 0.f));
    for (const Vec3s& v : other.vertices) mesh.vertices.push_back(v);
    for (const Vec3I& t : other.triangles) mesh.triangles.push_back(t + Vec3I(8));
    EXPECT_TRUE(vdbclay::isClosed(mesh));
    EXPECT_NEAR(vdbclay::enclosedVolume(mesh), 2.0, 1e-9);
    EXPECT_NEAR(vdbclay::surfaceArea(mesh), 12.0, 1e-9);
}

TEST(MeshMeasures, EmptyMesh)
{
    const TriangleMesh mesh;
    EXPECT_TRUE(vdbclay::isClosed(mesh));
    EXPECT_EQ(vdbclay::enclosedVolume(mesh), 0.0);
    EXPECT_EQ(vdbclay::surfaceArea(mesh), 0.0);
}

TEST(MeshMeasures, ValidationNamesTheBadTriangleOrVertex)
{
    TriangleMesh badIndex = cube();
    badIndex.triangles[5][1] = 8;
    std::string message = messageOf<vdbclay::InvalidArgument>([&] { vdbclay::validateMesh(badIndex); });
    EXPECT_NE(message.find("triangle 5"), std::string::npos) << message;
    EXPECT_NE(message.find("8 vertices"), std::string::npos) << message;
    EXPECT_THROW(vdbclay::isClosed(badIndex), vdbclay::InvalidArgument);
    EXPECT_THROW(vdbclay::enclosedVolume(badIndex), vdbclay::InvalidArgument);
    EXPECT_THROW(vdbclay::surfaceArea(badIndex), vdbclay::InvalidArgument);

    for (const float bad : {std::numeric_limits<float>::quiet_NaN(), std::numeric_limits<float>::infinity()}) {
        TriangleMesh badVertex = cube();
        badVertex.vertices[3][2] = bad;
        message = messageOf<vdbclay::InvalidArgument>([&] { vdbclay::validateMesh(badVertex); });
        EXPECT_NE(message.find("vertex 3"), std::string::npos) << message;
    }
    EXPECT_NO_THROW(vdbclay::validateMesh(cube()));
}

// --- Export -------------------------------------------------------------------------------------

namespace {
// Off the origin and with coordinates that are not short binary fractions, so that the files
// must keep every digit.
const Vec3s kCubeOffset(0.1f, -2.3f, 10.25f);
} // namespace

namespace {

/// Options that write the engine's Z-up axes, at scale 1: files that read back as the mesh.
vdbclay::MeshExportOptions zUp()
{
    vdbclay::MeshExportOptions options;
    options.upAxis = vdbclay::UpAxis::Z;
    return options;
}

/// Each normal unit length and pointing away from the mesh's centre (the cube is convex).
void expectUnitOutwardNormals(const TriangleMesh& mesh, const std::vector<Vec3s>& normals)
{
    ASSERT_EQ(normals.size(), mesh.vertices.size());
    const Vec3d centre = centroid(mesh);
    for (std::size_t v = 0; v < normals.size(); ++v) {
        EXPECT_NEAR(Vec3d(normals[v]).length(), 1.0, 1e-6) << "vertex " << v;
        EXPECT_GT(Vec3d(normals[v]).dot(Vec3d(mesh.vertices[v]) - centre), 0.5) << "vertex " << v;
    }
}

/// The vertices, normals, object name and first comment of an OBJ file that saveMesh wrote.
struct ObjFile {
    TriangleMesh mesh;
    std::vector<Vec3s> normals;
    std::string name, comment;
};

ObjFile readObj(const std::string& text)
{
    ObjFile obj;
    std::istringstream in(text);
    for (std::string line; std::getline(in, line);) {
        std::istringstream fields(line);
        std::string tag;
        fields >> tag;
        if (tag == "v" || tag == "vn") {
            Vec3s v;
            fields >> v[0] >> v[1] >> v[2];
            EXPECT_FALSE(fields.fail()) << line;
            (tag == "v" ? obj.mesh.vertices : obj.normals).push_back(v);
        } else if (tag == "f") {
            // "f a//a b//b c//c": vertex v has normal v, 1-based.
            Vec3I t;
            for (int c = 0; c < 3; ++c) {
                std::string corner;
                fields >> corner;
                const std::size_t slashes = corner.find("//");
                EXPECT_NE(slashes, std::string::npos) << line;
                if (slashes == std::string::npos) return obj;
                EXPECT_EQ(corner.substr(0, slashes), corner.substr(slashes + 2)) << line;
                const unsigned long index = std::stoul(corner.substr(0, slashes));
                EXPECT_GE(index, 1u) << "OBJ indices are 1-based: " << line;
                t[c] = Vec3I::ValueType(index - 1);
            }
            obj.mesh.triangles.push_back(t);
        } else if (tag == "o") {
            obj.name = line.substr(2);
        } else if (tag == "#") {
            if (obj.comment.empty()) obj.comment = line;
        } else {
            EXPECT_TRUE(tag.empty()) << "unexpected line " << line;
        }
    }
    return obj;
}

} // namespace

TEST_F(MeshFiles, ObjRoundTrips)
{
    const TriangleMesh mesh = cube(kCubeOffset);
    vdbclay::saveMesh(mesh, file("cube.obj"), zUp());

    const ObjFile obj = readObj(readFile(file("cube.obj")));
    EXPECT_EQ(obj.mesh.vertices, mesh.vertices);
    EXPECT_EQ(obj.mesh.triangles, mesh.triangles);
    expectUnitOutwardNormals(mesh, obj.normals);
    EXPECT_EQ(obj.name, "clay");
    EXPECT_EQ(obj.comment, std::string("# vdbclay ") + vdbclay::version());
}

TEST_F(MeshFiles, PlyRoundTrips)
{
    const TriangleMesh mesh = cube(kCubeOffset);
    vdbclay::saveMesh(mesh, file("cube.ply"));
    const std::string bytes = readFile(file("cube.ply"));

    const std::string endHeader = "end_header\n";
    const std::size_t headerEnd = bytes.find(endHeader);
    ASSERT_NE(headerEnd, std::string::npos);
    std::istringstream header(bytes.substr(0, headerEnd));
    std::vector<std::string> lines;
    for (std::string line; std::getline(header, line);) {
        if (line.rfind("comment", 0) != 0) lines.push_back(line);
    }
    const std::vector<std::string> expected = {"ply",
                                               "format binary_little_endian 1.0",
                                               "element vertex 8",
                                               "property float x",
                                               "property float y",
                                               "property float z",
                                               "property float nx",
                                               "property float ny",
                                               "property float nz",
                                               "element face 12",
                                               "property list uchar int vertex_indices"};
    EXPECT_EQ(lines, expected);

    std::size_t at = headerEnd + endHeader.size();
    ASSERT_EQ(bytes.size(), at + 8 * 24 + 12 * 13);
    std::vector<Vec3s> normals;
    for (const Vec3s& v : mesh.vertices) {
        EXPECT_EQ(readVec3s(bytes, at), v);
        normals.push_back(readVec3s(bytes, at + 12));
        at += 24;
    }
    expectUnitOutwardNormals(mesh, normals);
    for (const Vec3I& t : mesh.triangles) {
        EXPECT_EQ(static_cast<unsigned char>(bytes[at]), 3);
        EXPECT_EQ(Vec3I(readU32(bytes, at + 1), readU32(bytes, at + 5), readU32(bytes, at + 9)), t);
        at += 13;
    }
}

TEST_F(MeshFiles, StlRoundTrips)
{
    const TriangleMesh mesh = cube(kCubeOffset);
    vdbclay::saveMesh(mesh, file("cube.stl"));
    const std::string bytes = readFile(file("cube.stl"));

    ASSERT_EQ(bytes.size(), 84u + 50u * 12u);
    EXPECT_NE(bytes.substr(0, 5), "solid") << "binary STL must not look like ASCII STL";
    ASSERT_EQ(readU32(bytes, 80), 12u);
    // The first triangle lies in the cube's bottom face.
    EXPECT_EQ(readVec3s(bytes, 84), Vec3s(0.f, 0.f, -1.f));

    const Vec3d centre = centroid(mesh);
    for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
        const std::size_t at = 84 + 50 * t;
        const Vec3d normal(readVec3s(bytes, at));
        EXPECT_NEAR(normal.length(), 1.0, 1e-6);
        const Vec3I& tri = mesh.triangles[t];
        Vec3d faceCentre(0.0);
        for (int c = 0; c < 3; ++c) {
            EXPECT_EQ(readVec3s(bytes, at + 12 + 12 * c), mesh.vertices[tri[c]]);
            faceCentre += Vec3d(mesh.vertices[tri[c]]) / 3.0;
        }
        EXPECT_GT(normal.dot(faceCentre - centre), 0.0) << "normal of triangle " << t << " points inward";
        EXPECT_EQ(readU16(bytes, at + 48), 0u);
    }
}

TEST_F(MeshFiles, GlbRoundTrips)
{
    const TriangleMesh mesh = cube(kCubeOffset);
    vdbclay::saveMesh(mesh, file("cube.glb"), zUp());
    const std::string bytes = readFile(file("cube.glb"));

    ASSERT_GE(bytes.size(), 20u);
    EXPECT_EQ(bytes.substr(0, 4), "glTF");
    EXPECT_EQ(readU32(bytes, 4), 2u);
    EXPECT_EQ(readU32(bytes, 8), bytes.size());

    const std::uint32_t jsonLength = readU32(bytes, 12);
    EXPECT_EQ(jsonLength % 4, 0u);
    EXPECT_EQ(bytes.substr(16, 4), "JSON");
    ASSERT_LE(20u + jsonLength + 8u, bytes.size());
    const std::string json = bytes.substr(20, jsonLength);
    ASSERT_EQ(json.find_last_not_of(' '), json.rfind('}')) << "JSON padding must be spaces: " << json;
    EXPECT_NE(json.find(R"("version":"2.0")"), std::string::npos) << json;
    EXPECT_NE(json.find(std::string(R"("generator":"vdbclay )") + vdbclay::version() + "\""), std::string::npos)
        << json;
    EXPECT_NE(json.find(R"("nodes":[{"name":"clay","mesh":0}])"), std::string::npos) << json;
    EXPECT_EQ(jsonObjects(json, "meshes").at(0).find(R"({"name":"clay",)"), 0u) << json;
    EXPECT_NE(json.find(R"("mode":4)"), std::string::npos) << json;

    const std::size_t binStart = 20 + jsonLength;
    const std::uint32_t binLength = readU32(bytes, binStart);
    EXPECT_EQ(binLength % 4, 0u);
    EXPECT_EQ(bytes.substr(binStart + 4, 4), std::string("BIN\0", 4));
    ASSERT_EQ(binStart + 8 + binLength, bytes.size());
    const std::string bin = bytes.substr(binStart + 8, binLength);
    EXPECT_EQ(jsonInteger(jsonObjects(json, "buffers").at(0), "byteLength"), binLength);

    const std::vector<std::string> accessors = jsonObjects(json, "accessors");
    ASSERT_EQ(accessors.size(), 3u);
    const std::size_t position = jsonInteger(json, "POSITION");
    const std::size_t normal = jsonInteger(json, "NORMAL");
    const std::size_t indices = jsonInteger(json, "indices");
    ASSERT_LT(std::max({position, normal, indices}), accessors.size());

    // POSITION: bounds and data.
    EXPECT_NE(accessors[position].find(R"("componentType":5126)"), std::string::npos);
    EXPECT_NE(accessors[position].find(R"("type":"VEC3")"), std::string::npos);
    EXPECT_EQ(jsonInteger(accessors[position], "count"), 8u);
    // Exactly the stored floats, read as doubles.
    const Vec3d lo(kCubeOffset), hi(kCubeOffset + Vec3s(1.f));
    EXPECT_EQ(jsonNumbers(accessors[position], "min"), std::vector<double>({lo[0], lo[1], lo[2]}));
    EXPECT_EQ(jsonNumbers(accessors[position], "max"), std::vector<double>({hi[0], hi[1], hi[2]}));
    const std::string positions = accessorBytes(json, bin, position);
    ASSERT_EQ(positions.size(), 8u * 12u);
    for (std::size_t v = 0; v < 8; ++v) EXPECT_EQ(readVec3s(positions, 12 * v), mesh.vertices[v]);

    // NORMAL: unit and outward at every corner.
    EXPECT_EQ(jsonInteger(accessors[normal], "count"), 8u);
    const std::string normals = accessorBytes(json, bin, normal);
    ASSERT_EQ(normals.size(), 8u * 12u);
    const Vec3d centre = centroid(mesh);
    for (std::size_t v = 0; v < 8; ++v) {
        const Vec3d n(readVec3s(normals, 12 * v));
        EXPECT_NEAR(n.length(), 1.0, 1e-6) << "vertex " << v;
        EXPECT_GT(n.dot(Vec3d(mesh.vertices[v]) - centre), 0.5) << "vertex " << v;
    }

    // Indices: 32-bit, the triangles in order.
    EXPECT_NE(accessors[indices].find(R"("componentType":5125)"), std::string::npos);
    EXPECT_NE(accessors[indices].find(R"("type":"SCALAR")"), std::string::npos);
    EXPECT_EQ(jsonInteger(accessors[indices], "count"), 36u);
    const std::string indexBytes = accessorBytes(json, bin, indices);
    ASSERT_EQ(indexBytes.size(), 36u * 4u);
    for (std::size_t t = 0; t < 12; ++t) {
        EXPECT_EQ(Vec3I(readU32(indexBytes, 12 * t), readU32(indexBytes, 12 * t + 4), readU32(indexBytes, 12 * t + 8)),
                  mesh.triangles[t]);
    }

    const std::vector<std::string> views = jsonObjects(json, "bufferViews");
    ASSERT_EQ(views.size(), 3u);
    EXPECT_EQ(jsonInteger(views[jsonInteger(accessors[position], "bufferView")], "target"), 34962u);
    EXPECT_EQ(jsonInteger(views[jsonInteger(accessors[indices], "bufferView")], "target"), 34963u);
}

TEST_F(MeshFiles, ExtensionIsCaseInsensitive)
{
    vdbclay::saveMesh(cube(), file("cube.GLB"));
    vdbclay::saveMesh(cube(), file("cube.Obj"));
    EXPECT_EQ(readFile(file("cube.GLB")).substr(0, 4), "glTF");
    EXPECT_NE(readFile(file("cube.Obj")).find("\nf 1//1 3//3 2//2\n"), std::string::npos);
}

TEST_F(MeshFiles, EmptyMeshWritesValidEmptyFiles)
{
    const TriangleMesh empty;
    for (const char* name : {"empty.obj", "empty.ply", "empty.stl", "empty.glb"}) {
        EXPECT_NO_THROW(vdbclay::saveMesh(empty, file(name))) << name;
    }
    const std::string obj = readFile(file("empty.obj"));
    EXPECT_EQ(obj.find("\nv "), std::string::npos);
    EXPECT_EQ(obj.find("\nf "), std::string::npos);

    const std::string ply = readFile(file("empty.ply"));
    EXPECT_NE(ply.find("element vertex 0\n"), std::string::npos);
    EXPECT_NE(ply.find("element face 0\n"), std::string::npos);
    EXPECT_EQ(ply.size(), ply.find("end_header\n") + 11);

    const std::string stl = readFile(file("empty.stl"));
    ASSERT_EQ(stl.size(), 84u);
    EXPECT_EQ(readU32(stl, 80), 0u);

    // No triangles: a scene without a mesh and no BIN chunk.
    const std::string glb = readFile(file("empty.glb"));
    ASSERT_GE(glb.size(), 20u);
    EXPECT_EQ(glb.substr(0, 4), "glTF");
    EXPECT_EQ(readU32(glb, 8), glb.size());
    EXPECT_EQ(20u + readU32(glb, 12), glb.size());
    const std::string json = glb.substr(20);
    EXPECT_NE(json.find(R"("version":"2.0")"), std::string::npos) << json;
    EXPECT_EQ(json.find("meshes"), std::string::npos) << json;
}

namespace {

/// Positions of the vertices in the file of each format, read back.
std::vector<Vec3s> filePositions(const std::string& bytes, const std::string& extension)
{
    std::vector<Vec3s> positions;
    if (extension == ".obj") return readObj(bytes).mesh.vertices;
    if (extension == ".ply") {
        std::size_t at = bytes.find("end_header\n") + 11;
        for (int v = 0; v < 8; ++v, at += 24) positions.push_back(readVec3s(bytes, at));
    } else if (extension == ".stl") {
        // The first triangle's corners: vertices 0, 2, 1 of the cube.
        for (int c = 0; c < 3; ++c) positions.push_back(readVec3s(bytes, 84 + 12 + 12 * c));
    } else {
        const std::string json = bytes.substr(20, readU32(bytes, 12));
        const std::string bin = bytes.substr(20 + json.size() + 8);
        const std::string data = accessorBytes(json, bin, jsonInteger(json, "POSITION"));
        for (std::size_t v = 0; v < data.size() / 12; ++v) positions.push_back(readVec3s(data, 12 * v));
    }
    return positions;
}

} // namespace

TEST_F(MeshFiles, EachFormatGetsItsUpAxisAndTheScale)
{
    const TriangleMesh mesh = cube(kCubeOffset);
    const auto turned = [](const Vec3s& v) { return Vec3s(v[0], v[2], -v[1]); }; // Z-up to Y-up
    struct Case {
        const char* extension;
        std::optional<vdbclay::UpAxis> upAxis;
        bool yUp;
    };
    using vdbclay::UpAxis;
    const Case cases[] = {{".glb", std::nullopt, true},  {".obj", std::nullopt, true}, {".ply", std::nullopt, false},
                          {".stl", std::nullopt, false}, {".glb", UpAxis::Z, false},   {".obj", UpAxis::Z, false},
                          {".ply", UpAxis::Y, true},     {".stl", UpAxis::Y, true}};
    for (const Case& c : cases) {
        if (!c.upAxis) EXPECT_EQ(vdbclay::defaultUpAxis(std::string("cube") + c.extension) == UpAxis::Y, c.yUp);
        vdbclay::MeshExportOptions options;
        options.upAxis = c.upAxis;
        options.scale = 0.25;
        const std::string name = file(std::string("cube") + c.extension);
        vdbclay::saveMesh(mesh, name, options);
        const std::vector<Vec3s> positions = filePositions(readFile(name), c.extension);
        const bool firstTriangleOnly = std::string(c.extension) == ".stl";
        ASSERT_EQ(positions.size(), firstTriangleOnly ? 3u : 8u) << c.extension;
        for (std::size_t i = 0; i < positions.size(); ++i) {
            const Vec3s world = mesh.vertices[firstTriangleOnly ? mesh.triangles[0][i] : i];
            const Vec3s scaled(Vec3d(world) * 0.25);
            const Vec3s expected = c.yUp ? turned(scaled) : scaled;
            EXPECT_EQ(positions[i], expected) << c.extension << " vertex " << i << " up axis given "
                                              << c.upAxis.has_value();
        }
    }
}

TEST_F(MeshFiles, YUpNormalsTurnWithThePositions)
{
    const TriangleMesh mesh = cube(kCubeOffset);
    vdbclay::saveMesh(mesh, file("cube.obj")); // Y-up by default
    const ObjFile obj = readObj(readFile(file("cube.obj")));
    TriangleMesh inFile = mesh;
    inFile.vertices = obj.mesh.vertices;
    expectUnitOutwardNormals(inFile, obj.normals);
    EXPECT_NE(obj.normals, vdbclay::vertexNormals(mesh)); // turned, not the engine's
}

TEST_F(MeshFiles, NameGoesIntoGlbAndObjEscaped)
{
    vdbclay::MeshExportOptions options;
    options.name = R"(figure "A" \ 1)";
    vdbclay::saveMesh(cube(), file("cube.glb"), options);
    vdbclay::saveMesh(cube(), file("cube.obj"), options);
    const std::string glb = readFile(file("cube.glb"));
    const std::string json = glb.substr(20, readU32(glb, 12));
    EXPECT_NE(json.find(R"("nodes":[{"name":"figure \"A\" \\ 1","mesh":0}])"), std::string::npos) << json;
    EXPECT_EQ(readObj(readFile(file("cube.obj"))).name, options.name);
}

TEST_F(MeshFiles, BadOptionsThrowAndWriteNothing)
{
    const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
    for (const double scale : {0.0, -1.0, nan, inf}) {
        vdbclay::MeshExportOptions options;
        options.scale = scale;
        const std::string message =
            messageOf<vdbclay::InvalidArgument>([&] { vdbclay::saveMesh(cube(), file("cube.glb"), options); });
        EXPECT_NE(message.find("scale must be finite and > 0"), std::string::npos) << message;
    }
    for (const char* name : {"", "two\nlines", "tab\there"}) {
        vdbclay::MeshExportOptions options;
        options.name = name;
        EXPECT_THROW(vdbclay::saveMesh(cube(), file("cube.obj"), options), vdbclay::InvalidArgument) << name;
    }
    EXPECT_TRUE(directoryEntries(mDir).empty());
}

TEST_F(MeshFiles, UnknownExtensionThrowsAndWritesNothing)
{
    for (const char* name : {"cube.fbx", "cube", "cube.obj.tmp"}) {
        const std::string message = messageOf<vdbclay::InvalidArgument>([&] { vdbclay::saveMesh(cube(), file(name)); });
        EXPECT_NE(message.find(".obj, .ply, .stl or .glb"), std::string::npos) << message;
    }
    EXPECT_TRUE(directoryEntries(mDir).empty());
}

TEST_F(MeshFiles, InvalidMeshThrowsAndWritesNothing)
{
    TriangleMesh mesh = cube();
    mesh.triangles.back()[0] = 100;
    EXPECT_THROW(vdbclay::saveMesh(mesh, file("bad.stl")), vdbclay::InvalidArgument);
    EXPECT_TRUE(directoryEntries(mDir).empty());
}

TEST_F(MeshFiles, MissingDirectoryThrowsIoError)
{
    const std::string path = file("missing/cube.obj");
    const std::string message = messageOf<vdbclay::IoError>([&] { vdbclay::saveMesh(cube(), path); });
    EXPECT_NE(message.find(path), std::string::npos) << message;
    EXPECT_NE(message.find("No such file or directory"), std::string::npos) << message;
    EXPECT_TRUE(directoryEntries(mDir).empty());
}

// --- Atomic writes ------------------------------------------------------------------------------

TEST_F(MeshFiles, AtomicWriteReplacesTheFileThroughATemporaryBesideIt)
{
    const std::string path = file("data.bin");
    writeFile(path, "old content");
    std::vector<std::string> duringWrite;
    vdbclay::writeFileAtomically(path, [&](std::ostream& out) {
        out << "new content";
        duringWrite = directoryEntries(mDir);
    });
    EXPECT_EQ(readFile(path), "new content");
    EXPECT_EQ(directoryEntries(mDir), std::vector<std::string>({"data.bin"}));

    // While the writer ran, the old file was intact and the temporary sat beside it.
    ASSERT_EQ(duringWrite.size(), 2u);
    EXPECT_EQ(duringWrite[0].rfind(".data.bin.", 0), 0u) << duringWrite[0];
    EXPECT_EQ(duringWrite[0].substr(duringWrite[0].size() - 4), ".tmp") << duringWrite[0];
    EXPECT_EQ(duringWrite[1], "data.bin");
}

TEST_F(MeshFiles, AtomicWriteThatThrowsKeepsThePreviousFile)
{
    const std::string path = file("data.bin");
    const std::string previous("previous\0content\xff", 18);
    writeFile(path, previous);

    const std::string message = messageOf<vdbclay::IoError>([&] {
        vdbclay::writeFileAtomically(path, [](std::ostream& out) {
            out << std::string(100000, 'x');
            throw std::runtime_error("writer broke");
        });
    });
    EXPECT_NE(message.find(path), std::string::npos) << message;
    EXPECT_NE(message.find("writer broke"), std::string::npos) << message;
    EXPECT_EQ(readFile(path), previous);
    EXPECT_EQ(directoryEntries(mDir), std::vector<std::string>({"data.bin"}));

    // An engine error from the writer keeps its type; the cleanup is the same.
    EXPECT_THROW(vdbclay::writeFileAtomically(path, [](std::ostream&) { throw vdbclay::InvalidArgument("bad"); }),
                 vdbclay::InvalidArgument);
    EXPECT_EQ(readFile(path), previous);
    EXPECT_EQ(directoryEntries(mDir), std::vector<std::string>({"data.bin"}));
}

TEST_F(MeshFiles, AtomicWriteWithAFailedStreamKeepsThePreviousFile)
{
    const std::string path = file("data.bin");
    writeFile(path, "previous");
    EXPECT_THROW(vdbclay::writeFileAtomically(path,
                                              [](std::ostream& out) {
                                                  out << "partial";
                                                  out.setstate(std::ios::badbit);
                                              }),
                 vdbclay::IoError);
    EXPECT_EQ(readFile(path), "previous");
    EXPECT_EQ(directoryEntries(mDir), std::vector<std::string>({"data.bin"}));
}

TEST_F(MeshFiles, AtomicWriteRejectsMissingDirectoryEmptyPathAndDirectory)
{
    const std::string missing = file("missing/data.bin");
    const std::string message =
        messageOf<vdbclay::IoError>([&] { vdbclay::writeFileAtomically(missing, [](std::ostream& out) { out << "x"; }); });
    EXPECT_NE(message.find(missing), std::string::npos) << message;
    EXPECT_NE(message.find("No such file or directory"), std::string::npos) << message;

    EXPECT_THROW(vdbclay::writeFileAtomically("", [](std::ostream& out) { out << "x"; }), vdbclay::IoError);

    fs::create_directory(mDir / "sub");
    for (const std::string& path : {file("sub"), file("sub") + "/"}) {
        EXPECT_THROW(vdbclay::writeFileAtomically(path, [](std::ostream& out) { out << "x"; }), vdbclay::IoError)
            << path;
    }
    EXPECT_TRUE(fs::is_directory(mDir / "sub"));
    EXPECT_TRUE(fs::is_empty(mDir / "sub"));
    EXPECT_EQ(directoryEntries(mDir), std::vector<std::string>({"sub"}));
}
