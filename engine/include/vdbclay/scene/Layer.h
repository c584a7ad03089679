// The step pipeline's plug-in point: a layer is one stage of a deformation step (paper §2.2:
// "three independent deformation layers ... activated successively during each time step").
//
// A layer depends on this header only, and knows nothing of the other layers or of the scene:
// - its name, and its parameters described as data (ParamSpec), read and set by name;
// - the traits it declares (LayerTraits): whether it reports every cell it changes and whether
//   it looks only near the cells changed, which decide how the scene records undo, feeds the
//   meshers and views, and what it tells the next layers;
// - apply(context): one run, with the scene's state as named fields (LayerContext);
// - a report of named counters (LayerReport), which the step's statistics keep per layer.
// Built-in and custom layers (C++, shared library, Python) go through the same interface.
#pragma once

#include "vdbclay/core/Errors.h"
#include "vdbclay/tools/MovingTool.h"

#include <openvdb/openvdb.h>

#include <cstdint>
#include <functional>
#include <limits>
#include <memory>
#include <string>
#include <utility>
#include <variant>
#include <vector>

namespace vdbclay {

/// The version of this interface. A layer built as a shared library states the version it was
/// compiled against (VDBCLAY_LAYER_PLUGIN); a library of another version is refused on loading.
constexpr int kLayerInterfaceVersion = 1;

// --- Parameters as data ------------------------------------------------------------------

enum class ParamType { Real, Integer, Boolean, Choice };

/// A parameter's value: Real (double), Integer (int64), Boolean (bool) or Choice (string).
using ParamValue = std::variant<double, std::int64_t, bool, std::string>;

/// One parameter of a layer, described as data: enough for a binding to read, set and document
/// it, and for the layer to check a new value before keeping it.
struct ParamSpec {
    std::string name; ///< snake_case, unique within the layer
    ParamType type = ParamType::Real;
    ParamValue defaultValue;
    /// The allowed range of a number: [min, max], or open at an end marked open.
    double min = -std::numeric_limits<double>::infinity();
    double max = std::numeric_limits<double>::infinity();
    bool minOpen = false, maxOpen = false;
    std::vector<std::string> choices; ///< the allowed values of a Choice
    std::string doc;                  ///< one line: what it does, in which unit

