// The Python module vdbclay._core: the C++ API mirrored mechanically (classes keep their names,
// methods become snake_case). Arrays cross the boundary through the conversions of
// Conversions.h; engine exceptions become ValueError, OSError, MemoryError or RuntimeError.
#include "Bindings.h"

#include "Conversions.h"

#include "vdbclay/core/Errors.h"
#include "vdbclay/core/MemoryBudget.h"
#include "vdbclay/core/Version.h"

#include <exception>
#include <new>

namespace {

void translateEngineErrors()
{
    pybind11::register_exception_translator([](std::exception_ptr raised) {
        try {
            if (raised)
                std::rethrow_exception(raised);
        } catch (const vdbclay::InvalidArgument& e) {
            PyErr_SetString(PyExc_ValueError, e.what());
        } catch (const vdbclay::IoError& e) {
            PyErr_SetString(PyExc_OSError, e.what());
        } catch (const vdbclay::BudgetExceeded& e) {
            PyErr_SetString(PyExc_MemoryError, e.what());
        } catch (const vdbclay::Error& e) {
            PyErr_SetString(PyExc_RuntimeError, e.what());
        } catch (const std::bad_alloc&) {
            // The budget (set_memory_budget) is checked from an operation's bounds; this is the
            // system refusing memory below it.
            PyErr_SetString(PyExc_MemoryError,
                             "out of memory: the system refused an allocation within the memory budget ("
                             "vdbclay.memory_budget() bytes); lower the budget with vdbclay.set_memory_budget or "
                             "make the operation smaller");
        }
    });
}

} // namespace

PYBIND11_MODULE(_core, m)
{
    using namespace vdbclay_python;
    m.doc() = "vdbclay's C++ engine: virtual clay on a sparse OpenVDB grid.";
    m.attr("__version__") = vdbclay::version();
    translateEngineErrors();
    // Types before the functions that take them, so that signatures name them.
    bindMesh(m);
    bindClay(m);
    bindTool(m);
    bindLayers(m);
    bindScene(m);
    bindMesher(m);
    bindHeightfieldView(m);
    bindRender(m);
    bindRenderPolicy(m);
    m.def("memory_budget", &vdbclay::memoryBudget,
          "The memory budget in bytes (half the physical memory until set): an operation whose estimated "
          "allocation, added to its clay's memory, would pass it raises MemoryError before allocating.");
    m.def(
        "set_memory_budget",
        [](pybind11::handle bytes) { vdbclay::setMemoryBudget(vdbclay_python::toByteCount(bytes, "bytes")); },
        pybind11::arg("bytes"), "Sets the memory budget for the whole process (bytes > 0).");
    explainArgumentTypes(m);
}
