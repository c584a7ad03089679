// Mesh export to OBJ, binary PLY, binary STL and binary glTF (GLB). Binary formats are written
// little-endian byte by byte, whatever the host's byte order.
#include "vdbclay/io/AtomicFile.h"
#include "vdbclay/core/Errors.h"
#include "vdbclay/core/Mesh.h"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <limits>
#include <string_view>

namespace vdbclay {

namespace {

enum class Format { Obj, Ply, Stl, Glb };

Format formatOf(const std::string& path)
{
    std::string extension = std::filesystem::path(path).extension().string();
    std::transform(extension.begin(), extension.end(), extension.begin(),
                   [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
    if (extension == ".obj") return Format::Obj;
    if (extension == ".ply") return Format::Ply;
    if (extension == ".stl") return Format::Stl;
    if (extension == ".glb") return Format::Glb;
    throw InvalidArgument("cannot save a mesh to '" + path + "': unknown extension '" + extension
                          + "'; use .obj, .ply, .stl or .glb");
}

/// Collects output in a buffer of about 1 MiB so that a large mesh costs few stream calls.
class OutputBuffer {
public:
    explicit OutputBuffer(std::ostream& out) : mOut(out) { mBuffer.reserve(kCapacity + 64); }

    void text(std::string_view s)
    {
        mBuffer.append(s);
        flushIfFull();
    }
    /// Shortest decimal form that reads back as the same float.
    void number(float value)
    {
        char digits[32];
        mBuffer.append(digits, std::to_chars(digits, digits + sizeof(digits), value).ptr);
        flushIfFull();
    }
    void number(std::uint64_t value)
    {
        char digits[24];
        mBuffer.append(digits, std::to_chars(digits, digits + sizeof(digits), value).ptr);
        flushIfFull();
    }

    void u8(std::uint8_t value) { littleEndian(value, 1); }
    void u16(std::uint16_t value) { littleEndian(value, 2); }
    void u32(std::uint32_t value) { littleEndian(value, 4); }
    void f32(float value)
    {
        std::uint32_t bits;
        std::memcpy(&bits, &value, sizeof(bits));
        littleEndian(bits, 4);
    }
    void f32(const openvdb::Vec3s& v)
    {
        f32(v[0]);
        f32(v[1]);
        f32(v[2]);
    }
    void fill(char c, std::size_t count)
    {
        mBuffer.append(count, c);
        flushIfFull();
    }

    void flush()
    {
        mOut.write(mBuffer.data(), static_cast<std::streamsize>(mBuffer.size()));
        mBuffer.clear();
    }

private:
    static constexpr std::size_t kCapacity = 1 << 20;

    void littleEndian(std::uint32_t value, int bytes)
    {
        for (int b = 0; b < bytes; ++b) mBuffer.push_back(static_cast<char>((value >> (8 * b)) & 0xff));
        flushIfFull();
    }
    void flushIfFull()
    {
        if (mBuffer.size() >= kCapacity) flush();
    }

    std::ostream& mOut;
    std::string mBuffer;
};

/// Twice the triangle's area times its unit normal, in double.
openvdb::Vec3d areaVector(const TriangleMesh& mesh, const openvdb::Vec3I& t)
{
    const openvdb::Vec3d a(mesh.vertices[t[0]]), b(mesh.vertices[t[1]]), c(mesh.vertices[t[2]]);
    return (b - a).cross(c - a);
}

void writeObj(const TriangleMesh& mesh, OutputBuffer& out)
{
    out.text("# vdbclay\n");
    for (const openvdb::Vec3s& v : mesh.vertices) {
        out.text("v ");
        out.number(v[0]);
        out.text(" ");
        out.number(v[1]);
        out.text(" ");
        out.number(v[2]);
        out.text("\n");
    }
    for (const openvdb::Vec3I& t : mesh.triangles) {
        out.text("f ");
        out.number(std::uint64_t(t[0]) + 1);
        out.text(" ");
        out.number(std::uint64_t(t[1]) + 1);
        out.text(" ");
        out.number(std::uint64_t(t[2]) + 1);
        out.text("\n");
    }
}

void writePly(const TriangleMesh& mesh, OutputBuffer& out)
{
    out.text("ply\nformat binary_little_endian 1.0\ncomment vdbclay\nelement vertex ");
    out.number(std::uint64_t(mesh.vertices.size()));
    out.text("\nproperty float x\nproperty float y\nproperty float z\nelement face ");
    out.number(std::uint64_t(mesh.triangles.size()));
    out.text("\nproperty list uchar int vertex_indices\nend_header\n");
    for (const openvdb::Vec3s& v : mesh.vertices) out.f32(v);
    for (const openvdb::Vec3I& t : mesh.triangles) {
        out.u8(3);
        out.u32(t[0]);
        out.u32(t[1]);
        out.u32(t[2]);
    }
}

void writeStl(const TriangleMesh& mesh, OutputBuffer& out)
{
    // A binary STL header must not start with "solid", which readers take for ASCII STL.
    const std::string_view header = "vdbclay binary STL";
    out.text(header);
    out.fill('\0', 80 - header.size());
    out.u32(static_cast<std::uint32_t>(mesh.triangles.size()));
    for (const openvdb::Vec3I& t : mesh.triangles) {
        openvdb::Vec3d normal = areaVector(mesh, t);
        const double length = normal.length();
        // A zero normal tells readers to compute it from the vertices (degenerate triangle).
        normal = length > 0.0 ? normal / length : openvdb::Vec3d(0.0);
        out.f32(openvdb::Vec3s(normal));
        out.f32(mesh.vertices[t[0]]);
        out.f32(mesh.vertices[t[1]]);
        out.f32(mesh.vertices[t[2]]);
        out.u16(0);
    }
}

constexpr std::size_t paddingTo4(std::size_t size) { return (4 - size % 4) % 4; }

/// The GLB JSON chunk. A mesh without triangles becomes a scene without a mesh: glTF forbids
/// accessors of zero elements, and vertices alone would draw nothing.
std::string gltfJson(const TriangleMesh& mesh, std::uint64_t binSize)
{
    std::string json;
    json.reserve(1024);
    const auto put = [&json](auto value) {
        char digits[32];
        json.append(digits, std::to_chars(digits, digits + sizeof(digits), value).ptr);
    };

    json += R"({"asset":{"version":"2.0","generator":"vdbclay"},"scene":0,)";
    if (mesh.triangles.empty()) {
        json += R"("scenes":[{}]})";
        return json;
    }
    const std::uint64_t vertexCount = mesh.vertices.size(), indexCount = 3 * std::uint64_t(mesh.triangles.size());
    const std::uint64_t vertexBytes = 12 * vertexCount;

    json += R"("scenes":[{"nodes":[0]}],"nodes":[{"mesh":0}],)";
    json += R"("meshes":[{"primitives":[{"attributes":{"POSITION":0,"NORMAL":1},"indices":2,"mode":4}]}],)";
    json += R"("buffers":[{"byteLength":)";
    put(binSize);
    json += R"(}],"bufferViews":[{"buffer":0,"byteOffset":0,"byteLength":)";
    put(vertexBytes);
    json += R"(,"target":34962},{"buffer":0,"byteOffset":)";
    put(vertexBytes);
    json += R"(,"byteLength":)";
    put(vertexBytes);
    json += R"(,"target":34962},{"buffer":0,"byteOffset":)";
    put(2 * vertexBytes);
    json += R"(,"byteLength":)";
    put(4 * indexCount);
    json += R"(,"target":34963}],"accessors":[{"bufferView":0,"componentType":5126,"count":)";
    put(vertexCount);

    // glTF requires min and max of POSITION. Each float is written as the shortest decimal of
    // its exact double value, so a reader parsing doubles or floats gets the stored value.
    openvdb::Vec3s lo = mesh.vertices.front(), hi = lo;
    for (const openvdb::Vec3s& v : mesh.vertices) {
        lo = openvdb::math::minComponent(lo, v);
        hi = openvdb::math::maxComponent(hi, v);
    }
    const auto putVec = [&](const openvdb::Vec3s& v) {
        json += '[';
        for (int a = 0; a < 3; ++a) {
            if (a > 0) json += ',';
            put(double(v[a]));
        }
        json += ']';
    };
    json += R"(,"type":"VEC3","min":)";
    putVec(lo);
    json += R"(,"max":)";
    putVec(hi);
    json += R"(},{"bufferView":1,"componentType":5126,"count":)";
    put(vertexCount);
    json += R"(,"type":"VEC3"},{"bufferView":2,"componentType":5125,"count":)";
    put(indexCount);
    json += R"(,"type":"SCALAR"}]})";
    return json;
}

/// Area-weighted vertex normals, unit length as glTF requires.
std::vector<openvdb::Vec3s> vertexNormals(const TriangleMesh& mesh)
{
    std::vector<openvdb::Vec3d> sums(mesh.vertices.size(), openvdb::Vec3d(0.0));
    for (const openvdb::Vec3I& t : mesh.triangles) {
        const openvdb::Vec3d n = areaVector(mesh, t);
        sums[t[0]] += n;
        sums[t[1]] += n;
        sums[t[2]] += n;
    }
    std::vector<openvdb::Vec3s> normals(sums.size());
    for (std::size_t v = 0; v < sums.size(); ++v) {
        const double length = sums[v].length();
        // A vertex of degenerate triangles only has no direction; any unit vector is valid.
        normals[v] = length > 0.0 ? openvdb::Vec3s(sums[v] / length) : openvdb::Vec3s(0.f, 0.f, 1.f);
    }
    return normals;
}

constexpr std::uint32_t kGlbMagic = 0x46546C67;     // "glTF"
constexpr std::uint32_t kGlbJsonChunk = 0x4E4F534A; // "JSON"
constexpr std::uint32_t kGlbBinChunk = 0x004E4942;  // "BIN\0"

/// Sizes of a GLB file: positions, normals and indices in one buffer, no BIN chunk without
/// triangles.
struct GlbLayout {
    std::string json;
    std::uint64_t binSize = 0;
    std::uint64_t totalSize = 0;
};

GlbLayout glbLayout(const TriangleMesh& mesh)
{
    GlbLayout layout;
    if (!mesh.triangles.empty())
        layout.binSize = 24 * std::uint64_t(mesh.vertices.size()) + 12 * std::uint64_t(mesh.triangles.size());
    layout.json = gltfJson(mesh, layout.binSize);
    layout.totalSize = 12 + 8 + layout.json.size() + paddingTo4(layout.json.size());
    if (layout.binSize > 0) layout.totalSize += 8 + layout.binSize + paddingTo4(layout.binSize);
    return layout;
}

void writeGlb(const TriangleMesh& mesh, const GlbLayout& layout, OutputBuffer& out)
{
    out.u32(kGlbMagic);
    out.u32(2);
    out.u32(static_cast<std::uint32_t>(layout.totalSize));
    out.u32(static_cast<std::uint32_t>(layout.json.size() + paddingTo4(layout.json.size())));
    out.u32(kGlbJsonChunk);
    out.text(layout.json);
    out.fill(' ', paddingTo4(layout.json.size()));
    if (layout.binSize == 0) return;

    out.u32(static_cast<std::uint32_t>(layout.binSize + paddingTo4(layout.binSize)));
    out.u32(kGlbBinChunk);
    for (const openvdb::Vec3s& v : mesh.vertices) out.f32(v);
    for (const openvdb::Vec3s& n : vertexNormals(mesh)) out.f32(n);
    for (const openvdb::Vec3I& t : mesh.triangles) {
        out.u32(t[0]);
        out.u32(t[1]);
        out.u32(t[2]);
    }
    out.fill('\0', paddingTo4(layout.binSize)); // none today: every element is 4-byte aligned
}

/// The size fields of each binary format, checked before anything is written.
void checkFormatLimits(const TriangleMesh& mesh, Format format, const std::string& path, std::uint64_t glbSize)
{
    const auto tooLarge = [&](const std::string& what) {
        throw InvalidArgument("cannot save the mesh to '" + path + "': " + what
                              + "; save it as .obj, which has no size limit");
    };
    if (format == Format::Ply && mesh.vertices.size() > std::size_t(std::numeric_limits<std::int32_t>::max()))
        tooLarge("PLY stores vertex indices as 32-bit signed integers, and the mesh has "
                 + std::to_string(mesh.vertices.size()) + " vertices");
    if (format == Format::Stl && mesh.triangles.size() > std::numeric_limits<std::uint32_t>::max())
        tooLarge("binary STL counts triangles in 32 bits, and the mesh has " + std::to_string(mesh.triangles.size()));
    if (format == Format::Glb && glbSize > std::numeric_limits<std::uint32_t>::max())
        tooLarge("a GLB file is at most 4 GiB, and this one would take " + std::to_string(glbSize) + " bytes");
}

} // namespace

void saveMesh(const TriangleMesh& mesh, const std::string& path)
{
    validateMesh(mesh);
    const Format format = formatOf(path);

    GlbLayout glb;
    if (format == Format::Glb) glb = glbLayout(mesh);
    checkFormatLimits(mesh, format, path, glb.totalSize);

    writeFileAtomically(path, [&](std::ostream& stream) {
        OutputBuffer out(stream);
        switch (format) {
        case Format::Obj: writeObj(mesh, out); break;
        case Format::Ply: writePly(mesh, out); break;
        case Format::Stl: writeStl(mesh, out); break;
        case Format::Glb: writeGlb(mesh, glb, out); break;
        }
        out.flush();
    });
}

} // namespace vdbclay
