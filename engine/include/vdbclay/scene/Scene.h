// A deformation scene (paper §3 and §5): the clay, rigid tools (moving ones driven by the
// caller, static ones as supports), fixed cells, and an ordered pipeline of layers that each
// step runs in turn -- by default large-scale displacement, mass conservation and surface
// tension, as the paper does.
#pragma once

#include "vdbclay/core/Clay.h"
#include "vdbclay/scene/Layer.h"
#include "vdbclay/scene/LayerRegistry.h"
#include "vdbclay/tools/Tool.h"

#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace vdbclay {

using ToolId = std::size_t;

namespace detail {
class ToolRoom;
}

/// What one layer did in one step (its sub-steps summed).
struct LayerStepStats {
    std::string name;
    double milliseconds = 0.0;
    LayerReport report; ///< the layer's named counters ("relax_iterations", "crumbs", ...)
};

/// What one step did. Masses in world units (double); times in milliseconds.
struct StepStats {
    double massBefore = 0.0, massAfter = 0.0;
    std::size_t substeps = 0;         ///< a motion beyond half a voxel is cut into several
    std::vector<LayerStepStats> layers; ///< per layer that ran, in pipeline order
    std::size_t splits = 0, fusions = 0; ///< topology events of the >= iso cells
    std::size_t components = 0;                      ///< pieces of clay after the step
    bool contact = false;                            ///< a moving tool touched the clay

    /// The named counter summed over the layers that report it (a level: the last layer's);
    /// 0 when none does. "cells_touched" is reported by every built-in layer.
    double counter(const std::string& name) const;
    /// The statistics of the layer called `name`; nullptr when it did not run.
    const LayerStepStats* layer(const std::string& name) const;
};

class Scene {
public:
    /// The scene deforms `clay`, which must outlive it. Each deformation step (one moveTool,
    /// moveTools or step call) is an entry of the clay's undo history, as a sculpting edit is:
    /// clay.undo() puts back the clay from before the step and the tools it moved where they
    /// were, redo() moves them again (see setUndoable).
    explicit Scene(Clay& clay);
    ~Scene();
    Scene(const Scene&) = delete;
    Scene& operator=(const Scene&) = delete;

    // --- Tools and supports ---------------------------------------------------------
    /// Adds a tool at `pose`; a static one is a support that never moves. The tool's voxel
    /// size must be the clay's.
    ToolId addTool(const Tool& tool, const Pose& pose = {}, bool isStatic = false);
    void removeTool(ToolId id);
    std::size_t toolCount() const;
    /// The pose last given for the tool, as given (world units); the scene computes with its
    /// index-space form (toIndexPose).
    const Pose& pose(ToolId id) const;
    /// Cells whose matter never moves (a held region): the cells of the clay whose centres lie
    /// in the world box [minCorner, maxCorner].
    void fixBox(const openvdb::Vec3d& minCorner, const openvdb::Vec3d& maxCorner);
    void clearFixed();

    // --- Stepping -------------------------------------------------------------------
    /// Moves a tool to `pose` and runs the layers; a motion beyond half a voxel is cut into
    /// sub-steps so that the tool never jumps over clay. A failed call leaves scene and clay
    /// as they were.
    StepStats moveTool(ToolId id, const Pose& pose);
    /// Moves several tools at once (each to its pose) and runs the layers.
    StepStats moveTools(const std::vector<std::pair<ToolId, Pose>>& targets);
    /// Runs the layers once with no motion.
    StepStats step();

    // --- The pipeline ---------------------------------------------------------------
    std::size_t layerCount() const { return mLayers.size(); }
    Layer& layer(std::size_t index);
    /// Index of the layer called `name`; throws InvalidArgument if there is none.
    std::size_t layerIndex(const std::string& name) const;
    std::vector<std::string> layerNames() const;
    bool layerEnabled(std::size_t index) const;
    void setLayerEnabled(std::size_t index, bool enabled);
    /// Moves the layer at `from` to position `to`.
    void moveLayer(std::size_t from, std::size_t to);
    /// Inserts a layer at `index` (the end by default). Its name must not be one of the pipeline's.
    void addLayer(std::unique_ptr<Layer> layer, std::size_t index = std::size_t(-1));
    /// Inserts a built-in layer (builtinLayerNames()) with its default parameters.
    void addLayer(const std::string& builtinName, std::size_t index = std::size_t(-1));
    /// Inserts a layer from a shared library (loadLayerPlugin); a failure leaves the pipeline as it was.
    void loadLayer(const std::string& path, std::size_t index = std::size_t(-1));
    void removeLayer(std::size_t index);

