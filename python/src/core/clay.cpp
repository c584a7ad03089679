// Python bindings of the clay (core/Clay.h): sculpting, measures, dense exchange, files, copies
// and pickling, settings and the edit history. Every call takes the clay's lock (Conversions.h).
#include "vdbclay/core/Clay.h"
#include "vdbclay/core/Errors.h"
#include "vdbclay/core/Mesh.h"

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>

#include <cstdint>
#include <filesystem>
#include <limits>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "Bindings.h"
#include "Conversions.h"

namespace vdbclay_python {

namespace {

std::unique_ptr<PyClay> copyOf(PyClay& self)
{
    return wrap(withClay(self, [](vdbclay::Clay& clay) { return clay.copy(); }));
}

/// Pickle state: the .vdb bytes and the two budgets, which are settings the .vdb does not hold.
const char* sculptEdgeName(vdbclay::SculptEdge edge)
{
    return edge == vdbclay::SculptEdge::Surface ? "surface" : "centred";
}

vdbclay::SculptEdge toSculptEdge(py::handle value)
{
    if (py::isinstance<py::str>(value)) {
        const auto name = value.cast<std::string>();
        if (name == "surface") return vdbclay::SculptEdge::Surface;
        if (name == "centred" || name == "centered") return vdbclay::SculptEdge::Centred;
    }
    throw py::value_error("sculpt_edge must be 'surface' or 'centred', got "
                          + py::repr(value).cast<std::string>().substr(0, 80));
}

py::tuple pickleState(PyClay& self)
{
    auto [bytes, undoBudget, denseBudget] = withClay(self, [](vdbclay::Clay& clay) {
        return std::make_tuple(clay.toBytes(), clay.history().budgetBytes(), clay.denseBudgetBytes());
    });
    return py::make_tuple(py::bytes(bytes), undoBudget, denseBudget);
}

/// The clay of a pickle state (vdb_bytes, undo_budget_bytes, dense_budget_bytes); TypeError or
/// ValueError naming the part that is wrong.
std::unique_ptr<PyClay> fromPickleState(const py::object& state)
{
    if (!py::isinstance<py::tuple>(state) || py::len(state) != 3)
        throw py::type_error("a Clay pickle state must be a tuple (vdb_bytes, undo_budget_bytes, "
                             "dense_budget_bytes), got " + py::repr(state).cast<std::string>().substr(0, 80));
    const py::tuple parts = state;
    if (!py::isinstance<py::bytes>(parts[0]))
        throw py::type_error("a Clay pickle state's first part must be the .vdb bytes, got "
                             + py::str(py::type::of(parts[0]).attr("__name__")).cast<std::string>());
    const auto bytes = parts[0].cast<std::string>();
    const auto undoBudget = toByteCount(parts[1], "the pickle state's undo_budget_bytes");
    const auto denseBudget = toByteCount(parts[2], "the pickle state's dense_budget_bytes");
    py::gil_scoped_release release;
    auto clay = vdbclay::Clay::fromBytes(bytes);
    clay.setUndoBudgetBytes(undoBudget);
    clay.setDenseBudgetBytes(denseBudget);
    return wrap(std::move(clay));
}

/// add_X / remove_X pairs of the primitive tools share their argument conversion.
template <typename Method>
auto sphereEdit(Method method)
{
    return [method](PyClay& self, py::handle center, double radius, double strength) {
        const auto c = toVec3(center, "center");
        withClay(self, [&](vdbclay::Clay& clay) { (clay.*method)(c, radius, strength); });
    };
}

template <typename Method>
auto boxEdit(Method method)
{
    return [method](PyClay& self, py::handle minCorner, py::handle maxCorner, double strength) {
        const auto lo = toVec3(minCorner, "min_corner"), hi = toVec3(maxCorner, "max_corner");
        withClay(self, [&](vdbclay::Clay& clay) { (clay.*method)(lo, hi, strength); });
    };
}

template <typename Method>
auto capsuleEdit(Method method)
{
    return [method](PyClay& self, py::handle a, py::handle b, double radius, double strength) {
        const auto pa = toVec3(a, "a"), pb = toVec3(b, "b");
        withClay(self, [&](vdbclay::Clay& clay) { (clay.*method)(pa, pb, radius, strength); });
    };
}

template <typename Method>
auto meshEdit(Method method)
{
    return [method](PyClay& self, py::handle vertices, py::handle faces, double strength) {
        const auto tool = toTriangleMesh(vertices, faces);
        withClay(self, [&](vdbclay::Clay& clay) { (clay.*method)(tool, strength); });
    };
}

/// Sculpting: strength in (0, 1]; lengths and positions in world units.
void bindClaySculpting(py::class_<PyClay>& cls)
{
    using vdbclay::Clay;
    cls.def("add_sphere", sphereEdit(&Clay::addSphere), "center"_a, "radius"_a, "strength"_a = 1.0,
             "center: (3,) float; radius > 0; strength in (0, 1].")
        .def("remove_sphere", sphereEdit(&Clay::removeSphere), "center"_a, "radius"_a, "strength"_a = 1.0,
             "center: (3,) float; radius > 0; strength in (0, 1].")
        .def("add_box", boxEdit(&Clay::addBox), "min_corner"_a, "max_corner"_a, "strength"_a = 1.0,
             "min_corner, max_corner: (3,) float, min <= max on every axis; strength in (0, 1].")
        .def("remove_box", boxEdit(&Clay::removeBox), "min_corner"_a, "max_corner"_a, "strength"_a = 1.0,
             "min_corner, max_corner: (3,) float, min <= max on every axis; strength in (0, 1].")
        .def("add_capsule", capsuleEdit(&Clay::addCapsule), "a"_a, "b"_a, "radius"_a, "strength"_a = 1.0,
             "a, b: (3,) float segment ends; radius > 0; strength in (0, 1].")
        .def("remove_capsule", capsuleEdit(&Clay::removeCapsule), "a"_a, "b"_a, "radius"_a, "strength"_a = 1.0,
             "a, b: (3,) float segment ends; radius > 0; strength in (0, 1].")
        .def("add_mesh", meshEdit(&Clay::addMesh), "vertices"_a, "faces"_a, "strength"_a = 1.0,
             "A closed mesh as the tool. vertices: (#V,3) float world positions; faces: (#F,3) int.")
        .def("remove_mesh", meshEdit(&Clay::removeMesh), "vertices"_a, "faces"_a, "strength"_a = 1.0,
             "A closed mesh as the tool. vertices: (#V,3) float world positions; faces: (#F,3) int.")
        .def(
            "smooth_sphere",
            [](PyClay& self, py::handle center, double radius, double strength) {
                const auto c = toVec3(center, "center");
                withClay(self, [&](Clay& clay) { clay.smoothSphere(c, radius, strength); });
            },
            "center"_a, "radius"_a, "strength"_a = 0.5,
            "Mass-preserving low-pass filter inside a sphere. center: (3,) float; radius > 0; strength in (0, 1].")
        .def("undo", lockedCall([](Clay& clay) { return clay.undo(); }),
             "Reverts the newest edit bit for bit; False when there is nothing to undo.")
        .def("redo", lockedCall([](Clay& clay) { return clay.redo(); }),
             "Reapplies the newest undone edit bit for bit; False when there is nothing to redo.");
}

/// Measures: mass, counts, memory, bounds, samples.
void bindClayMeasures(py::class_<PyClay>& cls)
{
    using vdbclay::Clay;
    cls.def("mass", lockedCall([](Clay& clay) { return clay.mass(); }),
             "Sum of density * voxel_size^3 (world units^3).")
        .def("active_voxel_count", lockedCall([](Clay& clay) { return clay.activeVoxelCount(); }),
             "Voxels holding matter, tiles counted voxel by voxel.")
        .def("memory_bytes", lockedCall([](Clay& clay) { return clay.memoryBytes(); }),
             "Memory of the sparse grid in bytes.")
        .def(
            "bounds",
            [](PyClay& self) -> py::object {
                const auto box = withClay(self, [](Clay& clay) { return clay.worldBounds(); });
                if (!box)
                    return py::none();
                return py::make_tuple(toTuple(box->min()), toTuple(box->max()));
            },
            "((x,y,z) min, (x,y,z) max) world box of the cells holding matter, or None when empty.")
        .def(
            "statistics",
            [](PyClay& self) {
                const auto stats = withClay(self, [](Clay& clay) { return clay.statistics(); });
                return py::dict("active_voxels"_a = stats.activeVoxels, "leaf_count"_a = stats.leafCount,
                                "tile_count"_a = stats.tileCount, "memory_bytes"_a = stats.memoryBytes);
            },
            "dict of active_voxels, leaf_count, tile_count and memory_bytes of the sparse grid.")
        .def(
            "sample",
            [](PyClay& self, py::handle points) {
                const auto world = toPoints<openvdb::Vec3d>(points, "points", "N");
                auto values = withClay(self, [&](Clay& clay) { return clay.sample(world); });
                return toNumpy(std::move(values), {static_cast<py::ssize_t>(world.size())});
            },
            "points"_a, "points: (N,3) float world positions. Returns (N,) float32 trilinear densities.");
}

/// Dense exchange: to and from NumPy arrays.
void bindClayDense(py::class_<PyClay>& cls)
{
    using vdbclay::Clay;
    cls.def(
            "to_dense",
            [](PyClay& self, py::handle minIndex, py::handle maxIndex) {
                const auto lo = toCoord(minIndex, "min_index"), hi = toCoord(maxIndex, "max_index");
                auto values = withClay(self, [&](Clay& clay) { return clay.toDense(lo, hi); });
                std::vector<py::ssize_t> shape;
                for (int a = 0; a < 3; ++a)
                    shape.push_back(py::ssize_t(hi[a]) - py::ssize_t(lo[a]) + 1);
                return toNumpy(std::move(values), shape);
            },
            "min_index"_a, "max_index"_a,
            "min_index, max_index: (3,) int, an inclusive index box. Returns (nx,ny,nz) float32, x slowest; "
            "MemoryError beyond dense_budget_bytes.")
        .def_static(
            "from_dense",
            [](py::handle array, double voxelSize, py::handle originIndex, double iso) {
                const auto values = checkedArray<float>(array, "array", {kAnyExtent, kAnyExtent, kAnyExtent},
                                                        {"nx", "ny", "nz"}, Elements::Real);
                const auto origin = toCoord(originIndex, "origin_index");
                openvdb::Coord dims;
                for (int a = 0; a < 3; ++a) {
                    if (values.shape(a) > std::numeric_limits<std::int32_t>::max()) // Coord is int32
                        throw py::value_error("array extent " + std::to_string(values.shape(a)) + " on axis "
                                              + "xyz"[a] + " exceeds 2^31 - 1");
                    dims[a] = static_cast<std::int32_t>(values.shape(a));
                }
                py::gil_scoped_release release;
                return wrap(Clay::fromDense(values.data(), dims, voxelSize, origin, iso));
            },
            "array"_a, "voxel_size"_a = 1.0, "origin_index"_a = py::make_tuple(0, 0, 0), "iso"_a = 0.6,
            "array: (nx,ny,nz) float densities >= 0, x slowest, whose [0,0,0] is the cell origin_index: (3,) int.")
        .def_property(
            "dense_budget_bytes", lockedCall([](Clay& clay) { return clay.denseBudgetBytes(); }),
            lockedSetter("dense_budget_bytes", [](Clay& clay, std::size_t bytes) { clay.setDenseBudgetBytes(bytes); }),
            "Largest array to_dense may return, in bytes.");
}

/// The surface, files, bytes, copies and pickling.
void bindClayFiles(py::class_<PyClay>& cls)
{
    using vdbclay::Clay;
    cls.def(
            "mesh",
            [](PyClay& self, std::optional<double> iso, double adaptivity) {
                return withClay(self, [&](Clay& clay) { return clay.mesh(iso, adaptivity); });
            },
            "iso"_a = py::none(), "adaptivity"_a = 0.0,
            "The iso-surface (at the clay's iso unless given), closed and oriented outward. adaptivity in [0, 1] "
            "merges flat regions.")
        .def(
            "save",
            [](PyClay& self, py::handle path, bool levelSet) {
                const std::string file = toPath(path, "path");
                withClay(self, [&](Clay& clay) { clay.save(file, levelSet); });
            },
            "path"_a, "level_set"_a = false,
            "Writes a .vdb (fog-volume grid 'density', iso in its metadata), atomically; level_set=True adds a "
            "level-set grid 'surface' whose zero crossing is the iso surface.")
        .def_static(
            "load",
            [](py::handle path, std::optional<std::string> grid) {
                const std::string file = toPath(path, "path");
                const std::string name = grid.value_or("");
                if (grid && name.empty()) throw py::value_error("grid must name a grid of the file (or be None), got ''");
                py::gil_scoped_release release;
                return wrap(Clay::load(file, name));
            },
            "path"_a, "grid"_a = py::none(),
            "Reads a .vdb: the float grid named grid; by default 'density', or the file's only float grid. A level "
            "set becomes density with the tools' soft edge (iso surface on its zero crossing); a translation is "
            "kept as the clay's origin (cells keep their indices and world positions), a rotated or unevenly "
            "scaled transform is refused.")
        .def(
            "to_bytes",
            [](PyClay& self) {
                const auto bytes = withClay(self, [](Clay& clay) { return clay.toBytes(); });
                return py::bytes(bytes);
            },
            "The .vdb file content as bytes.")
        .def_static(
            "from_bytes",
            [](const py::bytes& data) {
                auto bytes = std::string(data);
                py::gil_scoped_release release;
                return wrap(Clay::fromBytes(bytes));
            },
            "data"_a, "A clay from the bytes to_bytes returned.")
        .def("copy", &copyOf, "A deep copy of the density and settings, with an empty edit history.")
        .def("__copy__", &copyOf)
        .def("__deepcopy__", [](PyClay& self, const py::dict&) { return copyOf(self); }, "memo"_a)
        .def("__getstate__", &pickleState)
        .def(
            "__setstate__",
            [](py::detail::value_and_holder& v_h, const py::object& state) {
                py::detail::initimpl::construct<py::class_<PyClay>>(v_h, fromPickleState(state), false);
            },
            py::detail::is_new_style_constructor(), "state"_a);
}

/// Settings and the edit history.
void bindClayHistory(py::class_<PyClay>& cls)
{
    using vdbclay::Clay;
    // Fixed at construction, so read without the lock.
    cls.def_property_readonly("voxel_size", [](PyClay& self) { return self.clay.voxelSize(); },
                               "World size of a cell.")
        .def_property_readonly("iso", [](PyClay& self) { return self.clay.iso(); }, "Density of the surface.")
        .def_property_readonly("origin", [](PyClay& self) { return toTuple(self.clay.origin()); },
                               "World position (x,y,z) of cell (0,0,0)'s centre: (0,0,0) unless given, or a loaded "
                               "file's translation.")
        .def_property_readonly("undo_depth", lockedCall([](Clay& clay) { return clay.history().undoDepth(); }),
                               "Number of edits undo can revert.")
        .def_property_readonly("redo_depth", lockedCall([](Clay& clay) { return clay.history().redoDepth(); }),
                               "Number of undone edits redo can reapply.")
        .def_property_readonly("undo_memory_bytes", lockedCall([](Clay& clay) { return clay.history().memoryBytes(); }),
                               "Memory the undo and redo stacks use.")
        .def_property(
            "undo_budget_bytes", lockedCall([](Clay& clay) { return clay.history().budgetBytes(); }),
            lockedSetter("undo_budget_bytes", [](Clay& clay, std::size_t bytes) { clay.setUndoBudgetBytes(bytes); }),
            "Memory the edit history may use; the oldest edits are forgotten beyond it.")
        .def_property("sculpt_edge", lockedCall([](Clay& clay) { return sculptEdgeName(clay.sculptEdge()); }),
                      [](PyClay& self, py::handle value) {
                          const auto edge = toSculptEdge(value);
                          withClay(self, [&](Clay& clay) { clay.setSculptEdge(edge); });
                      },
                      "Where sculpting puts a shape's surface: 'centred' (default: the density integrates to the "
                      "solid's volume; the mesh lies inside it, a sphere of radius 10 voxels 4.6% small) or "
                      "'surface' (the iso-surface: a sculpted solid meshes at its nominal size, its mass about 0.25 "
                      "voxel times its area above its volume).")
        .def("__repr__", [](PyClay& self) {
            const auto count = withClay(self, [](Clay& clay) { return clay.activeVoxelCount(); });
            const auto& o = self.clay.origin();
            const std::string origin = o == openvdb::Vec3d(0.0)
                                           ? ""
                                           : " origin=" + py::repr(toTuple(o)).cast<std::string>();
            return "<vdbclay.Clay voxel_size=" + py::repr(py::float_(self.clay.voxelSize())).cast<std::string>()
                   + " iso=" + py::repr(py::float_(self.clay.iso())).cast<std::string>() + origin
                   + " active_voxels=" + std::to_string(count) + ">";
        });
}

} // namespace

void bindClay(py::module_& m)
{
    using vdbclay::Clay;
    py::class_<PyClay> cls(m, "Clay",
                       "Virtual clay: a density in [0, 1] on a sparse grid; index (i,j,k) is the cell centred at "
                       "origin + voxel_size * (i,j,k), its surface the iso-surface at iso.");
    cls.def(
        "__init__",
        [](py::detail::value_and_holder& v_h, double voxelSize, double iso, py::handle origin) {
            const auto at = toVec3(origin, "origin");
            py::detail::initimpl::construct<py::class_<PyClay>>(v_h, wrap(Clay(voxelSize, iso, at)), false);
        },
        py::detail::is_new_style_constructor(), "voxel_size"_a = 1.0, "iso"_a = 0.6,
        "origin"_a = py::make_tuple(0.0, 0.0, 0.0),
        "An empty clay. voxel_size: in [1e-4, 1e6] (world units); iso: in (0, 1); origin: the world position "
        "(x,y,z) of cell (0,0,0)'s centre.");
    bindClaySculpting(cls);
    bindClayMeasures(cls);
    bindClayDense(cls);
    bindClayFiles(cls);
    bindClayHistory(cls);
    refuseOnLiveObjects<PyClay>(cls, "__init__", "Clay");
    refuseOnLiveObjects<PyClay>(cls, "__setstate__", "Clay");
}

} // namespace vdbclay_python
