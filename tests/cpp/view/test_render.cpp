// Headless pictures: the silhouette of a rendered sphere and box matches their analytic
// projection, pictures are shaded (not blank), the clay's normals from its density are truer
// than its mesh's, PNG and GIF files decode back to the pictures,
// threaded and serial renders agree, and bad cameras or sizes are refused.
#include "Fixtures.h"

#include "vdbclay/core/Errors.h"
#include "vdbclay/view/Render.h"

#include <zlib.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>
#include <set>

#include <unistd.h>

using namespace vdbclay;
using namespace vdbclay::testing;
using openvdb::Vec3d;

namespace {

/// Intersection over union of the rendered silhouette (alpha >= 128) and `inside(px, py)`,
/// tested at pixel centres.
template <typename Inside>
double silhouetteIoU(const Image& image, const Inside& inside)
{
    std::size_t both = 0, either = 0;
    for (int y = 0; y < image.height; ++y)
        for (int x = 0; x < image.width; ++x) {
            const bool a = image.alpha[std::size_t(y) * image.width + x] >= 128;
            const bool b = inside(x + 0.5, y + 0.5);
            both += a && b;
            either += a || b;
        }
    return either == 0 ? 0.0 : double(both) / double(either);
}

std::size_t distinctColours(const Image& image)
{
    std::set<std::uint32_t> colours;
    for (std::size_t i = 0; i < image.rgb.size(); i += 3)
        colours.insert(std::uint32_t(image.rgb[i]) << 16 | std::uint32_t(image.rgb[i + 1]) << 8 | image.rgb[i + 2]);
    return colours.size();
}

std::uint32_t bigEndian32(const std::string& s, std::size_t at)
{
    return std::uint32_t(std::uint8_t(s[at])) << 24 | std::uint32_t(std::uint8_t(s[at + 1])) << 16
           | std::uint32_t(std::uint8_t(s[at + 2])) << 8 | std::uint8_t(s[at + 3]);
}

/// A GIF decoder, written from the GIF89a specification (global table, LZW, no local tables,
/// no interlace -- what the encoder writes).
struct DecodedGif {
    int width = 0, height = 0, graphicControls = 0;
    bool loops = false;
    std::vector<std::array<std::uint8_t, 3>> palette;
    std::vector<std::vector<std::uint8_t>> frames; // palette indices
};

std::vector<std::uint8_t> lzwDecode(const std::string& data, int minCodeSize)
{
    const int clear = 1 << minCodeSize, end = clear + 1;
    std::vector<std::vector<std::uint8_t>> table;
    auto reset = [&] {
        table.clear();
        for (int i = 0; i < clear; ++i) table.push_back({std::uint8_t(i)});
        table.push_back({});
        table.push_back({});
    };
    reset();
    int codeSize = minCodeSize + 1, previous = -1;
    std::size_t bit = 0;
    std::vector<std::uint8_t> out;
    while (bit + codeSize <= data.size() * 8) {
        int code = 0;
        for (int k = 0; k < codeSize; ++k, ++bit) code |= ((std::uint8_t(data[bit / 8]) >> (bit % 8)) & 1) << k;
        if (code == clear) {
            reset();
            codeSize = minCodeSize + 1;
            previous = -1;
            continue;
        }
        if (code == end) break;
        if (previous < 0) {
            out.insert(out.end(), table[std::size_t(code)].begin(), table[std::size_t(code)].end());
            previous = code;
            continue;
        }
        std::vector<std::uint8_t> entry;
        if (code < int(table.size())) {
            entry = table[std::size_t(code)];
        } else {
            EXPECT_EQ(code, int(table.size())) << "a code beyond the table";
            entry = table[std::size_t(previous)];
            entry.push_back(table[std::size_t(previous)][0]);
        }
        if (table.size() < 4096) {
            auto added = table[std::size_t(previous)];
            added.push_back(entry[0]);
            table.push_back(added);
        }
        out.insert(out.end(), entry.begin(), entry.end());
        if (int(table.size()) == (1 << codeSize) && codeSize < 12) ++codeSize;
        previous = code;
    }
    return out;
}

DecodedGif decodeGif(const std::string& g)
{
    DecodedGif gif;
    EXPECT_EQ(g.substr(0, 6), "GIF89a");
    auto le16 = [&](std::size_t at) { return int(std::uint8_t(g[at])) | int(std::uint8_t(g[at + 1])) << 8; };
    gif.width = le16(6);
    gif.height = le16(8);
    const int packed = std::uint8_t(g[10]);
    EXPECT_TRUE(packed & 0x80) << "a global colour table";
    const int entries = 1 << ((packed & 7) + 1);
    std::size_t at = 13;
    for (int e = 0; e < entries; ++e, at += 3)
        gif.palette.push_back({std::uint8_t(g[at]), std::uint8_t(g[at + 1]), std::uint8_t(g[at + 2])});
    auto subBlocks = [&](std::size_t& p) {
        std::string data;
        while (p < g.size() && g[p] != 0) {
            const std::size_t n = std::uint8_t(g[p]);
            data += g.substr(p + 1, n);
            p += n + 1;
        }
        ++p;
        return data;
    };
    while (at < g.size()) {
        const std::uint8_t kind = std::uint8_t(g[at++]);
        if (kind == 0x3B) break;
        if (kind == 0x21) {
            const std::uint8_t label = std::uint8_t(g[at++]);
            const std::string data = subBlocks(at);
            if (label == 0xF9) ++gif.graphicControls;
            if (label == 0xFF && data.substr(0, 11) == "NETSCAPE2.0") gif.loops = true;
        } else if (kind == 0x2C) {
            EXPECT_EQ(le16(at + 4), gif.width);
            EXPECT_EQ(le16(at + 6), gif.height);
            EXPECT_EQ(std::uint8_t(g[at + 8]), 0) << "no local table, no interlace";
            at += 9;
            const int minCodeSize = std::uint8_t(g[at++]);
            gif.frames.push_back(lzwDecode(subBlocks(at), minCodeSize));
        } else {
            ADD_FAILURE() << "unknown GIF block " << int(kind);
            break;
        }
    }
    return gif;
}

/// A figure with no symmetry about the vertical axis: a turntable's frames must differ.
Clay makeFigure()
{
    Clay clay = makeSphere(8.0);
    clay.addCapsule(Vec3d(6, 0, 2), Vec3d(14, 3, 8), 2.5);
    clay.addBox(Vec3d(-10, -10, -11), Vec3d(10, 10, -7));
    return clay;
}

} // namespace

