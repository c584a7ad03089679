// The headless renderer, PNG and GIF writers (see Render.h).
#include "vdbclay/view/Render.h"

#include "vdbclay/io/AtomicFile.h"
#include "vdbclay/core/Errors.h"
#include "vdbclay/core/MemoryBudget.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <zlib.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <unordered_map>

namespace vdbclay {

namespace {

using openvdb::Vec3d;
constexpr double kPi = 3.14159265358979323846;

bool finite(const Vec3d& v) { return std::isfinite(v[0]) && std::isfinite(v[1]) && std::isfinite(v[2]); }

std::string text(const Vec3d& v)
{
    return "(" + std::to_string(v[0]) + ", " + std::to_string(v[1]) + ", " + std::to_string(v[2]) + ")";
}

/// The camera's orthonormal frame: right, up, forward (towards the target).
struct Frame {
    Vec3d right, up, forward;
};

Frame frameOf(const Camera& c)
{
    Frame f;
    f.forward = (c.target - c.position).unitSafe();
    f.right = f.forward.cross(c.up).unitSafe();
    f.up = f.right.cross(f.forward);
    return f;
}

template <typename Body>
void forRows(int count, bool threaded, const Body& body)
{
    if (!threaded) {
        body(0, count);
        return;
    }
    tbb::parallel_for(tbb::blocked_range<int>(0, count, 8),
                      [&](const tbb::blocked_range<int>& r) { body(r.begin(), r.end()); });
}

/// A vertex in the camera frame and on the (supersampled) screen.
struct ScreenVertex {
    double x, y;   // pixels, y down
    double z;      // distance along the view axis
    Vec3d normal;  // camera frame
};

/// The picture's samples before shading: depth and normal per sample.
struct Samples {
    int width, height;
    std::vector<float> depth; // +inf where no surface
    std::vector<Vec3d> normal;
};

/// Sutherland-Hodgman against the near plane z = near: the part of the triangle in front.
std::vector<ScreenVertex> clipNear(const std::array<ScreenVertex, 3>& in, double near)
{
    std::vector<ScreenVertex> out;
    for (int i = 0; i < 3; ++i) {
        const ScreenVertex& a = in[i];
        const ScreenVertex& b = in[(i + 1) % 3];
        const bool aIn = a.z >= near, bIn = b.z >= near;
        if (aIn) out.push_back(a);
        if (aIn != bIn) {
            const double s = (near - a.z) / (b.z - a.z);
            ScreenVertex v;
            v.x = a.x + s * (b.x - a.x); // camera-frame x, y here: projected afterwards
            v.y = a.y + s * (b.y - a.y);
            v.z = near;
            v.normal = a.normal + s * (b.normal - a.normal);
            out.push_back(v);
        }
    }
    return out;
}

/// The camera's focal length in (supersampled) pixels for a picture `height` pixels high.
double focalLength(const Camera& camera, int height)
{
    return camera.orthographic ? height / camera.orthoHeight
                               : 0.5 * height / std::tan(0.5 * camera.fovDegrees * kPi / 180.0);
}

/// The mesh's vertices in the camera frame, with area-weighted vertex normals (the cross
/// products' lengths are twice the areas). Projection comes afterwards, so that clipping
/// happens in 3D.
std::vector<ScreenVertex> cameraVertices(const TriangleMesh& mesh, const std::vector<openvdb::Vec3s>& given,
                                         const Camera& camera, bool threaded)
{
    const Frame f = frameOf(camera);
    // Serial: the sums are then the same on any number of threads.
    std::vector<Vec3d> normals(mesh.vertices.size(), Vec3d(0.0));
    for (const auto& t : mesh.triangles) {
        const Vec3d a(mesh.vertices[t[0]]), b(mesh.vertices[t[1]]), c(mesh.vertices[t[2]]);
        const Vec3d n = (b - a).cross(c - a);
        for (int k = 0; k < 3; ++k) normals[t[k]] += n;
    }
    // A given normal replaces the mesh's wherever it has a direction.
    for (std::size_t i = 0; i < given.size(); ++i) {
        if (given[i].lengthSqr() > 0.f) normals[i] = Vec3d(given[i]);
    }
    std::vector<ScreenVertex> cam(mesh.vertices.size());
    forRows(int(mesh.vertices.size()), threaded, [&](int begin, int end) {
        for (int i = begin; i < end; ++i) {
            const Vec3d d = Vec3d(mesh.vertices[i]) - camera.position;
            const Vec3d n = normals[i].unitSafe();
            cam[i] = {d.dot(f.right), d.dot(f.up), d.dot(f.forward), Vec3d(n.dot(f.right), n.dot(f.up), n.dot(f.forward))};
        }
    });
    return cam;
}

using ScreenTriangle = std::array<ScreenVertex, 3>;

/// The screen triangles: the mesh's, those crossing the near plane replaced by their front part.
std::vector<ScreenTriangle> screenTriangles(const TriangleMesh& mesh, const std::vector<ScreenVertex>& cam,
                                           const Camera& camera, int width, int height)
{
    const double distance = (camera.target - camera.position).length();
    const double near = camera.orthographic ? -std::numeric_limits<double>::infinity() : 1e-3 * distance;
    const double focal = focalLength(camera, height);
    auto project = [&](ScreenVertex v) {
        const double scale = camera.orthographic ? focal : focal / v.z;
        v.x = 0.5 * width + scale * v.x;
        v.y = 0.5 * height - scale * v.y;
        return v;
    };
    std::vector<ScreenTriangle> tris;
    tris.reserve(mesh.triangles.size());
    for (const auto& t : mesh.triangles) {
        const ScreenTriangle v{cam[t[0]], cam[t[1]], cam[t[2]]};
        if (v[0].z >= near && v[1].z >= near && v[2].z >= near) {
            tris.push_back({project(v[0]), project(v[1]), project(v[2])});
            continue;
        }
        const auto poly = clipNear(v, near);
        for (std::size_t k = 1; k + 1 < poly.size(); ++k)
            tris.push_back({project(poly[0]), project(poly[k]), project(poly[k + 1])});
    }
    return tris;
}

/// Rows per band of the rasteriser.
constexpr int kBand = 16;

/// For each band of kBand rows, the triangles that overlap it, in mesh order.
std::vector<std::vector<std::uint32_t>> binByBand(const std::vector<ScreenTriangle>& tris, int height)
{
    const int bands = (height + kBand - 1) / kBand;
    std::vector<std::vector<std::uint32_t>> binned{std::size_t(bands)};
    for (std::size_t i = 0; i < tris.size(); ++i) {
        const auto& v = tris[i];
        // Clamped before any conversion to int: a vertex near the camera projects far away.
        const double y0 = std::max(0.0, std::min({v[0].y, v[1].y, v[2].y}));
        const double y1 = std::min(double(height - 1), std::max({v[0].y, v[1].y, v[2].y}));
        if (!(y1 >= y0)) continue;
        const int b0 = std::max(0, int(std::floor(y0)) / kBand), b1 = std::min(bands - 1, int(std::floor(y1)) / kBand);
        for (int b = b0; b <= b1; ++b) binned[std::size_t(b)].push_back(std::uint32_t(i));
    }
    return binned;
}

/// Depth-tests one pixel centre (px, py) of a triangle of signed doubled area `area` and
/// keeps the nearer surface in sample i.
inline void drawSample(const ScreenTriangle& v, double area, double px, double py, bool orthographic, std::size_t i,
                       Samples& s)
{
    // Barycentric weights from the edge functions, either winding.
    double w0 = ((v[1].x - px) * (v[2].y - py) - (v[2].x - px) * (v[1].y - py)) / area;
    double w1 = ((v[2].x - px) * (v[0].y - py) - (v[0].x - px) * (v[2].y - py)) / area;
    double w2 = 1.0 - w0 - w1;
    if (w0 < 0.0 || w1 < 0.0 || w2 < 0.0) return;
    // Perspective-correct: 1/z and attribute/z are linear on the screen.
    double z;
    if (orthographic) {
        z = w0 * v[0].z + w1 * v[1].z + w2 * v[2].z;
    } else {
        w0 /= v[0].z;
        w1 /= v[1].z;
        w2 /= v[2].z;
        const double inv = w0 + w1 + w2;
        z = 1.0 / inv;
        w0 *= z;
        w1 *= z;
        w2 *= z;
    }
    if (!(z < s.depth[i])) return;
    s.depth[i] = float(z);
    s.normal[i] = w0 * v[0].normal + w1 * v[1].normal + w2 * v[2].normal;
}

/// Draws the rows [rowLo, rowHi] of one triangle into the samples.
void drawTriangle(const ScreenTriangle& v, int rowLo, int rowHi, bool orthographic, Samples& s)
{
    const int width = s.width, height = s.height;
    const double area = (v[1].x - v[0].x) * (v[2].y - v[0].y) - (v[2].x - v[0].x) * (v[1].y - v[0].y);
    if (!(std::abs(area) > 1e-12)) return;
    const double xl = std::clamp(std::min({v[0].x, v[1].x, v[2].x}), -1.0, double(width));
    const double xh = std::clamp(std::max({v[0].x, v[1].x, v[2].x}), -1.0, double(width));
    const double yl = std::clamp(std::min({v[0].y, v[1].y, v[2].y}), -1.0, double(height));
    const double yh = std::clamp(std::max({v[0].y, v[1].y, v[2].y}), -1.0, double(height));
    const int x0 = std::max(0, int(std::floor(xl))), x1 = std::min(width - 1, int(std::ceil(xh)));
    const int y0 = std::max(rowLo, int(std::floor(yl))), y1 = std::min(rowHi, int(std::ceil(yh)));
    for (int y = y0; y <= y1; ++y) {
        const double py = y + 0.5;
        for (int x = x0; x <= x1; ++x) drawSample(v, area, x + 0.5, py, orthographic, std::size_t(y) * width + x, s);
    }
}

Samples rasterise(const TriangleMesh& mesh, const std::vector<openvdb::Vec3s>& normals, const Camera& camera,
                  int width, int height, bool threaded)
{
    Samples s{width, height, std::vector<float>(std::size_t(width) * height, std::numeric_limits<float>::infinity()),
              std::vector<Vec3d>(std::size_t(width) * height, Vec3d(0.0))};
    if (mesh.triangles.empty()) return s;
    const std::vector<ScreenTriangle> tris =
        screenTriangles(mesh, cameraVertices(mesh, normals, camera, threaded), camera, width, height);
    // Bands of rows, each drawing the triangles that overlap it in mesh order: every sample
    // belongs to one band and sees the same triangles in the same order on any thread count.
    const std::vector<std::vector<std::uint32_t>> binned = binByBand(tris, height);
    forRows(int(binned.size()), threaded, [&](int bandBegin, int bandEnd) {
        for (int band = bandBegin; band < bandEnd; ++band) {
            const int rowLo = band * kBand, rowHi = std::min(height, rowLo + kBand) - 1;
            for (std::uint32_t ti : binned[std::size_t(band)]) drawTriangle(tris[ti], rowLo, rowHi, camera.orthographic, s);
        }
    });
    return s;
}

std::uint8_t toByte(double v) { return std::uint8_t(std::lround(std::clamp(v, 0.0, 1.0) * 255.0)); }

/// The shading of the samples of one picture: lights, crease term and the camera-frame
/// positions the crease term compares.
class Shader {
public:
    Shader(const Samples& s, const Camera& camera, const RenderSettings& settings)
        : mS(s), mCamera(camera), mSettings(settings), mFocal(focalLength(camera, s.height))
    {
    }

