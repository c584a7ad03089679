// Python bindings of the deformation scene: Tool, Scene, the layer pipeline and step statistics.
#include "Conversions.h"

#include "vdbclay/scene/Layers.h"
#include "vdbclay/scene/Scene.h"
#include "vdbclay/core/Shapes.h"
#include "vdbclay/tools/Tool.h"

#include <pybind11/stl.h>

#include <algorithm>
#include <cmath>
#include <functional>

namespace vdbclay_python {

namespace {

using vdbclay::Pose;

/// A tool as Python describes it: a shape, rasterised at the voxel size of the clay of the
/// scene it joins (a tool made from a clay has that clay's voxel size already).
struct PyTool {
    std::function<vdbclay::Tool(double)> make;
    std::string description;
    std::optional<double> voxelSize;

    vdbclay::Tool at(double h) const
    {
        if (voxelSize && std::abs(*voxelSize - h) > 1e-12 * h)
            throw vdbclay::InvalidArgument("this tool was made from a clay of voxel size " + std::to_string(*voxelSize)
                                           + ", the scene's clay has " + std::to_string(h));
        return make(h);
    }
};

/// position: (3,) world; rotation: None, a (3,3) matrix or a unit quaternion (w, x, y, z).
Pose toPose(py::handle position, py::handle rotation)
{
    Pose pose;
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

py::dict toDict(const vdbclay::StepStats& s)
{
    py::dict layerMs;
    for (const auto& [name, ms] : s.layerMilliseconds) layerMs[py::str(name)] = ms;
    return py::dict("mass_before"_a = s.massBefore, "mass_after"_a = s.massAfter, "substeps"_a = s.substeps,
                    "relax_iterations"_a = s.relaxIterations, "excess_left"_a = s.excessLeft,
                    "cells_touched"_a = s.cellsTouched, "layer_ms"_a = layerMs, "splits"_a = s.splits,
                    "fusions"_a = s.fusions, "crumbs"_a = s.crumbs, "components"_a = s.components,
                    "contact"_a = s.contact);
}

/// A layer written in Python: called as layer(clay, info) inside each step, with the GIL.
class PythonLayer final : public vdbclay::Layer {
public:
    PythonLayer(py::object callable, std::string name, py::object clay)
        : mCallable(std::move(callable)), mName(std::move(name)), mClay(std::move(clay))
    {
    }
    ~PythonLayer() override
    {
        py::gil_scoped_acquire gil; // Python objects may only be released with the GIL
        mCallable = py::object();
        mClay = py::object();
    }
    std::string name() const override { return mName; }
    void apply(vdbclay::LayerContext& context) override
    {
        py::gil_scoped_acquire gil;
        py::dict info("voxel_size"_a = context.voxelSize, "iso"_a = context.iso,
                      "moving_tools"_a = context.movingTools.size(), "cells_touched"_a = context.touched.size());
        mCallable(mClay, info); // a Python exception propagates and the scene rolls the step back
    }

private:
    py::object mCallable;
    std::string mName;
    py::object mClay;
};

struct PyScene {
    py::object clayObject; // keeps the clay alive as long as the scene
    PyClay* clay;
    std::unique_ptr<vdbclay::Scene> scene;

    template<typename Call>
    auto locked(Call&& call)
    {
        return withClay(*clay, [&](vdbclay::Clay&) { return call(*scene); });
    }
};

/// The settings of the three paper layers, as keyword arguments (None keeps the current value).
struct LayerSettings {
    std::optional<double> fluidity, distanceOffset, excessThreshold, tensionThreshold, targetGradient, reach;
    std::optional<std::size_t> maxRelaxIterations, crumbMaxCells;
    std::optional<bool> overMove, returnCrumbs;
    std::optional<int> routeRadius;
    std::optional<std::string> splat;
};

/// "cell" or "point", the names of LargeScaleParams::splat in Python.
vdbclay::Splat splatNamed(const std::string& name)
{
    if (name == "cell") return vdbclay::Splat::Cell;
    if (name == "point") return vdbclay::Splat::Point;
    throw vdbclay::InvalidArgument("splat must be 'cell' (the moved cell's stretched box) or 'point' (the paper's "
                                   "trilinear point splat), got '" + name + "'");
}

/// The scene's first layer of type LayerT (the user may have removed it: then none).
template<typename LayerT>
LayerT* findLayer(vdbclay::Scene& scene)
{
    for (std::size_t i = 0; i < scene.layerCount(); ++i)
        if (auto* l = dynamic_cast<LayerT*>(&scene.layer(i))) return l;
    return nullptr;
}

void configure(vdbclay::Scene& scene, const LayerSettings& s)
{
    // New parameters are all checked (by building layers with them) before any is set, so a
    // bad one leaves the scene as it was.
    auto* large = findLayer<vdbclay::LargeScaleDisplacementLayer>(scene);
    auto* mass = findLayer<vdbclay::MassConservationLayer>(scene);
    auto* tension = findLayer<vdbclay::SurfaceTensionLayer>(scene);
    vdbclay::LargeScaleParams lp = large ? large->params() : vdbclay::LargeScaleParams{};
    vdbclay::MassConservationParams mp = mass ? mass->params() : vdbclay::MassConservationParams{};
    vdbclay::SurfaceTensionParams tp = tension ? tension->params() : vdbclay::SurfaceTensionParams{};
    if (s.fluidity) lp.fluidity = *s.fluidity;
    if (s.distanceOffset) lp.distanceOffset = *s.distanceOffset;
    if (s.reach) lp.reach = *s.reach;
    if (s.splat) lp.splat = splatNamed(*s.splat);
    if (s.excessThreshold) mp.excessThreshold = *s.excessThreshold;
    if (s.maxRelaxIterations) mp.maxIterations = *s.maxRelaxIterations;
    if (s.overMove) mp.overMove = *s.overMove;
    if (s.routeRadius) mp.routeRadius = *s.routeRadius;
    if (s.tensionThreshold) tp.lowDensity = *s.tensionThreshold;
    if (s.targetGradient) tp.targetGradient = *s.targetGradient;
    if (s.crumbMaxCells) tp.crumbMaxCells = *s.crumbMaxCells;
    if (s.returnCrumbs) tp.returnCrumbs = *s.returnCrumbs;
    vdbclay::LargeScaleDisplacementLayer checkLarge(lp);
    vdbclay::MassConservationLayer checkMass(mp);
    vdbclay::SurfaceTensionLayer checkTension(tp);
    if (large) large->setParams(lp);
    if (mass) mass->setParams(mp);
    if (tension) tension->setParams(tp);
}

#define VDBCLAY_LAYER_KWARGS                                                                                    \
    "fluidity"_a = py::none(), "excess_threshold"_a = py::none(), "max_relax_iterations"_a = py::none(),        \
    "tension_threshold"_a = py::none(), "distance_offset"_a = py::none(), "over_move"_a = py::none(),           \
    "target_gradient"_a = py::none(), "crumb_max_cells"_a = py::none(), "return_crumbs"_a = py::none(), \
        "reach"_a = py::none(), "route_radius"_a = py::none(), "splat"_a = py::none()

LayerSettings settings(std::optional<double> fluidity, std::optional<double> excessThreshold,
                       std::optional<std::size_t> maxRelax, std::optional<double> tensionThreshold,
                       std::optional<double> distanceOffset, std::optional<bool> overMove,
                       std::optional<double> targetGradient, std::optional<std::size_t> crumbMaxCells,
                       std::optional<bool> returnCrumbs, std::optional<double> reach, std::optional<int> routeRadius,
                       std::optional<std::string> splat)
{
    return LayerSettings{fluidity,      distanceOffset, excessThreshold, tensionThreshold, targetGradient, reach,
                         maxRelax,      crumbMaxCells,  overMove,        returnCrumbs,     routeRadius,    splat};
}

/// The pipeline as Python sees it: layer names in order, with enable, disable and move.
struct PyLayerList {
    py::object sceneObject;
    PyScene* owner;
    std::size_t index(const std::string& name) { return owner->scene->layerIndex(name); }
};

} // namespace

void bindScene(py::module_& m)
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