TEST(Render, SphereSilhouetteMatchesItsProjection)
{
    const double r = 10.0;
    const Vec3d centre(0.3, -0.2, 0.1);
    Clay clay = makeSphere(r, 1.0, centre);
    Camera camera;
    camera.orthographic = true;
    camera.orthoHeight = 28.0;
    camera.target = centre;
    camera.position = centre + Vec3d(0, -60, 0);
    RenderSettings s;
    s.width = s.height = 112;
    const Image image = renderClay(clay, camera, s);
    // The iso surface's radius: the soft edge's middle is on the sphere, iso 0.6 is 0.1 inside,
    // marching cubes' interpolation of the clamped ramp a little more.
    const double pixels = (r - 0.15) / (camera.orthoHeight / s.height);
    const double iou = silhouetteIoU(image, [&](double x, double y) {
        return (x - 56.0) * (x - 56.0) + (y - 56.0) * (y - 56.0) <= pixels * pixels;
    });
    EXPECT_GT(iou, 0.97);
    EXPECT_GT(distinctColours(image), 50u); // shaded: the form reads
}

/// The pinhole projection of the box [lo, hi] (the convex hull of its corners' images) holds
/// the pixel centre (x, y).
struct ProjectedBox {
    std::vector<std::pair<double, double>> hull;