    /// The colour of sample (x, y), which holds a surface.
    Vec3d colour(int x, int y) const
    {
        const std::size_t i = std::size_t(y) * mS.width + x;
        Vec3d n = mS.normal[i].unitSafe();
        if (n[2] > 0.0) n = -n; // drawn from both sides: the normal faces the camera
        const double occlusion = mSettings.crease > 0.0 ? creaseOcclusion(x, y, n) : 0.0;
        const double lambert = std::max(0.0, -n.dot(mKey)) * 0.75 + std::max(0.0, -n.dot(mFill)) * 0.25;
        // A little specular from the key light (Blinn), so round and flat parts differ.
        const Vec3d half = (-mKey + Vec3d(0.0, 0.0, -1.0)).unitSafe();
        const double c1 = std::max(0.0, n.dot(half)), c3 = c1 * c1 * c1, c6 = c3 * c3, c12 = c6 * c6;
        const double specular = 0.12 * c12 * c12; // exponent 24, without pow in the hot loop
        const double light = (mSettings.ambient + (1.0 - mSettings.ambient) * lambert)
                             * (1.0 - mSettings.crease * occlusion);
        return mSettings.colour * light + Vec3d(specular);
    }

private:
    /// A sample's camera-frame position, for the crease term.
    Vec3d position(int x, int y, double z) const
    {
        const double sx = (x + 0.5 - 0.5 * mS.width), sy = (0.5 * mS.height - (y + 0.5));
        return mCamera.orthographic ? Vec3d(sx / mFocal, sy / mFocal, z) : Vec3d(sx * z / mFocal, sy * z / mFocal, z);
    }

