// The binding units, one per engine component (python/src/<component>/ mirrors
// engine/include/vdbclay/<component>/), each adding its classes to the module vdbclay._core.
#pragma once

#include <pybind11/pybind11.h>

namespace vdbclay_python {

namespace py = pybind11;

/// Clay (core/clay.cpp) and Mesh, the triangle mesh of core/Mesh.h (core/mesh.cpp).
void bindClay(py::module_& m);
void bindMesh(py::module_& m);
/// Tool (tools/tool.cpp).
void bindTool(py::module_& m);
/// Scene and its step statistics (scene/scene.cpp); the pipeline, its layers and their
/// parameters, Python layers and plug-ins (scene/layers.cpp).
void bindScene(py::module_& m);
void bindLayers(py::module_& m);
/// IncrementalMesher (mesh/mesher.cpp).
void bindMesher(py::module_& m);
/// HeightfieldView (view/heightfield_view.cpp), Camera and the renderer (view/render.cpp),
/// RenderPolicy (view/render_policy.cpp).
void bindHeightfieldView(py::module_& m);
void bindRender(py::module_& m);
void bindRenderPolicy(py::module_& m);
/// Wraps every function and method of the module so that arguments of the wrong type get a
/// short TypeError naming the argument (ArgumentErrors.cpp); called after all bindings.
void explainArgumentTypes(py::module_& m);

} // namespace vdbclay_python
