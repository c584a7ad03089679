// Python bindings of the pipeline (scene/Layer.h, scene/LayerRegistry.h): the layer list, each
// layer with its traits and its parameters -- a mapping generated from the layer's ParamSpec
// list, so that no parameter is written out here -- layers written in Python, built-in layers
// added by name and layers loaded from shared libraries.
#include "scene/PyScene.h"

#include "Bindings.h"

#include "vdbclay/scene/Layer.h"
#include "vdbclay/scene/LayerRegistry.h"

#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>

#include <algorithm>
#include <filesystem>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace vdbclay_python {

namespace {

using vdbclay::Layer;
using vdbclay::ParamSpec;
using vdbclay::ParamType;
using vdbclay::ParamValue;

std::string typeName(py::handle value) { return py::str(py::type::of(value).attr("__name__")).cast<std::string>(); }

bool isNumpyBool(py::handle value)
{
    return py::hasattr(value, "dtype") && py::str(value.attr("dtype").attr("kind")).cast<std::string>() == "b";
}

/// A Python value as a parameter value: bool, int, float or str (NumPy scalars too). The layer
/// then checks it against the parameter's type and range.
ParamValue toParamValue(py::handle value, const std::string& name)
{
    if (PyBool_Check(value.ptr()) || isNumpyBool(value)) return value.cast<bool>();
    if (PyLong_Check(value.ptr()) || (PyIndex_Check(value.ptr()) && !PyFloat_Check(value.ptr()))) {
        try {
            return value.cast<std::int64_t>();
        } catch (const py::cast_error&) {
            throw py::value_error("parameter " + name + ": " + py::str(value).cast<std::string>()
                                  + " is too large a whole number");
        }
    }
    if (PyFloat_Check(value.ptr()) || py::hasattr(value, "__float__")) return value.cast<double>();
    if (PyUnicode_Check(value.ptr())) return value.cast<std::string>();
    throw py::type_error("parameter " + name + " takes a number, True/False or a name, got " + typeName(value));
}

py::object toPython(const ParamValue& value)
{
    return std::visit([](const auto& v) -> py::object { return py::cast(v); }, value);
}

const char* typeText(ParamType type)
{
    switch (type) {
    case ParamType::Real: return "real";
    case ParamType::Integer: return "integer";
    case ParamType::Boolean: return "boolean";
    case ParamType::Choice: return "choice";
    }
    return "unknown";
}

std::string joined(const std::vector<std::string>& names)
{
    std::string text;
    for (const std::string& n : names) text += (text.empty() ? "" : ", ") + n;
    return text.empty() ? "none" : text;
}

/// A layer of a scene, found by name at each call: the pipeline may be reordered in between.
struct PyLayer {
    py::object sceneObject; // keeps the scene alive as long as this handle
    PyScene* owner;
    std::string name;

    template <typename Call>
    auto locked(Call&& call)
    {
        return owner->locked([&](vdbclay::Scene& scene) {
            const std::size_t index = scene.layerIndex(name); // throws if the layer was removed
            return call(scene, index, scene.layer(index));
        });
    }
};

/// The parameter's description; KeyError naming the layer's parameters when it has none so called.
ParamSpec specOf(const Layer& layer, const std::string& name)
{
    std::vector<std::string> known;
    for (const ParamSpec& spec : layer.parameters()) {
        if (spec.name == name) return spec;
        known.push_back(spec.name);
    }
    throw py::key_error("layer \"" + layer.name() + "\" has no parameter " + name + " (its parameters: "
                        + joined(known) + ")");
}

std::vector<std::string> paramNames(PyLayer& self)
{
    return self.locked([](vdbclay::Scene&, std::size_t, Layer& layer) {
        std::vector<std::string> names;
        for (const ParamSpec& spec : layer.parameters()) names.push_back(spec.name);
        return names;
    });
}

py::object getParam(PyLayer& self, const std::string& name)
{
    return toPython(self.locked([&](vdbclay::Scene&, std::size_t, Layer& layer) {
        specOf(layer, name);
        return layer.param(name);
    }));
}

void setParam(PyLayer& self, const std::string& name, py::handle value)
{
    if (value.is_none())
        throw py::type_error("parameter " + name + " cannot be None (leave it out of configure to keep its value)");
    const ParamValue v = toParamValue(value, name);
    self.locked([&](vdbclay::Scene&, std::size_t, Layer& layer) {
        specOf(layer, name);
        layer.setParam(name, v); // checked by the layer: a refused value leaves the old one
        return 0;
    });
}

py::list describe(PyLayer& self)
{
    const auto specs = self.locked([](vdbclay::Scene&, std::size_t, Layer& layer) {
        std::vector<std::pair<ParamSpec, ParamValue>> rows;
        for (const ParamSpec& spec : layer.parameters()) rows.emplace_back(spec, layer.param(spec.name));
        return rows;
    });
    py::list rows;
    for (const auto& [spec, value] : specs)
        rows.append(py::dict("name"_a = spec.name, "type"_a = typeText(spec.type),
                             "default"_a = toPython(spec.defaultValue), "value"_a = toPython(value),
                             "allowed"_a = spec.allowed(), "doc"_a = spec.doc));
    return rows;
}

/// The layer's parameters as a mapping: read, set (checked by the layer), listed, described.
struct PyLayerParams {
    PyLayer layer;
};
} // namespace
} // namespace vdbclay_python

