// Python bindings of the triangle mesh (core/Mesh.h): its arrays as copies the caller owns, its
// normals and measures, its export (USD through the optional pxr package, vdbclay/_usd.py) and
// its conversions to and from trimesh (vdbclay/_interop.py).
#include "Bindings.h"
#include "Conversions.h"

#include "vdbclay/core/Mesh.h"

#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>

#include <algorithm>
#include <cctype>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <optional>
#include <string>

namespace vdbclay_python {

namespace {

using vdbclay::TriangleMesh;

/// `count` rows of 3 values of T copied out of `data`: a writable array the caller owns, which
/// Open3D, trimesh and in-place NumPy code accept, and which cannot change the mesh.
template <typename T>
py::array_t<T> copiedRows(const void* data, std::size_t count)
{
    py::array_t<T> rows({py::ssize_t(count), py::ssize_t(3)});
    if (count > 0) std::memcpy(rows.mutable_data(), data, count * 3 * sizeof(T));
    return rows;
}

std::optional<vdbclay::UpAxis> upAxisOf(const std::optional<std::string>& name)
{
    if (!name) return std::nullopt;
    std::string lower = *name;
    std::transform(lower.begin(), lower.end(), lower.begin(), [](unsigned char c) { return char(std::tolower(c)); });
    if (lower == "z") return vdbclay::UpAxis::Z;
    if (lower == "y") return vdbclay::UpAxis::Y;
    throw py::value_error("up_axis must be \"z\", \"y\" or None (each format's convention), got \"" + *name + "\"");
}

bool isUsdPath(const std::filesystem::path& path)
{
    std::string extension = path.extension().string();
    std::transform(extension.begin(), extension.end(), extension.begin(),
                   [](unsigned char c) { return char(std::tolower(c)); });
    return extension == ".usd" || extension == ".usda" || extension == ".usdc";
}

void save(py::object self, const std::filesystem::path& path, const std::optional<std::string>& upAxis, double scale,
          const std::string& name)
{
    vdbclay::MeshExportOptions options;
    options.upAxis = upAxisOf(upAxis);
    options.scale = scale;
    options.name = name;
    if (isUsdPath(path)) {
        py::module_::import("vdbclay.usd").attr("save_mesh")(self, path, upAxis, scale, name);
        return;
    }
    const TriangleMesh& mesh = self.cast<const TriangleMesh&>();
    py::gil_scoped_release release;
    vdbclay::saveMesh(mesh, path.string(), options);
}

} // namespace

void bindMesh(py::module_& m)
{
    py::class_<TriangleMesh>(m, "Mesh", "A triangle mesh in world units, faces counter-clockwise seen from outside.")
        .def(py::init([](py::handle vertices, py::handle faces) {
                 auto mesh = toTriangleMesh(vertices, faces);
                 vdbclay::validateMesh(mesh);
                 return mesh;
             }),
             "vertices"_a, "faces"_a,
             "vertices: (#V,3) float world positions; faces: (#F,3) int indices into vertices.")
        .def_property_readonly(
            "vertices",
            [](const TriangleMesh& mesh) { return copiedRows<float>(mesh.vertices.data(), mesh.vertices.size()); },
            "(#V,3) float32 world positions (a copy: writable, the mesh stays as it is).")
        .def_property_readonly(
            "faces",
            [](const TriangleMesh& mesh) {
                // As int32: an index above 2^31 would need more than 2^31 vertices (24 GiB of
                // positions), and the constructor refuses such indices.
                return copiedRows<std::int32_t>(mesh.triangles.data(), mesh.triangles.size());
            },
            "(#F,3) int32 vertex indices, counter-clockwise seen from outside (a copy).")
        .def_property_readonly(
            "normals",
            [](const TriangleMesh& mesh) {
                const auto normals = vdbclay::vertexNormals(mesh);
                return copiedRows<float>(normals.data(), normals.size());
            },
            "(#V,3) float32 unit vertex normals, area-weighted, outward for an outward mesh (a copy); the normals "
            "that save() writes.")
        .def("volume", &vdbclay::enclosedVolume, py::call_guard<py::gil_scoped_release>(),
             "Enclosed volume (world units^3), > 0 when oriented outward; ValueError if not closed.")
        .def("area", &vdbclay::surfaceArea, py::call_guard<py::gil_scoped_release>(), "Surface area (world units^2).")
        .def("is_closed", &vdbclay::isClosed, py::call_guard<py::gil_scoped_release>(),
             "True when every edge is shared by exactly two faces, once in each direction.")
        .def(
            "distance_to",
            [](const TriangleMesh& self, const TriangleMesh& other, std::size_t samples, unsigned seed) {
                py::gil_scoped_release release;
                return vdbclay::oneSidedDistance(self, other, samples, seed);
            },
            "other"_a, py::kw_only(), "samples"_a = 100000, "seed"_a = 1,
            "(mean, max) distance in world units from this surface (`samples` area-weighted points, seeded, and every "
            "vertex) to `other`'s; the symmetric (Hausdorff) distance is the larger max of a.distance_to(b) and "
            "b.distance_to(a). ValueError when either mesh has no non-degenerate triangle.")
        .def("save", &save, "path"_a, py::kw_only(), "up_axis"_a = py::none(), "scale"_a = 1.0, "name"_a = "clay",
             "Writes .obj, .ply (binary), .stl (binary) or .glb (binary glTF) by extension, atomically, with vertex "
             "normals; .usd, .usda or .usdc through the optional usd-core package (pip install vdbclay[usd]).\n"
             "up_axis: \"z\" (the engine's), \"y\", or None for each format's convention, which every format comes "
             "in upright with in Blender: Y for .glb (the glTF specification) and .obj (its importers' default), "
             "Z for .stl, .ply and USD (a stage says its up axis).\n"
             "scale: file units per world unit (> 0). glTF and USD mean metres: a clay built in centimetres is "
             "saved to scale with scale=0.01.\n"
             "name: the object's name (GLB node and mesh, OBJ object, USD prim).")
        .def("to_trimesh",
             [](py::object self) { return py::module_::import("vdbclay._interop").attr("to_trimesh")(self); },
             "A trimesh.Trimesh of this mesh (float64 copies; trimesh must be installed).")
        .def_static(
            "from_trimesh",
            [](py::object trimesh) { return py::module_::import("vdbclay._interop").attr("from_trimesh")(trimesh); },
            "mesh"_a, "A Mesh of a trimesh.Trimesh's vertices and faces.")
        .def("__repr__", [](const TriangleMesh& mesh) {
            return "<vdbclay.Mesh " + std::to_string(mesh.vertices.size()) + " vertices, "
                   + std::to_string(mesh.triangles.size()) + " faces>";
        });
}

} // namespace vdbclay_python
