#include "vdbclay/scene/LayerRegistry.h"

#include "scene/BuiltinLayers.h"

#include <dlfcn.h>
#include <sys/stat.h>

#include <memory>

namespace vdbclay {

std::vector<std::string> builtinLayerNames()
{
    std::vector<std::string> names;
    for (const auto& entry : detail::builtinLayers()) names.push_back(entry.first);
    return names;
}

std::unique_ptr<Layer> createBuiltinLayer(const std::string& name)
{
    std::string known;
    for (const auto& [builtin, make] : detail::builtinLayers()) {
        if (builtin == name) return make();
        known += (known.empty() ? "" : ", ") + builtin;
    }
    throw InvalidArgument("no built-in layer named \"" + name + "\" (the built-in layers: " + known + ")");
}

namespace {

/// A layer from a shared library: forwards every call to it, and keeps the library loaded
/// until the layer is gone (members are destroyed in reverse order: the layer first).
class PluginLayer final : public Layer {
public:
    PluginLayer(std::shared_ptr<void> library, std::unique_ptr<Layer> layer)
        : mLibrary(std::move(library)), mLayer(std::move(layer))
    {
    }
    std::string name() const override { return mLayer->name(); }
    LayerTraits traits() const override { return mLayer->traits(); }
    std::vector<ParamSpec> parameters() const override { return mLayer->parameters(); }
    ParamValue param(const std::string& name) const override { return mLayer->param(name); }
    void setParam(const std::string& name, const ParamValue& value) override { mLayer->setParam(name, value); }
    void apply(LayerContext& context) override { mLayer->apply(context); }

private:
    std::shared_ptr<void> mLibrary;
    std::unique_ptr<Layer> mLayer;
};

std::string loadError()
{
    const char* text = dlerror();
    return text ? text : "unknown error";
}

} // namespace

std::unique_ptr<Layer> loadLayerPlugin(const std::string& path)
{
    struct stat info {};
    if (path.empty() || ::stat(path.c_str(), &info) != 0 || !S_ISREG(info.st_mode))
        throw IoError("no layer library at \"" + path + "\": give the path of a shared library (.so) built with "
                      "VDBCLAY_LAYER_PLUGIN");
    // RTLD_LOCAL: the library's own copies of engine code stay its own.
    void* handle = dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL);
    if (!handle) throw IoError("cannot load the layer library \"" + path + "\": " + loadError());
    std::shared_ptr<void> library(handle, [](void* h) { dlclose(h); });
    using VersionFunction = int (*)();
    using CreateFunction = Layer* (*)();
    auto version = reinterpret_cast<VersionFunction>(dlsym(handle, "vdbclay_layer_interface_version"));
    auto create = reinterpret_cast<CreateFunction>(dlsym(handle, "vdbclay_create_layer"));
    if (!version || !create)
        throw InvalidArgument("\"" + path + "\" is not a layer library: it has no vdbclay_layer_interface_version "
                              "or vdbclay_create_layer; add VDBCLAY_LAYER_PLUGIN(YourLayer) to one of its sources");
    if (version() != kLayerInterfaceVersion)
        throw InvalidArgument("the layer library \"" + path + "\" was built against layer interface version "
                              + std::to_string(version()) + ", this engine has version "
                              + std::to_string(kLayerInterfaceVersion) + ": rebuild it against this engine");
    std::unique_ptr<Layer> layer(create());
    if (!layer) throw InvalidArgument("the layer library \"" + path + "\" made no layer (vdbclay_create_layer gave null)");
    return std::make_unique<PluginLayer>(std::move(library), std::move(layer));
}

} // namespace vdbclay