VDBCLAY_REQUIRE_CONSTRUCTED(vdbclay_python::PyLayer)
VDBCLAY_REQUIRE_CONSTRUCTED(vdbclay_python::PyLayerParams)
VDBCLAY_REQUIRE_CONSTRUCTED(vdbclay::LayerTraits)

namespace vdbclay_python {
namespace {


void bindLayerParams(py::module_& m)
{
    py::class_<PyLayerParams>(m, "LayerParams",
                              "A layer's parameters by name, generated from its description: params[name] reads, "
                              "params[name] = value sets (checked by the layer: a refused value raises ValueError "
                              "naming the allowed range and keeps the old one), dict(params), describe().")
        .def("__getitem__", [](PyLayerParams& p, const std::string& name) { return getParam(p.layer, name); })
        .def("__setitem__",
             [](PyLayerParams& p, const std::string& name, py::handle value) { setParam(p.layer, name, value); })
        .def("__contains__",
             [](PyLayerParams& p, const std::string& name) {
                 const auto names = paramNames(p.layer);
                 return std::find(names.begin(), names.end(), name) != names.end();
             })
        .def("__len__", [](PyLayerParams& p) { return paramNames(p.layer).size(); })
        .def("__iter__", [](PyLayerParams& p) { return py::iter(py::cast(paramNames(p.layer))); })
        .def("keys", [](PyLayerParams& p) { return paramNames(p.layer); })
        .def("values",
             [](PyLayerParams& p) {
                 py::list values;
                 for (const auto& name : paramNames(p.layer)) values.append(getParam(p.layer, name));
                 return values;
             })
        .def("items",
             [](PyLayerParams& p) {
                 py::list items;
                 for (const auto& name : paramNames(p.layer)) items.append(py::make_tuple(name, getParam(p.layer, name)));
                 return items;
             })
        .def("describe", [](PyLayerParams& p) { return describe(p.layer); },
             "One dict per parameter: name, type (real, integer, boolean, choice), default, value, allowed (the "
             "range or the choices, as text) and doc.")
        .def("__repr__", [](PyLayerParams& p) {
            std::string text = "<vdbclay.LayerParams of " + p.layer.name;
            for (const auto& name : paramNames(p.layer))
                text += " " + name + "=" + py::repr(getParam(p.layer, name)).cast<std::string>();
            return text + ">";
        });
}

void bindLayer(py::module_& m)
{
    py::class_<vdbclay::LayerTraits>(m, "LayerTraits", "What a layer declares (scene/Layer.h).")
        .def_readonly("reports_every_change", &vdbclay::LayerTraits::reportsEveryChange,
                      "It reports every cell it changes: the scene need not compare the whole clay.")
        .def_readonly("looks_near_changes", &vdbclay::LayerTraits::looksNearChanges,
                      "It looks only near the cells the other layers changed.")
        .def("__repr__", [](const vdbclay::LayerTraits& t) {
            return std::string("<vdbclay.LayerTraits reports_every_change=") + (t.reportsEveryChange ? "True" : "False")
                   + " looks_near_changes=" + (t.looksNearChanges ? "True" : "False") + ">";
        });

    py::class_<PyLayer>(m, "Layer", "A layer of a scene's pipeline: its name, whether it runs, traits, parameters.")
        .def_readonly("name", &PyLayer::name)
        .def_property(
            "enabled",
            [](PyLayer& l) { return l.locked([](vdbclay::Scene& s, std::size_t i, Layer&) { return s.layerEnabled(i); }); },
            [](PyLayer& l, bool on) {
                l.locked([&](vdbclay::Scene& s, std::size_t i, Layer&) {
                    s.setLayerEnabled(i, on);
                    return 0;
                });
            })
        .def_property_readonly("traits",
                               [](PyLayer& l) { return l.locked([](vdbclay::Scene&, std::size_t, Layer& layer) { return layer.traits(); }); })
        .def_property_readonly("params", [](PyLayer& l) { return PyLayerParams{l}; })
        .def("__repr__", [](PyLayer& l) { return "<vdbclay.Layer " + l.name + ">"; });
}

/// A layer written in Python: called as layer(clay, info) inside each step, with the GIL. Its
/// traits come from its attributes reports_every_change and looks_near_changes (False when
/// absent); a layer that reports its changes returns them as an (N, 3) array of cell indices.
class PythonLayer final : public Layer {
public:
    PythonLayer(py::object callable, std::string name, py::object clay)
        : mCallable(std::move(callable)), mName(std::move(name)), mClay(std::move(clay))
    {
        mTraits.reportsEveryChange = py::bool_(py::getattr(mCallable, "reports_every_change", py::bool_(false)));
        mTraits.looksNearChanges = py::bool_(py::getattr(mCallable, "looks_near_changes", py::bool_(false)));
    }
    ~PythonLayer() override
    {
        py::gil_scoped_acquire gil; // Python objects may only be released with the GIL
        mCallable = py::object();
        mClay = py::object();
    }
    std::string name() const override { return mName; }
    vdbclay::LayerTraits traits() const override { return mTraits; }
    void apply(vdbclay::LayerContext& context) override
    {
        py::gil_scoped_acquire gil;
        // While the layer runs, other threads' calls on the clay raise instead of waiting (the
        // layer holds the clay's lock and may be waiting for them): Conversions.h, lockClay.
        struct Running {
            std::atomic<int>& count;
            explicit Running(std::atomic<int>& c) : count(c) { ++count; }
            ~Running() { --count; }
        } running(mClay.cast<PyClay&>().pythonLayersRunning);
        const py::object changed = mCallable(mClay, info(context)); // an exception rolls the step back
        if (mTraits.reportsEveryChange) report(changed, context);
    }

private:
    py::dict info(const vdbclay::LayerContext& context) const
    {
        py::dict info("voxel_size"_a = context.voxelSize, "iso"_a = context.iso,
                      "moving_tools"_a = context.movingTools.size(), "whole_clay"_a = context.wholeClay,
                      "cells_touched"_a = context.changedGiven);
        if (mTraits.looksNearChanges) info["changed"] = cells(context.changed, context.changedGiven);
        return info;
    }

