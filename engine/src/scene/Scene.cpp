#include "vdbclay/scene/Scene.h"

#include "vdbclay/core/Blocks.h"
#include "vdbclay/core/Errors.h"
#include "vdbclay/core/MemoryBudget.h"
#include "vdbclay/core/Topology.h"

#include "tools/ClayUnderTool.h"
#include "tools/ToolRoom.h"
#include "core/Validate.h"

#include <openvdb/math/Quat.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>
#include <numeric>
#include <optional>
#include <utility>

namespace vdbclay {

using openvdb::Coord;
using openvdb::Vec3d;

struct Scene::ToolSlot {
    Tool tool;
    Pose pose;  // as the caller gave it (world units)
    Pose index; // the same in index space (toIndexPose): every computation of the scene uses it
    bool isStatic;
    std::optional<PlacedTool> placed; // the tool at `index`, kept while it does not move
};

namespace {

constexpr double kMaxStepVoxels = 0.5; // a longer motion is cut into sub-steps

Pose interpolate(const Pose& a, const Pose& b, double t)
{
    Pose p;
    p.translation = a.translation + t * (b.translation - a.translation);
    p.rotation = openvdb::math::slerp(a.rotation, b.rotation, t);
    return p;
}

// Poses here are in index space (toIndexPose): local and clay positions in voxels.
Vec3d apply(const Pose& p, const Vec3d& local) { return p.rotation * local + p.translation; }
Vec3d applyInverse(const Pose& p, const Vec3d& clay) { return p.rotation.transpose() * (clay - p.translation); }

/// The largest distance, in voxels, that a corner of the tool's box travels from a to b.
double travelVoxels(const Tool& tool, const Pose& a, const Pose& b)
{
    const openvdb::CoordBBox box = tool.localBounds();
    if (box.empty()) return 0.0;
    double longest = 0.0;
    for (int corner = 0; corner < 8; ++corner) {
        const Vec3d local(corner & 1 ? box.max().x() : box.min().x(), corner & 2 ? box.max().y() : box.min().y(),
                          corner & 4 ? box.max().z() : box.min().z());
        longest = std::max(longest, (apply(b, local) - apply(a, local)).length());
    }
    return longest;
}

/// The times in [0, 1] during which the tool, moving from a to b, may reach the clay's box: its
/// frame origin, moving linearly, within the farthest corner of its box (plus two voxels) of
/// the box, whatever its rotation. Empty when it stays away the whole motion.
std::optional<std::pair<double, double>> timesNear(const Tool& tool, const Pose& a, const Pose& b,
                                                   const openvdb::CoordBBox& clay)
{
    const openvdb::CoordBBox box = tool.localBounds();
    double reach = 0.0;
    for (int corner = 0; corner < 8; ++corner)
        reach = std::max(reach, Vec3d(corner & 1 ? box.max().x() : box.min().x(), corner & 2 ? box.max().y() : box.min().y(),
                                      corner & 4 ? box.max().z() : box.min().z())
                                    .length());
    reach += 2.0;
    double t0 = 0.0, t1 = 1.0; // the segment clipped to the box grown by reach, axis by axis
    for (int axis = 0; axis < 3; ++axis) {
        const double lo = clay.min()[axis] - reach, hi = clay.max()[axis] + reach;
        const double p = a.translation[axis], d = b.translation[axis] - p;
        if (d == 0.0) {
            if (p < lo || p > hi) return std::nullopt;
            continue;
        }
        const double u = (lo - p) / d, v = (hi - p) / d;
        t0 = std::max(t0, std::min(u, v));
        t1 = std::min(t1, std::max(u, v));
    }
    if (t0 > t1) return std::nullopt;
    return std::make_pair(t0, t1);
}

bool touchesClay(const PlacedTool& placed, const openvdb::FloatGrid& clay)
{
    return detail::findClayCellUnderTool(placed.density->tree(), clay.tree(),
                                         [](const openvdb::Coord&, float) { return true; });
}

/// The first pose between a and b at which the tool touches the clay (§3.1: "the exact time of
/// the collision"), by bisection; b itself when the search cannot do better.
Pose contactPose(const Tool& tool, const Pose& a, const Pose& b, const openvdb::FloatGrid& clay)
{
    double lo = 0.0, hi = 1.0;
    for (int i = 0; i < 8; ++i) {
        const double mid = 0.5 * (lo + hi);
        if (touchesClay(tool.placeInIndexSpace(interpolate(a, b, mid)), clay)) hi = mid;
        else lo = mid;
    }
    return interpolate(a, b, hi);
}

double milliseconds(std::chrono::steady_clock::time_point since)
{
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - since).count();
}

} // namespace