    static double cross(const std::pair<double, double>& o, const std::pair<double, double>& a,
                        const std::pair<double, double>& b)
    {
        return (a.first - o.first) * (b.second - o.second) - (a.second - o.second) * (b.first - o.first);
    }
    ProjectedBox(const Vec3d& lo, const Vec3d& hi, const Camera& camera, int width, int height)
    {
        const Vec3d f = (camera.target - camera.position).unit();
        const Vec3d right = f.cross(camera.up).unit(), up = right.cross(f);
        const double focal = 0.5 * height / std::tan(0.5 * camera.fovDegrees * kPi / 180.0);
        std::vector<std::pair<double, double>> pts;
        for (int c = 0; c < 8; ++c) {
            const Vec3d p(c & 1 ? hi.x() : lo.x(), c & 2 ? hi.y() : lo.y(), c & 4 ? hi.z() : lo.z());
            const Vec3d d = p - camera.position;
            pts.emplace_back(0.5 * width + focal * d.dot(right) / d.dot(f), 0.5 * height - focal * d.dot(up) / d.dot(f));
        }
        // Andrew's monotone chain.
        std::sort(pts.begin(), pts.end());
        hull.resize(16);
        std::size_t k = 0;
        for (std::size_t i = 0; i < pts.size(); ++i) {
            while (k >= 2 && cross(hull[k - 2], hull[k - 1], pts[i]) <= 0) --k;
            hull[k++] = pts[i];
        }
        for (std::size_t i = pts.size() - 1, t = k + 1; i > 0; --i) {
            while (k >= t && cross(hull[k - 2], hull[k - 1], pts[i - 1]) <= 0) --k;
            hull[k++] = pts[i - 1];
        }
        hull.resize(k - 1);
    }
    bool operator()(double x, double y) const
    {
        for (std::size_t i = 0; i < hull.size(); ++i)
            if (cross(hull[i], hull[(i + 1) % hull.size()], {x, y}) < 0) return false;
        return true;
    }
};

TEST(Render, BoxSilhouetteMatchesItsPerspectiveProjection)
{
    const Vec3d lo(-6, -4, -3), hi(5, 7, 2);
    Camera camera;
    camera.position = Vec3d(20, -30, 15);
    camera.target = Vec3d(0, 1, 0);
    camera.fovDegrees = 40.0;
    RenderSettings s;
    s.width = 160;
    s.height = 120;
    // An exact box mesh: the silhouette is the projection up to the pixels its outline crosses.
    const Image exact = renderMesh(makeBoxMesh(openvdb::Vec3s(lo), openvdb::Vec3s(hi)), camera, s);
    EXPECT_GT(silhouetteIoU(exact, ProjectedBox(lo, hi, camera, s.width, s.height)), 0.98);
    // The clay box at a quarter-voxel size: its iso surface lies 0.2 voxel inside the faces and
    // marching cubes bevels its edges by about a voxel, which the silhouette shows.
    const double h = 0.25;
    Clay clay(h);
    clay.addBox(lo, hi);
    const Image image = renderClay(clay, camera, s);
    EXPECT_GT(silhouetteIoU(image, ProjectedBox(lo + Vec3d(0.2 * h), hi - Vec3d(0.2 * h), camera, s.width, s.height)),
              0.95);
    // Three faces are seen, each lit differently.
    EXPECT_GT(distinctColours(image), 3u);
}

TEST(Render, DefaultCameraFramesTheClay)
{
    Clay clay = makeFigure();
    RenderSettings s;
    s.width = 96;
    s.height = 72;
    const Image image = renderClay(clay, std::nullopt, s);
    std::size_t covered = 0, onBorder = 0;
    for (int y = 0; y < image.height; ++y)
        for (int x = 0; x < image.width; ++x) {
            const bool in = image.alpha[std::size_t(y) * image.width + x] > 0;
            covered += in;
            onBorder += in && (x == 0 || y == 0 || x == image.width - 1 || y == image.height - 1);
        }
    EXPECT_GT(covered, image.width * image.height / 8);
    EXPECT_EQ(onBorder, 0u); // the whole figure is in the picture
    for (float d : image.depth) EXPECT_TRUE(d > 0.0f);
}

