// Layer 2 as a pipeline stage: its parameters described for the scene and the bindings, and the
// scene's context handed to conserveMass (§3.2), seeded near the cells changed when it can be.
#include "vdbclay/layers/mass_conservation/MassConservation.h"
#include "vdbclay/scene/LayerParams.h"

#include "tools/ClayUnderTool.h"

#include <algorithm>
#include <limits>
#include <memory>
#include <optional>

namespace vdbclay {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

class MassConservationLayer final : public ParameterisedLayer<MassConservationParams> {
public:
    std::string name() const override { return "mass_conservation"; }
    LayerTraits traits() const override { return {true, true, params().settleLaterChanges}; }
    void apply(LayerContext& c) override
    {
        // Excess can only be where matter changed since this layer last ran, or under a tool that
        // moved into the clay (where it holds matter), unless some was left over: then the seeds
        // are those cells, in the order a scan of the whole clay would queue them, and the result
        // is the scan's. When the changes are many, the scan costs less than sorting them.
        std::optional<std::vector<openvdb::Coord>> seeds;
        if (!mExcessCarried && c.worthLookingNearChanges()) {
            seeds.emplace(c.changed.begin(), c.changed.begin() + std::ptrdiff_t(c.changedGiven));
            for (const MovingToolField& tool : c.movingTools)
                detail::forEachClayCellUnderTool(tool.density->tree(), c.density.tree(),
                                                 [&](const openvdb::Coord& cell, float) { seeds->push_back(cell); });
            std::sort(seeds->begin(), seeds->end());
            seeds->erase(std::unique(seeds->begin(), seeds->end()), seeds->end());
        }
        const MassConservationStats s =
            conserveMass(c.density, c.toolDensity, c.toolDirections, params(), seeds ? &*seeds : nullptr, &c.changed);
        mExcessCarried = s.excessLeft > 0.0;
        c.report.count("cells_touched", double(s.cellsTouched));
        c.report.count("relax_iterations", double(s.iterations));
        c.report.level("excess_left", s.excessLeft);
        c.report.count("ms_routes", s.milliseconds.routes);
        c.report.count("ms_relax", s.milliseconds.relax);
    }

protected:
    const ParamTable<MassConservationParams>& table() const override
    {
        static const ParamTable<MassConservationParams> t =
            ParamTable<MassConservationParams>()
                .real("excess_threshold", &MassConservationParams::excessThreshold, 1, kInf,
                      "a cell holds excess above this times its room (§3.2.3: a bit above 1)", false, true)
                .integer("max_relax_iterations", &MassConservationParams::maxIterations, 1, 9.0e15,
                         "relaxation pops a step at most; what is left is carried to the next step")
                .flag("over_move", &MassConservationParams::overMove,
                      "move 6/5 of the excess, since a sixth comes back from the neighbours (§3.2.3)")
                .integer("route_radius", &MassConservationParams::routeRadius, 0, 64,
                         "voxels within which excess is routed to the closest free surface; 0: the paper's rule")
                .flag("fill_first", &MassConservationParams::fillFirst,
                      "excess with no route fills the hollow of the surface next to it first, whole (beyond "
                      "the paper: a press's rim rises as full cells); false: the paper's six-way rule")
                .integer("window_cells", &MassConservationParams::windowCells, 0, 9.0e15,
                         "cells of the dense window the pops run on (same result; 0: on the tree)")
                .flag("settle_later_changes", &MassConservationParams::settleLaterChanges,
                      "run again at the end of a sub-step near what the later layers changed, so that no "
                      "cell ends a step above the threshold; false: once a step, as the paper");
        return t;
    }
    void check(const MassConservationParams& p) const override
    {
        // conserveMass checks its parameters before it touches a grid: an empty one will do.
        auto empty = openvdb::FloatGrid::create(0.0f);
        conserveMass(*empty, nullptr, nullptr, p);
    }

private:
    bool mExcessCarried = true; // the last run left excess (or there was none yet): scan the clay
};

} // namespace

namespace layers {
std::unique_ptr<Layer> make_mass_conservation() { return std::make_unique<MassConservationLayer>(); }
} // namespace layers

} // namespace vdbclay