    /// Crease term: neighbours at a few pixels that rise above the sample's tangent plane
    /// occlude it (a fold, a print); on a convex surface they fall below and nothing darkens.
    double creaseOcclusion(int x, int y, const Vec3d& n) const
    {
        static const int kOffsets[8][2] = {{1, 0}, {-1, 0}, {0, 1}, {0, -1}, {1, 1}, {-1, -1}, {1, -1}, {-1, 1}};
        const int W = mS.width, H = mS.height, radius = 3 * mSettings.supersample;
        const Vec3d p = position(x, y, mS.depth[std::size_t(y) * W + x]);
        double occlusion = 0.0;
        for (const auto& o : kOffsets) {
            const int nx = x + o[0] * radius, ny = y + o[1] * radius;
            if (nx < 0 || ny < 0 || nx >= W || ny >= H) continue;
            const float nz = mS.depth[std::size_t(ny) * W + nx];
            if (!std::isfinite(nz)) continue;
            const Vec3d d = position(nx, ny, nz) - p;
            const double len = d.length();
            if (len <= 0.0) continue;
            // Rising above the tangent plane, fading with distance beyond the radius.
            const double rise = std::max(0.0, n.dot(d) / len - 0.15);
            const double reach = (p[2] / mFocal) * radius * 4.0; // world size of 4 radii
            occlusion += rise * (mCamera.orthographic ? 1.0 : std::min(1.0, reach / len));
        }
        return std::min(1.0, occlusion / 8.0 * 2.0);
    }

