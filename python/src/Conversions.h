// What the binding units share: the one place where NumPy arrays and Python sequences become
// engine values, and the Python-side Clay (a clay with the lock that serialises its calls).
#pragma once

#include "vdbclay/core/Clay.h"
#include "vdbclay/core/Errors.h"
#include "vdbclay/core/Mesh.h"

#include "Constructed.h"

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <atomic>
#include <chrono>
#include <cstdint>
#include <cstring>
#include <limits>
#include <memory>
#include <mutex>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

namespace vdbclay_python {

namespace py = pybind11;
using namespace py::literals;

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
inline std::string shapeText(const std::vector<py::ssize_t>& shape, const std::vector<const char*>& extentNames = {})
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

/// Refuses integers that T cannot hold. Checked on Python integers, which are exact for every
/// NumPy integer type, so that no value wraps around when it is cast to T.
template <typename T>
void checkIntegerRange(const py::array& array, const char* name)
{
    if (array.size() == 0)
        return;
    const auto lowest = py::int_(std::numeric_limits<T>::lowest());
    const auto highest = py::int_(std::numeric_limits<T>::max());
    const py::object min = array.attr("min")(), max = array.attr("max")();
    if (min < lowest || max > highest) {
        const auto text = [](const py::object& value) { return py::str(value).cast<std::string>(); };
        throw py::value_error(std::string(name) + " must hold integers in [" + text(lowest) + ", " + text(highest)
                              + "], got values from " + text(min) + " to " + text(max));
    }
}

/// Refuses an array whose elements are not the kind asked for.
inline void checkElements(const py::array& array, const char* name, Elements elements)
{
    const char kind = array.dtype().kind();
    const bool isInteger = kind == 'i' || kind == 'u';
    if (elements == Elements::Integer && !isInteger)
        throw py::value_error(std::string(name) + " must hold integers, got dtype "
                              + py::str(array.dtype()).cast<std::string>());
    if (elements == Elements::Real && !isInteger && kind != 'f')
        throw py::value_error(std::string(name) + " must hold real numbers, got dtype "
                              + py::str(array.dtype()).cast<std::string>());
}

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

    checkElements(array, name, elements);
    if constexpr (std::is_integral_v<T>)
        checkIntegerRange<T>(array, name);
    return CArray<T>(array); // a copy only when the dtype or the layout differ
}

/// A 3-vector (center, corner, segment end) from a tuple, list or array of 3 numbers.
inline openvdb::Vec3d toVec3(py::handle object, const char* name)
{
    const auto array = checkedArray<double>(object, name, {3}, {}, Elements::Real);
    const double* v = array.data();
    return {v[0], v[1], v[2]};
}

/// An index triple (i, j, k) from 3 integers.
inline openvdb::Coord toCoord(py::handle object, const char* name)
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
inline vdbclay::TriangleMesh toTriangleMesh(py::handle vertices, py::handle faces)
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
inline py::array_t<float> toNumpy(std::vector<float>&& values, const std::vector<py::ssize_t>& shape)
{
    auto* owned = new std::vector<float>(std::move(values));
    py::capsule owner(owned, [](void* p) { delete static_cast<std::vector<float>*>(p); });
    return py::array_t<float>(shape, owned->data(), owner);
}

/// A NumPy array of `shape` holding a copy of `values`.
template <typename T>
py::array_t<T> copyToArray(const std::vector<T>& values, std::vector<py::ssize_t> shape)
{
    py::array_t<T> array(shape);
    if (!values.empty()) std::memcpy(array.mutable_data(), values.data(), values.size() * sizeof(T));
    return array;
}

static_assert(sizeof(openvdb::Vec3s) == 3 * sizeof(float) && sizeof(openvdb::Vec3I) == 3 * sizeof(std::int32_t),
              "mesh vertices and triangles are copied as packed triples");

// --- The clay as a Python object ----------------------------------------------------------------

/// A Clay with the mutex that serialises calls from several Python threads: calls run with the
/// GIL released and the engine does not support concurrent calls on one clay.
struct PyClay {
    explicit PyClay(vdbclay::Clay&& c) : clay(std::move(c)) {}
    vdbclay::Clay clay;
    /// Recursive: a Python layer inside a step calls back into its clay on the step's thread.
    std::recursive_timed_mutex mutex;
    /// Set while a Python layer of a step on this clay runs (it holds the mutex): another
    /// thread's call then raises instead of waiting, since the layer may be waiting for it.
    std::atomic<int> pythonLayersRunning{0};
};

