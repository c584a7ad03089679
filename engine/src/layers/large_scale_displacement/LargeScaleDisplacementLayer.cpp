// Layer 1 as a pipeline stage: its parameters described for the scene and the bindings, and
// the scene's context handed to displaceLargeScale (§3.1).
#include "vdbclay/layers/large_scale_displacement/LargeScaleDisplacement.h"
#include "layers/large_scale_displacement/EveryPushStops.h"
#include "vdbclay/core/Blocks.h"
#include "vdbclay/scene/LayerParams.h"

#include <limits>
#include <memory>

namespace vdbclay {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

class LargeScaleDisplacementLayer final : public ParameterisedLayer<LargeScaleParams> {
public:
    std::string name() const override { return "large_scale_displacement"; }
    // It reports every cell it moves (their leaf blocks when the scene would not keep so many
    // cells); it starts from the moving tools, and reads the others' changes only to tell where
    // its pushes' stops may differ from the last step's.
    LayerTraits traits() const override { return {true, true}; }
    void apply(LayerContext& c) override
    {
        tellWhatChanged(c);
        const BlocksInstead blocks{c.tooManyCellsToList, c.changedBlocks};
        const std::size_t cellsBefore = c.changed.size();
        const std::size_t blocksBefore = c.changedBlocks ? c.changedBlocks->size() : 0;
        const LargeScaleStats s = displaceLargeScale(c.density, c.movingTools, c.staticDensity, c.fixedCells,
                                                     params(), &c.changed, &mCarry, &blocks, &mStops);
        mOwnBlocks.clear();
        for (std::size_t i = cellsBefore; i < c.changed.size(); ++i) mOwnBlocks.push_back(blockOrigin(c.changed[i]));
        if (c.changedBlocks)
            mOwnBlocks.insert(mOwnBlocks.end(), c.changedBlocks->begin() + std::ptrdiff_t(blocksBefore),
                              c.changedBlocks->end());
        mOwnBlocksKnown = true;
        c.report.count("cells_touched", double(s.cellsMoved));
        c.report.count("cells_reached", double(s.cellsReached));
        c.report.count("pushes_stopped_everywhere", s.pushesStoppedEverywhere ? 1.0 : 0.0);
        // Whether the stops were asked of the whole clay, or of how many blocks near the changes.
        c.report.count("stops_asked_whole", s.stopsAskedWhole ? 1.0 : 0.0);
        c.report.count("stop_blocks_asked", double(s.stopBlocksAsked));
        // Whether the fields were asked only at the cells whose pushes go on, and at how many.
        c.report.count("fields_only_where_pushes_go_on", s.fieldsOnlyWherePushesGoOn ? 1.0 : 0.0);
        c.report.count("cells_where_pushes_go_on", double(s.cellsWherePushesGoOn));
        // Where the layer's time goes, stage by stage.
        c.report.count("ms_attach", s.milliseconds.attach);
        c.report.count("ms_propagate", s.milliseconds.propagate);
        c.report.count("ms_displace", s.milliseconds.displace);
        c.report.count("ms_splat", s.milliseconds.splat);
        c.report.count("ms_sharpen", s.milliseconds.sharpen);
        c.report.count("ms_write", s.milliseconds.write);
    }

protected:
    const ParamTable<LargeScaleParams>& table() const override
    {
        static const ParamTable<LargeScaleParams> t =
            ParamTable<LargeScaleParams>()
                .real("fluidity", &LargeScaleParams::fluidity, 0, 1,
                      "fraction of the tools' displacement the clay carries: 1 dry clay, 0 fluid (§3.1.3)")
                .real("distance_offset", &LargeScaleParams::distanceOffset, 0, kInf,
                      "constant added to every pseudo-distance, the paper's other fluidity mode (§3.1.3)", false, true)
                .real("border_density", &LargeScaleParams::borderDensity, 0, 1,
                      "cells below this density are outside the clay for the propagation", false, true)
                .real("reach", &LargeScaleParams::reach, 0, kInf,
                      "pseudo-distance (voxels) at which a moving tool's influence fades out; inf: the paper's rule",
                      true, false)
                .choice("splat", &LargeScaleParams::splat, {{"cell", Splat::Cell}, {"point", Splat::Point}},
                        "how moved matter lands: cell (its box, stretched) or point (the paper's trilinear splat)")
                .flag("rigid_whole_voxels", &LargeScaleParams::rigidWholeVoxels,
                      "a piece one tool carries rigidly moves by whole voxels (false: the paper's splat, which "
                      "blurs it)")
                .flag("sharpen_splat", &LargeScaleParams::sharpenSplat,
                      "the splat's numerical diffusion is taken back by a limited anti-diffusion (false: the "
                      "paper's splat alone, which widens surfaces moved by sub-voxel steps)")
                .flag("pushes_stop_at_supports", &LargeScaleParams::pushesStopAtSupports,
                      "matter is not pushed towards a support through clay resting on it, so a press raises a rim "
                      "(false: the paper's k-rule, which squashes a slab against its table)")
                .flag("fields_only_where_pushes_go_on", &LargeScaleParams::fieldsOnlyWherePushesGoOn,
                      "with pushes_stop_at_supports, a step where some pushes go on asks the fields only at the "
                      "cells that can move (the same result bit for bit; false: the whole fields)");
        return t;
    }
    void check(const LargeScaleParams& p) const override
    {
        // displaceLargeScale checks its parameters before it touches a grid: an empty one will do.
        auto empty = openvdb::FloatGrid::create(0.0f);
        displaceLargeScale(*empty, {}, nullptr, nullptr, p);
    }

private:
    /// Where the clay or what holds it may have changed since the last run: the others' cells,
    /// this layer's own, and the blocks where the tools were or are and their face neighbours
    /// (a tool holds the cells next to its own). Unknown (the first step, an edit, an undo, a
    /// rolled back step, new supports): the memory forgets, and the whole clay is asked.
    void tellWhatChanged(const LayerContext& c)
    {
        if (c.wholeClay || !c.toolBlocksChanged || !mOwnBlocksKnown) {
            mStops.forget();
            return;
        }
        for (std::size_t i = 0; i < c.changedGiven; ++i) mStops.changed(blockOrigin(c.changed[i]));
        for (const openvdb::Coord& b : mOwnBlocks) mStops.changed(b);
        for (const openvdb::Coord& b : *c.toolBlocksChanged) {
            mStops.changed(b);
            for (const openvdb::Coord& s : faceSteps())
                mStops.changed(b.offsetBy(s.x() * int(kBlockDim), s.y() * int(kBlockDim), s.z() * int(kBlockDim)));
        }
    }

    RigidCarry mCarry; // the leads of the pieces tools carried rigidly
    detail::large_scale::PushStopMemory mStops; // which blocks' pushes go on (EveryPushStops.h)
    std::vector<openvdb::Coord> mOwnBlocks;     // the blocks the last run changed
    bool mOwnBlocksKnown = false;
};

} // namespace

namespace layers {
std::unique_ptr<Layer> make_large_scale_displacement() { return std::make_unique<LargeScaleDisplacementLayer>(); }
} // namespace layers

} // namespace vdbclay
