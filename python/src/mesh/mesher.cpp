// Python bindings of incremental meshing (paper §4.1): IncrementalMesher(clay).update() gives
// the surface, re-meshing only what changed since the last update.
#include "Bindings.h"
#include "Conversions.h"

#include "vdbclay/mesh/IncrementalMesher.h"

#include <pybind11/stl.h>

#include <optional>

namespace vdbclay_python {

namespace {

struct PyMesher {
    py::object clayObject; // keeps the clay alive as long as the mesher, which watches it
    PyClay* clay;
    std::unique_ptr<vdbclay::IncrementalMesher> mesher;

    /// Runs `call(mesher)` with the GIL released and the clay locked: meshing reads the clay.
    template<typename Call>
    auto locked(Call&& call)
    {
        return withClay(*clay, [&](vdbclay::Clay&) { return call(*mesher); });
    }
};

} // namespace
} // namespace vdbclay_python

VDBCLAY_REQUIRE_CONSTRUCTED(vdbclay_python::PyMesher)

namespace vdbclay_python {
namespace {

py::dict toDict(const vdbclay::IncrementalMeshStats& s)
{
    return py::dict("full"_a = s.full, "dirty_boxes"_a = s.dirtyBoxes, "chunks_remeshed"_a = s.chunksRemeshed,
                    "chunks_kept"_a = s.chunksKept, "chunks"_a = s.chunks,
                    "chunks_by_volume_to_mesh"_a = s.chunksByVolumeToMesh, "vertices"_a = s.vertices,
                    "triangles"_a = s.triangles, "shared_vertices"_a = s.sharedVertices, "mesh_ms"_a = s.meshMilliseconds,
                    "weld_ms"_a = s.weldMilliseconds, "total_ms"_a = s.totalMilliseconds);
}

} // namespace

void bindMesher(py::module_& m)
{
    using vdbclay::IncrementalMeshStats;
    py::class_<PyMesher>(m, "IncrementalMesher",
                         "The clay's surface kept up to date chunk by chunk (Dewaele & Cani 2003, §4.1): update() "
                         "re-meshes only the chunks the changes since the last update reach, and gives the same "
                         "surface as clay.mesh().")
        .def(py::init([](py::object clayObject, std::optional<double> iso, int chunkSize) {
                 auto& clay = clayArgument(clayObject, "IncrementalMesher");
                 auto mesher = withClay(clay, [&](vdbclay::Clay& c) {
                     return std::make_unique<vdbclay::IncrementalMesher>(c, iso, chunkSize);
                 });
                 return PyMesher{clayObject, &clay, std::move(mesher)};
             }),
             "clay"_a, "iso"_a = py::none(), "chunk_size"_a = 32,
             "clay: the Clay to mesh. iso in (0, 1) (the clay's iso by default). chunk_size: voxels along a chunk's "
             "edge, a power of two in [8, 256] (32).")
        .def("update", [](PyMesher& self) { return self.locked([](vdbclay::IncrementalMesher& m) { return m.update(); }); },
             "The surface now as a Mesh, re-meshing only the chunks changed since the last update (all of them the "
             "first time). The engine edits its mesh in place; the Mesh returned is a copy that stays as it is.")
        .def("full_remesh",
             [](PyMesher& self) { return self.locked([](vdbclay::IncrementalMesher& m) { return m.fullRemesh(); }); },
             "The surface now as a Mesh, every chunk re-meshed from scratch.")
        .def_property_readonly(
            "stats", [](PyMesher& self) { return toDict(self.mesher->stats()); },
            "dict about the last update: full, dirty_boxes, chunks_remeshed, chunks_kept, chunks, "
            "chunks_by_volume_to_mesh, vertices, "
            "triangles, shared_vertices, mesh_ms, weld_ms, total_ms.")
        .def_property_readonly("chunks_remeshed", [](PyMesher& self) { return self.mesher->stats().chunksRemeshed; },
                               "Chunks meshed again by the last update.")
        .def_property_readonly("chunks", [](PyMesher& self) { return self.mesher->stats().chunks; },
                               "Chunks holding surface after the last update.")
        .def_property_readonly("milliseconds", [](PyMesher& self) { return self.mesher->stats().totalMilliseconds; },
                               "Time the last update took (ms).")
        .def_property_readonly("chunk_size", [](PyMesher& self) { return self.mesher->chunkSize(); })
        .def_property_readonly("iso", [](PyMesher& self) { return self.mesher->iso(); })
        .def_property_readonly("clay", [](PyMesher& self) { return self.clayObject; })
        .def("__repr__", [](PyMesher& self) {
            return "<vdbclay.IncrementalMesher chunk_size=" + std::to_string(self.mesher->chunkSize())
                   + " chunks=" + std::to_string(self.mesher->stats().chunks) + ">";
        });
}

} // namespace vdbclay_python
