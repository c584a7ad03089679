// The units of benchmarks._native, each adding its functions to the module.
#pragma once

#include <pybind11/pybind11.h>

namespace vdbclay_python {

/// DenseScene, the dense baseline (dense_scene.cpp).
void bindDenseScene(pybind11::module_& m);
/// density_summary, stream_pass_seconds, volume_to_mesh_seconds (dense_scene.cpp).
void bindMeasures(pybind11::module_& m);
/// one_sided_distance (surface_distance.cpp).
void bindSurfaceDistance(pybind11::module_& m);

} // namespace vdbclay_python
