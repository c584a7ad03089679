// benchmarks._native: the benchmark suite's helpers beyond vdbclay's public API. Its functions
// take vdbclay's Clay and Mesh, whose Python types vdbclay._core registers: it is imported first.
#include "NativeBindings.h"

PYBIND11_MODULE(_native, m)
{
    m.doc() = "The benchmark suite's native helpers: the dense baseline, measures, surface distance.";
    pybind11::module_::import("vdbclay._core");
    vdbclay_python::bindDenseScene(m);
    vdbclay_python::bindMeasures(m);
    vdbclay_python::bindSurfaceDistance(m);
}