    // Lights fixed to the camera (right, up, forward): a key from the upper left, a dim fill
    // from the right, so that the form reads from any side the camera turns to.
    // Directions the light travels (into the picture): n . -key is the Lambert term.
    const Vec3d mKey = Vec3d(0.5, -0.6, 0.62).unitSafe(), mFill = Vec3d(-0.7, 0.1, 0.7).unitSafe();
    const Samples& mS;
    const Camera& mCamera;
    const RenderSettings& mSettings;
    double mFocal;
};

/// Averages each ss x ss block of sample colours into a pixel, with its coverage and depth.
Image downsample(const Samples& s, const std::vector<Vec3d>& colour, const RenderSettings& settings)
{
    const int ss = settings.supersample, W = s.width;
    Image image;
    image.width = W / ss;
    image.height = s.height / ss;
    const std::size_t pixels = std::size_t(image.width) * image.height;
    image.rgb.resize(pixels * 3);
    image.alpha.resize(pixels);
    image.depth.assign(pixels, std::numeric_limits<float>::infinity());
    forRows(image.height, settings.threaded, [&](int begin, int end) {
        for (int y = begin; y < end; ++y) {
            for (int x = 0; x < image.width; ++x) {
                Vec3d sum(0.0);
                int covered = 0;
                float nearest = std::numeric_limits<float>::infinity();
                for (int dy = 0; dy < ss; ++dy) {
                    for (int dx = 0; dx < ss; ++dx) {
                        const std::size_t i = std::size_t(y * ss + dy) * W + (x * ss + dx);
                        sum += colour[i];
                        if (std::isfinite(s.depth[i])) {
                            ++covered;
                            nearest = std::min(nearest, s.depth[i]);
                        }
                    }
                }
                const std::size_t o = std::size_t(y) * image.width + x;
                sum *= 1.0 / (ss * ss);
                for (int c = 0; c < 3; ++c) image.rgb[o * 3 + c] = toByte(sum[c]);
                image.alpha[o] = toByte(double(covered) / (ss * ss));
                image.depth[o] = nearest;
            }
        }
    });
    return image;
}

/// Shades the samples and averages each ss x ss block into a pixel.
Image shade(const Samples& s, const Camera& camera, const RenderSettings& settings)
{
    const int W = s.width, H = s.height;
    const Shader shader(s, camera, settings);
    std::vector<Vec3d> colour(std::size_t(W) * H, settings.background);
    forRows(H, settings.threaded, [&](int begin, int end) {
        for (int y = begin; y < end; ++y)
            for (int x = 0; x < W; ++x) {
                const std::size_t i = std::size_t(y) * W + x;
                if (std::isfinite(s.depth[i])) colour[i] = shader.colour(x, y);
            }
    });
    return downsample(s, colour, settings);
}

// --- Byte helpers -----------------------------------------------------------------------------

void putBigEndian32(std::string& out, std::uint32_t v)
{
    for (int shift = 24; shift >= 0; shift -= 8) out.push_back(char((v >> shift) & 0xFF));
}

void putLittleEndian16(std::string& out, int v)
{
    out.push_back(char(v & 0xFF));
    out.push_back(char((v >> 8) & 0xFF));
}

void requireImage(const Image& image)
{
    const std::size_t pixels = std::size_t(std::max(0, image.width)) * std::size_t(std::max(0, image.height));
    if (image.width < 1 || image.height < 1 || image.rgb.size() != pixels * 3 || image.alpha.size() != pixels)
        throw InvalidArgument("an image needs width, height >= 1 and width * height * 3 RGB bytes and width * height "
                              "alpha bytes, got "
                              + std::to_string(image.width) + " x " + std::to_string(image.height));
}

/// GIF's variable-length LZW: codes are packed least significant bit first.
class LzwWriter {
public:
    explicit LzwWriter(std::string& out) : mOut(out) {}
    void encode(const std::vector<std::uint8_t>& indices)
    {
        constexpr int kMinCodeSize = 8, kClear = 256, kEnd = 257, kMaxCodes = 4096;
        mOut.push_back(char(kMinCodeSize));
        // next[code * 256 + byte]: the code of string(code) + byte, 0 when not in the table.
        std::vector<std::uint16_t> next(std::size_t(kMaxCodes) * 256, 0);
        int codeSize = kMinCodeSize + 1, nextCode = kEnd + 1;
        emit(kClear, codeSize);
        int prefix = indices.empty() ? -1 : indices[0];
        for (std::size_t i = 1; i < indices.size(); ++i) {
            const std::uint8_t k = indices[i];
            const std::size_t key = std::size_t(prefix) * 256 + k;
            if (next[key] != 0) {
                prefix = next[key];
                continue;
            }
            emit(prefix, codeSize);
            next[key] = std::uint16_t(nextCode++);
            // The decoder adds its entries one code later, so it widens its codes once the
            // table holds 2^codeSize + 1 entries from the encoder's point of view.
            if (nextCode > (1 << codeSize) && codeSize < 12) ++codeSize;
            if (nextCode == kMaxCodes) {
                emit(kClear, codeSize);
                std::fill(next.begin(), next.end(), 0);
                codeSize = kMinCodeSize + 1;
                nextCode = kEnd + 1;
            }
            prefix = k;
        }
        if (prefix >= 0) emit(prefix, codeSize);
        emit(kEnd, codeSize);
        if (mBits > 0) mBlock.push_back(char(mAccumulator & 0xFF));
        flushBlock();
        mOut.push_back('\0'); // block terminator
    }

private:
    void emit(int code, int size)
    {
        mAccumulator |= std::uint32_t(code) << mBits;
        mBits += size;
        while (mBits >= 8) {
            mBlock.push_back(char(mAccumulator & 0xFF));
            mAccumulator >>= 8;
            mBits -= 8;
            if (mBlock.size() == 255) flushBlock();
        }
    }
    void flushBlock()
    {
        if (mBlock.empty()) return;
        mOut.push_back(char(mBlock.size())); // sub-blocks of at most 255 bytes, each led by its size
        mOut += mBlock;
        mBlock.clear();
    }
    std::string& mOut;
    std::string mBlock;
    std::uint32_t mAccumulator = 0;
    int mBits = 0;
};

} // namespace

// --- Cameras ----------------------------------------------------------------------------------

void validateCamera(const Camera& c)
{
    if (!finite(c.position) || !finite(c.target) || !finite(c.up))
        throw InvalidArgument("camera position, target and up must be finite, got position " + text(c.position)
                              + ", target " + text(c.target) + ", up " + text(c.up));
    const Vec3d view = c.target - c.position;
    if (!(view.length() > 0.0))
        throw InvalidArgument("camera position and target must differ, both are " + text(c.position));
    if (!(c.up.length() > 0.0) || view.unitSafe().cross(c.up.unitSafe()).length() < 1e-6)
        throw InvalidArgument("camera up " + text(c.up) + " must be non-zero and not parallel to the view direction "
                              + text(view));
    if (c.orthographic) {
        if (!std::isfinite(c.orthoHeight) || c.orthoHeight <= 0.0)
            throw InvalidArgument("an orthographic camera's height must be finite and > 0, got "
                                  + std::to_string(c.orthoHeight));
    } else if (!std::isfinite(c.fovDegrees) || c.fovDegrees <= 0.0 || c.fovDegrees >= 170.0) {
        throw InvalidArgument("field of view must be in (0, 170) degrees, got " + std::to_string(c.fovDegrees));
    }
}

Camera frameBounds(const openvdb::BBoxd& bounds, int width, int height, const Vec3d& direction, double fovDegrees,
                   bool orthographic)
{
    if (width < 1 || height < 1)
        throw InvalidArgument("picture size must be >= 1 x 1, got " + std::to_string(width) + " x "
                              + std::to_string(height));
    if (!finite(direction) || !(direction.length() > 0.0))
        throw InvalidArgument("camera direction must be finite and non-zero, got " + text(direction));
    if (!finite(bounds.min()) || !finite(bounds.max()))
        throw InvalidArgument("bounds to frame must be finite");
    Camera c;
    c.target = bounds.getCenter();
    const double radius = std::max(1e-9, 0.5 * (bounds.max() - bounds.min()).length());
    const Vec3d d = direction.unitSafe();
    // Up is z unless the camera looks along z; then y.
    c.up = std::abs(d[2]) > 0.999 ? Vec3d(0.0, 1.0, 0.0) : Vec3d(0.0, 0.0, 1.0);
    const double aspect = double(width) / height;
    c.orthographic = orthographic;
    c.fovDegrees = fovDegrees;
    if (orthographic) {
        c.orthoHeight = 2.1 * radius / std::min(1.0, aspect);
        c.position = c.target + d * (3.0 * radius);
    } else {
        if (!std::isfinite(fovDegrees) || fovDegrees <= 0.0 || fovDegrees >= 170.0)
            throw InvalidArgument("field of view must be in (0, 170) degrees, got " + std::to_string(fovDegrees));
        // The narrower of the two fields of view must hold the bounding sphere.
        const double half = 0.5 * fovDegrees * kPi / 180.0;
        const double narrow = aspect >= 1.0 ? half : std::atan(std::tan(half) * aspect);
        c.position = c.target + d * (1.05 * radius / std::sin(narrow));
    }
    return c;
}

void validateRenderSettings(const RenderSettings& s)
{
    if (s.width < 1 || s.height < 1 || s.width > 8192 || s.height > 8192)
        throw InvalidArgument("picture size must be in [1, 8192] x [1, 8192], got " + std::to_string(s.width) + " x "
                              + std::to_string(s.height));
    if (s.supersample < 1 || s.supersample > 4)
        throw InvalidArgument("supersample must be in [1, 4], got " + std::to_string(s.supersample));
    auto unit = [](const Vec3d& v) { return finite(v) && v[0] >= 0 && v[1] >= 0 && v[2] >= 0 && v[0] <= 1 && v[1] <= 1 && v[2] <= 1; };
    if (!unit(s.colour) || !unit(s.background))
        throw InvalidArgument("colours must have components in [0, 1], got colour " + text(s.colour) + ", background "
                              + text(s.background));
    if (!(s.ambient >= 0.0 && s.ambient <= 1.0) || !(s.crease >= 0.0 && s.crease <= 1.0))
        throw InvalidArgument("ambient and crease must be in [0, 1], got " + std::to_string(s.ambient) + " and "
                              + std::to_string(s.crease));
}

namespace {

/// Checks the memory budget for `frames` pictures before any is drawn: each frame's image (RGB,
/// alpha and depth: 8 bytes a pixel) is kept, with the copy its caller makes (a GIF, NumPy's
/// frames: 3 bytes a pixel), and one frame at a time has its supersampled depth and normals (28
/// bytes a sample) and its screen triangles.
void requirePictureMemory(const TriangleMesh& mesh, const RenderSettings& s, int frames, const char* what)
{
    const double pixels = double(s.width) * double(s.height);
    const double samples = pixels * s.supersample * s.supersample;
    const double triangles = double(mesh.triangles.size()) * 128.0 + double(mesh.vertices.size()) * 48.0;
    requireMemory(0, double(frames) * pixels * 11.0 + samples * 28.0 + triangles, what);
}

void requireNormals(const TriangleMesh& mesh, const std::vector<openvdb::Vec3s>& normals)
{
    if (!normals.empty() && normals.size() != mesh.vertices.size())
        throw InvalidArgument("a picture's normals must be one per vertex: got " + std::to_string(normals.size())
                              + " normals for " + std::to_string(mesh.vertices.size()) + " vertices");
}

} // namespace

Image renderMesh(const TriangleMesh& mesh, const Camera& camera, const RenderSettings& settings)
{
    return renderMesh(mesh, {}, camera, settings);
}

Image renderMesh(const TriangleMesh& mesh, const std::vector<openvdb::Vec3s>& normals, const Camera& camera,
                 const RenderSettings& settings)
{
    validateCamera(camera);
    validateRenderSettings(settings);
    validateMesh(mesh);
    requireNormals(mesh, normals);
    requirePictureMemory(mesh, settings, 1, "drawing this picture");
    const int ss = settings.supersample;
    const Samples samples =
        rasterise(mesh, normals, camera, settings.width * ss, settings.height * ss, settings.threaded);
    return shade(samples, camera, settings);
}

Image renderClay(const Clay& clay, const std::optional<Camera>& camera, const RenderSettings& settings)
{
    if (camera) validateCamera(*camera);
    validateRenderSettings(settings);
    requirePictureMemory(TriangleMesh{}, settings, 1, "drawing this picture"); // before meshing the clay
    const auto bounds = clay.worldBounds();
    Camera c = camera ? *camera
                      : frameBounds(bounds ? *bounds : openvdb::BBoxd(Vec3d(-1.0), Vec3d(1.0)), settings.width,
                                    settings.height);
    const TriangleMesh mesh = bounds ? clay.mesh() : TriangleMesh{};
    return renderMesh(mesh, densityNormals(clay.grid(), mesh.vertices, settings.threaded), c, settings);
}

std::vector<Image> turntable(const TriangleMesh& mesh, const Camera& camera, int frames, const RenderSettings& settings)
{
    return turntable(mesh, {}, camera, frames, settings);
}

std::vector<Image> turntable(const TriangleMesh& mesh, const std::vector<openvdb::Vec3s>& normals,
                             const Camera& camera, int frames, const RenderSettings& settings)
{
    validateCamera(camera);
    validateRenderSettings(settings);
    if (frames < 1 || frames > 3600)
        throw InvalidArgument("frames must be in [1, 3600], got " + std::to_string(frames));
    validateMesh(mesh);
    requireNormals(mesh, normals);
    requirePictureMemory(mesh, settings, frames, "drawing these turntable frames");
    std::vector<Image> images;
    images.reserve(std::size_t(frames));
    const Vec3d axis = camera.up.unitSafe();
    for (int i = 0; i < frames; ++i) {
        // Rodrigues: the camera's offset from the target turned about the up axis.
        const double angle = 2.0 * kPi * i / frames, c = std::cos(angle), s = std::sin(angle);
        const Vec3d v = camera.position - camera.target;
        const Vec3d turned = v * c + axis.cross(v) * s + axis * (axis.dot(v) * (1.0 - c));
        Camera at = camera;
        at.position = camera.target + turned;
        const int ss = settings.supersample;
        images.push_back(shade(rasterise(mesh, normals, at, settings.width * ss, settings.height * ss,
                                         settings.threaded),
                               at, settings));
    }
    return images;
}

// --- PNG --------------------------------------------------------------------------------------

std::string encodePng(const Image& image, bool withAlpha)
{
    requireImage(image);
    const int channels = withAlpha ? 4 : 3;
    std::string raw;
    raw.reserve(std::size_t(image.height) * (std::size_t(image.width) * channels + 1));
    for (int y = 0; y < image.height; ++y) {
        raw.push_back('\0'); // filter: none
        for (int x = 0; x < image.width; ++x) {
            const std::size_t i = std::size_t(y) * image.width + x;
            raw.append(reinterpret_cast<const char*>(&image.rgb[i * 3]), 3);
            if (withAlpha) raw.push_back(char(image.alpha[i]));
        }
    }
    uLongf size = compressBound(uLong(raw.size()));
    std::string compressed(size, '\0');
    if (compress2(reinterpret_cast<Bytef*>(&compressed[0]), &size, reinterpret_cast<const Bytef*>(raw.data()),
                  uLong(raw.size()), 6)
        != Z_OK)
        throw BudgetExceeded("zlib could not compress the picture");
    compressed.resize(size);

    std::string png("\x89PNG\r\n\x1a\n", 8);
    auto chunk = [&](const char* type, const std::string& data) {
        putBigEndian32(png, std::uint32_t(data.size()));
        std::string body(type, 4);
        body += data;
        png += body;
        putBigEndian32(png, std::uint32_t(crc32(0L, reinterpret_cast<const Bytef*>(body.data()), uInt(body.size()))));
    };
    std::string header;
    putBigEndian32(header, std::uint32_t(image.width));
    putBigEndian32(header, std::uint32_t(image.height));
    header += char(8);                      // bits per channel
    header += char(withAlpha ? 6 : 2);      // RGBA or RGB
    header += std::string("\0\0\0", 3);     // deflate, adaptive filtering, no interlace
    chunk("IHDR", header);
    chunk("IDAT", compressed);
    chunk("IEND", std::string());
    return png;
}

void savePng(const Image& image, const std::string& path, bool withAlpha)
{
    const std::string bytes = encodePng(image, withAlpha);
    writeFileAtomically(path, [&](std::ostream& out) { out.write(bytes.data(), std::streamsize(bytes.size())); });
}

// --- GIF --------------------------------------------------------------------------------------

namespace {

/// Throws InvalidArgument unless the frames and delay make a GIF.
void requireGifFrames(const std::vector<Image>& frames, int delayCentiseconds)
{
    if (frames.empty()) throw InvalidArgument("a GIF needs at least one frame");
    if (delayCentiseconds < 0 || delayCentiseconds > 65535)
        throw InvalidArgument("frame delay must be in [0, 65535] centiseconds, got " + std::to_string(delayCentiseconds));
    for (const Image& f : frames) {
        requireImage(f);
        if (f.width != frames[0].width || f.height != frames[0].height)
            throw InvalidArgument("GIF frames must share one size: " + std::to_string(frames[0].width) + " x "
                                  + std::to_string(frames[0].height) + " and " + std::to_string(f.width) + " x "
                                  + std::to_string(f.height));
        if (f.width > 65535 || f.height > 65535) throw InvalidArgument("GIF frames are at most 65535 pixels a side");
    }
}

/// One 256-colour palette for all frames and the palette entry of each colour. The palette:
/// the 256 most used colours at 5 bits a channel (each the mean of the colours it stands for).
/// Shaded clay is one hue in many brightnesses: a few hundred such colours.
class GifPalette {
public:
    explicit GifPalette(const std::vector<Image>& frames)
    {
        std::vector<std::uint64_t> count(kColours, 0);
        std::vector<std::array<std::uint64_t, 3>> sum(kColours, {0, 0, 0});
        for (const Image& f : frames) {
            for (std::size_t i = 0; i < f.rgb.size(); i += 3) {
                const int k = key(&f.rgb[i]);
                ++count[std::size_t(k)];
                for (int c = 0; c < 3; ++c) sum[std::size_t(k)][c] += f.rgb[i + c];
            }
        }
        std::vector<int> used;
        for (int k = 0; k < kColours; ++k)
            if (count[std::size_t(k)] > 0) used.push_back(k);
        // Most used first; ties by key, so the palette does not depend on the sort's algorithm.
        std::sort(used.begin(), used.end(), [&](int a, int b) {
            return count[std::size_t(a)] != count[std::size_t(b)] ? count[std::size_t(a)] > count[std::size_t(b)] : a < b;
        });
        if (used.size() > 256) used.resize(256);
        for (int k : used) {
            std::array<int, 3> rgb;
            for (int c = 0; c < 3; ++c) rgb[c] = int(sum[std::size_t(k)][c] / count[std::size_t(k)]);
            mEntries.push_back(rgb);
        }
    }

