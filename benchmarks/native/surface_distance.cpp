// Surface distance between two meshes for the benchmark suite (benchmarks._native): the engine's
// oneSidedDistance, under the name the suite has always called.
#include "NativeBindings.h"

#include "Conversions.h"

#include "vdbclay/core/Mesh.h"

namespace vdbclay_python {

void bindSurfaceDistance(py::module_& m)
{
    m.def(
        "one_sided_distance",
        [](const vdbclay::TriangleMesh& from, const vdbclay::TriangleMesh& to, std::size_t samples, unsigned seed) {
            py::gil_scoped_release release; // the pair becomes a tuple after, with the GIL
            return vdbclay::oneSidedDistance(from, to, samples, seed);
        },
        "from_mesh"_a, "to_mesh"_a, "samples"_a = 200000, "seed"_a = 1,
        "(mean, max) distance from points of from_mesh (area-weighted samples and every vertex) to to_mesh, in "
        "world units.");
}

} // namespace vdbclay_python