    py::class_<PyLayerList>(m, "LayerList", "The scene's layers, run in this order by each step.")
        .def("names", [](PyLayerList& l) { return l.owner->scene->layerNames(); })
        .def("__len__", [](PyLayerList& l) { return l.owner->scene->layerCount(); })
        .def("__iter__", [](PyLayerList& l) { return py::iter(py::cast(l.owner->scene->layerNames())); })
        .def("__getitem__", [](PyLayerList& l, std::size_t i) { return l.owner->scene->layer(i).name(); })
        .def("__contains__", [](PyLayerList& l, const std::string& name) {
            const auto names = l.owner->scene->layerNames();
            return std::find(names.begin(), names.end(), name) != names.end();
        })
        .def("is_enabled", [](PyLayerList& l, const std::string& name) {
            return l.owner->scene->layerEnabled(l.index(name));
        }, "name"_a)
        .def("enable", [](PyLayerList& l, const std::string& name) {
            l.owner->scene->setLayerEnabled(l.index(name), true);
        }, "name"_a)
        .def("disable", [](PyLayerList& l, const std::string& name) {
            l.owner->scene->setLayerEnabled(l.index(name), false);
        }, "name"_a)
        .def("move", [](PyLayerList& l, const std::string& name, std::size_t index) {
            l.owner->scene->moveLayer(l.index(name), index);
        }, "name"_a, "index"_a, "Moves the layer called name to position index.")
        .def("remove", [](PyLayerList& l, const std::string& name) { l.owner->scene->removeLayer(l.index(name)); },
             "name"_a)
        .def("__repr__", [](PyLayerList& l) {
            std::string text = "<vdbclay.LayerList";
            for (std::size_t i = 0; i < l.owner->scene->layerCount(); ++i)
                text += std::string(" ") + (l.owner->scene->layerEnabled(i) ? "" : "-") + l.owner->scene->layer(i).name();
            return text + ">";
        });