    const std::vector<std::array<int, 3>>& entries() const { return mEntries; }

    /// The entry nearest the colour at p, found once per 5-bit colour.
    std::uint8_t indexOf(const std::uint8_t* p)
    {
        const int k = key(p);
        if (mNearest[std::size_t(k)] < 0) mNearest[std::size_t(k)] = std::int16_t(nearestEntry(p));
        return std::uint8_t(mNearest[std::size_t(k)]);
    }

private:
    static constexpr int kColours = 32768; // 5 bits a channel
    static int key(const std::uint8_t* p) { return (p[0] >> 3) << 10 | (p[1] >> 3) << 5 | (p[2] >> 3); }

    int nearestEntry(const std::uint8_t* p) const
    {
        int best = 0;
        long bestDistance = std::numeric_limits<long>::max();
        for (std::size_t e = 0; e < mEntries.size(); ++e) {
            long d = 0;
            for (int c = 0; c < 3; ++c) {
                const long diff = long(p[c]) - mEntries[e][c];
                d += diff * diff;
            }
            if (d < bestDistance) {
                bestDistance = d;
                best = int(e);
            }
        }
        return best;
    }

    std::vector<std::array<int, 3>> mEntries;
    std::vector<std::int16_t> mNearest = std::vector<std::int16_t>(kColours, -1); // -1: not looked up yet
};

/// The GIF89a header: the screen, the global colour table, endless looping.
void putGifHeader(std::string& gif, int width, int height, const GifPalette& palette)
{
    putLittleEndian16(gif, width);
    putLittleEndian16(gif, height);
    gif += char(0xF7); // a global colour table of 256 entries, 8 bits of colour resolution
    gif += char(0);    // background colour index
    gif += char(0);    // square pixels
    const auto& entries = palette.entries();
    for (int e = 0; e < 256; ++e)
        for (int c = 0; c < 3; ++c) gif += char(e < int(entries.size()) ? entries[std::size_t(e)][c] : 0);
    // NETSCAPE2.0: loop for ever.
    gif += std::string("\x21\xFF\x0BNETSCAPE2.0\x03\x01\x00\x00\x00", 19);
}

/// One frame: its delay, the whole screen, its pixels as palette indices.
void putGifFrame(std::string& gif, const Image& f, int delayCentiseconds, GifPalette& palette)
{
    gif += std::string("\x21\xF9\x04\x04", 4); // graphic control: keep the frame, no transparency
    putLittleEndian16(gif, delayCentiseconds);
    gif += std::string("\x00\x00", 2);
    gif += char(0x2C); // image descriptor: the whole screen, no local table
    putLittleEndian16(gif, 0);
    putLittleEndian16(gif, 0);
    putLittleEndian16(gif, f.width);
    putLittleEndian16(gif, f.height);
    gif += char(0);
    std::vector<std::uint8_t> indices(std::size_t(f.width) * f.height);
    for (std::size_t i = 0; i < indices.size(); ++i) indices[i] = palette.indexOf(&f.rgb[i * 3]);
    LzwWriter(gif).encode(indices);
}

} // namespace

std::string encodeGif(const std::vector<Image>& frames, int delayCentiseconds)
{
    requireGifFrames(frames, delayCentiseconds);
    GifPalette palette(frames);
    std::string gif = "GIF89a";
    putGifHeader(gif, frames[0].width, frames[0].height, palette);
    for (const Image& f : frames) putGifFrame(gif, f, delayCentiseconds, palette);
    gif += char(0x3B);
    return gif;
}

void saveGif(const std::vector<Image>& frames, const std::string& path, int delayCentiseconds)
{
    const std::string bytes = encodeGif(frames, delayCentiseconds);
    writeFileAtomically(path, [&](std::ostream& out) { out.write(bytes.data(), std::streamsize(bytes.size())); });
}

} // namespace vdbclay
