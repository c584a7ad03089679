// Headless pictures of the clay: a z-buffer rasteriser of a triangle mesh (the clay's
// marching-cubes surface, a heightfield mesh, any mesh) through a perspective or orthographic
// camera, shaded so that the shape reads -- two directional lights fixed to the camera,
// ambient light and a screen-space crease term -- and written as PNG, or as an animated GIF for
// a turntable. Nothing needs a GPU, a display or an imaging library: PNG goes through zlib
// (already a dependency of OpenVDB), GIF through the LZW coder below.
//
// Why a rasteriser of the mesh rather than OpenVDB's level-set ray tracer: the clay is a fog
// volume, so the tracer would need a level set built from it first (MeshToVolume or
// LevelSetUtil, each about 14 s to compile and a full-volume conversion per picture), while
// marching cubes is already there and cheap; and a rasteriser draws the heightfield's open
// meshes and any user mesh with the same code.
#pragma once

#include "vdbclay/core/Clay.h"
#include "vdbclay/core/Mesh.h"

#include <openvdb/openvdb.h>

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace vdbclay {

/// A pinhole (or orthographic) camera in world units.
struct Camera {
    openvdb::Vec3d position{0.0, -10.0, 0.0};
    openvdb::Vec3d target{0.0, 0.0, 0.0};
    openvdb::Vec3d up{0.0, 0.0, 1.0}; ///< need not be orthogonal to the view, only not parallel
    double fovDegrees = 35.0;         ///< vertical field of view of a perspective camera, in (0, 170)
    bool orthographic = false;
    double orthoHeight = 10.0;        ///< world height of the picture for an orthographic camera, > 0
};

/// Throws InvalidArgument when a value is not finite, the position is the target, up is
/// parallel to the view, or the field of view or the orthographic height is out of range.
void validateCamera(const Camera& camera);

/// A camera looking at the centre of `bounds` from `direction` (from the centre towards the
/// camera; default: in front (-y), to the right and above, z up), far enough for the bounding
/// sphere to fit a width x height picture.
Camera frameBounds(const openvdb::BBoxd& bounds, int width, int height,
                   const openvdb::Vec3d& direction = openvdb::Vec3d(0.55, -1.0, 0.6), double fovDegrees = 35.0,
                   bool orthographic = false);

struct RenderSettings {
    int width = 640, height = 480;  ///< pixels, each in [1, 8192]
    int supersample = 2;            ///< samples per pixel side, in [1, 4] (antialiased silhouettes)
    openvdb::Vec3d colour{0.80, 0.52, 0.38};     ///< the clay, linear [0, 1]
    openvdb::Vec3d background{0.93, 0.93, 0.93};
    double ambient = 0.22;          ///< in [0, 1]
    double crease = 0.5;            ///< strength of the screen-space crease darkening, in [0, 1]
    bool threaded = true;           ///< the picture is the same either way
};

/// Throws InvalidArgument for values out of range.
void validateRenderSettings(const RenderSettings& settings);

/// A rendered picture.
struct Image {
    int width = 0, height = 0;
    std::vector<std::uint8_t> rgb;   ///< width * height * 3, row-major, top row first
    std::vector<std::uint8_t> alpha; ///< width * height: 255 where the surface covers the pixel, 0 where none
    std::vector<float> depth;        ///< width * height: nearest distance along the view axis, +inf where none
};

/// Unit outward normals of the surface of a density grid (the clay's) at world points: minus
/// the gradient of the trilinear density (a 3D Sobel operator, one voxel apart). Smooth across
/// the marching-cubes triangles, so curved surfaces shade without rings. A zero vector where the
/// density is flat (the renderer then uses the mesh's own normal there).
std::vector<openvdb::Vec3s> densityNormals(const openvdb::FloatGrid& density, const std::vector<openvdb::Vec3s>& points,
                                           bool threaded = true);

/// The mesh seen through `camera`. Triangles are drawn from both sides, shaded with the
/// area-weighted vertex normals of the mesh, or with `normals` (one per vertex, e.g.
/// densityNormals; empty: the mesh's).
Image renderMesh(const TriangleMesh& mesh, const Camera& camera, const RenderSettings& settings = {});
Image renderMesh(const TriangleMesh& mesh, const std::vector<openvdb::Vec3s>& normals, const Camera& camera,
                 const RenderSettings& settings);
/// The clay's iso-surface shaded with densityNormals; without a camera, frameBounds of the clay
/// from the default direction. An empty clay gives the background.
Image renderClay(const Clay& clay, const std::optional<Camera>& camera, const RenderSettings& settings = {});

/// `frames` pictures of the mesh with the camera turned around the axis through its target
/// along its up vector, a full turn in equal steps starting at `camera`; normals as renderMesh.
std::vector<Image> turntable(const TriangleMesh& mesh, const Camera& camera, int frames,
                             const RenderSettings& settings = {});
std::vector<Image> turntable(const TriangleMesh& mesh, const std::vector<openvdb::Vec3s>& normals,
                             const Camera& camera, int frames, const RenderSettings& settings);

/// PNG bytes: RGB, or RGBA with the coverage as alpha.
std::string encodePng(const Image& image, bool withAlpha = false);
/// Writes encodePng atomically; throws IoError when the file cannot be written.
void savePng(const Image& image, const std::string& path, bool withAlpha = false);
/// GIF89a bytes of an endlessly looping animation: one 256-colour palette for all frames (the
/// most used colours, at 5 bits a channel), `delayCentiseconds` per frame. Frames must share
/// one size.
std::string encodeGif(const std::vector<Image>& frames, int delayCentiseconds = 8);
/// Writes encodeGif atomically.
void saveGif(const std::vector<Image>& frames, const std::string& path, int delayCentiseconds = 8);

} // namespace vdbclay
