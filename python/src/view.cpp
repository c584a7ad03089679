// Python bindings of the views of the clay: HeightfieldView (§4.2-4.3), the headless renderer
// (Camera, render, turntable) and RenderPolicy.
#include "Conversions.h"

#include "vdbclay/view/HeightfieldView.h"
#include "vdbclay/view/Render.h"
#include "vdbclay/view/RenderPolicy.h"

#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <optional>

namespace vdbclay_python {

namespace {

using vdbclay::Camera;
using vdbclay::HeightfieldView;
using vdbclay::Image;
using vdbclay::RenderSettings;

/// A view holds the Python clay it watches, so the clay lives as long as the view; its calls
/// take the clay's lock, as the clay's own calls do.
struct PyHeightfieldView {
    py::object clayObject;
    PyClay* clay;
    std::unique_ptr<HeightfieldView> view;

    template <typename Call>
    auto locked(Call&& call)
    {
        return withClay(*clay, [&](vdbclay::Clay&) { return call(*view); });
    }
};

py::dict toDict(const vdbclay::HeightfieldStats& s)
{
    return py::dict("full_scan"_a = s.fullScan, "rows"_a = s.rows, "rows_touched"_a = s.rowsTouched,
                    "rows_searched"_a = s.rowsSearched, "rows_changed"_a = s.rowsChanged, "cells_read"_a = s.cellsRead,
                    "boxes"_a = s.boxes, "ms"_a = s.milliseconds);
}

template <typename T>
py::array_t<T> copyToArray(const std::vector<T>& values, std::vector<py::ssize_t> shape)
{
    py::array_t<T> array(shape);
    if (!values.empty()) std::memcpy(array.mutable_data(), values.data(), values.size() * sizeof(T));
    return array;
}

py::tuple toTuple(const openvdb::Coord& c) { return py::make_tuple(c.x(), c.y(), c.z()); }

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

/// The subject's mesh (a Clay is meshed at its iso), its bounds for framing, with the clay
/// locked while it is read. The GIL is released inside.
struct Subject {
    vdbclay::TriangleMesh mesh;
    std::optional<openvdb::BBoxd> bounds;
};

Subject subjectOf(py::handle subject)
{
    if (py::isinstance<PyClay>(subject)) {
        auto& clay = subject.cast<PyClay&>();
        return withClay(clay, [](vdbclay::Clay& c) {
            Subject s;
            s.bounds = c.worldBounds();
            if (s.bounds) s.mesh = c.mesh();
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

} // namespace

void bindView(py::module_& m)
{
    py::class_<PyHeightfieldView>(
        m, "HeightfieldView",
        "The clay seen along a grid axis as a heightfield (Dewaele & Cani 2003, section 4.2): each row's first "
        "node at or above iso, the crossing by linear interpolation; update() brings only the rows the clay's "
        "changes cross up to date through each row's znear/zfar cache (section 4.3).")
        .def(py::init([](py::object clayObject, const std::string& axis, int margin, double maxJump, int refine) {
                 if (!py::isinstance<PyClay>(clayObject))
                     throw py::type_error("HeightfieldView views a vdbclay.Clay, got "
                                          + py::str(py::type::of(clayObject)).cast<std::string>());
                 auto& clay = clayObject.cast<PyClay&>();
                 vdbclay::HeightfieldSettings s;
                 s.margin = margin;
                 s.maxJump = maxJump;
                 s.refine = refine;
                 const vdbclay::ViewAxis a = vdbclay::parseViewAxis(axis);
                 auto view = withClay(clay, [&](vdbclay::Clay& c) { return std::make_unique<HeightfieldView>(c, a, s); });
                 return PyHeightfieldView{clayObject, &clay, std::move(view)};
             }),
             "clay"_a, "axis"_a = "z", "margin"_a = 8, "max_jump"_a = 2.0, "refine"_a = 4,
             "clay: the Clay to view (kept alive by the view). axis: the side the camera looks from, 'z' or '+z' "
             "(above, looking down), '-z', 'x', '-x', 'y', '-y'. margin >= 1: cells kept around the clay. "
             "max_jump > 0 (voxels): points whose depths differ more are never joined. refine in [1, 16]: rays "
             "per cell side where the depth varies quickly.")
        .def("update", [](PyHeightfieldView& self) { return toDict(self.locked([](HeightfieldView& v) { return v.update(); })); },
             "Applies the changes since the last update (the first scans every row). Returns the figures: "
             "full_scan, rows, rows_touched, rows_searched, rows_changed, cells_read, boxes, ms.")
        .def("rebuild", [](PyHeightfieldView& self) { return toDict(self.locked([](HeightfieldView& v) { return v.rebuild(); })); },
             "Forgets the cache and searches every row from the camera (the full scan); returns the figures.")
        .def(
            "depth",
            [](PyHeightfieldView& self) {
                auto [values, h, w] = self.locked(
                    [](HeightfieldView& v) { return std::make_tuple(v.depth(), v.height(), v.width()); });
                return copyToArray(values, {h, w});
            },
            "(height, width) float32: the world coordinate along the axis where each row meets the surface, NaN "
            "where it holds no clay. Row 0 is the top of the picture.")
        .def(
            "first_nodes",
            [](PyHeightfieldView& self) {
                auto [values, h, w] = self.locked(
                    [](HeightfieldView& v) { return std::make_tuple(v.firstNodes(), v.height(), v.width()); });
                return copyToArray(values, {h, w});
            },
            "(height, width) int32: index along each row (0 nearest the camera) of its first node at or above "
            "iso, row_length where there is none.")
        .def(
            "image",
            [](PyHeightfieldView& self) {
                auto [rgb, h, w] = self.locked(
                    [](HeightfieldView& v) { return std::make_tuple(v.image(), v.height(), v.width()); });
                return copyToArray(rgb, {h, w, 3});
            },
            "(height, width, 3) uint8: the heightfield shaded from its slopes, one pixel per row.")
        .def("mesh", [](PyHeightfieldView& self) { return self.locked([](HeightfieldView& v) { return v.mesh(); }); },
             "The heightfield as a Mesh (world units, counter-clockwise seen from the camera): triangles only "
             "between points of nearby depth, extra rays where the depth varies quickly.")
        .def("row_start",
             [](PyHeightfieldView& self, int px, int py) {
                 auto [start, w, h] = self.locked([&](HeightfieldView& v) {
                     const bool inside = px >= 0 && py >= 0 && px < v.width() && py < v.height();
                     return std::make_tuple(inside ? std::optional(v.rowStart(px, py)) : std::nullopt, v.width(),
                                            v.height());
                 });
                 if (!start)
                     throw py::value_error("pixel (" + std::to_string(px) + ", " + std::to_string(py)
                                           + ") is outside the " + std::to_string(w) + " x " + std::to_string(h)
                                           + " heightfield");
                 return toTuple(*start);
             },
             "px"_a, "py"_a, "Index (i, j, k) of the cell nearest the camera in the row of pixel (px, py).")
        .def_property_readonly("row_step", [](PyHeightfieldView& self) { return toTuple(self.view->rowStep()); },
                               "Index step along a row, away from the camera.")
        // Read under the clay's lock: an update on another thread may be growing the domain.
        .def_property_readonly("row_length", [](PyHeightfieldView& self) { return self.locked([](HeightfieldView& v) { return v.rowLength(); }); })
        .def_property_readonly("width", [](PyHeightfieldView& self) { return self.locked([](HeightfieldView& v) { return v.width(); }); })
        .def_property_readonly("height", [](PyHeightfieldView& self) { return self.locked([](HeightfieldView& v) { return v.height(); }); })
        .def_property_readonly("axis", [](PyHeightfieldView& self) { return vdbclay::toString(self.view->axis()); })
        .def_property_readonly(
            "domain",
            [](PyHeightfieldView& self) -> py::object {
                const auto box = self.locked([](HeightfieldView& v) { return v.domain(); });
                if (box.empty()) return py::none();
                return py::make_tuple(toTuple(box.min()), toTuple(box.max()));
            },
            "Inclusive index box (min, max) the rows cover, None while the clay is empty.")
        .def_property_readonly("clay", [](PyHeightfieldView& self) { return self.clayObject; });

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
                image = vdbclay::renderMesh(subj.mesh, c, s);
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
                images = vdbclay::turntable(subj.mesh, c, frames, s);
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

    py::class_<vdbclay::RenderPolicy>(
        m, "RenderPolicy",
        "Chooses marching cubes or the heightfield for the next frame from the measured times and the number of "
        "marked cells (section 4.2): marching cubes when the tool left the clay, when nothing is marked, before any "
        "marching-cubes time is known, or when the predicted update (cells x last time per cell) fits the frame "
        "budget left after the simulation; otherwise the heightfield, unless its last update was slower still.")
        .def(py::init([](double budget) {
                 vdbclay::RenderPolicySettings s;
                 s.frameBudgetMs = budget;
                 return vdbclay::RenderPolicy(s);
             }),
             "frame_budget_ms"_a = 40.0)
        .def("record_simulation", &vdbclay::RenderPolicy::recordSimulation, "ms"_a)
        .def("record_marching_cubes", &vdbclay::RenderPolicy::recordMarchingCubes, "ms"_a, "cells"_a)
        .def("record_heightfield", &vdbclay::RenderPolicy::recordHeightfield, "ms"_a)
        .def("predicted_marching_cubes_ms", &vdbclay::RenderPolicy::predictedMarchingCubesMs, "dirty_cells"_a)
        .def(
            "choose",
            [](const vdbclay::RenderPolicy& p, std::uint64_t dirty, bool interacting) {
                return vdbclay::toString(p.choose(dirty, interacting));
            },
            "dirty_cells"_a, "interacting"_a, "'marching_cubes' or 'heightfield'.")
        .def_property_readonly("frame_budget_ms", [](const vdbclay::RenderPolicy& p) { return p.settings().frameBudgetMs; });
}

} // namespace vdbclay_python