    static py::array_t<std::int32_t> cells(const std::vector<openvdb::Coord>& coords, std::size_t count)
    {
        py::array_t<std::int32_t> array({py::ssize_t(count), py::ssize_t(3)});
        auto rows = array.mutable_unchecked<2>();
        for (std::size_t i = 0; i < count; ++i)
            for (int a = 0; a < 3; ++a) rows(py::ssize_t(i), a) = coords[i][a];
        return array;
    }

    void report(const py::object& changed, vdbclay::LayerContext& context) const
    {
        if (changed.is_none()) return; // nothing changed
        const std::string what = "the cells Python layer \"" + mName + "\" changed (it declares reports_every_change)";
        const auto rows = checkedArray<std::int32_t>(changed, what.c_str(), {kAnyExtent, 3}, {"N"}, Elements::Integer);
        const std::int32_t* v = rows.data();
        for (py::ssize_t r = 0; r < rows.shape(0); ++r) context.changed.emplace_back(v[3 * r], v[3 * r + 1], v[3 * r + 2]);
        context.report.count("cells_touched", double(rows.shape(0)));
    }

    py::object mCallable;
    std::string mName;
    py::object mClay;
    vdbclay::LayerTraits mTraits;
};

std::string pythonLayerName(const py::object& layer, const std::optional<std::string>& name)
{
    if (name) return *name;
    if (py::hasattr(layer, "name") && py::isinstance<py::str>(layer.attr("name"))) return layer.attr("name").cast<std::string>();
    return py::str(py::getattr(layer, "__name__", py::str("python_layer")));
}

/// The pipeline as Python sees it: layer names in order; layers by name; enable, disable, move,
/// remove; built-in layers added by name and plug-ins loaded from shared libraries.
struct PyLayerList {
    py::object sceneObject;
    PyScene* owner;