Scene::Scene(Clay& clay) : mClay(clay), mFixed(openvdb::BoolGrid::create(false)), mSelf(std::make_shared<Scene*>(this))
{
    for (const std::string& name : builtinLayerNames()) mLayers.emplace_back(createBuiltinLayer(name), true);
}

double StepStats::counter(const std::string& name) const
{
    double total = 0.0;
    for (const LayerStepStats& l : layers)
        for (const LayerReport::Counter& c : l.report.counters())
            if (c.name == name) total = c.summed ? total + c.value : c.value;
    return total;
}

const LayerStepStats* StepStats::layer(const std::string& name) const
{
    for (const LayerStepStats& l : layers)
        if (l.name == name) return &l;
    return nullptr;
}

Scene::~Scene() = default;

void Scene::requireNotStepping(const char* what) const
{
    if (mStepping)
        throw StateError(std::string("cannot ") + what + " during a step of this scene (a layer called it): a layer "
                         + "may read the clay it is given; step, move tools, change the pipeline or the tools "
                         + "between steps");
}

/// Marks the scene as stepping and its clay as deformed for the lifetime of one step.
class Scene::StepGuard {
public:
    explicit StepGuard(Scene& scene) : mScene(scene)
    {
        mScene.requireNotStepping("step");
        mScene.mClay.requireIdle("step a scene");
        mScene.mStepping = mScene.mClay.mDeforming = true;
    }
    ~StepGuard() { mScene.mStepping = mScene.mClay.mDeforming = false; }
    StepGuard(const StepGuard&) = delete;
    StepGuard& operator=(const StepGuard&) = delete;

private:
    Scene& mScene;
};

Scene::ToolSlot& Scene::slot(ToolId id)
{
    if (id >= mTools.size() || !mTools[id]) throw InvalidArgument("unknown tool id " + std::to_string(id));
    return *mTools[id];
}
const Scene::ToolSlot& Scene::slot(ToolId id) const { return const_cast<Scene*>(this)->slot(id); }

ToolId Scene::addTool(const Tool& tool, const Pose& pose, bool isStatic)
{
    requireNotStepping("add a tool");
    if (std::abs(tool.voxelSize() - mClay.voxelSize()) > 1e-12 * mClay.voxelSize())
        throw InvalidArgument("the tool was made at voxel size " + std::to_string(tool.voxelSize())
                              + " but the clay's is " + std::to_string(mClay.voxelSize())
                              + ": make the tool with the clay's voxel size");
    const Pose index = toIndexPose(pose, mClay.frame()); // validates the pose before the scene changes
    PlacedTool placed = tool.placeInIndexSpace(index);
    mTools.push_back(std::make_unique<ToolSlot>(ToolSlot{tool, pose, index, isStatic, std::move(placed)}));
    if (isStatic) mRoom.reset(); // the supports changed
    return mTools.size() - 1;
}

void Scene::removeTool(ToolId id)
{
    requireNotStepping("remove a tool");
    if (slot(id).isStatic) mRoom.reset(); // the supports changed
    mTools[id].reset();
}

std::size_t Scene::toolCount() const
{
    return std::count_if(mTools.begin(), mTools.end(), [](const auto& t) { return bool(t); });
}

const Pose& Scene::pose(ToolId id) const { return slot(id).pose; }

void Scene::fixBox(const Vec3d& minCorner, const Vec3d& maxCorner)
{
    requireNotStepping("fix cells");
    detail::requireFinite(minCorner, "min_corner");
    detail::requireFinite(maxCorner, "max_corner");
    detail::requireOrdered(minCorner, maxCorner, "min_corner", "max_corner");
    const VoxelFrame& frame = mClay.frame();
    detail::requireIndexRange(minCorner, frame, "min_corner");
    detail::requireIndexRange(maxCorner, frame, "max_corner");
    const openvdb::Vec3d low = frame.index(minCorner), high = frame.index(maxCorner);
    const Coord lo(int(std::ceil(low[0])), int(std::ceil(low[1])), int(std::ceil(low[2])));
    const Coord hi(int(std::floor(high[0])), int(std::floor(high[1])), int(std::floor(high[2])));
    const openvdb::CoordBBox box(lo, hi);
    if (box.empty()) return;
    // fill() makes tiles inside the box and leaves (about 200 bytes each) only on its faces.
    double blocks = 1.0, inner = 1.0;
    for (int a = 0; a < 3; ++a) {
        const double span = std::floor(double(hi[a]) / 8.0) - std::floor(double(lo[a]) / 8.0) + 1.0;
        blocks *= span;
        inner *= std::max(0.0, span - 2.0);
    }
    requireMemory(mClay.memoryBytes() + mFixed->memUsage(), (blocks - inner) * 200.0, "fixing this box of cells");
    mFixed->tree().fill(box, true, true);
    mAnyFixed = true;
}