TEST(Render, ThreadedAndSerialPicturesAgree)
{
    Clay clay = makeFigure();
    RenderSettings s;
    s.width = 80;
    s.height = 60;
    const Image a = renderClay(clay, std::nullopt, s);
    s.threaded = false;
    const Image b = renderClay(clay, std::nullopt, s);
    EXPECT_EQ(a.rgb, b.rgb);
    EXPECT_EQ(a.alpha, b.alpha);
}

TEST(Render, AGivenMeshIsDrawnAndAnEmptyClayIsBackground)
{
    const TriangleMesh cube = makeBoxMesh(openvdb::Vec3s(-1.0f), openvdb::Vec3s(1.0f));
    Camera camera;
    camera.position = Vec3d(3, -4, 2.5);
    camera.target = Vec3d(0);
    RenderSettings s;
    s.width = s.height = 64;
    const Image image = renderMesh(cube, camera, s);
    EXPECT_GT(std::count(image.alpha.begin(), image.alpha.end(), 255), 400);
    EXPECT_GE(distinctColours(image), 4u);

    const Image empty = renderClay(Clay(), std::nullopt, s);
    EXPECT_EQ(std::count(empty.alpha.begin(), empty.alpha.end(), 0), 64 * 64);
    EXPECT_EQ(distinctColours(empty), 1u);
}

TEST(Render, PngDecodesToThePicture)
{
    Clay clay = makeSphere(6.0);
    RenderSettings s;
    s.width = 40;
    s.height = 30;
    const Image image = renderClay(clay, std::nullopt, s);
    for (bool alpha : {false, true}) {
        const std::string png = encodePng(image, alpha);
        ASSERT_EQ(png.substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8));
        ASSERT_EQ(png.substr(12, 4), "IHDR");
        EXPECT_EQ(bigEndian32(png, 16), 40u);
        EXPECT_EQ(bigEndian32(png, 20), 30u);
        EXPECT_EQ(png[25], alpha ? 6 : 2);
        const std::size_t idat = 8 + 25; // after the signature and the IHDR chunk
        ASSERT_EQ(png.substr(idat + 4, 4), "IDAT");
        const std::uint32_t length = bigEndian32(png, idat);
        const int channels = alpha ? 4 : 3;
        std::string raw(std::size_t(30) * (40 * channels + 1), '\0');
        uLongf rawSize = uLongf(raw.size());
        ASSERT_EQ(uncompress(reinterpret_cast<Bytef*>(&raw[0]), &rawSize,
                             reinterpret_cast<const Bytef*>(png.data() + idat + 8), length),
                  Z_OK);
        ASSERT_EQ(rawSize, raw.size());
        std::size_t wrong = 0;
        for (int y = 0; y < 30; ++y) {
            const std::size_t row = std::size_t(y) * (40 * channels + 1);
            wrong += raw[row] != 0;
            for (int x = 0; x < 40; ++x) {
                const std::size_t i = std::size_t(y) * 40 + x;
                for (int c = 0; c < 3; ++c) wrong += std::uint8_t(raw[row + 1 + x * channels + c]) != image.rgb[i * 3 + c];
                if (alpha) wrong += std::uint8_t(raw[row + 1 + x * channels + 3]) != image.alpha[i];
            }
        }
        EXPECT_EQ(wrong, 0u);
        EXPECT_EQ(png.substr(png.size() - 8, 4), "IEND");
    }
}

