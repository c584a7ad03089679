// Which surface to draw next (paper §4.2): marching cubes over the cells marked since the last
// mesh, or the fast heightfield while the user deforms the clay. "As we can measure the time
// taken by computation for the simulation, and we know how many cells have to be updated, it's
// quite easy to decide when we must switch to fast rendering, and go back to marching cubes."
//
// The rule, from the last measured times:
//   - not interacting (the tool left the clay), or nothing marked: marching cubes -- there is
//     time to update every marked cell, and its surface has the back and the hidden parts;
//   - no marching-cubes time measured yet: marching cubes, to measure one;
//   - otherwise predict the marching-cubes update as dirty cells x the last update's time per
//     cell; marching cubes when that fits in the frame budget left after the simulation step,
//     else the heightfield -- unless its last update took longer than the predicted marching
//     cubes (then nothing is gained by the cheaper-looking mode).
#pragma once

#include <cstdint>
#include <optional>
#include <string>

namespace vdbclay {

enum class RenderMode { MarchingCubes, Heightfield };
std::string toString(RenderMode mode);

struct RenderPolicySettings {
    /// Milliseconds a frame may take, simulation and rendering together (25 frames/s by default).
    double frameBudgetMs = 40.0;
};

class RenderPolicy {
public:
    /// Throws InvalidArgument when the budget is not finite and > 0.
    explicit RenderPolicy(const RenderPolicySettings& settings = {});

    /// The last simulation step took `ms`.
    void recordSimulation(double ms);
    /// The last marching-cubes update took `ms` for `cells` marked cells.
    void recordMarchingCubes(double ms, std::uint64_t cells);
    /// The last heightfield update took `ms`.
    void recordHeightfield(double ms);

    /// The mode for the next frame with `dirtyCells` marked cells.
    RenderMode choose(std::uint64_t dirtyCells, bool interacting) const;
    /// dirtyCells x the last marching-cubes time per cell; empty before any measure.
    std::optional<double> predictedMarchingCubesMs(std::uint64_t dirtyCells) const;

    const RenderPolicySettings& settings() const { return mSettings; }

private:
    RenderPolicySettings mSettings;
    double mSimulationMs = 0.0;
    std::optional<double> mMcMsPerCell;
    std::optional<double> mHeightfieldMs;
};

} // namespace vdbclay