void Scene::clearFixed()
{
    requireNotStepping("clear the fixed cells");
    mFixed = openvdb::BoolGrid::create(false);
    mAnyFixed = false;
}

// --- The pipeline ---------------------------------------------------------------------

Layer& Scene::layer(std::size_t index)
{
    if (index >= mLayers.size())
        throw InvalidArgument("no layer at index " + std::to_string(index) + " (the scene has "
                              + std::to_string(mLayers.size()) + ")");
    return *mLayers[index].first;
}

std::size_t Scene::layerIndex(const std::string& name) const
{
    for (std::size_t i = 0; i < mLayers.size(); ++i)
        if (mLayers[i].first->name() == name) return i;
    throw InvalidArgument("no layer named \"" + name + "\"");
}

std::vector<std::string> Scene::layerNames() const
{
    std::vector<std::string> names;
    for (const auto& l : mLayers) names.push_back(l.first->name());
    return names;
}

bool Scene::layerEnabled(std::size_t index) const
{
    const_cast<Scene*>(this)->layer(index);
    return mLayers[index].second;
}

void Scene::setLayerEnabled(std::size_t index, bool enabled)
{
    requireNotStepping("enable or disable a layer");
    layer(index);
    mLayers[index].second = enabled;
}

void Scene::moveLayer(std::size_t from, std::size_t to)
{
    requireNotStepping("move a layer");
    layer(from);
    layer(to);
    auto item = std::move(mLayers[from]);
    mLayers.erase(mLayers.begin() + from);
    mLayers.insert(mLayers.begin() + to, std::move(item));
}

void Scene::addLayer(std::unique_ptr<Layer> layer, std::size_t index)
{
    requireNotStepping("add a layer");
    if (!layer) throw InvalidArgument("the layer is null");
    const std::string name = layer->name();
    if (name.empty()) throw InvalidArgument("a layer needs a name (Layer::name() gave an empty one)");
    for (const auto& l : mLayers)
        if (l.first->name() == name)
            throw InvalidArgument("the pipeline has a layer named \"" + name + "\" already: give the new one another name");
    if (index == std::size_t(-1) || index > mLayers.size()) index = mLayers.size();
    forgetChanges(); // a new layer may reuse a removed one's address
    mLayers.insert(mLayers.begin() + index, {std::move(layer), true});
}

void Scene::addLayer(const std::string& builtinName, std::size_t index)
{
    addLayer(createBuiltinLayer(builtinName), index);
}

void Scene::loadLayer(const std::string& path, std::size_t index) { addLayer(loadLayerPlugin(path), index); }

void Scene::removeLayer(std::size_t index)
{
    requireNotStepping("remove a layer");
    layer(index);
    forgetChanges();
    mLayers.erase(mLayers.begin() + index);
}

// --- Stepping ---------------------------------------------------------------------

StepStats Scene::step() { return moveTools({}); }

StepStats Scene::moveTool(ToolId id, const Pose& pose) { return moveTools({{id, pose}}); }