    /// Whether steps enter the clay's undo history (the default). A step's entry holds the
    /// leaf blocks it changed (under the paper's rule a press changes every block of its clay),
    /// within the history's memory budget (Clay::setUndoBudgetBytes), oldest forgotten first.
    /// Off, a step clears the history instead: long batch runs then keep no copies.
    void setUndoable(bool on)
    {
        requireNotStepping("change undoable");
        mUndoable = on;
    }
    bool undoable() const { return mUndoable; }
    /// The clay's undo and redo (Clay::undo): the last step or edit, whichever came last.
    bool undo() { return mClay.undo(); }
    bool redo() { return mClay.redo(); }

    /// Counting pieces (for the split and fusion events) visits every cell >= iso each step;
    /// large scenes may turn it off.
    void setCountComponents(bool on) { mCountComponents = on; }

    Clay& clay() { return mClay; }
    const Clay& clay() const { return mClay; }

private:
    struct ToolSlot;
    using Placements = std::vector<std::pair<ToolId, Pose>>; // tools and their world poses
    /// One call's motion: where the tools go (index space), and what to put back on failure.
    struct Motion {
        Placements targets;
        std::vector<Pose> targetPoses, startPoses, startWorldPoses;
        std::vector<std::optional<PlacedTool>> startPlaced; // so that a failed step puts them back as they were
        openvdb::FloatGrid::Ptr snapshot;
    };
    Motion startMotion(const Placements& targets, std::vector<Pose> targetPoses);
    openvdb::FloatGrid::Ptr takeSnapshot();
    void keepSnapshot(const Motion& motion, const std::vector<openvdb::CoordBBox>& changed, bool unreported);
    bool unreportedChanges() const;
    /// How many sub-steps of at most half a voxel the whole motion would take (a whole number).
    double substepCount(const Motion& motion);
    /// The sub-step after `step` of `count` (step / count is the motion's time): the next one
    /// while a tool is near the clay, else the first that brings one near, else the last.
    double nextSubstep(const Motion& motion, double step, double count);
    /// Moves the tools to time t of the motion; the fields of those that touch the clay.
    std::vector<MovingToolField> advanceTools(const Motion& motion, double t, StepStats& stats);
    void placeAllTools(std::vector<const PlacedTool*>& placed, std::vector<bool>& isStatic);
    void rollBack(const Motion& motion);
    /// The regions the step changed: the leaf blocks the layers reported, or (some layer does
    /// not report) those differing from the snapshot when the history or a watcher needs them.
    std::vector<openvdb::CoordBBox> stepRegions(const Motion& motion, bool unreported);
    /// Enters the step into the history and tells the watchers what changed.
    void finishStep(const Motion& motion, const std::vector<openvdb::CoordBBox>& changed);
    /// The clay's mass before a step: the figure measured after this scene's last step while
    /// nothing changed the clay since, else a sum over the whole clay.
    bool clayAsLastStepLeftIt() const; // no edit, undo or other scene changed it since
    double massBeforeStep() const;
    std::size_t piecesBeforeStep() const;
    /// Whether the step left every cell >= iso as it was, given the leaf blocks it changed.
    static bool sameCellsAtIso(const openvdb::FloatTree& before, const openvdb::FloatTree& after,
                               const std::vector<openvdb::CoordBBox>& changed, double iso);
    /// The clay's mass after a step: `before` plus the change of the blocks it changed (when
    /// every layer reports its changes), else a sum over the whole clay. Kept for the next step.
    double massAfterStep(const Motion& motion, const std::vector<openvdb::CoordBBox>& changed, bool unreported,
                         double before);
    void runLayers(const std::vector<MovingToolField>& moving, const std::vector<const PlacedTool*>& placed,
                   const std::vector<bool>& isStatic, bool wholeClay, StepStats& stats);
    /// Whether the layers after `layer` changed cells since it last ran in this sub-step.
    bool changedSinceItRan(const Layer& layer) const;
    void runLayer(Layer& layer, const std::vector<MovingToolField>& moving, bool wholeClay,
                  const std::vector<openvdb::Coord>* toolBlocksChanged, StepStats& stats);
    /// Adds the cells a layer changed to the log the others read and to the step's blocks.
    void noteChanged(std::vector<openvdb::Coord>::const_iterator begin, std::vector<openvdb::Coord>::const_iterator end);
    void noteStepBlocks(std::vector<openvdb::Coord>::const_iterator begin,
                        std::vector<openvdb::Coord>::const_iterator end);
    /// The longest record of changed cells the scene keeps: beyond 16 cells a leaf of the clay,
    /// the layers that look near changes look at the whole clay instead.
    std::size_t changeLogLimit() const;
    bool logsChanges() const; ///< some enabled layer looks near the changes
    void keepUnseenChanges();
    void forgetChanges();
    /// Enters the step into the clay's history: the regions `changed` as `before` held them,
    /// and the tools' poses on either side.
    void recordStep(const openvdb::FloatGrid& before, const std::vector<openvdb::CoordBBox>& changed,
                    Placements from, Placements to);
    /// Puts tools at the given world poses (an undone or redone step); removed tools are skipped.
    void placeTools(const Placements& poses);
    ToolSlot& slot(ToolId id);
    const ToolSlot& slot(ToolId id) const;
    /// Throws StateError while a step runs (a layer called back into its scene): `what` names the call.
    void requireNotStepping(const char* what) const;
    class StepGuard;

