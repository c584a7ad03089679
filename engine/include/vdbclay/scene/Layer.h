// The step pipeline's plug-in point: a layer is one stage of a deformation step (paper §2.2:
// "three independent deformation layers ... activated successively during each time step").
// A layer sees the scene through this narrow context and knows nothing of the other layers.
#pragma once

#include "vdbclay/tools/MovingTool.h"

#include <openvdb/openvdb.h>

#include <cstddef>
#include <optional>
#include <string>
#include <vector>

namespace vdbclay {

/// What a layer reports about its run in one step; the scene sums them into StepStats.
struct LayerReport {
    std::size_t cellsTouched = 0;
    std::size_t relaxIterations = 0;
    std::optional<double> excessLeft; ///< set by a layer that relaxes excess
    std::size_t crumbsRemoved = 0;
};

/// The scene state a layer may read and change during one step, all in the clay's index space.
struct LayerContext {
    openvdb::FloatGrid& density;                     ///< the clay
    double voxelSize;
    double iso;
    const std::vector<MovingToolField>& movingTools; ///< tools that moved into the clay this step
    const openvdb::FloatGrid* toolDensity;           ///< every tool at its pose, summed and clamped to 1
    const openvdb::Int32Grid* toolDirections;        ///< the allowed outward directions in tool cells
    const openvdb::FloatGrid* staticDensity;         ///< the supports
    const openvdb::BoolGrid* fixedCells;             ///< cells whose matter never moves
    /// The cells the other layers changed since this one last ran: this step's before it and
    /// the previous step's after it (duplicates possible). Append the cells you change.
    std::vector<openvdb::Coord>& touched;
    LayerReport& report;
    /// True when the clay may have changed outside the pipeline since the last step (the first
    /// step, a sculpting edit, undo, or a layer that is not one of the three built-in ones in
    /// the pipeline): a layer that works only near `touched` must look at the whole clay then.
    bool wholeClay = true;
};

class Layer {
public:
    virtual ~Layer() = default;
    virtual std::string name() const = 0;
    virtual void apply(LayerContext& context) = 0;
};

} // namespace vdbclay
