// Python bindings of the deformation scene (scene/Scene.h): tools and supports, fixed cells,
// stepping, the undo history, and the step statistics built from the engine's StepStats (the
// layers' named counters summed, and per layer). The pipeline itself is in layers.cpp.
#include "scene/PyScene.h"

#include "Bindings.h"
#include "tools/PyTool.h"

#include "vdbclay/scene/LayerRegistry.h"
#include "vdbclay/scene/Scene.h"

#include <pybind11/stl.h>

#include <cmath>
#include <optional>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

namespace vdbclay_python {

namespace {

using vdbclay::Pose;

/// A counter as Python shows it: a count as an int, a level (the last value) as a float.
py::object counterValue(double value, bool summed)
{
    if (summed && std::floor(value) == value && std::abs(value) < 9.0e15) return py::int_(static_cast<long long>(value));
    return py::float_(value);
}

/// The keys step statistics always had, present (0) even when no layer of the pipeline reports them.
const char* const kAlwaysCounted[] = {"cells_touched", "relax_iterations", "excess_left", "crumbs"};

/// The step's figures; every counter a layer reports appears summed over the layers (StepStats::
/// counter), and per layer under "layers" with the layer's milliseconds as "ms".
py::dict toDict(const vdbclay::StepStats& s)
{
    py::dict stats("mass_before"_a = s.massBefore, "mass_after"_a = s.massAfter, "substeps"_a = s.substeps,
                   "splits"_a = s.splits, "fusions"_a = s.fusions, "components"_a = s.components,
                   "contact"_a = s.contact);
    py::dict layerMs, layers;
    for (const vdbclay::LayerStepStats& layer : s.layers) {
        py::dict entry("ms"_a = layer.milliseconds);
        for (const auto& counter : layer.report.counters()) {
            entry[py::str(counter.name)] = counterValue(counter.value, counter.summed);
            // The scene's own figures keep their names; a counter cannot hide one.
            if (!stats.contains(counter.name))
                stats[py::str(counter.name)] = counterValue(s.counter(counter.name), counter.summed);
        }
        layers[py::str(layer.name)] = entry;
        layerMs[py::str(layer.name)] = layer.milliseconds;
    }
    for (const char* name : kAlwaysCounted)
        if (!stats.contains(name)) stats[name] = 0;
    stats["layer_ms"] = layerMs;
    stats["layers"] = layers;
    return stats;
}

/// The keywords of Scene() and configure(), documented from the built-in layers' descriptions.
std::string settingsDoc()
{
    std::string doc = "clay: the Clay to deform. Keywords set the parameters of the pipeline's layers by name "
                      "(None keeps a value; scene.layers[name].params.describe() lists them):";
    for (const std::string& layerName : vdbclay::builtinLayerNames()) {
        doc += "\n" + layerName + ":";
        for (const vdbclay::ParamSpec& spec : vdbclay::createBuiltinLayer(layerName)->parameters())
            doc += "\n  " + spec.name + " " + spec.allowed() + " (default " + vdbclay::toString(spec.defaultValue)
                   + "): " + spec.doc;
    }
    return doc;
}

template <typename Call>
void lockedVoid(PyScene& self, Call&& call)
{
    self.locked([&](vdbclay::Scene& scene) {
        call(scene);
        return 0;
    });
}

void bindSceneTools(py::class_<PyScene>& cls)
{
    cls.def(
            "add_tool",
            [](PyScene& self, const PyTool& tool, py::handle position, py::handle rotation, bool isStatic) {
                const Pose pose = toPose(position, rotation);
                return self.locked([&](vdbclay::Scene& scene) {
                    return scene.addTool(tool.at(self.clay->clay.voxelSize()), pose, isStatic);
                });
            },
            "tool"_a, "position"_a = py::none(), "rotation"_a = py::none(), "static"_a = false,
            "Adds a tool at a pose and returns its id. position: (3,) world; rotation: None, a (3,3) matrix or a unit "
            "quaternion (w, x, y, z). A static tool is a support.")
        .def(
            "remove_tool",
            [](PyScene& self, py::handle tool) {
                const std::size_t id = toIndex(tool, "tool");
                lockedVoid(self, [&](vdbclay::Scene& scene) { scene.removeTool(id); });
            },
            "tool"_a)
        .def(
            "fix_box",
            [](PyScene& self, py::handle minCorner, py::handle maxCorner) {
                const auto lo = toVec3(minCorner, "min_corner"), hi = toVec3(maxCorner, "max_corner");
                lockedVoid(self, [&](vdbclay::Scene& scene) { scene.fixBox(lo, hi); });
            },
            "min_corner"_a, "max_corner"_a, "Fixes the cells whose centres lie in the world box: their matter never moves.")
        .def(
            "pose",
            [](PyScene& self, py::handle tool) {
                const std::size_t id = toIndex(tool, "tool");
                const Pose p = self.locked([&](vdbclay::Scene& scene) { return scene.pose(id); });
                py::array_t<double> r({3, 3});
                for (int i = 0; i < 3; ++i)
                    for (int j = 0; j < 3; ++j) r.mutable_at(i, j) = p.rotation(i, j);
                return py::make_tuple(toTuple(p.translation), r);
            },
            "tool"_a, "(position, rotation matrix) of a tool.")
        .def_property_readonly("tool_count", [](PyScene& self) {
            return self.locked([](vdbclay::Scene& s) { return s.toolCount(); });
        });
}

void bindSceneSteps(py::class_<PyScene>& cls)
{
    cls.def(
            "move_tool",
            [](PyScene& self, py::handle tool, py::handle position, py::handle rotation) {
                const std::size_t id = toIndex(tool, "tool");
                const Pose pose = toPose(position, rotation);
                return toDict(self.locked([&](vdbclay::Scene& scene) { return scene.moveTool(id, pose); }));
            },
            "tool"_a, "position"_a = py::none(), "rotation"_a = py::none(),
            "Moves a tool to a pose (None keeps the identity) and runs one step; returns its statistics.")
        .def(
            "move_tools",
            [](PyScene& self, py::iterable moves) {
                std::vector<std::pair<vdbclay::ToolId, Pose>> targets;
                for (py::handle move : moves) {
                    const py::tuple m = py::isinstance<py::tuple>(move) || py::isinstance<py::list>(move)
                                            ? py::tuple(py::reinterpret_borrow<py::object>(move))
                                            : py::tuple();
                    if (m.size() != 3)
                        throw py::type_error("each move must be a (tool, position, rotation) triple, got "
                                             + py::repr(move).cast<std::string>());
                    targets.emplace_back(toIndex(m[0], "a move's tool"), toPose(m[1], m[2]));
                }
                return toDict(self.locked([&](vdbclay::Scene& scene) { return scene.moveTools(targets); }));
            },
            "moves"_a, "moves: a list of (tool, position, rotation); moves them together and runs one step.")
        .def("step", [](PyScene& self) { return toDict(self.locked([](vdbclay::Scene& s) { return s.step(); })); },
             "Runs the layers once with no motion; returns the step's statistics.");
}

void bindScenePipeline(py::class_<PyScene>& cls)
{
    cls.def(
           "configure",
           [](PyScene& self, const py::kwargs& settings) { configure(self, settings); },
           "Sets the layers' parameters by name, all or none (the keywords of Scene(); None keeps a value).")
        .def_property_readonly("layers", &layerList,
                               "The pipeline: names in order, layers[name] (params, traits, enabled), enable, "
                               "disable, move, remove, add (a built-in), load (a plug-in).")
        .def("add_layer", &addPythonLayer, "layer"_a, "name"_a = py::none(), "index"_a = py::none(),
             "Adds a Python layer, called as layer(clay, info) in each step (slow, but allowed), at index (the end "
             "by default). An exception in it rolls the step back. A layer with reports_every_change = True "
             "returns the cells it changed as an (N, 3) int array (None: none); without it the scene compares "
             "the whole clay after the step.");
}

void bindSceneHistory(py::class_<PyScene>& cls)
{
    cls.def("undo", [](PyScene& self) { return self.locked([](vdbclay::Scene& s) { return s.undo(); }); },
             "Undoes the newest step or sculpting edit of the clay, whichever came last (the clay's undo): a "
             "step's clay comes back bit for bit, and the tools it moved go back to their poses. False when "
             "there is nothing to undo.")
        .def("redo", [](PyScene& self) { return self.locked([](vdbclay::Scene& s) { return s.redo(); }); },
             "Redoes the newest undone step or edit (the clay's redo); False when there is nothing to redo.")
        .def_property(
            "undoable", [](PyScene& self) { return self.locked([](vdbclay::Scene& s) { return s.undoable(); }); },
            [](PyScene& self, bool on) {
                lockedVoid(self, [&](vdbclay::Scene& s) { s.setUndoable(on); });
            },
            "Whether steps enter the clay's undo history (True by default), within its memory budget "
            "(Clay.undo_budget_bytes); False: a step clears the history and keeps no copy (long batch runs).")
        .def("set_count_components", [](PyScene& self, bool on) { self.scene->setCountComponents(on); }, "on"_a,
             "Counting pieces each step (for split and fusion events) visits every cell; large scenes may turn it off.");
}

} // namespace

void bindScene(py::module_& m)
{
    py::class_<PyScene> cls(m, "Scene",
                            "The clay, its tools and supports, fixed cells and the layers each step runs: by default "
                            "large-scale displacement, mass conservation, surface tension (Dewaele & Cani 2003).");
    cls.def(
           "__init__",
           [](py::detail::value_and_holder& v_h, py::object clayObject, const py::kwargs& settings) {
               auto& clay = clayArgument(clayObject, "Scene");
               PyScene scene{clayObject, &clay, std::make_unique<vdbclay::Scene>(clay.clay)};
               configure(scene, settings);
               py::detail::initimpl::construct<py::class_<PyScene>>(v_h, std::move(scene), false);
           },
           py::detail::is_new_style_constructor(), "clay"_a, settingsDoc().c_str())
        .def_property_readonly("clay", [](PyScene& self) { return self.clayObject; });
    bindSceneTools(cls);
    bindSceneSteps(cls);
    bindScenePipeline(cls);
    bindSceneHistory(cls);
    refuseOnLiveObjects<PyScene>(cls, "__init__", "Scene");
}

} // namespace vdbclay_python