TEST(Render, TurntableGifDecodesToDifferingFrames)
{
    Clay clay = makeFigure();
    RenderSettings s;
    s.width = 64;
    s.height = 48;
    const auto bounds = *clay.worldBounds();
    const Camera camera = frameBounds(bounds, s.width, s.height);
    const int count = 6;
    const auto frames = turntable(clay.mesh(), camera, count, s);
    ASSERT_EQ(frames.size(), std::size_t(count));
    const std::string bytes = encodeGif(frames, 10);
    const DecodedGif gif = decodeGif(bytes);
    EXPECT_EQ(gif.width, 64);
    EXPECT_EQ(gif.height, 48);
    EXPECT_TRUE(gif.loops);
    EXPECT_EQ(gif.graphicControls, count);
    ASSERT_EQ(gif.frames.size(), std::size_t(count));
    for (int f = 0; f < count; ++f) {
        ASSERT_EQ(gif.frames[f].size(), std::size_t(64 * 48));
        // Each pixel's palette colour is the rendered one, up to the 5-bit palette.
        std::size_t far = 0;
        for (std::size_t i = 0; i < gif.frames[f].size(); ++i) {
            const auto& c = gif.palette[gif.frames[f][i]];
            for (int k = 0; k < 3; ++k) far += std::abs(int(c[k]) - int(frames[f].rgb[i * 3 + k])) > 12;
        }
        EXPECT_LT(far, gif.frames[f].size() / 50) << "frame " << f;
        if (f > 0) {
            std::size_t differ = 0;
            for (std::size_t i = 0; i < gif.frames[f].size(); ++i) differ += gif.frames[f][i] != gif.frames[0][i];
            EXPECT_GT(differ, gif.frames[f].size() / 50) << "frame " << f << " repeats frame 0";
        }
    }
    // A long picture needs several table resets: a 300 x 200 noise-like frame still decodes.
    Image noise;
    noise.width = 300;
    noise.height = 200;
    noise.alpha.assign(300 * 200, 255);
    std::mt19937 rng(3);
    for (int i = 0; i < 300 * 200; ++i) {
        const std::uint8_t v = std::uint8_t(rng() % 200);
        noise.rgb.insert(noise.rgb.end(), {v, std::uint8_t(v / 2), std::uint8_t(255 - v)});
    }
    const DecodedGif big = decodeGif(encodeGif({noise}, 0));
    ASSERT_EQ(big.frames.size(), 1u);
    ASSERT_EQ(big.frames[0].size(), std::size_t(300 * 200));
    std::size_t far = 0;
    for (std::size_t i = 0; i < big.frames[0].size(); ++i)
        for (int k = 0; k < 3; ++k) far += std::abs(int(big.palette[big.frames[0][i]][k]) - int(noise.rgb[i * 3 + k])) > 12;
    EXPECT_EQ(far, 0u);
}

TEST(Render, SavesAtomicallyAndRefusesBadInput)
{
    Clay clay = makeSphere(5.0);
    RenderSettings s;
    s.width = 32;
    s.height = 24;
    const Image image = renderClay(clay, std::nullopt, s);
    const auto dir = std::filesystem::temp_directory_path() / ("vdbclay_render_" + std::to_string(::getpid()));
    std::filesystem::create_directories(dir);
    savePng(image, (dir / "a.png").string());
    saveGif({image, image}, (dir / "a.gif").string());
    EXPECT_GT(std::filesystem::file_size(dir / "a.png"), 100u);
    EXPECT_GT(std::filesystem::file_size(dir / "a.gif"), 100u);
    EXPECT_THROW(savePng(image, (dir / "missing" / "a.png").string()), IoError);
    std::filesystem::remove_all(dir);

    Camera bad;
    bad.position = Vec3d(std::nan(""), 0, 0);
    EXPECT_THROW(renderClay(clay, bad, s), InvalidArgument);
    bad = Camera{};
    bad.position = bad.target;
    EXPECT_THROW(renderClay(clay, bad, s), InvalidArgument);
    bad = Camera{};
    bad.up = Vec3d(0, 1, 0); // along the view
    EXPECT_THROW(renderClay(clay, bad, s), InvalidArgument);
    bad = Camera{};
    bad.fovDegrees = 180.0;
    EXPECT_THROW(renderClay(clay, bad, s), InvalidArgument);
    bad = Camera{};
    bad.orthographic = true;
    bad.orthoHeight = 0.0;
    EXPECT_THROW(renderClay(clay, bad, s), InvalidArgument);
    RenderSettings zero = s;
    zero.width = 0;
    EXPECT_THROW(renderClay(clay, std::nullopt, zero), InvalidArgument);
    zero = s;
    zero.supersample = 5;
    EXPECT_THROW(renderClay(clay, std::nullopt, zero), InvalidArgument);
    EXPECT_THROW(turntable(clay.mesh(), Camera{}, 0, s), InvalidArgument);
    EXPECT_THROW(encodeGif({}), InvalidArgument);
    Image other = image;
    other.width = 16;
    EXPECT_THROW(encodeGif({image, other}), InvalidArgument);
    EXPECT_THROW(frameBounds(*clay.worldBounds(), 0, 10), InvalidArgument);
}