StepStats Scene::moveTools(const std::vector<std::pair<ToolId, Pose>>& targets)
{
    const StepGuard stepping(*this); // a layer calling back into the scene or the clay gets a StateError
    // Everything is checked before the clay changes. The caller's poses enter index space here,
    // once; from here on all pose and displacement arithmetic is in voxels.
    std::vector<Pose> targetPoses;
    std::vector<ToolId> ids;
    for (const auto& [id, pose] : targets) {
        if (slot(id).isStatic) throw InvalidArgument("tool " + std::to_string(id) + " is static: it cannot move");
        // A tool has one pose a step; its placement would also be replaced under the first move.
        if (std::find(ids.begin(), ids.end(), id) != ids.end())
            throw InvalidArgument("tool " + std::to_string(id) + " is named twice in one call: give each tool once");
        ids.push_back(id);
        targetPoses.push_back(toIndexPose(pose, mClay.frame()));
    }
    const Motion motion = startMotion(targets, std::move(targetPoses));
    StepStats stats;
    stats.massBefore = massBeforeStep();
    const std::size_t componentsBefore = mCountComponents ? piecesBeforeStep() : 0;
    const bool unreported = unreportedChanges();
    mStepBlocks.clear();
    try {
        // Layers that work near the cells changed this step must see the whole clay when it
        // changed elsewhere since the last step, or when a layer does not report its changes.
        const bool editedElsewhere = !mSeenEditRevision || *mSeenEditRevision != mClay.mEditRevision;
        const double count = substepCount(motion);
        for (double step = 0.0; step < count;) {
            step = nextSubstep(motion, step, count);
            const std::vector<MovingToolField> moving = advanceTools(motion, step == count ? 1.0 : step / count, stats);
            std::vector<const PlacedTool*> placed;
            std::vector<bool> isStatic;
            placeAllTools(placed, isStatic);
            runLayers(moving, placed, isStatic, unreported || (editedElsewhere && stats.substeps == 0), stats);
            ++stats.substeps;
        }
    } catch (...) {
        rollBack(motion);
        throw;
    }
    const std::vector<openvdb::CoordBBox> changed = stepRegions(motion, unreported);
    finishStep(motion, changed);
    stats.massAfter = massAfterStep(motion, changed, unreported, stats.massBefore);
    if (mCountComponents) {
        const bool sameCells = !unreported && sameCellsAtIso(motion.snapshot->tree(), mClay.mGrid->tree(), changed, mClay.iso());
        stats.components = sameCells ? componentsBefore : countComponents(*mClay.mGrid, mClay.iso());
        mKnownMass->pieces = stats.components;
        if (stats.components > componentsBefore) stats.splits = stats.components - componentsBefore;
        else stats.fusions = componentsBefore - stats.components;
    }
    keepSnapshot(motion, changed, unreported);
    return stats;
}

Scene::Motion Scene::startMotion(const Placements& targets, std::vector<Pose> targetPoses)
{
    Motion m;
    m.targets = targets;
    m.targetPoses = std::move(targetPoses);
    m.snapshot = takeSnapshot();
    for (const auto& [id, pose] : targets) {
        m.startPoses.push_back(slot(id).index);
        m.startWorldPoses.push_back(slot(id).pose);
        m.startPlaced.push_back(slot(id).placed);
    }
    return m;
}

openvdb::FloatGrid::Ptr Scene::takeSnapshot()
{
    // The snapshot puts the clay back after a failed step: the last step's, when it is still
    // the clay's state, or a copy of the whole tree. A failed step's clay becomes its snapshot,
    // so the kept one is taken, not shared.
    openvdb::FloatGrid::Ptr kept = std::move(mKeptSnapshot);
    mKeptSnapshot.reset();
    if (kept && mKeptRevisions == std::make_pair(mClay.mEditRevision, mClay.mDeformRevision)) return kept;
    kept.reset();
    requireMemory(mClay.memoryBytes() + mClay.mHistory.memoryBytes(), double(mClay.memoryBytes()),
                  "this step's snapshot of the clay");
    return mClay.mGrid->deepCopy();
}

namespace {

/// Gives `copy` the clay's values and active states in the given leaf blocks: a leaf's buffer
/// and mask, or the tile or background value the clay holds there.
void copyBlocks(openvdb::FloatTree& copy, const openvdb::FloatTree& clay, const std::vector<openvdb::CoordBBox>& blocks)
{
    using Leaf = openvdb::FloatTree::LeafNodeType;
    std::vector<std::pair<const Leaf*, Leaf*>> leaves; // made serially, filled in parallel
    leaves.reserve(blocks.size());
    for (const openvdb::CoordBBox& block : blocks) {
        const Coord origin = block.min();
        if (const Leaf* from = clay.probeConstLeaf(origin)) {
            leaves.emplace_back(from, copy.touchLeaf(origin));
            continue;
        }
        float value = 0.0f, held = 0.0f;
        const bool on = clay.probeValue(origin, value);
        if (!copy.probeConstLeaf(origin) && copy.probeValue(origin, held) == on && held == value) continue;
        copy.addTile(1, origin, value, on); // replaces the copy's leaf (level 1: one leaf block)
    }
    tbb::parallel_for(std::size_t(0), leaves.size(), [&](std::size_t i) {
        const auto& [from, to] = leaves[i];
        std::copy_n(from->buffer().data(), Leaf::SIZE, to->buffer().data());
        to->setValueMask(from->getValueMask());
    });
}

} // namespace

void Scene::keepSnapshot(const Motion& m, const std::vector<openvdb::CoordBBox>& changed, bool unreported)
{
    // Brought up to the clay in the leaf blocks the step changed, the step's snapshot is the
    // next one's. Without the layers' blocks (one does not report its changes) it is dropped,
    // and so it is when copying fails: the step is done, the next one copies the whole tree.
    mKeptSnapshot.reset();
    if (unreported) return;
    try {
        copyBlocks(m.snapshot->tree(), mClay.mGrid->tree(), changed);
    } catch (...) {
        return;
    }
    mKeptSnapshot = m.snapshot;
    mKeptRevisions = {mClay.mEditRevision, mClay.mDeformRevision};
}