    /// The allowed values as text, for error messages and documentation: "[0, 1]", "(0, inf]",
    /// "true or false", "one of point, cell".
    std::string allowed() const;
    /// `value` converted to this parameter's type (an integral Real is accepted for an Integer,
    /// an Integer for a Real), checked against the range or the choices. Throws InvalidArgument
    /// naming the layer, the parameter and what is allowed.
    ParamValue check(const std::string& layerName, const ParamValue& value) const;
};

/// The value as text ("0.25", "16", "true", "cell").
std::string toString(const ParamValue& value);

// --- What a layer declares ------------------------------------------------------------------

struct LayerTraits {
    /// Every cell whose density the layer changes is appended to LayerContext::changed. When a
    /// layer in the pipeline does not declare it, the scene cannot know what a step changed: it
    /// compares the whole clay before and after the step (for undo, meshing and views) and tells
    /// every layer to look at the whole clay (LayerContext::wholeClay).
    bool reportsEveryChange = false;
    /// The layer looks only near LayerContext::changed (and under the moving tools) when
    /// wholeClay is false, so the scene keeps for it the cells the other layers changed since it
    /// last ran. A layer without it is given none.
    bool looksNearChanges = false;
    /// The layer restores a bound that the layers after it may break (mass conservation: no
    /// cell above its threshold, which surface tension's gifts of faint matter can pass). When a
    /// later layer changed cells, the scene runs it once more at the end of the sub-step, near
    /// those changes when it looks near changes. The paper runs each layer once a step.
    bool settlesLaterChanges = false;
};

/// Named counters of one run of a layer. A count is summed over a step's sub-steps (cells moved,
/// queue pops); a level keeps the last value (the excess left).
class LayerReport {
public:
    struct Counter {
        std::string name;
        double value = 0.0;
        bool summed = true; ///< false: a level, the last value wins
    };
    void count(const std::string& name, double amount) { merge({name, amount, true}); }
    void level(const std::string& name, double value) { merge({name, value, false}); }
    /// Adds a count to this one, or sets a level.
    void merge(const Counter& counter);
    const std::vector<Counter>& counters() const { return mCounters; }
    /// The counter's value; 0 when the layer did not report it.
    double value(const std::string& name) const;

private:
    std::vector<Counter> mCounters; // in the order first reported
};

/// The scene state a layer may read and change during one run, all in the clay's index space.
struct LayerContext {
    openvdb::FloatGrid& density;                     ///< the clay: a fog volume, background 0
    double voxelSize;                                ///< world units per voxel
    double iso;                                      ///< the surface's density
    const std::vector<MovingToolField>& movingTools; ///< tools that moved into the clay this step
    const openvdb::FloatGrid* toolDensity;           ///< every tool at its pose, summed and clamped to 1
    const openvdb::Int32Grid* toolDirections;        ///< the allowed outward directions in tool cells
    const openvdb::FloatGrid* staticDensity;         ///< the supports (nullptr: none)
    const openvdb::BoolGrid* fixedCells;             ///< cells whose matter never moves (nullptr: none)
    /// For a layer that looksNearChanges: the cells the other layers changed since it last ran
    /// (this step's before it and the previous step's after it; duplicates possible). For every
    /// layer: append the cells you change (required when you declare reportsEveryChange).
    std::vector<openvdb::Coord>& changed;
    /// Where `changed` held the others' cells when the run began: the layer's own start after it.
    std::size_t changedGiven;
    LayerReport& report;
    /// True when the clay may have changed in ways not listed in `changed` (the first step, a
    /// sculpting edit, undo, or a layer that does not report its changes): a layer that looks
    /// only near the changes must look at the whole clay then.
    bool wholeClay = true;
    /// The origins of the leaf blocks where the tools' room (toolDensity, toolDirections) may
    /// differ from what it was when the layer last ran (where the moving tools were then and are
    /// now); nullptr when that is not known (the first step, new supports, a rolled back step).
    const std::vector<openvdb::Coord>* toolBlocksChanged = nullptr;
    /// Asked with the number of cells a layer changed, before it appends them to `changed`:
    /// true when the scene would not keep a list that long (it keeps the leaf blocks changed
    /// only, and the layers that look near changes look at the whole clay next). The layer may
    /// then append the origins of the leaf blocks holding those cells to `changedBlocks` instead,
    /// in the order it would have listed the cells: under the paper's rule layer 1 changes every
    /// cell of a pressed block (36 M cells at 512 x 512 x 256, 431 MB as a list). Unset or
    /// nullptr: list the cells.
    std::function<bool(std::size_t)> tooManyCellsToList;
    std::vector<openvdb::Coord>* changedBlocks = nullptr;

    /// Whether a layer may work near the others' changes only, and whether that is cheaper than
    /// one pass over the clay: beyond 16 cells a leaf, sorting and visiting them costs more.
    bool worthLookingNearChanges() const
    {
        return !wholeClay && changedGiven < 16 * std::size_t(density.tree().leafCount());
    }
};

// --- The interface ----------------------------------------------------------------------------

class Layer {
public:
    virtual ~Layer() = default;
    /// snake_case, unique within a pipeline: the key of the step's statistics.
    virtual std::string name() const = 0;
    virtual LayerTraits traits() const { return {}; }
    /// The parameters, described; their current values through param().
    virtual std::vector<ParamSpec> parameters() const { return {}; }
    /// The current value; throws InvalidArgument for a name the layer does not have.
    virtual ParamValue param(const std::string& name) const;
    /// Checks `value` (ParamSpec::check, then the layer's own checks across parameters) and keeps
    /// it; throws InvalidArgument and keeps the old value when it is not allowed.
    virtual void setParam(const std::string& name, const ParamValue& value);
    /// One run of the layer inside a step. An exception rolls the whole step back.
    virtual void apply(LayerContext& context) = 0;

protected:
    /// The description of `name` among parameters(); throws InvalidArgument naming the others.
    ParamSpec findParam(const std::string& name) const;
};

using LayerFactory = std::unique_ptr<Layer> (*)();

} // namespace vdbclay

/// Makes a shared library a layer plug-in: `VDBCLAY_LAYER_PLUGIN(MyLayer)` in one source file,
/// with MyLayer default-constructible. Scene::loadLayer(path) finds the entry point, checks the
/// interface version and adds a MyLayer.
#define VDBCLAY_LAYER_PLUGIN(LayerClass)                                                                \
    extern "C" __attribute__((visibility("default"))) int vdbclay_layer_interface_version()           \
    {                                                                                                  \
        return ::vdbclay::kLayerInterfaceVersion;                                                      \
    }                                                                                                  \
    extern "C" __attribute__((visibility("default"))) ::vdbclay::Layer* vdbclay_create_layer()        \
    {                                                                                                  \
        return new LayerClass();                                                                       \
    }
