// The Python module vdbclay._core: the C++ API mirrored mechanically (classes keep their names,
// methods become snake_case). Arrays cross the boundary through the conversions of
// Conversions.h; engine exceptions become ValueError, OSError, MemoryError or RuntimeError.
#include "Bindings.h"

#include "vdbclay/core/Errors.h"
#include "vdbclay/core/Version.h"

#include <exception>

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
}