bool Scene::unreportedChanges() const
{
    return std::any_of(mLayers.begin(), mLayers.end(),
                       [](const auto& l) { return l.second && !l.first->traits().reportsEveryChange; });
}

double Scene::substepCount(const Motion& m)
{
    double travel = 0.0;
    for (std::size_t t = 0; t < m.targets.size(); ++t)
        travel = std::max(travel, travelVoxels(slot(m.targets[t].first).tool, m.startPoses[t], m.targetPoses[t]));
    return std::max(1.0, std::ceil(travel / kMaxStepVoxels));
}

double Scene::nextSubstep(const Motion& m, double step, double count)
{
    // Short steps only while some tool is near the clay (as it is now: the clay a tool pushes
    // moves with it); through empty space a tool jumps, since it cannot touch clay there.
    if (count <= step + 1.0) return count; // the last sub-step: nothing to skip (and no pass over the tree)
    openvdb::CoordBBox clay;
    if (!mClay.mGrid->tree().evalActiveVoxelBoundingBox(clay)) return count;
    double next = count;
    for (std::size_t t = 0; t < m.targets.size(); ++t) {
        const auto span = timesNear(slot(m.targets[t].first).tool, m.startPoses[t], m.targetPoses[t], clay);
        if (!span) continue;
        const double first = std::floor(span->first * count), last = std::ceil(span->second * count);
        if (first <= step + 1.0 && last > step) return step + 1.0;
        if (first > step) next = std::min(next, first);
    }
    return next;
}

std::vector<MovingToolField> Scene::advanceTools(const Motion& m, double time, StepStats& stats)
{
    const openvdb::FloatGrid& grid = *mClay.mGrid;
    std::vector<MovingToolField> moving;
    for (std::size_t t = 0; t < m.targets.size(); ++t) {
        ToolSlot& ts = slot(m.targets[t].first);
        const Pose from = ts.index;
        const Pose to = time == 1.0 ? m.targetPoses[t] : interpolate(m.startPoses[t], m.targetPoses[t], time);
        PlacedTool now = ts.tool.placeInIndexSpace(to);
        std::optional<Pose> contact;
        if (ts.placed && touchesClay(*ts.placed, grid)) contact = from;
        else if (touchesClay(now, grid)) contact = contactPose(ts.tool, from, to, grid);
        ts.index = to;
        ts.placed = std::move(now);
        if (!contact) continue;
        stats.contact = true;
        const Pose c = *contact;
        // Layer 1 asks each clay cell's displacement. Without a rotation the two matrix
        // products are skipped: multiplying by the identity changes no bit of the result.
        const bool turns = !(c.rotation == openvdb::Mat3d::identity() && to.rotation == openvdb::Mat3d::identity());
        MovingToolField field;
        field.density = ts.placed->density.get();
        field.displacement = [c, to, turns](const Vec3d& index) {
            if (!turns) return ((index - c.translation) + to.translation) - index;
            return apply(to, applyInverse(c, index)) - index;
        };
        if (!turns) field.translation = MovingToolField::Translation{c.translation, to.translation};
        field.id = m.targets[t].first;
        moving.push_back(std::move(field));
    }
    return moving;
}

void Scene::placeAllTools(std::vector<const PlacedTool*>& placed, std::vector<bool>& isStatic)
{
    for (auto& ts : mTools) {
        if (!ts) continue;
        if (!ts->placed) ts->placed = ts->tool.placeInIndexSpace(ts->index);
        placed.push_back(&*ts->placed);
        isStatic.push_back(ts->isStatic);
    }
}

void Scene::rollBack(const Motion& m)
{
    mStepBlocks = {};
    mClay.mGrid = m.snapshot;
    forgetChanges();
    for (std::size_t t = 0; t < m.targets.size(); ++t) {
        ToolSlot& ts = slot(m.targets[t].first);
        ts.pose = m.startWorldPoses[t];
        ts.index = m.startPoses[t];
        // Placed as before, the tool touches the clay from its start as the step before left
        // it: the next step then moves the clay as if this one had not been tried.
        ts.placed = m.startPlaced[t];
    }
}

