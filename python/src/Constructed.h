// Objects made without their constructor (Cls.__new__(Cls), or an unpickled object whose state
// never arrived) hold no C++ value: pybind11 would hand the bindings uninitialised memory. Every
// bound type's caster checks first and raises TypeError instead.
#pragma once

#include <pybind11/pybind11.h>

#include <string>
#include <typeinfo>

namespace vdbclay_python {

/// True unless `src` is an instance of the bound type `type` whose C++ value was never made.
inline bool isConstructed(pybind11::handle src, const std::type_info& type)
{
    auto* info = pybind11::detail::get_type_info(type);
    if (!info || !PyObject_TypeCheck(src.ptr(), info->type)) return true;
    auto* inst = reinterpret_cast<pybind11::detail::instance*>(src.ptr());
    const auto vh = inst->get_value_and_holder(info, /*throw_if_missing=*/false);
    return vh && vh.holder_constructed();
}

/// Makes `method` (__init__ or __setstate__) of the bound class T raise TypeError when called on
/// an object that exists already: pybind11 ignores such a call silently, so the object would
/// keep its old state while the caller believes it has the new one.
template <typename T, typename Class>
void refuseOnLiveObjects(Class& cls, const char* method, const char* typeName)
{
    const pybind11::object original = cls.attr(method);
    const std::string name = typeName, what = method;
    const std::string doc = pybind11::str(original.attr("__doc__"));
    pybind11::cpp_function guarded(
        [original, name, what](pybind11::handle self, pybind11::args args, pybind11::kwargs kwargs) {
            if (PyObject_TypeCheck(self.ptr(), pybind11::detail::get_type_info(typeid(T))->type)) {
                auto* inst = reinterpret_cast<pybind11::detail::instance*>(self.ptr());
                if (inst->get_value_and_holder(pybind11::detail::get_type_info(typeid(T)), false).holder_constructed())
                    throw pybind11::type_error("this vdbclay." + name + " exists already: " + what
                                               + " only makes new objects; make another with vdbclay." + name + "(...)");
            }
            return original(self, *args, **kwargs);
        },
        pybind11::name("checked"), pybind11::is_method(cls), pybind11::doc(doc.c_str()));
    cls.attr(method) = guarded;
}

/// A caster that refuses an instance without its C++ value.
template <typename T>
class ConstructedCaster : public pybind11::detail::type_caster_base<T> {
public:
    bool load(pybind11::handle src, bool convert)
    {
        if (!isConstructed(src, typeid(T))) {
            const std::string name = pybind11::str(pybind11::type::of(src).attr("__name__"));
            throw pybind11::type_error("this vdbclay." + name + " was made without its constructor (" + name
                                       + ".__new__ alone, or a pickle without its state): make it with vdbclay."
                                       + name + "(...)");
        }
        return pybind11::detail::type_caster_base<T>::load(src, convert);
    }
};

} // namespace vdbclay_python

/// Declares that the bound type T refuses instances made without their constructor. Must come
/// before the first use of T in a binding (at namespace scope, outside any namespace).
#define VDBCLAY_REQUIRE_CONSTRUCTED(T)                                                                               \
    namespace pybind11::detail {                                                                                     \
    template <>                                                                                                      \
    class type_caster<T> : public vdbclay_python::ConstructedCaster<T> {};                                           \
    }
