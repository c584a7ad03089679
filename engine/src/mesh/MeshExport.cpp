// Mesh export to OBJ, binary PLY, binary STL and binary glTF (GLB), with vertex normals, turned
// to each format's up axis and scaled to its units (MeshExportOptions in core/Mesh.h). Binary formats are written
// little-endian byte by byte, whatever the host's byte order.
#include "vdbclay/io/AtomicFile.h"
#include "vdbclay/core/Errors.h"
#include "vdbclay/core/Mesh.h"
#include "vdbclay/core/Version.h"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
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
openvdb::Vec3d areaVector(const std::vector<openvdb::Vec3s>& vertices, const openvdb::Vec3I& t)
{
    const openvdb::Vec3d a(vertices[t[0]]), b(vertices[t[1]]), c(vertices[t[2]]);
    return (b - a).cross(c - a);
}

/// The mesh as the file holds it: positions scaled and turned to the file's up axis, normals
/// turned with them (a rotation and a positive scale keep unit normals unit and outward).
struct FileGeometry {
    std::vector<openvdb::Vec3s> positions, normals;
    const std::vector<openvdb::Vec3I>& triangles;
};

openvdb::Vec3s toFileAxes(const openvdb::Vec3s& v, UpAxis up)
{
    return up == UpAxis::Y ? openvdb::Vec3s(v[0], v[2], -v[1]) : v;
}

FileGeometry fileGeometry(const TriangleMesh& mesh, UpAxis up, double scale, bool withNormals)
{
    FileGeometry g{{}, {}, mesh.triangles};
    g.positions.resize(mesh.vertices.size());
    for (std::size_t v = 0; v < mesh.vertices.size(); ++v)
        g.positions[v] = toFileAxes(openvdb::Vec3s(openvdb::Vec3d(mesh.vertices[v]) * scale), up);
    if (withNormals) {
        g.normals = vertexNormals(mesh);
        for (openvdb::Vec3s& n : g.normals) n = toFileAxes(n, up);
    }
    return g;
}

/// The first lines of a text header: who wrote the file and how to read its axes and units.
std::string provenance(const char* prefix, UpAxis up, double scale)
{
    char digits[32];
    const std::string scaleText(digits, std::to_chars(digits, digits + sizeof(digits), scale).ptr);
    return std::string(prefix) + "vdbclay " + version() + "\n" + prefix + "up axis " + (up == UpAxis::Y ? "y" : "z")
           + ", " + scaleText + " file units per world unit\n";
}

void writeObj(const FileGeometry& g, const std::string& header, const std::string& name, OutputBuffer& out)
{
    out.text(header);
    out.text("o ");
    out.text(name);
    out.text("\n");
    const auto triple = [&out](const char* tag, const openvdb::Vec3s& v) {
        out.text(tag);
        for (int a = 0; a < 3; ++a) {
            out.text(" ");
            out.number(v[a]);
        }
        out.text("\n");
    };
    for (const openvdb::Vec3s& v : g.positions) triple("v", v);
    for (const openvdb::Vec3s& n : g.normals) triple("vn", n);
    // Vertex v has normal v: "f a//a b//b c//c", 1-based.
    for (const openvdb::Vec3I& t : g.triangles) {
        out.text("f");
        for (int c = 0; c < 3; ++c) {
            out.text(" ");
            out.number(std::uint64_t(t[c]) + 1);
            out.text("//");
            out.number(std::uint64_t(t[c]) + 1);
        }
        out.text("\n");
    }
}

void writePly(const FileGeometry& g, const std::string& header, OutputBuffer& out)
{
    out.text("ply\nformat binary_little_endian 1.0\n");
    out.text(header);
    out.text("element vertex ");
    out.number(std::uint64_t(g.positions.size()));
    out.text("\nproperty float x\nproperty float y\nproperty float z\n"
             "property float nx\nproperty float ny\nproperty float nz\nelement face ");
    out.number(std::uint64_t(g.triangles.size()));
    out.text("\nproperty list uchar int vertex_indices\nend_header\n");
    for (std::size_t v = 0; v < g.positions.size(); ++v) {
        out.f32(g.positions[v]);
        out.f32(g.normals[v]);
    }
    for (const openvdb::Vec3I& t : g.triangles) {
        out.u8(3);
        out.u32(t[0]);
        out.u32(t[1]);
        out.u32(t[2]);
    }
}

void writeStl(const FileGeometry& g, OutputBuffer& out)
{
    // A binary STL header must not start with "solid", which readers take for ASCII STL.
    const std::string header = std::string("vdbclay ") + version() + " binary STL";
    out.text(std::string_view(header).substr(0, 80));
    out.fill('\0', 80 - std::min<std::size_t>(80, header.size()));
    out.u32(static_cast<std::uint32_t>(g.triangles.size()));
    for (const openvdb::Vec3I& t : g.triangles) {
        openvdb::Vec3d normal = areaVector(g.positions, t);
        const double length = normal.length();
        // A zero normal tells readers to compute it from the vertices (degenerate triangle).
        normal = length > 0.0 ? normal / length : openvdb::Vec3d(0.0);
        out.f32(openvdb::Vec3s(normal));
        out.f32(g.positions[t[0]]);
        out.f32(g.positions[t[1]]);
        out.f32(g.positions[t[2]]);
        out.u16(0);
    }
}

constexpr std::size_t paddingTo4(std::size_t size) { return (4 - size % 4) % 4; }