std::vector<openvdb::CoordBBox> Scene::stepRegions(const Motion& m, bool unreported)
{
    // When every layer reports the cells it changes (the built-in ones do), the step's undo
    // entry, the change watchers (meshers, views) and the mass get the leaf blocks holding those
    // cells, at a cost that follows the step (the locality scene's large block is 512 x 512 x
    // 256). A layer that does not report may change any cell: then the whole trees are compared.
    std::vector<openvdb::CoordBBox> changed;
    if (unreported) {
        if (mClay.watched() || mUndoable) changed = differingRegions(m.snapshot->tree(), mClay.mGrid->tree());
    } else {
        std::sort(mStepBlocks.begin(), mStepBlocks.end());
        mStepBlocks.erase(std::unique(mStepBlocks.begin(), mStepBlocks.end()), mStepBlocks.end());
        for (const Coord& origin : mStepBlocks)
            changed.push_back(openvdb::CoordBBox::createCube(origin, kBlockDim));
    }
    mStepBlocks = {};
    return changed;
}

namespace {

/// The sum of the active densities of the leaf block at `origin` (a leaf's, or its tile's).
double blockDensitySum(const openvdb::FloatTree& tree, const Coord& origin)
{
    if (const auto* leaf = tree.probeConstLeaf(origin)) {
        const float* v = leaf->buffer().data();
        const auto& mask = leaf->getValueMask();
        double s = 0.0;
        if (mask.isOn()) { // a full leaf (most of a deformed clay's): no test per cell, the same sum
            for (openvdb::Index j = 0; j < openvdb::Index(kBlockCells); ++j) s += double(v[j]);
            return s;
        }
        for (openvdb::Index j = 0; j < openvdb::Index(kBlockCells); ++j)
            s += mask.isOn(j) ? double(v[j]) : 0.0;
        return s;
    }
    float value = 0.0f;
    return tree.probeValue(origin, value) ? double(value) * double(kBlockCells) : 0.0;
}

} // namespace

bool Scene::clayAsLastStepLeftIt() const
{
    return mKnownMass && mKnownMass->editRevision == mClay.mEditRevision
           && mKnownMass->deformRevision == mClay.mDeformRevision;
}

double Scene::massBeforeStep() const
{
    return clayAsLastStepLeftIt() ? mKnownMass->mass : mClay.mass();
}

namespace {

/// The cells of a leaf block that are active and >= iso (a leaf's, or its tile's: all or none).
openvdb::util::NodeMask<3> cellsAtIso(const openvdb::FloatTree& tree, const Coord& origin, float iso)
{
    openvdb::util::NodeMask<3> cells;
    if (const auto* leaf = tree.probeConstLeaf(origin)) {
        const float* v = leaf->buffer().data();
        for (openvdb::Index i = 0; i < kBlockCells; ++i)
            if (v[i] >= iso) cells.setOn(i);
        cells &= leaf->getValueMask();
        return cells;
    }
    float value = 0.0f;
    if (tree.probeValue(origin, value) && value >= iso) cells.setOn();
    return cells;
}

} // namespace

bool Scene::sameCellsAtIso(const openvdb::FloatTree& before, const openvdb::FloatTree& after,
                           const std::vector<openvdb::CoordBBox>& changed, double iso)
{
    // Pieces are made of the cells >= iso: where none of them came or went, the count stands.
    return std::all_of(changed.begin(), changed.end(), [&](const openvdb::CoordBBox& block) {
        return cellsAtIso(before, block.min(), float(iso)) == cellsAtIso(after, block.min(), float(iso));
    });
}

std::size_t Scene::piecesBeforeStep() const
{
    return clayAsLastStepLeftIt() && mKnownMass->pieces ? *mKnownMass->pieces
                                                        : countComponents(*mClay.mGrid, mClay.iso());
}

double Scene::massAfterStep(const Motion& m, const std::vector<openvdb::CoordBBox>& changed, bool unreported,
                            double before)
{
    ++mClay.mDeformRevision;
    double after;
    if (unreported) {
        after = mClay.mass();
    } else {
        // Per block in parallel, added in block order: the same figure with any thread count.
        std::vector<double> change(changed.size(), 0.0);
        tbb::parallel_for(tbb::blocked_range<std::size_t>(0, changed.size()), [&](const auto& range) {
            for (std::size_t i = range.begin(); i != range.end(); ++i)
                change[i] = blockDensitySum(mClay.mGrid->tree(), changed[i].min())
                            - blockDensitySum(m.snapshot->tree(), changed[i].min());
        });
        const double h = mClay.voxelSize();
        after = before + std::accumulate(change.begin(), change.end(), 0.0) * h * h * h;
    }
    mKnownMass = KnownMass{mClay.mEditRevision, mClay.mDeformRevision, after, std::nullopt};
    return after;
}

