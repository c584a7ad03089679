// Layer plug-ins for the tests (Scene::loadLayer): a working one, one built against another
// interface version, and a library without the entry points. The build makes three libraries
// of this file, chosen by PLUGIN_KIND.
#include "vdbclay/scene/LayerParams.h"

namespace {

struct ScaleParams {
    double factor = 1.0;
};

/// Multiplies every value, tiles included, by `factor` (a layer that changes the clay, reporting nothing).
class ScaleLayer final : public vdbclay::ParameterisedLayer<ScaleParams> {
public:
    std::string name() const override { return "scale_from_plugin"; }
    void apply(vdbclay::LayerContext& context) override
    {
        for (auto v = context.density.tree().beginValueOn(); v; ++v) v.setValue(*v * float(params().factor));
        context.report.count("scaled", 1.0);
    }

protected:
    const vdbclay::ParamTable<ScaleParams>& table() const override
    {
        static const auto t = vdbclay::ParamTable<ScaleParams>().real("factor", &ScaleParams::factor, 0, 2, "scale");
        return t;
    }
};

} // namespace

#if PLUGIN_KIND == 0
VDBCLAY_LAYER_PLUGIN(ScaleLayer)
#elif PLUGIN_KIND == 1
extern "C" __attribute__((visibility("default"))) int vdbclay_layer_interface_version() { return 999; }
extern "C" __attribute__((visibility("default"))) vdbclay::Layer* vdbclay_create_layer() { return new ScaleLayer(); }
#else
extern "C" __attribute__((visibility("default"))) int some_other_function() { return 0; }
#endif
