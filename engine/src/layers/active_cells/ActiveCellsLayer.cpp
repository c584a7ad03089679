// An example built-in layer: reports the clay's active cells (tiles counted whole) as the
// counter "active_cells", when `enabled_counting` is true. It changes no cell.
#include "vdbclay/scene/LayerParams.h"

#include <memory>

namespace vdbclay {

namespace {

struct ActiveCellsParams {
    bool counting = true;
};

class ActiveCellsLayer final : public ParameterisedLayer<ActiveCellsParams> {
public:
    std::string name() const override { return "active_cells"; }
    LayerTraits traits() const override { return {true, false}; }
    void apply(LayerContext& c) override
    {
        if (params().counting) c.report.level("active_cells", double(c.density.activeVoxelCount()));
    }

protected:
    const ParamTable<ActiveCellsParams>& table() const override
    {
        static const auto t = ParamTable<ActiveCellsParams>().flag("counting", &ActiveCellsParams::counting,
                                                                   "report the clay's active cells at each step");
        return t;
    }
};

} // namespace

namespace layers {
std::unique_ptr<Layer> make_active_cells() { return std::make_unique<ActiveCellsLayer>(); }
} // namespace layers

} // namespace vdbclay