/// Waits for the clay's lock; raises RuntimeError when the holder is a step whose Python layer
/// runs, which may be waiting for this very thread (joining it): waiting would never end.
inline std::unique_lock<std::recursive_timed_mutex> lockClay(PyClay& self)
{
    std::unique_lock<std::recursive_timed_mutex> lock(self.mutex, std::defer_lock);
    while (!lock.try_lock_for(std::chrono::milliseconds(20))) {
        if (self.pythonLayersRunning.load() > 0)
            throw vdbclay::StateError(
                "the clay is in a Scene step whose Python layer is running on another thread: a layer may use "
                "its clay itself, but other threads cannot while it runs (the layer could be waiting for them); "
                "use the clay from the layer's own thread, or after the step");
    }
    return lock;
}

/// Runs `call(clay)` with the GIL released and the clay locked. `call` must not touch Python
/// objects: convert arguments before, and results after, which the return value allows.
template <typename Call>
inline auto withClay(PyClay& self, Call&& call)
{
    py::gil_scoped_release release;
    const auto lock = lockClay(self);
    return call(self.clay);
}

/// A count of bytes from Python: a whole number >= 0 (name: the argument, for the message).
inline std::size_t toByteCount(py::handle value, const char* name)
{
    if (PyBool_Check(value.ptr()) || !PyIndex_Check(value.ptr()))
        throw py::type_error(std::string(name) + " must be a whole number of bytes >= 0, got "
                             + py::repr(value).cast<std::string>());
    const py::int_ number = py::reinterpret_steal<py::int_>(PyNumber_Index(value.ptr()));
    if (number < py::int_(0) || number > py::int_(std::numeric_limits<std::size_t>::max()))
        throw py::value_error(std::string(name) + " must be in [0, 2^64 - 1] bytes, got "
                              + py::str(number).cast<std::string>());
    return number.cast<std::size_t>();
}

/// An index (tool id, layer position) from Python: a whole number >= 0.
inline std::size_t toIndex(py::handle value, const char* name)
{
    if (PyBool_Check(value.ptr()) || !PyIndex_Check(value.ptr()))
        throw py::type_error(std::string(name) + " must be a whole number >= 0, got " + py::repr(value).cast<std::string>());
    const py::int_ number = py::reinterpret_steal<py::int_>(PyNumber_Index(value.ptr()));
    if (number < py::int_(0) || number > py::int_(std::numeric_limits<std::int64_t>::max()))
        throw py::value_error(std::string(name) + " must be >= 0, got " + py::str(number).cast<std::string>());
    return number.cast<std::size_t>();
}

/// A file path from a str, bytes or os.PathLike, without NUL characters (no file name holds one).
inline std::string toPath(py::handle value, const char* name)
{
    py::object path;
    try {
        path = py::module_::import("os").attr("fspath")(value);
    } catch (py::error_already_set&) {
        throw py::type_error(std::string(name) + " must be a str, bytes or os.PathLike, got "
                             + py::str(py::type::of(value).attr("__name__")).cast<std::string>());
    }
    std::string text = py::isinstance<py::bytes>(path) ? path.cast<std::string>()
                                                       : py::module_::import("os").attr("fsencode")(path).cast<std::string>();
    if (text.find('\0') != std::string::npos)
        throw py::value_error(std::string(name) + " must not contain a NUL character, got " + py::repr(value).cast<std::string>());
    return text;
}

/// The vdbclay.Clay an argument names; TypeError naming what was given otherwise.
inline PyClay& clayArgument(py::handle object, const char* what)
{
    if (!py::isinstance<PyClay>(object))
        throw py::type_error(std::string(what) + " needs a vdbclay.Clay, got "
                             + py::str(py::type::of(object).attr("__name__")).cast<std::string>());
    return object.cast<PyClay&>();
}

/// A method without arguments that runs `call(clay)` through withClay.
template <typename Call>
inline auto lockedCall(Call call)
{
    return [call](PyClay& self) { return withClay(self, call); };
}

/// A property setter of a byte count called `name` that runs `set(clay, bytes)` through withClay.
template <typename Set>
inline auto lockedSetter(const char* name, Set set)
{
    return [name, set](PyClay& self, py::handle value) {
        const std::size_t bytes = toByteCount(value, name);
        withClay(self, [&](vdbclay::Clay& clay) { set(clay, bytes); });
    };
}

inline std::unique_ptr<PyClay> wrap(vdbclay::Clay&& clay) { return std::make_unique<PyClay>(std::move(clay)); }

inline py::tuple toTuple(const openvdb::Vec3d& v) { return py::make_tuple(v[0], v[1], v[2]); }

} // namespace vdbclay_python

VDBCLAY_REQUIRE_CONSTRUCTED(vdbclay_python::PyClay)
VDBCLAY_REQUIRE_CONSTRUCTED(vdbclay::TriangleMesh)
