// Layer 3 as a pipeline stage: its parameters described for the scene and the bindings, and the
// scene's context handed to applySurfaceTension (§3.3), near the cells changed when it can be.
#include "vdbclay/layers/surface_tension/SurfaceTension.h"
#include "vdbclay/core/Blocks.h"
#include "vdbclay/scene/LayerParams.h"

#include <limits>
#include <memory>

namespace vdbclay {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

class SurfaceTensionLayer final : public ParameterisedLayer<SurfaceTensionParams> {
public:
    std::string name() const override { return "surface_tension"; }
    LayerTraits traits() const override { return {true, true}; }
    void apply(LayerContext& c) override
    {
        SurfaceTensionParams p = params();
        p.iso = c.iso;
        // Crumbs can only appear where matter moved this step, unless the clay changed elsewhere:
        // the search starts near the cells changed. When they are many (the search looks at 27
        // cells around each), one scan of the whole clay costs less.
        const bool local = c.worthLookingNearChanges();
        // The faint cells' decisions change only near what changed since the last run: the
        // others' cells, this layer's own, and where the tools moved.
        const bool faintLocal = local && c.toolBlocksChanged && mOwnChangesKnown;
        std::vector<openvdb::CoordBBox> faintNear;
        if (faintLocal) {
            for (std::size_t i = 0; i < c.changedGiven; ++i) faintNear.emplace_back(c.changed[i], c.changed[i]);
            for (const openvdb::Coord& own : mOwnChanges) faintNear.emplace_back(own, own);
            for (const openvdb::Coord& block : *c.toolBlocksChanged)
                faintNear.push_back(openvdb::CoordBBox::createCube(block, kBlockDim));
        }
        // c.changed holds the others' cells only until this layer appends its own.
        std::vector<openvdb::Coord> changed;
        const SurfaceTensionStats s = applySurfaceTension(c.density, c.toolDensity, p, local ? &c.changed : nullptr,
                                                          &changed, faintLocal ? &faintNear : nullptr);
        c.changed.insert(c.changed.end(), changed.begin(), changed.end());
        mOwnChanges = std::move(changed);
        mOwnChangesKnown = true;
        c.report.count("cells_touched", double(s.cellsMoved));
        c.report.count("crumbs", double(s.crumbsRemoved));
        c.report.count("faint_leaves_scanned", double(s.faintLeavesScanned));
    }

private:
    std::vector<openvdb::Coord> mOwnChanges; // the cells the last run changed
    bool mOwnChangesKnown = false;

protected:
    const ParamTable<SurfaceTensionParams>& table() const override
    {
        static const ParamTable<SurfaceTensionParams> t =
            ParamTable<SurfaceTensionParams>()
                .real("tension_threshold", &SurfaceTensionParams::lowDensity, 0, 1,
                      "cells fainter than this may give their matter to the clay (the paper's 0.3)", true, true)
                .real("target_gradient", &SurfaceTensionParams::targetGradient, 0, kInf,
                      "a faint cell gives where its density gradient (per voxel) is below this", false, true)
                .integer("crumb_max_cells", &SurfaceTensionParams::crumbMaxCells, 1, 9.0e15,
                         "a piece of at most this many cells >= iso is a crumb")
                .flag("return_crumbs", &SurfaceTensionParams::returnCrumbs,
                      "a crumb's matter goes to the closest dense cells (true) or is dropped")
                .integer("search_radius", &SurfaceTensionParams::searchRadius, 1, 16,
                         "6-neighbour steps a faint cell looks for the clay")
                .integer("return_radius", &SurfaceTensionParams::returnRadius, 1, 9.0e15,
                         "6-neighbour steps from a crumb to the dense cell that takes its matter");
        return t;
    }
    void check(const SurfaceTensionParams& p) const override
    {
        // applySurfaceTension checks its parameters before it touches a grid: an empty one will do.
        auto empty = openvdb::FloatGrid::create(0.0f);
        applySurfaceTension(*empty, nullptr, p);
    }
};

} // namespace

namespace layers {
std::unique_ptr<Layer> make_surface_tension() { return std::make_unique<SurfaceTensionLayer>(); }
} // namespace layers

} // namespace vdbclay