/// A JSON string literal of a name that has no control characters (checked before).
std::string jsonString(const std::string& text)
{
    std::string quoted = "\"";
    for (const char c : text) {
        if (c == '"' || c == '\\') quoted += '\\';
        quoted += c;
    }
    return quoted + '"';
}

/// The GLB JSON chunk. A mesh without triangles becomes a scene without a mesh: glTF forbids
/// accessors of zero elements, and vertices alone would draw nothing.
std::string gltfJson(const FileGeometry& g, const std::string& name, std::uint64_t binSize)
{
    std::string json;
    json.reserve(1024);
    const auto put = [&json](auto value) {
        char digits[32];
        json.append(digits, std::to_chars(digits, digits + sizeof(digits), value).ptr);
    };

    json += R"({"asset":{"version":"2.0","generator":"vdbclay )" + std::string(version()) + R"("},"scene":0,)";
    if (g.triangles.empty()) {
        json += R"("scenes":[{}]})";
        return json;
    }
    const std::uint64_t vertexCount = g.positions.size(), indexCount = 3 * std::uint64_t(g.triangles.size());
    const std::uint64_t vertexBytes = 12 * vertexCount;

    json += R"("scenes":[{"nodes":[0]}],"nodes":[{"name":)" + jsonString(name) + R"(,"mesh":0}],)";
    json += R"("meshes":[{"name":)" + jsonString(name);
    json += R"(,"primitives":[{"attributes":{"POSITION":0,"NORMAL":1},"indices":2,"mode":4}]}],)";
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
    openvdb::Vec3s lo = g.positions.front(), hi = lo;
    for (const openvdb::Vec3s& v : g.positions) {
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

GlbLayout glbLayout(const FileGeometry& g, const std::string& name)
{
    GlbLayout layout;
    if (!g.triangles.empty())
        layout.binSize = 24 * std::uint64_t(g.positions.size()) + 12 * std::uint64_t(g.triangles.size());
    layout.json = gltfJson(g, name, layout.binSize);
    layout.totalSize = 12 + 8 + layout.json.size() + paddingTo4(layout.json.size());
    if (layout.binSize > 0) layout.totalSize += 8 + layout.binSize + paddingTo4(layout.binSize);
    return layout;
}

void writeGlb(const FileGeometry& g, const GlbLayout& layout, OutputBuffer& out)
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
    for (const openvdb::Vec3s& v : g.positions) out.f32(v);
    for (const openvdb::Vec3s& n : g.normals) out.f32(n);
    for (const openvdb::Vec3I& t : g.triangles) {
        out.u32(t[0]);
        out.u32(t[1]);
        out.u32(t[2]);
    }
    out.fill('\0', paddingTo4(layout.binSize)); // none today: every element is 4-byte aligned
}

/// Throws InvalidArgument unless the options can be written.
void checkOptions(const MeshExportOptions& options, const std::string& path)
{
    if (!std::isfinite(options.scale) || !(options.scale > 0.0))
        throw InvalidArgument("cannot save a mesh to '" + path + "': scale must be finite and > 0, got "
                              + std::to_string(options.scale));
    if (options.name.empty())
        throw InvalidArgument("cannot save a mesh to '" + path + "': the name must not be empty");
    for (const char c : options.name) {
        if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f)
            throw InvalidArgument("cannot save a mesh to '" + path
                                  + "': the name must not hold control characters (a line break, a tab)");
    }
}

/// The size fields of each binary format, checked before anything is written.
void checkFormatLimits(const TriangleMesh& mesh, Format format, const std::string& path)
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
}

} // namespace

std::vector<openvdb::Vec3s> vertexNormals(const TriangleMesh& mesh)
{
    std::vector<openvdb::Vec3d> sums(mesh.vertices.size(), openvdb::Vec3d(0.0));
    for (const openvdb::Vec3I& t : mesh.triangles) {
        const openvdb::Vec3d n = areaVector(mesh.vertices, t);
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

UpAxis defaultUpAxis(const std::string& path)
{
    const Format format = formatOf(path);
    return format == Format::Glb || format == Format::Obj ? UpAxis::Y : UpAxis::Z;
}

void saveMesh(const TriangleMesh& mesh, const std::string& path, const MeshExportOptions& options)
{
    validateMesh(mesh);
    const Format format = formatOf(path);
    checkOptions(options, path);
    checkFormatLimits(mesh, format, path);

    const UpAxis up = options.upAxis.value_or(defaultUpAxis(path));
    const FileGeometry geometry = fileGeometry(mesh, up, options.scale, format != Format::Stl);
    GlbLayout glb;
    if (format == Format::Glb) {
        glb = glbLayout(geometry, options.name);
        if (glb.totalSize > std::numeric_limits<std::uint32_t>::max())
            throw InvalidArgument("cannot save the mesh to '" + path + "': a GLB file is at most 4 GiB, and this one "
                                  "would take " + std::to_string(glb.totalSize) + " bytes; save it as .obj, which "
                                  "has no size limit");
    }

    writeFileAtomically(path, [&](std::ostream& stream) {
        OutputBuffer out(stream);
        switch (format) {
        case Format::Obj: writeObj(geometry, provenance("# ", up, options.scale), options.name, out); break;
        case Format::Ply: writePly(geometry, provenance("comment ", up, options.scale), out); break;
        case Format::Stl: writeStl(geometry, out); break;
        case Format::Glb: writeGlb(geometry, glb, out); break;
        }
        out.flush();
    });
}

} // namespace vdbclay
