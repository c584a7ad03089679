// Python bindings of the choice between marching cubes and the heightfield (view/RenderPolicy.h,
// paper §4.2).
#include "Bindings.h"
#include "Conversions.h"

#include "vdbclay/view/RenderPolicy.h"

#include <pybind11/stl.h>

#include <cstdint>

VDBCLAY_REQUIRE_CONSTRUCTED(vdbclay::RenderPolicy)

namespace vdbclay_python {

void bindRenderPolicy(py::module_& m)
{
    py::class_<vdbclay::RenderPolicy>(
        m, "RenderPolicy",
        "Chooses marching cubes or the heightfield for the next frame from the measured times and the number of "
        "marked cells (section 4.2): marching cubes when the tool left the clay, when nothing is marked, before any "
        "marching-cubes time is known, or when the predicted update (cells x last time per cell) fits the frame "
        "budget left after the simulation; otherwise the heightfield, unless its last update was slower still.")
        .def(py::init([](double budget) {
                 vdbclay::RenderPolicySettings s;
                 s.frameBudgetMs = budget;
                 return vdbclay::RenderPolicy(s);
             }),
             "frame_budget_ms"_a = 40.0)
        .def("record_simulation", &vdbclay::RenderPolicy::recordSimulation, "ms"_a)
        .def("record_marching_cubes", &vdbclay::RenderPolicy::recordMarchingCubes, "ms"_a, "cells"_a)
        .def("record_heightfield", &vdbclay::RenderPolicy::recordHeightfield, "ms"_a)
        .def("predicted_marching_cubes_ms", &vdbclay::RenderPolicy::predictedMarchingCubesMs, "dirty_cells"_a)
        .def(
            "choose",
            [](const vdbclay::RenderPolicy& p, std::uint64_t dirty, bool interacting) {
                return vdbclay::toString(p.choose(dirty, interacting));
            },
            "dirty_cells"_a, "interacting"_a, "'marching_cubes' or 'heightfield'.")
        .def_property_readonly("frame_budget_ms", [](const vdbclay::RenderPolicy& p) { return p.settings().frameBudgetMs; });
}

} // namespace vdbclay_python
