// The scene as the Python bindings hold it, and what its two binding units share: the scene
// (scene.cpp) and its pipeline of layers with their parameters (layers.cpp).
#pragma once

#include "Conversions.h"

#include "vdbclay/scene/Scene.h"

#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace vdbclay_python {

struct PyScene {
    py::object clayObject; // keeps the clay alive as long as the scene
    PyClay* clay;
    std::unique_ptr<vdbclay::Scene> scene;

    /// Runs `call(scene)` with the GIL released and the clay locked, as every clay call does.
    template <typename Call>
    auto locked(Call&& call)
    {
        return withClay(*clay, [&](vdbclay::Clay&) { return call(*scene); });
    }
};

/// Sets the layers' parameters given as keywords: each goes to the layers of the pipeline that
/// declare a parameter of its name; None keeps the current value. All or nothing: when one is
/// refused, the ones already set get their old values back. An unknown name is a TypeError
/// listing the known ones.
void configure(PyScene& scene, const py::kwargs& settings);

/// Adds a Python layer to the scene (Scene.add_layer): name, else the callable's attribute
/// name, else its __name__.
void addPythonLayer(PyScene& scene, py::object layer, std::optional<std::string> name,
                    std::optional<std::size_t> index);

/// The scene's LayerList (Scene.layers).
py::object layerList(py::object scene);

/// The keyword names configure takes for the scene's pipeline, in pipeline order.
std::vector<std::string> parameterNames(vdbclay::Scene& scene);

} // namespace vdbclay_python

VDBCLAY_REQUIRE_CONSTRUCTED(vdbclay_python::PyScene)