void Scene::finishStep(const Motion& m, const std::vector<openvdb::CoordBBox>& changed)
{
    Placements from, to;
    for (std::size_t t = 0; t < m.targets.size(); ++t) {
        from.emplace_back(m.targets[t].first, m.startWorldPoses[t]);
        to.push_back(m.targets[t]);
        slot(m.targets[t].first).pose = m.targets[t].second;
    }
    if (mUndoable) recordStep(*m.snapshot, changed, std::move(from), std::move(to));
    else mClay.mHistory.clear(); // the step changed the clay outside the history
    mSeenEditRevision = mClay.mEditRevision;
    if (mClay.watched()) mClay.noteChanged(changed);
}

void Scene::runLayers(const std::vector<MovingToolField>& moving, const std::vector<const PlacedTool*>& placed,
                      const std::vector<bool>& isStatic, bool wholeClay, StepStats& stats)
{
    // The tools' room (ToolRoom.h): the supports' part is kept from step to step.
    std::vector<const PlacedTool*> supports, movable;
    for (std::size_t t = 0; t < placed.size(); ++t) (isStatic[t] ? supports : movable).push_back(placed[t]);
    if (!mRoom) mRoom = std::make_unique<detail::ToolRoom>();
    if (mRoom->setSupports(supports)) mToolBlocksBefore.reset();
    const detail::ToolRoom::Overlay overlay(*mRoom, movable);
    // Where the room may differ from the last run: where the moving tools were and are.
    std::vector<Coord> toolBlocks = overlay.blocks();
    std::optional<std::vector<Coord>> toolChanged;
    if (mToolBlocksBefore) {
        toolChanged = toolBlocks;
        toolChanged->insert(toolChanged->end(), mToolBlocksBefore->begin(), mToolBlocksBefore->end());
        std::sort(toolChanged->begin(), toolChanged->end());
        toolChanged->erase(std::unique(toolChanged->begin(), toolChanged->end()), toolChanged->end());
    }
    mToolBlocksBefore = std::move(toolBlocks);
    const std::vector<Coord>* toolBlocksChanged = toolChanged ? &*toolChanged : nullptr;
    for (auto& [layer, enabled] : mLayers)
        if (enabled) runLayer(*layer, moving, wholeClay, toolBlocksChanged, stats);
    for (auto& [layer, enabled] : mLayers)
        if (enabled && layer->traits().settlesLaterChanges && changedSinceItRan(*layer))
            runLayer(*layer, moving, wholeClay, toolBlocksChanged, stats);
    keepUnseenChanges();
}

bool Scene::changedSinceItRan(const Layer& layer) const
{
    // Without a record of what it has seen (dropped as too long, or the layer does not look near
    // changes) any later layer may have changed something.
    const auto seen = mLayerSeen.find(&layer);
    return seen == mLayerSeen.end() || seen->second < mChanges.size();
}

void Scene::runLayer(Layer& layer, const std::vector<MovingToolField>& moving, bool wholeClay,
                     const std::vector<Coord>* toolBlocksChanged, StepStats& stats)
{
    // A layer that looks near the changes is told the cells the other layers changed since it
    // last ran (this step's before it, and the previous step's after it), so that it also sees
    // what, say, surface tension over-filled at the end of the previous step. Without that
    // record (new, re-enabled, or the record dropped as too long) it sees the whole clay.
    const bool looks = layer.traits().looksNearChanges;
    const auto seen = mLayerSeen.find(&layer);
    const bool known = seen != mLayerSeen.end();
    std::vector<Coord> changed;
    if (looks && known) changed.assign(mChanges.begin() + std::ptrdiff_t(seen->second), mChanges.end());
    const std::size_t given = changed.size();
    LayerReport report;
    LayerContext context{*mClay.mGrid,
                         mClay.voxelSize(),
                         mClay.iso(),
                         moving,
                         mRoom->density(),
                         mRoom->directions(),
                         mRoom->supportDensity(),
                         mAnyFixed ? mFixed.get() : nullptr,
                         changed,
                         given,
                         report,
                         wholeClay || (looks && !known),
                         toolBlocksChanged,
                         {},
                         nullptr};
    // The test the record below applies once the layer has run, asked by the layer before it
    // lists its cells; it then lists the blocks holding them, and the record is dropped alike.
    std::vector<Coord> changedBlocks;
    context.tooManyCellsToList = [&](std::size_t cells) {
        return !logsChanges() || mChanges.size() + (changed.size() - given) + cells > changeLogLimit();
    };
    context.changedBlocks = &changedBlocks;
    const auto start = std::chrono::steady_clock::now();
    layer.apply(context);
    const double ms = milliseconds(start);
    const std::string name = layer.name();
    auto entry = std::find_if(stats.layers.begin(), stats.layers.end(), [&](const auto& l) { return l.name == name; });
    if (entry == stats.layers.end()) entry = stats.layers.insert(stats.layers.end(), LayerStepStats{name, 0.0, {}});
    entry->milliseconds += ms;
    for (const LayerReport::Counter& counter : report.counters()) entry->report.merge(counter);
    if (!changedBlocks.empty()) {
        if (logsChanges()) forgetChanges();
        noteStepBlocks(changedBlocks.begin(), changedBlocks.end());
        return;
    }
    // A record longer than the clay is worth is dropped (the layers that look near changes see
    // the whole clay instead) before it is copied: a layer that does not ask may list millions
    // of cells a step (layer 1 asks, and lists its blocks then).
    if (logsChanges() && mChanges.size() + (changed.size() - given) > changeLogLimit()) {
        forgetChanges();
        noteStepBlocks(changed.begin() + std::ptrdiff_t(given), changed.end());
        return;
    }
    noteChanged(changed.begin() + std::ptrdiff_t(given), changed.end());
    if (looks) mLayerSeen[&layer] = mChanges.size();
}