    vdbclay::Scene& scene() { return *owner->scene; }
    std::size_t index(const std::string& name) { return scene().layerIndex(name); }
    PyLayer layer(const std::string& name)
    {
        index(name); // a ValueError naming the layers now, not at first use
        return PyLayer{sceneObject, owner, name};
    }
    /// Runs `add(scene)`, which inserts one layer, and returns the new layer.
    template <typename Add>
    PyLayer added(Add&& add)
    {
        const std::string name = owner->locked([&](vdbclay::Scene& s) {
            const auto before = s.layerNames();
            add(s);
            for (const auto& n : s.layerNames())
                if (std::find(before.begin(), before.end(), n) == before.end()) return n;
            return std::string();
        });
        return PyLayer{sceneObject, owner, name};
    }
};

} // namespace
} // namespace vdbclay_python

VDBCLAY_REQUIRE_CONSTRUCTED(vdbclay_python::PyLayerList)

namespace vdbclay_python {
namespace {

std::size_t position(const std::optional<std::size_t>& index) { return index ? *index : std::size_t(-1); }

/// A LayerList method acting on the layer called name: act(scene, its index).
template <typename Act>
auto onLayer(Act act)
{
    return [act](PyLayerList& l, const std::string& name) {
        l.layer(name).locked([&](vdbclay::Scene& s, std::size_t i, Layer&) {
            act(s, i);
            return 0;
        });
    };
}

void bindLayerListEdits(py::class_<PyLayerList>& cls)
{
    cls.def("enable", onLayer([](vdbclay::Scene& s, std::size_t i) { s.setLayerEnabled(i, true); }), "name"_a)
        .def("disable", onLayer([](vdbclay::Scene& s, std::size_t i) { s.setLayerEnabled(i, false); }), "name"_a)
        .def("remove", onLayer([](vdbclay::Scene& s, std::size_t i) { s.removeLayer(i); }), "name"_a)
        .def(
            "move",
            [](PyLayerList& l, const std::string& name, std::size_t to) {
                onLayer([to](vdbclay::Scene& s, std::size_t i) { s.moveLayer(i, to); })(l, name);
            },
            "name"_a, "index"_a, "Moves the layer called name to position index.")
        .def(
            "add",
            [](PyLayerList& l, const std::string& name, std::optional<std::size_t> index) {
                return l.added([&](vdbclay::Scene& s) { s.addLayer(name, position(index)); });
            },
            "name"_a, "index"_a = py::none(),
            "Inserts the built-in layer called name (builtin_layer_names()) with its default parameters at index "
            "(the end by default) and returns it. ValueError if the name is unknown or in the pipeline already.")
        .def(
            "load",
            [](PyLayerList& l, const std::filesystem::path& path, std::optional<std::size_t> index) {
                return l.added([&](vdbclay::Scene& s) { s.loadLayer(path.string(), position(index)); });
            },
            "path"_a, "index"_a = py::none(),
            "Loads a layer from a shared library built with VDBCLAY_LAYER_PLUGIN, inserts it at index (the end by "
            "default) and returns it. OSError if the file is missing or cannot be loaded, ValueError if it has no "
            "entry point or was built against another interface version; the pipeline is then unchanged.");
}

void bindLayerList(py::module_& m)
{
    py::class_<PyLayerList> cls(m, "LayerList", "The scene's layers, run in this order by each step.");
    cls.def("names", [](PyLayerList& l) { return l.scene().layerNames(); })
        .def("__len__", [](PyLayerList& l) { return l.scene().layerCount(); })
        .def("__iter__", [](PyLayerList& l) { return py::iter(py::cast(l.scene().layerNames())); })
        .def("__getitem__", [](PyLayerList& l, std::size_t i) { return l.scene().layer(i).name(); }, "index"_a,
             "The name of the layer at index.")
        .def("__getitem__", &PyLayerList::layer, "name"_a, "The layer called name: its params, traits, enabled.")
        .def("__contains__",
             [](PyLayerList& l, const std::string& name) {
                 const auto names = l.scene().layerNames();
                 return std::find(names.begin(), names.end(), name) != names.end();
             })
        .def("is_enabled", [](PyLayerList& l, const std::string& name) { return l.scene().layerEnabled(l.index(name)); },
             "name"_a)
        .def("__repr__", [](PyLayerList& l) {
            std::string text = "<vdbclay.LayerList";
            for (std::size_t i = 0; i < l.scene().layerCount(); ++i)
                text += std::string(" ") + (l.scene().layerEnabled(i) ? "" : "-") + l.scene().layer(i).name();
            return text + ">";
        });
    bindLayerListEdits(cls);
}

struct Setting {
    std::size_t layer;
    std::string name;
    ParamValue value;
};

std::vector<std::size_t> layersDeclaring(vdbclay::Scene& scene, const std::string& name)
{
    std::vector<std::size_t> found;
    for (std::size_t i = 0; i < scene.layerCount(); ++i)
        for (const ParamSpec& spec : scene.layer(i).parameters())
            if (spec.name == name) found.push_back(i);
    return found;
}

/// Sets every setting, or, when one is refused, puts back the ones set before it and rethrows.
void applyAll(vdbclay::Scene& scene, const std::vector<Setting>& settings)
{
    std::vector<std::pair<const Setting*, ParamValue>> applied; // with the value each replaced
    try {
        for (const Setting& s : settings) {
            Layer& layer = scene.layer(s.layer);
            ParamValue old = layer.param(s.name);
            layer.setParam(s.name, s.value);
            applied.emplace_back(&s, std::move(old));
        }
    } catch (...) {
        for (auto it = applied.rbegin(); it != applied.rend(); ++it) scene.layer(it->first->layer).setParam(it->first->name, it->second);
        throw;
    }
}

} // namespace

std::vector<std::string> parameterNames(vdbclay::Scene& scene)
{
    std::vector<std::string> names;
    for (std::size_t i = 0; i < scene.layerCount(); ++i)
        for (const ParamSpec& spec : scene.layer(i).parameters())
            if (std::find(names.begin(), names.end(), spec.name) == names.end()) names.push_back(spec.name);
    return names;
}

void configure(PyScene& self, const py::kwargs& settings)
{
    std::vector<std::string> names;                       // every keyword, None too: each must be known
    std::vector<std::pair<std::string, ParamValue>> given; // converted with the GIL, None left out
    for (const auto& [key, value] : settings) {
        names.push_back(py::str(key).cast<std::string>());
        if (!value.is_none()) given.emplace_back(names.back(), toParamValue(value, names.back()));
    }
    self.locked([&](vdbclay::Scene& scene) {
        for (const std::string& name : names)
            if (layersDeclaring(scene, name).empty())
                throw py::type_error("no layer of the pipeline has a parameter " + name + " (the parameters: "
                                     + joined(parameterNames(scene)) + ")");
        std::vector<Setting> resolved;
        for (const auto& [name, value] : given)
            for (std::size_t layer : layersDeclaring(scene, name)) resolved.push_back({layer, name, value});
        applyAll(scene, resolved);
        return 0;
    });
}

void bindLayers(py::module_& m)
{
    bindLayerParams(m);
    bindLayer(m);
    bindLayerList(m);
    m.def("builtin_layer_names", &vdbclay::builtinLayerNames,
          "The built-in layers' names, in the order of the default pipeline (LayerList.add takes them).");
}

/// Adds a Python layer to the scene (Scene.add_layer).
void addPythonLayer(PyScene& self, py::object layer, std::optional<std::string> name, std::optional<std::size_t> index)
{
    if (!PyCallable_Check(layer.ptr())) throw py::value_error("a layer must be callable as layer(clay, info)");
    auto pyLayer = std::make_unique<PythonLayer>(layer, pythonLayerName(layer, name), self.clayObject);
    self.locked([&](vdbclay::Scene& scene) {
        scene.addLayer(std::move(pyLayer), position(index));
        return 0;
    });
}

py::object layerList(py::object scene) { return py::cast(PyLayerList{scene, &scene.cast<PyScene&>()}); }

} // namespace vdbclay_python
