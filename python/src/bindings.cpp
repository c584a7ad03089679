// The Python module vdbclay._core: the C++ API mirrored mechanically (classes keep their names,
// methods become snake_case). Arrays cross the boundary through the one "NumPy conversion"
// section below; engine exceptions become ValueError, OSError, MemoryError or RuntimeError.
#include "vdbclay/Clay.h"
#include "vdbclay/Errors.h"
#include "vdbclay/Mesh.h"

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

namespace py = pybind11;
using namespace py::literals;

namespace {

// --- NumPy conversion ------------------------------------------------------------------------
// Every array argument goes through checkedArray: it accepts any array-like, checks the shape
// and the element kind first, and only then converts to a C-contiguous array of the engine's
// type, so a Fortran-ordered or strided input is copied in its logical order, never scrambled.

/// Which numbers an argument may hold: Real accepts floating-point and integer arrays, Integer
/// only integer arrays (an index of 1.5 has no meaning, so it is refused, not rounded).
enum class Elements { Real, Integer };

/// A dimension of an expected shape that may have any extent.
constexpr py::ssize_t kAnyExtent = -1;

/// A shape as Python prints it, "(N, 3)" or "(3,)"; extentNames name the kAnyExtent dimensions.
std::string shapeText(const std::vector<py::ssize_t>& shape, const std::vector<const char*>& extentNames = {})
{
    std::string text = "(";
    for (std::size_t d = 0; d < shape.size(); ++d) {
        if (d > 0)
            text += ", ";
        text += shape[d] == kAnyExtent && d < extentNames.size() ? extentNames[d] : std::to_string(shape[d]);
    }
    return text + (shape.size() == 1 ? ",)" : ")");
}

template <typename T>
using CArray = py::array_t<T, py::array::c_style | py::array::forcecast>;

/// `object` as a C-contiguous array of T. expected: the shape, kAnyExtent where any extent
/// goes; extentNames: how the error message names those extents (e.g. "N").
template <typename T>
CArray<T> checkedArray(py::handle object, const char* name, const std::vector<py::ssize_t>& expected,
                       const std::vector<const char*>& extentNames, Elements elements)
{
    const std::string expectedText = shapeText(expected, extentNames);
    const py::array array = py::array::ensure(object);
    if (!array)
        throw py::value_error(std::string(name) + " must be an array of numbers of shape " + expectedText);

    const std::vector<py::ssize_t> shape(array.shape(), array.shape() + array.ndim());
    bool shapeMatches = shape.size() == expected.size();
    for (std::size_t d = 0; shapeMatches && d < shape.size(); ++d)
        shapeMatches = expected[d] == kAnyExtent || expected[d] == shape[d];
    if (!shapeMatches)
        throw py::value_error(std::string(name) + " must have shape " + expectedText + ", got " + shapeText(shape));

    const char kind = array.dtype().kind();
    const bool isInteger = kind == 'i' || kind == 'u';
    if (elements == Elements::Integer && !isInteger)
        throw py::value_error(std::string(name) + " must hold integers, got dtype "
                              + py::str(array.dtype()).cast<std::string>());
    if (elements == Elements::Real && !isInteger && kind != 'f')
        throw py::value_error(std::string(name) + " must hold real numbers, got dtype "
                              + py::str(array.dtype()).cast<std::string>());

    if constexpr (std::is_integral_v<T>) {
        // Checked on Python integers, which are exact for every NumPy integer type, so that no
        // value wraps around when it is cast to T.
        if (array.size() > 0) {
            const auto lowest = py::int_(std::numeric_limits<T>::lowest());
            const auto highest = py::int_(std::numeric_limits<T>::max());
            const py::object min = array.attr("min")(), max = array.attr("max")();
            if (min < lowest || max > highest) {
                const auto text = [](const py::object& value) { return py::str(value).cast<std::string>(); };
                throw py::value_error(std::string(name) + " must hold integers in [" + text(lowest) + ", "
                                      + text(highest) + "], got values from " + text(min) + " to " + text(max));
            }
        }
    }
    return CArray<T>(array); // a copy only when the dtype or the layout differ
}

/// A 3-vector (center, corner, segment end) from a tuple, list or array of 3 numbers.
openvdb::Vec3d toVec3(py::handle object, const char* name)
{
    const auto array = checkedArray<double>(object, name, {3}, {}, Elements::Real);
    const double* v = array.data();
    return {v[0], v[1], v[2]};
}

/// An index triple (i, j, k) from 3 integers.
openvdb::Coord toCoord(py::handle object, const char* name)
{
    const auto array = checkedArray<std::int32_t>(object, name, {3}, {}, Elements::Integer);
    const std::int32_t* v = array.data();
    return {v[0], v[1], v[2]};
}

/// (N, 3) real rows as N points of type Vec (openvdb::Vec3d or Vec3s).
template <typename Vec>
std::vector<Vec> toPoints(py::handle object, const char* name, const char* countName)
{
    using Component = typename Vec::ValueType;
    const auto array = checkedArray<Component>(object, name, {kAnyExtent, 3}, {countName}, Elements::Real);
    const Component* values = array.data();
    std::vector<Vec> rows(static_cast<std::size_t>(array.shape(0)));
    for (std::size_t r = 0; r < rows.size(); ++r)
        rows[r] = Vec(values[3 * r], values[3 * r + 1], values[3 * r + 2]);
    return rows;
}

/// A triangle mesh from vertices (#V, 3) and faces (#F, 3). Face indices must be representable
/// as int32, the dtype Mesh.faces returns; the engine checks that they index existing vertices.
vdbclay::TriangleMesh toTriangleMesh(py::handle vertices, py::handle faces)
{
    vdbclay::TriangleMesh mesh;
    mesh.vertices = toPoints<openvdb::Vec3s>(vertices, "vertices", "#V");
    const auto indices = checkedArray<std::int32_t>(faces, "faces", {kAnyExtent, 3}, {"#F"}, Elements::Integer);
    const std::int32_t* values = indices.data();
    mesh.triangles.resize(static_cast<std::size_t>(indices.shape(0)));
    for (std::size_t f = 0; f < mesh.triangles.size(); ++f) {
        for (int c = 0; c < 3; ++c) {
            if (values[3 * f + c] < 0)
                throw py::value_error("faces must hold vertex indices >= 0, got " + std::to_string(values[3 * f + c])
                                      + " in face " + std::to_string(f));
            mesh.triangles[f][c] = static_cast<openvdb::Index32>(values[3 * f + c]);
        }
    }
    return mesh;
}

/// A NumPy array that takes ownership of `values` without copying them.
py::array_t<float> toNumpy(std::vector<float>&& values, const std::vector<py::ssize_t>& shape)
{
    auto* owned = new std::vector<float>(std::move(values));
    py::capsule owner(owned, [](void* p) { delete static_cast<std::vector<float>*>(p); });
    return py::array_t<float>(shape, owned->data(), owner);
}

static_assert(sizeof(openvdb::Vec3s) == 3 * sizeof(float) && sizeof(openvdb::Vec3I) == 3 * sizeof(std::int32_t),
              "mesh vertices and triangles are viewed as packed triples");

/// A read-only NumPy view of `count` rows of 3 values at `data`, kept alive by `owner`.
template <typename T>
py::array readOnlyRows(const void* data, std::size_t count, py::handle owner)
{
    const auto n = static_cast<py::ssize_t>(count);
    const auto itemSize = static_cast<py::ssize_t>(sizeof(T));
    py::array_t<T> view({n, py::ssize_t(3)}, {3 * itemSize, itemSize}, static_cast<const T*>(data), owner);
    // The view must not change the mesh behind the engine's back (faces are validated once).
    view.attr("setflags")("write"_a = false);
    return view;
}

// --- The clay as a Python object ----------------------------------------------------------------

/// A Clay with the mutex that serialises calls from several Python threads: calls run with the
/// GIL released and the engine does not support concurrent calls on one clay.
struct PyClay {
    explicit PyClay(vdbclay::Clay&& c) : clay(std::move(c)) {}
    vdbclay::Clay clay;
    std::mutex mutex;
};

/// Runs `call(clay)` with the GIL released and the clay locked. `call` must not touch Python
/// objects: convert arguments before, and results after, which the return value allows.
template <typename Call>
auto withClay(PyClay& self, Call&& call)
{
    py::gil_scoped_release release;
    std::lock_guard<std::mutex> lock(self.mutex);
    return call(self.clay);
}

/// A method without arguments that runs `call(clay)` through withClay.
template <typename Call>
auto lockedCall(Call call)
{
    return [call](PyClay& self) { return withClay(self, call); };
}

/// A property setter that runs `set(clay, bytes)` through withClay.
template <typename Set>
auto lockedSetter(Set set)
{
    return [set](PyClay& self, std::size_t bytes) { withClay(self, [&](vdbclay::Clay& clay) { set(clay, bytes); }); };
}

std::unique_ptr<PyClay> wrap(vdbclay::Clay&& clay) { return std::make_unique<PyClay>(std::move(clay)); }

py::tuple toTuple(const openvdb::Vec3d& v) { return py::make_tuple(v[0], v[1], v[2]); }

std::unique_ptr<PyClay> copyOf(PyClay& self)
{
    return wrap(withClay(self, [](vdbclay::Clay& clay) { return clay.copy(); }));
}

/// Pickle state: the .vdb bytes and the two budgets, which are settings the .vdb does not hold.
py::tuple pickleState(PyClay& self)
{
    auto [bytes, undoBudget, denseBudget] = withClay(self, [](vdbclay::Clay& clay) {
        return std::make_tuple(clay.toBytes(), clay.history().budgetBytes(), clay.denseBudgetBytes());
    });
    return py::make_tuple(py::bytes(bytes), undoBudget, denseBudget);
}

std::unique_ptr<PyClay> fromPickleState(const py::tuple& state)
{
    if (state.size() != 3)
        throw py::value_error("Clay pickle state must be (vdb_bytes, undo_budget_bytes, dense_budget_bytes)");
    const auto bytes = state[0].cast<std::string>();
    const auto undoBudget = state[1].cast<std::size_t>();
    const auto denseBudget = state[2].cast<std::size_t>();
    py::gil_scoped_release release;
    auto clay = vdbclay::Clay::fromBytes(bytes);
    clay.setUndoBudgetBytes(undoBudget);
    clay.setDenseBudgetBytes(denseBudget);
    return wrap(std::move(clay));
}

void translateEngineErrors()
{
    py::register_exception_translator([](std::exception_ptr raised) {
        try {
            if (raised)
                std::rethrow_exception(raised);
        } catch (const vdbclay::InvalidArgument& e) {
            PyErr_SetString(PyExc_ValueError, e.what());
        } catch (const vdbclay::IoError& e) {
            PyErr_SetString(PyExc_OSError, e.what());
        } catch (const vdbclay::BudgetExceeded& e) {
            PyErr_SetString(PyExc_MemoryError, e.what());
        } catch (const vdbclay::Error& e) {
            PyErr_SetString(PyExc_RuntimeError, e.what());
        }
    });
}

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

void bindClay(py::module_& m)
{
    using vdbclay::Clay;
    py::class_<PyClay>(m, "Clay",
                       "Virtual clay: a density in [0, 1] on a sparse grid; index (i,j,k) is the cell centred at "
                       "voxel_size * (i,j,k), its surface the iso-surface at iso.")
        .def(py::init([](double voxelSize, double iso) { return wrap(Clay(voxelSize, iso)); }), "voxel_size"_a = 1.0,
             "iso"_a = 0.6, "An empty clay. voxel_size: finite > 0 (world units); iso: in (0, 1).")

        // Sculpting: strength in (0, 1]; lengths and positions in world units.
        .def("add_sphere", sphereEdit(&Clay::addSphere), "center"_a, "radius"_a, "strength"_a = 1.0,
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
             "Reapplies the newest undone edit bit for bit; False when there is nothing to redo.")

        // Measures.
        .def("mass", lockedCall([](Clay& clay) { return clay.mass(); }),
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
            "points"_a, "points: (N,3) float world positions. Returns (N,) float32 trilinear densities.")

        // Dense exchange.
        .def(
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
            lockedSetter([](Clay& clay, std::size_t bytes) { clay.setDenseBudgetBytes(bytes); }),
            "Largest array to_dense may return, in bytes.")

        // Surface and files.
        .def(
            "mesh",
            [](PyClay& self, std::optional<double> iso, double adaptivity) {
                return withClay(self, [&](Clay& clay) { return clay.mesh(iso, adaptivity); });
            },
            "iso"_a = py::none(), "adaptivity"_a = 0.0,
            "The iso-surface (at the clay's iso unless given), closed and oriented outward. adaptivity in [0, 1] "
            "merges flat regions.")
        .def(
            "save",
            [](PyClay& self, const std::filesystem::path& path) {
                withClay(self, [&](Clay& clay) { clay.save(path.string()); });
            },
            "path"_a, "Writes a .vdb (fog-volume grid 'density', iso in its metadata), atomically.")
        .def_static(
            "load", [](const std::filesystem::path& path) { return wrap(Clay::load(path.string())); }, "path"_a,
            py::call_guard<py::gil_scoped_release>(), "Reads a .vdb written by save (or any valid density grid).")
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
        .def(py::pickle(&pickleState, &fromPickleState))

        // Settings and the edit history.
        // Fixed at construction, so read without the lock.
        .def_property_readonly("voxel_size", [](PyClay& self) { return self.clay.voxelSize(); },
                               "World size of a cell.")
        .def_property_readonly("iso", [](PyClay& self) { return self.clay.iso(); }, "Density of the surface.")
        .def_property_readonly("undo_depth", lockedCall([](Clay& clay) { return clay.history().undoDepth(); }),
                               "Number of edits undo can revert.")
        .def_property_readonly("redo_depth", lockedCall([](Clay& clay) { return clay.history().redoDepth(); }),
                               "Number of undone edits redo can reapply.")
        .def_property_readonly("undo_memory_bytes", lockedCall([](Clay& clay) { return clay.history().memoryBytes(); }),
                               "Memory the undo and redo stacks use.")
        .def_property(
            "undo_budget_bytes", lockedCall([](Clay& clay) { return clay.history().budgetBytes(); }),
            lockedSetter([](Clay& clay, std::size_t bytes) { clay.setUndoBudgetBytes(bytes); }),
            "Memory the edit history may use; the oldest edits are forgotten beyond it.")
        .def("__repr__", [](PyClay& self) {
            const auto count = withClay(self, [](Clay& clay) { return clay.activeVoxelCount(); });
            return "<vdbclay.Clay voxel_size=" + py::repr(py::float_(self.clay.voxelSize())).cast<std::string>()
                   + " iso=" + py::repr(py::float_(self.clay.iso())).cast<std::string>()
                   + " active_voxels=" + std::to_string(count) + ">";
        });
}

} // namespace

PYBIND11_MODULE(_core, m)
{
    m.doc() = "vdbclay's C++ engine: virtual clay on a sparse OpenVDB grid.";
    translateEngineErrors();
    bindMesh(m);
    bindClay(m);
}
