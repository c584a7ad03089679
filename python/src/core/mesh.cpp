// Python bindings of the triangle mesh (core/Mesh.h): its arrays as read-only views, its
// measures and its export.
#include "Bindings.h"
#include "Conversions.h"

#include "vdbclay/core/Mesh.h"

#include <pybind11/stl/filesystem.h>

#include <cstdint>
#include <filesystem>
#include <string>

namespace vdbclay_python {

void bindMesh(py::module_& m)
{
    using vdbclay::TriangleMesh;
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
            [](py::object self) {
                const auto& mesh = self.cast<const TriangleMesh&>();
                return readOnlyRows<float>(mesh.vertices.data(), mesh.vertices.size(), self);
            },
            "(#V,3) float32 world positions (a read-only view).")
        .def_property_readonly(
            "faces",
            [](py::object self) {
                // Viewed as int32: an index above 2^31 would need more than 2^31 vertices
                // (24 GiB of positions), and the constructor refuses such indices.
                const auto& mesh = self.cast<const TriangleMesh&>();
                return readOnlyRows<std::int32_t>(mesh.triangles.data(), mesh.triangles.size(), self);
            },
            "(#F,3) int32 vertex indices, counter-clockwise seen from outside (a read-only view).")
        .def("volume", &vdbclay::enclosedVolume, py::call_guard<py::gil_scoped_release>(),
             "Enclosed volume (world units^3), > 0 when oriented outward; ValueError if not closed.")
        .def("area", &vdbclay::surfaceArea, py::call_guard<py::gil_scoped_release>(), "Surface area (world units^2).")
        .def("is_closed", &vdbclay::isClosed, py::call_guard<py::gil_scoped_release>(),
             "True when every edge is shared by exactly two faces, once in each direction.")
        .def(
            "save",
            [](const TriangleMesh& mesh, const std::filesystem::path& path) { vdbclay::saveMesh(mesh, path.string()); },
            "path"_a, py::call_guard<py::gil_scoped_release>(),
            "Writes .obj, .ply (binary), .stl (binary) or .glb (binary glTF) by extension, atomically.")
        .def("__repr__", [](const TriangleMesh& mesh) {
            return "<vdbclay.Mesh " + std::to_string(mesh.vertices.size()) + " vertices, "
                   + std::to_string(mesh.triangles.size()) + " faces>";
        });
}

} // namespace vdbclay_python
