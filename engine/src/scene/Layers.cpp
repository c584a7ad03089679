#include "vdbclay/scene/Layers.h"

#include "tools/ClayUnderTool.h"

#include <algorithm>
#include <optional>

namespace vdbclay {

namespace {

/// Whether the cells changed are few enough for a layer to work near them: beyond 16 a leaf,
/// one pass over the clay's leaves costs less than sorting and visiting them.
bool fewChanges(const LayerContext& c)
{
    return !c.wholeClay && c.touched.size() < 16 * std::size_t(c.density.tree().leafCount());
}

/// The free functions check their parameters before touching a grid: a run on an empty one
/// is how a layer checks new parameters without keeping invalid ones.
template<typename Run>
void checkOnEmptyGrid(Run&& run)
{
    auto empty = openvdb::FloatGrid::create(0.0f);
    run(*empty);
}

} // namespace

LargeScaleDisplacementLayer::LargeScaleDisplacementLayer(const LargeScaleParams& params) { setParams(params); }

void LargeScaleDisplacementLayer::setParams(const LargeScaleParams& params)
{
    const std::vector<MovingToolField> none;
    checkOnEmptyGrid([&](openvdb::FloatGrid& g) { displaceLargeScale(g, none, nullptr, nullptr, params); });
    mParams = params;
}

void LargeScaleDisplacementLayer::apply(LayerContext& c)
{
    const LargeScaleStats s =
        displaceLargeScale(c.density, c.movingTools, c.staticDensity, c.fixedCells, mParams, &c.touched);
    c.report.cellsTouched += s.cellsMoved;
}

MassConservationLayer::MassConservationLayer(const MassConservationParams& params) { setParams(params); }

void MassConservationLayer::setParams(const MassConservationParams& params)
{
    checkOnEmptyGrid([&](openvdb::FloatGrid& g) { conserveMass(g, nullptr, nullptr, params); });
    mParams = params;
}

void MassConservationLayer::apply(LayerContext& c)
{
    // Excess can only be where matter changed since this layer last ran, or under a tool that
    // moved into the clay (where it holds matter), unless some was left over: then the seeds are those cells, in the
    // order a scan of the whole clay would queue them, and the result is the scan's. When the
    // changes are many, the scan costs less than sorting them.
    std::optional<std::vector<openvdb::Coord>> seeds;
    if (!mExcessCarried && fewChanges(c)) {
        seeds.emplace(c.touched);
        for (const MovingToolField& tool : c.movingTools)
            detail::forEachClayCellUnderTool(tool.density->tree(), c.density.tree(),
                                             [&](const openvdb::Coord& cell, float) { seeds->push_back(cell); });
        std::sort(seeds->begin(), seeds->end());
        seeds->erase(std::unique(seeds->begin(), seeds->end()), seeds->end());
    }
    const MassConservationStats s =
        conserveMass(c.density, c.toolDensity, c.toolDirections, mParams, seeds ? &*seeds : nullptr, &c.touched);
    mExcessCarried = s.excessLeft > 0.0;
    c.report.cellsTouched += s.cellsTouched;
    c.report.relaxIterations += s.iterations;
    c.report.excessLeft = s.excessLeft;
}

SurfaceTensionLayer::SurfaceTensionLayer(const SurfaceTensionParams& params) { setParams(params); }

void SurfaceTensionLayer::setParams(const SurfaceTensionParams& params)
{
    checkOnEmptyGrid([&](openvdb::FloatGrid& g) { applySurfaceTension(g, nullptr, params); });
    mParams = params;
}

void SurfaceTensionLayer::apply(LayerContext& c)
{
    SurfaceTensionParams p = mParams;
    p.iso = c.iso;
    // Crumbs can only appear where matter moved this step, unless the clay changed elsewhere:
    // the search starts near the cells changed. When they are many (the search looks at 27
    // cells around each), one scan of the whole clay costs less.
    const bool local = fewChanges(c);
    std::vector<openvdb::Coord> changed;
    const SurfaceTensionStats s =
        applySurfaceTension(c.density, c.toolDensity, p, local ? &c.touched : nullptr, &changed);
    c.touched.insert(c.touched.end(), changed.begin(), changed.end());
    c.report.cellsTouched += s.cellsMoved;
    c.report.crumbsRemoved += s.crumbsRemoved;
}

} // namespace vdbclay