void Scene::noteChanged(std::vector<Coord>::const_iterator begin, std::vector<Coord>::const_iterator end)
{
    if (logsChanges()) mChanges.insert(mChanges.end(), begin, end);
    noteStepBlocks(begin, end);
}

std::size_t Scene::changeLogLimit() const
{
    return 16 * std::size_t(mClay.mGrid->tree().leafCount()) + 4096;
}

bool Scene::logsChanges() const
{
    return std::any_of(mLayers.begin(), mLayers.end(),
                       [](const auto& l) { return l.second && l.first->traits().looksNearChanges; });
}

void Scene::noteStepBlocks(std::vector<Coord>::const_iterator begin, std::vector<Coord>::const_iterator end)
{
    // Always kept: the step's mass is measured over these blocks.
    for (auto c = begin; c != end; ++c) {
        const Coord origin = blockOrigin(*c);
        if (mStepBlocks.empty() || mStepBlocks.back() != origin) mStepBlocks.push_back(origin);
    }
}

void Scene::keepUnseenChanges()
{
    // Keep only what some enabled layer that looks near the changes has not seen yet.
    std::map<const Layer*, std::size_t> kept;
    std::size_t oldest = mChanges.size();
    for (auto& [layer, enabled] : mLayers) {
        const auto seen = mLayerSeen.find(layer.get());
        if (!enabled || seen == mLayerSeen.end()) continue;
        kept.insert(*seen);
        oldest = std::min(oldest, seen->second);
    }
    mChanges.erase(mChanges.begin(), mChanges.begin() + std::ptrdiff_t(oldest));
    for (auto& entry : kept) entry.second -= oldest;
    mLayerSeen = std::move(kept);
}

void Scene::forgetChanges()
{
    mChanges.clear();
    mLayerSeen.clear();
    mToolBlocksBefore.reset();
}

void Scene::recordStep(const openvdb::FloatGrid& before, const std::vector<openvdb::CoordBBox>& changed,
                       Placements from, Placements to)
{
    // Each box is a leaf block (reported by the layers, or found by differingRegions) or a tile
    // that `before` holds whole (differingRegions), so its content there in `before` is one leaf
    // or one value: what a Region saves.
    std::vector<Region> regions;
    regions.reserve(changed.size());
    for (const openvdb::CoordBBox& box : changed) {
        const int dim = box.dim().x();
        regions.push_back(Region{box.min(), openvdb::Index(dim <= 8 ? 1 : dim <= 128 ? 2 : 3)});
    }
    Delta delta = Delta::capture(before.tree(), regions);
    delta.dropUnchanged(mClay.mGrid->tree()); // a block reported but left as it was
    if (delta.empty() && from.empty()) return;  // nothing to undo
    delta.reserveFor(mClay.mGrid->tree());
    delta.setOnSwap([self = std::weak_ptr<Scene*>(mSelf), from = std::move(from), to = std::move(to)](bool undone) {
        if (const auto scene = self.lock()) (*scene)->placeTools(undone ? from : to);
    });
    mClay.mHistory.push(std::move(delta));
}

void Scene::placeTools(const Placements& poses)
{
    for (const auto& [id, pose] : poses) {
        if (id >= mTools.size() || !mTools[id]) continue; // removed since the step
        ToolSlot& ts = *mTools[id];
        ts.pose = pose;
        ts.index = toIndexPose(pose, mClay.frame());
        ts.placed.reset();
    }
}

} // namespace vdbclay