    Clay& mClay;
    std::vector<std::unique_ptr<ToolSlot>> mTools; // index = ToolId; removed tools leave null
    openvdb::BoolGrid::Ptr mFixed;
    bool mAnyFixed = false; // mFixed holds a cell (asked by every layer of every step)
    std::vector<std::pair<std::unique_ptr<Layer>, bool>> mLayers; // layer, enabled
    std::unique_ptr<detail::ToolRoom> mRoom; // the tools' densities and directions, as the layers read them
    bool mCountComponents = true;
    std::vector<openvdb::Coord> mChanges;              // cells the layers changed, oldest first
    // The blocks the moving tools covered when the layers last ran (unknown: nullopt).
    std::optional<std::vector<openvdb::Coord>> mToolBlocksBefore;
    std::map<const Layer*, std::size_t> mLayerSeen;    // per layer: how much of mChanges it has seen
    std::optional<std::uint64_t> mSeenEditRevision; // the clay's edit revision after the last step
    struct KnownMass {
        std::uint64_t editRevision, deformRevision;
        double mass;
        std::optional<std::size_t> pieces; // when counted
    };
    std::optional<KnownMass> mKnownMass; // the mass (and pieces) after the last step, and the clay's revisions then
    // The last step's snapshot brought up to the clay it left, and the clay's revisions then:
    // the next step's snapshot while nothing else changed the clay (copied block by block as a
    // step changes them, instead of the whole tree each step).
    openvdb::FloatGrid::Ptr mKeptSnapshot;
    std::pair<std::uint64_t, std::uint64_t> mKeptRevisions{0, 0};
    bool mUndoable = true;
    bool mStepping = false; // a step's layers run: the pipeline, tools and fixed cells hold still
    // Origins of the leaf blocks holding the cells the layers reported changed in this call,
    // oldest first, repeats possible: what an undoable step saves, in the time of what changed.
    std::vector<openvdb::Coord> mStepBlocks;
    // The steps in the clay's history reach the scene through this while it lives: the clay
    // may outlive the scene, and its undo then restores the clay alone.
    std::shared_ptr<Scene*> mSelf;
};

} // namespace vdbclay