namespace {

/// The largest and the mean angle (degrees) between each normal and the sphere's radial direction.
std::pair<double, double> radialAngles(const std::vector<openvdb::Vec3s>& normals, const TriangleMesh& mesh,
                                       const Vec3d& centre)
{
    double largest = 0.0, sum = 0.0;
    for (std::size_t v = 0; v < normals.size(); ++v) {
        const Vec3d radial = (Vec3d(mesh.vertices[v]) - centre).unitSafe();
        const double cosine = std::clamp(Vec3d(normals[v]).unitSafe().dot(radial), -1.0, 1.0);
        const double angle = std::acos(cosine) * 180.0 / 3.14159265358979323846;
        largest = std::max(largest, angle);
        sum += angle;
    }
    return {largest, sum / double(normals.size())};
}

} // namespace

TEST(Render, DensityNormalsAreUnitOutwardAndTruerThanTheMeshs)
{
    // Off the grid on purpose, so that the marching-cubes pattern changes all over the sphere.
    const Vec3d centre(0.3, -0.2, 0.1);
    const Clay clay = makeSphere(20.0, 1.0, centre);
    const TriangleMesh mesh = clay.mesh();
    const std::vector<openvdb::Vec3s> normals = densityNormals(clay.grid(), mesh.vertices);
    ASSERT_EQ(normals.size(), mesh.vertices.size());
    for (const openvdb::Vec3s& n : normals) ASSERT_NEAR(Vec3d(n).length(), 1.0, 1e-5);
    EXPECT_EQ(normals, densityNormals(clay.grid(), mesh.vertices, false)); // threaded or not

    const auto [densityLargest, densityMean] = radialAngles(normals, mesh, centre);
    const auto [meshLargest, meshMean] = radialAngles(vertexNormals(mesh), mesh, centre);
    // Measured: density 3.57 / 1.34 degrees, mesh 7.29 / 1.38: the mesh's normals stray twice as
    // far where the triangle pattern changes, which the lighting shows as rings.
    EXPECT_LT(densityLargest, 4.5);
    EXPECT_LT(densityMean, 1.6);
    EXPECT_LT(densityLargest, 0.6 * meshLargest) << "mesh: " << meshLargest << " degrees";
    EXPECT_LE(densityMean, meshMean);
}

TEST(Render, NormalsMustBeOnePerVertex)
{
    const TriangleMesh cube = makeBoxMesh(openvdb::Vec3s(-1.0f), openvdb::Vec3s(1.0f));
    Camera camera;
    camera.position = Vec3d(3, -4, 2.5);
    RenderSettings s;
    s.width = s.height = 16;
    EXPECT_THROW(renderMesh(cube, std::vector<openvdb::Vec3s>(3, openvdb::Vec3s(0, 0, 1)), camera, s), InvalidArgument);
    EXPECT_THROW(turntable(cube, std::vector<openvdb::Vec3s>(1), camera, 2, s), InvalidArgument);
    // Zero normals fall back to the mesh's: the same picture as without normals.
    EXPECT_EQ(renderMesh(cube, std::vector<openvdb::Vec3s>(cube.vertices.size()), camera, s).rgb,
              renderMesh(cube, camera, s).rgb);
}
