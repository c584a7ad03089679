// Arguments of the wrong type (a str for a float, None, a list) get a short TypeError naming the
// argument and what it accepts, instead of pybind11's list of every signature and the whole call.
// Each function of the module is wrapped once, after all bindings: the wrapper calls the original
// and, only when pybind11 refused the arguments, asks vdbclay._argument_errors.explain for the
// message. The wrapper keeps the original's name and docstring (signature lines included, so
// help() and the type stubs read the same).
#include "Bindings.h"

#include <string>

namespace vdbclay_python {

namespace {

bool isPybindRefusal(const py::error_already_set& e)
{
    if (!e.matches(PyExc_TypeError)) return false;
    const std::string message = py::str(e.value());
    return message.find("incompatible function arguments") != std::string::npos
           || message.find("incompatible constructor arguments") != std::string::npos;
}

[[noreturn]] void rethrowExplained(py::error_already_set& e, const std::string& qualname, const py::tuple& args,
                                   const py::dict& kwargs, const py::dict& classes)
{
    if (!isPybindRefusal(e)) throw;
    const py::object explained = py::module_::import("vdbclay._argument_errors")
                                     .attr("explain")(qualname, py::str(e.value()), args, kwargs, classes);
    if (explained.is_none()) throw;
    throw py::type_error(explained.cast<std::string>());
}

std::string qualifiedName(const py::object& cls, const std::string& name)
{
    return py::str(cls.attr("__name__")).cast<std::string>() + "." + name;
}

py::object wrapMethod(const py::object& original, const py::object& cls, const std::string& name,
                      const std::string& qualname, const py::dict& classes)
{
    const std::string doc = py::str(original.attr("__doc__"));
    // pybind11 treats a function named __init__ or __setstate__ as a constructor and silently
    // ignores a second call on a live object, which refuseOnLiveObjects' "checked" refuses.
    const bool constructs = name == "__init__" || name == "__setstate__";
    py::options options;
    options.disable_function_signatures();
    return py::cpp_function(
        [original, qualname, classes](py::handle self, py::args args, py::kwargs kwargs) -> py::object {
            try {
                return original(self, *args, **kwargs);
            } catch (py::error_already_set& e) {
                py::list all;
                all.append(self);
                for (const auto& a : args) all.append(a);
                rethrowExplained(e, qualname, py::tuple(all), kwargs, classes);
            }
        },
        py::name(constructs ? "checked" : name.c_str()), py::is_method(cls), py::doc(doc.c_str()));
}

py::object wrapFunction(const py::object& original, const std::string& qualname, const std::string& name,
                        const py::dict& classes)
{
    const std::string doc = py::str(original.attr("__doc__"));
    py::options options;
    options.disable_function_signatures();
    return py::cpp_function(
        [original, qualname, classes](py::args args, py::kwargs kwargs) -> py::object {
            try {
                return original(*args, **kwargs);
            } catch (py::error_already_set& e) {
                rethrowExplained(e, qualname, args, kwargs, classes);
            }
        },
        py::name(name.c_str()), py::doc(doc.c_str()));
}

/// Methods worth wrapping: the public ones, the constructor, calls and item access.
bool wrapsMember(const std::string& name)
{
    if (name.rfind("__", 0) != 0) return name.rfind("_", 0) != 0;
    return name == "__init__" || name == "__call__" || name == "__getitem__" || name == "__setitem__";
}

void wrapClass(const py::object& cls, const py::dict& classes)
{
    const py::dict members = cls.attr("__dict__").attr("copy")();
    const py::object property = py::module_::import("builtins").attr("property");
    for (const auto& item : members) {
        const std::string name = py::str(item.first);
        const py::object member = py::reinterpret_borrow<py::object>(item.second);
        if (!wrapsMember(name)) continue;
        if (PyInstanceMethod_Check(member.ptr())) {
            const auto function = py::reinterpret_borrow<py::object>(PyInstanceMethod_GET_FUNCTION(member.ptr()));
            py::setattr(cls, name.c_str(), wrapMethod(function, cls, name, qualifiedName(cls, name), classes));
        } else if (py::isinstance<py::staticmethod>(member)) {
            const auto function = wrapFunction(member.attr("__func__"), qualifiedName(cls, name), name, classes);
            py::setattr(cls, name.c_str(), py::staticmethod(function));
        } else if (py::type::of(member).is(property) && !member.attr("fset").is_none()) {
            // Named "Class.name=" so that the message reads as an assignment.
            const py::object setter = wrapMethod(member.attr("fset"), cls, name, qualifiedName(cls, name) + "=", classes);
            py::setattr(cls, name.c_str(), property(member.attr("fget"), setter, member.attr("fdel"), member.attr("__doc__")));
        }
    }
}

} // namespace

void explainArgumentTypes(py::module_& m)
{
    py::dict classes;
    const py::list names = py::module_::import("builtins").attr("dir")(m);
    for (const auto& n : names) {
        const py::object value = m.attr(n);
        if (PyType_Check(value.ptr()))
            classes[py::str(m.attr("__name__")).attr("__add__")(py::str(".")).attr("__add__")(n)] = value;
    }
    for (const auto& n : names) {
        const std::string name = py::str(n);
        if (name.rfind("__", 0) == 0) continue;
        const py::object value = m.attr(n);
        if (PyType_Check(value.ptr()))
            wrapClass(value, classes);
        else if (PyCFunction_Check(value.ptr())) // _render is vdbclay.render's: its message names render
            m.attr(name.c_str()) = wrapFunction(value, name.substr(name.find_first_not_of('_')), name, classes);
    }
}

} // namespace vdbclay_python
