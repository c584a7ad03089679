// The switch between marching cubes and the heightfield (see RenderPolicy.h for the rule).
#include "vdbclay/view/RenderPolicy.h"

#include "vdbclay/core/Errors.h"

#include <algorithm>
#include <cmath>

namespace vdbclay {

namespace {

void requireTime(double ms, const char* what)
{
    if (!std::isfinite(ms) || ms < 0.0)
        throw InvalidArgument(std::string(what) + " must be a finite time >= 0 (ms), got " + std::to_string(ms));
}

} // namespace

std::string toString(RenderMode mode) { return mode == RenderMode::MarchingCubes ? "marching_cubes" : "heightfield"; }

RenderPolicy::RenderPolicy(const RenderPolicySettings& settings) : mSettings(settings)
{
    if (!std::isfinite(settings.frameBudgetMs) || settings.frameBudgetMs <= 0.0)
        throw InvalidArgument("frame_budget_ms must be finite and > 0, got " + std::to_string(settings.frameBudgetMs));
}

void RenderPolicy::recordSimulation(double ms)
{
    requireTime(ms, "simulation_ms");
    mSimulationMs = ms;
}

void RenderPolicy::recordMarchingCubes(double ms, std::uint64_t cells)
{
    requireTime(ms, "marching_cubes_ms");
    // An update of no cell says nothing about the cost per cell: keep the previous estimate.
    if (cells > 0) mMcMsPerCell = ms / double(cells);
}

void RenderPolicy::recordHeightfield(double ms)
{
    requireTime(ms, "heightfield_ms");
    mHeightfieldMs = ms;
}

std::optional<double> RenderPolicy::predictedMarchingCubesMs(std::uint64_t dirtyCells) const
{
    if (!mMcMsPerCell) return std::nullopt;
    return *mMcMsPerCell * double(dirtyCells);
}

RenderMode RenderPolicy::choose(std::uint64_t dirtyCells, bool interacting) const
{
    if (!interacting || dirtyCells == 0) return RenderMode::MarchingCubes;
    const auto predicted = predictedMarchingCubesMs(dirtyCells);
    if (!predicted) return RenderMode::MarchingCubes;
    const double spare = std::max(0.0, mSettings.frameBudgetMs - mSimulationMs);
    if (*predicted <= spare) return RenderMode::MarchingCubes;
    if (mHeightfieldMs && *mHeightfieldMs >= *predicted) return RenderMode::MarchingCubes;
    return RenderMode::Heightfield;
}

} // namespace vdbclay