    py::class_<PyScene>(m, "Scene",
                        "The clay, its tools and supports, fixed cells and the layers each step runs: large-scale "
                        "displacement, mass conservation, surface tension (Dewaele & Cani 2003).")
        .def(py::init([](py::object clayObject, std::optional<double> fluidity, std::optional<double> excessThreshold,
                         std::optional<std::size_t> maxRelax, std::optional<double> tensionThreshold,
                         std::optional<double> distanceOffset, std::optional<bool> overMove,
                         std::optional<double> targetGradient, std::optional<std::size_t> crumbMaxCells,
                         std::optional<bool> returnCrumbs, std::optional<double> reach,
                         std::optional<int> routeRadius, std::optional<std::string> splat) {
                 auto& clay = clayObject.cast<PyClay&>();
                 auto scene = std::make_unique<vdbclay::Scene>(clay.clay);
                 configure(*scene, settings(fluidity, excessThreshold, maxRelax, tensionThreshold, distanceOffset,
                                            overMove, targetGradient, crumbMaxCells, returnCrumbs, reach, routeRadius,
                                            splat));
                 return PyScene{clayObject, &clay, std::move(scene)};
             }),
             "clay"_a, VDBCLAY_LAYER_KWARGS,
             "clay: the Clay to deform. fluidity in [0, 1] (1 dry, 0 fluid; default 1); excess_threshold >= 1 "
             "(1.01); max_relax_iterations > 0 (300000); tension_threshold in (0, 1) (0.3); distance_offset >= 0 "
             "(0); over_move (True); target_gradient >= 0 (0.25); crumb_max_cells >= 1 (8); return_crumbs (True); reach > 0, the pseudo-distance at which a moving "
             "tool's influence fades to 0 (infinity: the paper's rule; a finite reach keeps a press local and "
             "its cost local); route_radius in [0, 64] (16): within this many voxels of the excess the relaxation "
             "sends it towards the closest room, as plastic clay flows to the nearest free surface (0: the paper's "
             "rule, equal shares to the six neighbours, a random walk through full clay); splat 'cell' (default) or "
             "'point': how moved matter lands, as the moved cell's box stretched by the displacement's gradient, or "
             "as the paper's point shared trilinearly by 8 cells (the point leaves a bead where a pulled bar's flow "
             "stands still).")
        .def(
            "configure",
            [](PyScene& self, std::optional<double> fluidity, std::optional<double> excessThreshold,
               std::optional<std::size_t> maxRelax, std::optional<double> tensionThreshold,
               std::optional<double> distanceOffset, std::optional<bool> overMove,
               std::optional<double> targetGradient, std::optional<std::size_t> crumbMaxCells,
               std::optional<bool> returnCrumbs, std::optional<double> reach, std::optional<int> routeRadius,
               std::optional<std::string> splat) {
                const auto s = settings(fluidity, excessThreshold, maxRelax, tensionThreshold, distanceOffset,
                                        overMove, targetGradient, crumbMaxCells, returnCrumbs, reach, routeRadius,
                                        splat);
                self.locked([&](vdbclay::Scene& scene) {
                    configure(scene, s);
                    return 0;
                });
            },
            VDBCLAY_LAYER_KWARGS, "Changes the layers' settings (the keywords of Scene(); None keeps a value).")
        .def(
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
        .def("remove_tool", [](PyScene& self, std::size_t id) {
            self.locked([&](vdbclay::Scene& scene) {
                scene.removeTool(id);
                return 0;
            });
        }, "tool"_a)
        .def(
            "fix_box",
            [](PyScene& self, py::handle minCorner, py::handle maxCorner) {
                const auto lo = toVec3(minCorner, "min_corner"), hi = toVec3(maxCorner, "max_corner");
                self.locked([&](vdbclay::Scene& scene) {
                    scene.fixBox(lo, hi);
                    return 0;
                });
            },
            "min_corner"_a, "max_corner"_a, "Fixes the cells whose centres lie in the world box: their matter never moves.")
        .def(
            "move_tool",
            [](PyScene& self, std::size_t id, py::handle position, py::handle rotation) {
                const Pose pose = toPose(position, rotation);
                return toDict(self.locked([&](vdbclay::Scene& scene) { return scene.moveTool(id, pose); }));
            },
            "tool"_a, "position"_a = py::none(), "rotation"_a = py::none(),
            "Moves a tool to a pose (None keeps the identity) and runs one step; returns its statistics.")
        .def(
            "move_tools",
            [](PyScene& self, const std::vector<std::tuple<std::size_t, py::object, py::object>>& moves) {
                std::vector<std::pair<vdbclay::ToolId, Pose>> targets;
                for (const auto& [id, position, rotation] : moves) targets.emplace_back(id, toPose(position, rotation));
                return toDict(self.locked([&](vdbclay::Scene& scene) { return scene.moveTools(targets); }));
            },
            "moves"_a, "moves: a list of (tool, position, rotation); moves them together and runs one step.")
        .def("step", [](PyScene& self) { return toDict(self.locked([](vdbclay::Scene& s) { return s.step(); })); },
             "Runs the layers once with no motion; returns the step's statistics.")
        .def(
            "pose",
            [](PyScene& self, std::size_t id) {
                const Pose p = self.locked([&](vdbclay::Scene& scene) { return scene.pose(id); });
                py::array_t<double> r({3, 3});
                for (int i = 0; i < 3; ++i)
                    for (int j = 0; j < 3; ++j) r.mutable_at(i, j) = p.rotation(i, j);
                return py::make_tuple(toTuple(p.translation), r);
            },
            "tool"_a, "(position, rotation matrix) of a tool.")
        .def_property_readonly("tool_count", [](PyScene& self) {
            return self.locked([](vdbclay::Scene& s) { return s.toolCount(); });
        })
        .def_property_readonly("clay", [](PyScene& self) { return self.clayObject; })
        .def_property_readonly(
            "layers", [](py::object self) { return PyLayerList{self, &self.cast<PyScene&>()}; },
            "The pipeline: names in order, enable(name), disable(name), move(name, index), remove(name).")
        .def(
            "add_layer",
            [](PyScene& self, py::object layer, std::optional<std::string> name, std::optional<std::size_t> index) {
                if (!PyCallable_Check(layer.ptr()))
                    throw py::value_error("a layer must be callable as layer(clay, info)");
                std::string layerName = name ? *name : std::string(py::str(py::getattr(layer, "__name__", py::str("python_layer"))));
                auto pyLayer = std::make_unique<PythonLayer>(layer, layerName, self.clayObject);
                self.locked([&](vdbclay::Scene& scene) {
                    scene.addLayer(std::move(pyLayer), index ? *index : std::size_t(-1));
                    return 0;
                });
            },
            "layer"_a, "name"_a = py::none(), "index"_a = py::none(),
            "Adds a Python layer, called as layer(clay, info) in each step (slow, but allowed), at index (the end "
            "by default). An exception in it rolls the step back.")
        .def("undo", [](PyScene& self) { return self.locked([](vdbclay::Scene& s) { return s.undo(); }); },
             "Undoes the newest step or sculpting edit of the clay, whichever came last (the clay's undo): a "
             "step's clay comes back bit for bit, and the tools it moved go back to their poses. False when "
             "there is nothing to undo.")
        .def("redo", [](PyScene& self) { return self.locked([](vdbclay::Scene& s) { return s.redo(); }); },
             "Redoes the newest undone step or edit (the clay's redo); False when there is nothing to redo.")
        .def_property(
            "undoable", [](PyScene& self) { return self.locked([](vdbclay::Scene& s) { return s.undoable(); }); },
            [](PyScene& self, bool on) {
                self.locked([&](vdbclay::Scene& s) {
                    s.setUndoable(on);
                    return 0;
                });
            },
            "Whether steps enter the clay's undo history (True by default), within its memory budget "
            "(Clay.undo_budget_bytes); False: a step clears the history and keeps no copy (long batch runs).")
        .def("set_count_components", [](PyScene& self, bool on) { self.scene->setCountComponents(on); }, "on"_a,
             "Counting pieces each step (for split and fusion events) visits every cell; large scenes may turn it off.");
}

} // namespace vdbclay_python
