// Python bindings of the headless renderer (view/Render.h): Camera, and the functions behind
// vdbclay.render and vdbclay.turntable (shaded PNG pictures and turntable GIFs).
#include "Bindings.h"
#include "Conversions.h"

#include "vdbclay/view/Render.h"

#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>

#include <filesystem>
#include <optional>
#include <string>

VDBCLAY_REQUIRE_CONSTRUCTED(vdbclay::Camera)

namespace vdbclay_python {

namespace {

using vdbclay::Camera;
using vdbclay::Image;
using vdbclay::RenderSettings;

RenderSettings renderSettings(int width, int height, int supersample, double crease, py::handle colour,
                              py::handle background)
{
    RenderSettings s;
    s.width = width;
    s.height = height;
    s.supersample = supersample;
    s.crease = crease;
    if (!colour.is_none()) s.colour = toVec3(colour, "colour");
    if (!background.is_none()) s.background = toVec3(background, "background");
    vdbclay::validateRenderSettings(s);
    return s;
}

/// The subject's mesh (a Clay is meshed at its iso and shaded with the normals of its density,
/// smooth where the mesh's would show rings), its bounds for framing, with the clay locked while
/// it is read. The GIL is released inside.
struct Subject {
    vdbclay::TriangleMesh mesh;
    std::vector<openvdb::Vec3s> normals; // empty: the mesh's own
    std::optional<openvdb::BBoxd> bounds;
};

Subject subjectOf(py::handle subject)
{
    if (py::isinstance<PyClay>(subject)) {
        auto& clay = subject.cast<PyClay&>();
        return withClay(clay, [](vdbclay::Clay& c) {
            Subject s;
            s.bounds = c.worldBounds();
            if (s.bounds) {
                s.mesh = c.mesh();
                s.normals = vdbclay::densityNormals(c.grid(), s.mesh.vertices);
            }
            return s;
        });
    }
    if (py::isinstance<vdbclay::TriangleMesh>(subject)) {
        Subject s;
        s.mesh = subject.cast<const vdbclay::TriangleMesh&>(); // a copy: the renderer runs without the GIL
        if (!s.mesh.vertices.empty()) {
            openvdb::BBoxd box;
            for (const auto& v : s.mesh.vertices) box.expand(openvdb::Vec3d(v));
            s.bounds = box;
        }
        return s;
    }
    throw py::type_error("render takes a vdbclay.Clay or a vdbclay.Mesh, got "
                         + py::str(py::type::of(subject)).cast<std::string>());
}

/// camera must be None or a Camera: anything else is a TypeError before any work.
void requireCamera(const py::object& camera)
{
    if (!camera.is_none() && !py::isinstance<Camera>(camera))
        throw py::type_error("camera must be a vdbclay.Camera or None, got "
                             + py::str(py::type::of(camera)).cast<std::string>());
}

Camera cameraFor(const py::object& camera, const Subject& subject, int width, int height)
{
    if (!camera.is_none()) return camera.cast<Camera>();
    const openvdb::BBoxd box = subject.bounds ? *subject.bounds : openvdb::BBoxd(openvdb::Vec3d(-1), openvdb::Vec3d(1));
    return vdbclay::frameBounds(box, width, height);
}

py::array imageArray(const Image& image, bool alpha)
{
    const py::ssize_t h = image.height, w = image.width;
    if (!alpha) return copyToArray(image.rgb, {h, w, 3});
    py::array_t<std::uint8_t> array({h, w, py::ssize_t(4)});
    std::uint8_t* out = array.mutable_data();
    for (std::size_t i = 0; i < image.alpha.size(); ++i) {
        std::memcpy(out + 4 * i, &image.rgb[3 * i], 3);
        out[4 * i + 3] = image.alpha[i];
    }
    return array;
}

void bindCamera(py::module_& m)
{
    py::class_<Camera>(m, "Camera", "A pinhole or orthographic camera in world units.")
        .def(py::init([](py::handle position, py::handle target, py::handle up, double fov, bool orthographic,
                         double orthoHeight) {
                 Camera c;
                 c.position = toVec3(position, "position");
                 c.target = toVec3(target, "target");
                 c.up = toVec3(up, "up");
                 c.fovDegrees = fov;
                 c.orthographic = orthographic;
                 c.orthoHeight = orthoHeight;
                 vdbclay::validateCamera(c);
                 return c;
             }),
             "position"_a, "target"_a = py::make_tuple(0.0, 0.0, 0.0), "up"_a = py::make_tuple(0.0, 0.0, 1.0),
             "fov"_a = 35.0, "orthographic"_a = false, "ortho_height"_a = 10.0,
             "position, target, up: 3-vectors (world); fov: vertical field of view in (0, 170) degrees; "
             "orthographic: a parallel projection whose picture is ortho_height (> 0) world units high.")
        .def_static(
            "framing",
            [](py::handle lo, py::handle hi, int width, int height, py::handle direction, double fov, bool ortho) {
                const openvdb::BBoxd box(toVec3(lo, "min_corner"), toVec3(hi, "max_corner"));
                return vdbclay::frameBounds(box, width, height, toVec3(direction, "direction"), fov, ortho);
            },
            "min_corner"_a, "max_corner"_a, "width"_a = 640, "height"_a = 480,
            "direction"_a = py::make_tuple(0.55, -1.0, 0.6), "fov"_a = 35.0, "orthographic"_a = false,
            "A camera looking at the box's centre from `direction` (from the centre towards the camera), far "
            "enough for the box to fit a width x height picture.")
        .def_property_readonly("position", [](const Camera& c) { return toTuple(c.position); })
        .def_property_readonly("target", [](const Camera& c) { return toTuple(c.target); })
        .def_property_readonly("up", [](const Camera& c) { return toTuple(c.up); })
        .def_property_readonly("fov", [](const Camera& c) { return c.fovDegrees; })
        .def_property_readonly("orthographic", [](const Camera& c) { return c.orthographic; })
        .def_property_readonly("ortho_height", [](const Camera& c) { return c.orthoHeight; })
        .def("__repr__", [](const Camera& c) {
            auto v = [](const openvdb::Vec3d& p) {
                return "(" + std::to_string(p[0]) + ", " + std::to_string(p[1]) + ", " + std::to_string(p[2]) + ")";
            };
            return "<vdbclay.Camera position=" + v(c.position) + " target=" + v(c.target)
                   + (c.orthographic ? " orthographic height=" + std::to_string(c.orthoHeight)
                                     : " fov=" + std::to_string(c.fovDegrees))
                   + ">";
        });
}

/// A picture of a Clay or a Mesh as PNG bytes, framed from the default direction: what a
/// notebook shows for the object (IPython calls _repr_png_).
py::bytes reprPng(py::handle subject)
{
    RenderSettings s;
    s.width = 480;
    s.height = 360;
    const Subject subj = subjectOf(subject);
    const Camera c = cameraFor(py::none(), subj, s.width, s.height);
    std::string png;
    {
        py::gil_scoped_release release;
        png = vdbclay::encodePng(vdbclay::renderMesh(subj.mesh, subj.normals, c, s));
    }
    return py::bytes(png);
}

} // namespace

void bindRender(py::module_& m)
{
    bindCamera(m);
    // Clay and Mesh are bound before this unit (module.cpp), so their pictures are added here.
    for (const char* name : {"Clay", "Mesh"}) {
        py::object type = m.attr(name);
        py::setattr(type, "_repr_png_",
                    py::cpp_function(&reprPng, py::name("_repr_png_"), py::is_method(type),
                                     "A 480 x 360 PNG picture, framed from the front right, above (for notebooks)."));
    }
    m.def(
        "_render",
        [](py::handle subject, std::optional<std::filesystem::path> path, py::object camera, int width, int height,
           int supersample, double crease, py::handle colour, py::handle background, bool alpha) {
            const RenderSettings s = renderSettings(width, height, supersample, crease, colour, background);
            requireCamera(camera);
            const Subject subj = subjectOf(subject);
            const Camera c = cameraFor(camera, subj, s.width, s.height);
            Image image;
            {
                py::gil_scoped_release release;
                image = vdbclay::renderMesh(subj.mesh, subj.normals, c, s);
                if (path) vdbclay::savePng(image, path->string(), alpha);
            }
            return py::make_tuple(imageArray(image, alpha), copyToArray(image.depth, {image.height, image.width}));
        },
        "subject"_a, "path"_a = py::none(), "camera"_a = py::none(), "width"_a = 640, "height"_a = 480,
        "supersample"_a = 2, "crease"_a = 0.5, "colour"_a = py::none(), "background"_a = py::none(), "alpha"_a = false);

    m.def(
        "_turntable",
        [](py::handle subject, std::optional<std::filesystem::path> path, int frames, py::object camera, int width,
           int height, int supersample, int delay) {
            const RenderSettings s = renderSettings(width, height, supersample, 0.5, py::none(), py::none());
            requireCamera(camera);
            if (frames < 1 || frames > 3600)
                throw py::value_error("frames must be in [1, 3600], got " + std::to_string(frames));
            const Subject subj = subjectOf(subject);
            const Camera c = cameraFor(camera, subj, s.width, s.height);
            std::vector<Image> images;
            {
                py::gil_scoped_release release;
                images = vdbclay::turntable(subj.mesh, subj.normals, c, frames, s);
                if (path) vdbclay::saveGif(images, path->string(), delay);
            }
            py::array_t<std::uint8_t> out({py::ssize_t(images.size()), py::ssize_t(s.height), py::ssize_t(s.width),
                                           py::ssize_t(3)});
            for (std::size_t f = 0; f < images.size(); ++f)
                std::memcpy(out.mutable_data() + f * images[f].rgb.size(), images[f].rgb.data(), images[f].rgb.size());
            return out;
        },
        "subject"_a, "path"_a = py::none(), "frames"_a = 36, "camera"_a = py::none(), "width"_a = 320,
        "height"_a = 240, "supersample"_a = 2, "delay"_a = 8);
}

} // namespace vdbclay_python
