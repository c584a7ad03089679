// Python bindings of the tools (tools/Tool.h): Tool's shapes, and the poses Python gives them.
#include "tools/PyTool.h"

#include "Bindings.h"

#include "vdbclay/core/Mesh.h"
#include "vdbclay/core/Shapes.h"

#include <cmath>
#include <string>

namespace vdbclay_python {

/// position: (3,) world; rotation: None, a (3,3) matrix or a unit quaternion (w, x, y, z).
vdbclay::Pose toPose(py::handle position, py::handle rotation)
{
    vdbclay::Pose pose;
    if (!position.is_none()) pose.translation = toVec3(position, "position");
    if (rotation.is_none()) return pose;
    const py::array array = py::array::ensure(rotation);
    if (array && array.ndim() == 1 && array.shape(0) == 4) {
        const auto q = checkedArray<double>(rotation, "rotation", {4}, {}, Elements::Real);
        const double w = q.data()[0], x = q.data()[1], y = q.data()[2], z = q.data()[3];
        const double norm = std::sqrt(w * w + x * x + y * y + z * z);
        if (!std::isfinite(norm) || std::abs(norm - 1.0) > 1e-6)
            throw py::value_error("a rotation quaternion (w, x, y, z) must have unit length, got length "
                                  + std::to_string(norm));
        pose.rotation = openvdb::Mat3d(1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
                                       2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
                                       2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y));
        return pose;
    }
    const auto m = checkedArray<double>(rotation, "rotation (a (3,3) matrix or a (4,) quaternion w, x, y, z)",
                                        {3, 3}, {}, Elements::Real);
    const double* v = m.data();
    pose.rotation = openvdb::Mat3d(v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7], v[8]);
    return pose;
}

void bindTool(py::module_& m)
{
    using vdbclay::Tool;
    py::class_<PyTool>(m, "Tool",
                       "A rigid tool: a density field with a soft edge in its own frame, rasterised at the voxel "
                       "size of the clay of the scene it is added to.")
        .def_static(
            "sphere",
            [](double radius) {
                vdbclay::SphereShape(openvdb::Vec3d(0.0), radius); // checks the radius now
                return PyTool{[radius](double h) { return Tool::sphere(radius, h); },
                              "sphere radius " + std::to_string(radius), std::nullopt};
            },
            "radius"_a, "A ball of radius > 0 (world units) centred on the tool's origin.")
        .def_static(
            "box",
            [](py::handle minCorner, py::handle maxCorner) {
                const auto lo = toVec3(minCorner, "min_corner"), hi = toVec3(maxCorner, "max_corner");
                vdbclay::BoxShape(lo, hi);
                return PyTool{[lo, hi](double h) { return Tool::box(lo, hi, h); }, "box", std::nullopt};
            },
            "min_corner"_a, "max_corner"_a, "The box [min_corner, max_corner] of the tool's frame: (3,) floats each.")
        .def_static(
            "capsule",
            [](py::handle a, py::handle b, double radius) {
                const auto pa = toVec3(a, "a"), pb = toVec3(b, "b");
                vdbclay::CapsuleShape(pa, pb, radius);
                return PyTool{[pa, pb, radius](double h) { return Tool::capsule(pa, pb, radius, h); }, "capsule",
                              std::nullopt};
            },
            "a"_a, "b"_a, "radius"_a, "Points within radius of the segment a-b (round ends).")
        .def_static(
            "cylinder",
            [](py::handle a, py::handle b, double radius) {
                const auto pa = toVec3(a, "a"), pb = toVec3(b, "b");
                vdbclay::CapsuleShape(pa, pb, radius);
                if ((pb - pa).length() == 0.0) throw py::value_error("a cylinder needs two distinct ends a and b");
                return PyTool{[pa, pb, radius](double h) { return Tool::cylinder(pa, pb, radius, h); }, "cylinder",
                              std::nullopt};
            },
            "a"_a, "b"_a, "radius"_a, "The cylinder of radius around the segment a-b, with flat caps.")
        .def_static(
            "from_mesh",
            [](py::handle vertices, py::handle faces) {
                auto mesh = toTriangleMesh(vertices, faces);
                vdbclay::validateMesh(mesh);
                if (mesh.triangles.empty() || !vdbclay::isClosed(mesh))
                    throw py::value_error("a tool mesh must be closed (every edge shared by two faces)");
                return PyTool{[mesh](double h) { return Tool::fromMesh(mesh, h); }, "mesh", std::nullopt};
            },
            "vertices"_a, "faces"_a, "The interior of a closed mesh: vertices (#V,3) float, faces (#F,3) int.")
        .def_static(
            "from_clay",
            [](PyClay& clay) {
                auto grid = withClay(clay, [](vdbclay::Clay& c) { return c.grid().deepCopy(); });
                const double h = clay.clay.voxelSize();
                Tool tool = Tool::fromDensity(*grid); // checks it now: the tool is fixed from here on
                return PyTool{[tool](double) { return tool; }, "clay piece", h};
            },
            "clay"_a, "A previously sculpted piece of clay as a tool; its index space is the tool's frame.")
        .def("__repr__", [](const PyTool& t) { return "<vdbclay.Tool " + t.description + ">"; });
}

} // namespace vdbclay_python
