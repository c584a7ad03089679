// Layer 1 under pushesStopAtSupports, for a step where some pushes go on (EveryPushStops.h says
// which blocks hold them): the fields asked only at the cells that can move.
//
// A cell whose line of clay reaches a support along every pushed direction has all its pushed
// components set to 0 (SupportLines.h), whatever its pseudo-distances. So only the cells whose
// line goes on along some pushed direction can move. Each of them lies upstream of a cell that
// fails the check (the last cell of its line denser than the border), through cells at or above
// the border: walking back from the failing cells finds them all. Their displacements need the
// k-rule's d1 and d2 at those cells and d12, each the cheapest path of the fields' own rule
// (a step into a cell costs 1 / density; only clay no source holds is entered; d12 is the least
// of the two fields where they meet the other source, BlockSweeps.h's meetSources). Each is
// found by A* towards its goal, with a lower bound that follows from the densest cell of the
// clay: every step costs at least 1 / that density. The searches cost what the few moving cells
// need, where the fields cost the whole clay.
//
// The results are the whole fields' bit for bit. A field's value is the least float sum along
// a path summed from its source on; a search from the far end sums the other way, so it only
// bounds the value, and the value itself comes from a search from the source's cells that lie
// near enough to start a path that cheap. Most cells need neither: bounds of d1, d2 and d12
// often give the tool the whole weight already. When the searches would cost more than a
// budget, or the step is one they do not cover (several tools, a tool that meets no support),
// the caller computes the fields everywhere instead.
#pragma once

#include "core/ClayBlocks.h"
#include "core/TileWalk.h"
#include "layers/large_scale_displacement/Attachments.h"
#include "layers/large_scale_displacement/Propagation.h"
#include "layers/large_scale_displacement/Splat.h"
#include "vdbclay/core/Blocks.h"
#include "vdbclay/tools/MovingTool.h"

#include <openvdb/openvdb.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_reduce.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <map>
#include <optional>
#include <queue>
#include <unordered_map>
#include <vector>

namespace vdbclay::detail::large_scale {

/// The densest cell of the grid, leaves and tiles, active or not: the fields read every value.
inline float densestValue(const openvdb::FloatTree& tree)
{
    std::vector<const openvdb::FloatTree::LeafNodeType*> leaves;
    tree.getNodes(leaves);
    float densest = tbb::parallel_reduce(
        tbb::blocked_range<std::size_t>(0, leaves.size()), 0.0f,
        [&](const auto& range, float most) {
            for (std::size_t i = range.begin(); i != range.end(); ++i) {
                const float* values = leaves[i]->buffer().data();
                for (int k = 0; k < kBlockCells; ++k) most = std::max(most, values[k]);
            }
            return most;
        },
        [](float a, float b) { return std::max(a, b); });
    forEachTile(tree, false, [&](float value, const openvdb::Coord&, int) { densest = std::max(densest, value); });
    return densest;
}

/// The cells the searches step through, as the fields see them.
class PathCells {
public:
    PathCells(ClayBlocks& blocks, Owners& owners, float border, int immobile)
        : mBlocks(blocks), mOwners(owners), mBorder(border), mImmobile(immobile)
    {}

    int owner(CellId c)
    {
        const std::int32_t* attached = mOwners.attachedOf(blockOf(c));
        return attached ? attached[offsetOf(c)] : Attachments::kNone;
    }
    float density(CellId c) const { return mBlocks.density(c); }
    /// Clay no source holds: what a field enters.
    bool open(CellId c) { return density(c) > mBorder && owner(c) == Attachments::kNone; }
    bool immobile(CellId c) { return owner(c) == mImmobile; }
    CellId neighbour(CellId c, int direction) { return mBlocks.neighbour(c, direction); }
    Coord coord(CellId c) const { return mBlocks.coord(c); }
    CellId idOf(const Coord& c) { return mBlocks.idOf(c); }
    ClayBlocks& blocks() { return mBlocks; }
    float border() const { return mBorder; }

private:
    ClayBlocks& mBlocks;
    Owners& mOwners;
    const float mBorder;
    const int mImmobile;
};

/// A* over the clay cells with the fields' step costs, from seeds with given costs to a goal: a
/// cell next to the immobile set or the tool (stepping into it at its step cost, or at none), or
/// a given cell. `cheapestStep` bounds every step's cost from below (1 / the densest cell), so
/// the L1 distance to the goal times it never overestimates what is left: the first path found
/// is the cheapest. The searches spend from a shared budget of cells expanded.
class CheapestPaths {
public:
    CheapestPaths(PathCells& cells, double cheapestStep, const openvdb::CoordBBox& immobileBox, std::size_t budget)
        : mCells(cells), mCheapestStep(cheapestStep), mImmobileBox(immobileBox), mBudget(budget)
    {}

    struct Seed {
        CellId cell;
        float cost;
    };

    /// The cheapest path from the seeds to a cell next to the immobile set, plus the step into
    /// that cell when `enterIt`; kFar where none leads there; nullopt once the budget is spent.
    std::optional<float> toImmobile(const std::vector<Seed>& seeds, bool enterIt)
    {
        return search(
            seeds, [this](CellId n) { return mCells.immobile(n); },
            [this, enterIt](CellId n) { return enterIt ? 1.0f / mCells.density(n) : 0.0f; },
            [this](const Coord& c) { return mCheapestStep * std::max(0.0, double(distanceL1(c, mImmobileBox)) - 1.0); });
    }
    /// The same to a cell next to the tool's (in `toolBox`), the step into it not counted.
    std::optional<float> toTool(const std::vector<Seed>& seeds, const openvdb::CoordBBox& toolBox)
    {
        return search(
            seeds, [this](CellId n) { return mCells.owner(n) == 0; }, [](CellId) { return 0.0f; },
            [this, toolBox](const Coord& c) { return mCheapestStep * std::max(0.0, double(distanceL1(c, toolBox)) - 1.0); });
    }

    /// A float no lower than the cost of a path found summed the other way (`found`), which
    /// differs from the fields' sum by float rounding only: at most one rounding per step.
    float atLeast(float found) const
    {
        const double steps = double(found) / mCheapestStep + 2.0;
        const double bound = double(found) * (1.0 + 1.2e-7 * steps);
        float up = float(bound);
        if (double(up) < bound) up = std::nextafter(up, kFar);
        return up;
    }

    /// The field of a source (`sources`: the supports' cells, or the tool's) at `goal`, summed
    /// as the fields sum it (from the source on), given `atMost`, a cost no path below it exceeds
    /// by more than float rounding (the reverse search's): only the source's cells near enough
    /// to start such a path are its seeds. kFar where none leads there; nullopt once the budget
    /// is spent.
    std::optional<float> fromCellsToCell(const std::vector<Coord>& sources, CellId goal, float atMost)
    {
        // The last step, into the goal, costs what the goal's own density says.
        const openvdb::CoordBBox at(mCells.coord(goal), mCells.coord(goal));
        const double last = 1.0 / double(mCells.density(goal));
        return search(
            seedsNear(sources, at, atMost, last), [goal](CellId n) { return n == goal; },
            [this](CellId n) { return 1.0f / mCells.density(n); },
            [this, at, last](const Coord& c) { return toGoal(double(distanceL1(c, at)), last); });
    }
    /// The immobile set's field where it meets the tool's cells (their step cost added), in the
    /// same way. `toolCells`: the tool's cells that clay or a support touches (the others meet
    /// nothing).
    std::optional<float> fromImmobileToTool(const std::vector<Coord>& immobileCells, const std::vector<Coord>& toolCells,
                                            float atMost)
    {
        openvdb::CoordBBox toolBox;
        for (const Coord& c : toolCells) toolBox.expand(c);
        // The last step, into a tool's cell, costs at least what its densest cell says.
        double last = kFar;
        for (const Coord& c : toolCells) last = std::min(last, 1.0 / double(mCells.density(mCells.idOf(c))));
        // The seeds near the box, then those near one of its cells: a wide tool's box is far
        // closer to the supports than most of its cells.
        std::vector<Seed> seeds = seedsNear(immobileCells, toolBox, atMost, last);
        const double reach = reachOf(atMost, last);
        std::vector<Coord> nearCells; // the tool's cells a seed may reach: those near the supports' box
        for (const Coord& t : toolCells)
            if (double(distanceL1(t, mImmobileBox)) <= reach) nearCells.push_back(t);
        seeds.erase(std::remove_if(seeds.begin(), seeds.end(),
                                   [&](const Seed& s) {
                                       const Coord at = mCells.coord(s.cell);
                                       return std::none_of(nearCells.begin(), nearCells.end(), [&](const Coord& t) {
                                           return double(distanceL1(at, openvdb::CoordBBox(t, t))) <= reach;
                                       });
                                   }),
                    seeds.end());
        return search(
            seeds, [this](CellId n) { return mCells.owner(n) == 0; }, [this](CellId n) { return 1.0f / mCells.density(n); },
            [this, toolBox, last](const Coord& c) { return toGoal(double(distanceL1(c, toolBox)), last); });
    }

    /// A lower bound of every path's cost from `c` to a cell next to the immobile set, counting
    /// the step into `c` itself (as d2 at `c` does): one cheapest step per cell on the way, less
    /// what the float sums may round off.
    double leastToImmobile(const Coord& c) const
    {
        const double cellsOnTheWay = double(distanceL1(c, mImmobileBox));
        return mCheapestStep * cellsOnTheWay * (1.0 - 1e-7 * cellsOnTheWay);
    }

private:
    struct Entry {
        double bound; // cost so far plus the lower bound of what is left
        float cost;
        CellId cell;
    };
    /// The queue's order: the lowest bound first; among equal bounds the costliest path (the
    /// one furthest on), so that a straight path to the goal is followed before its sides.
    struct Later {
        bool operator()(const Entry& a, const Entry& b) const
        {
            if (a.bound != b.bound) return a.bound > b.bound;
            return a.cost < b.cost;
        }
    };

    /// A lower bound of the cost from a cell `cells` steps from the goal, the last step
    /// (into the goal) costing at least `last` (0 steps: at the goal, in a seed).
    double toGoal(double cells, double last) const
    {
        return cells > 0.0 ? mCheapestStep * (cells - 1.0) + last * (1.0 - 1e-6) : 0.0;
    }
    /// How many steps from the goal a seed may lie and still start a path costing `atMost`.
    double reachOf(float atMost, double last) const
    {
        return (double(atMost) * (1.0 + 1e-4) - last * (1.0 - 1e-6)) / mCheapestStep + 1.0;
    }
    /// The cells of `sources` from which a path to `goal` could cost at most `atMost` (with room
    /// for float rounding): each cell it enters costs at least the cheapest step.
    std::vector<Seed> seedsNear(const std::vector<Coord>& sources, const openvdb::CoordBBox& goal, float atMost,
                                double last)
    {
        const double reach = reachOf(atMost, last);
        std::vector<Seed> seeds;
        for (const Coord& c : sources)
            if (double(distanceL1(c, goal)) <= reach) seeds.push_back({mCells.idOf(c), 0.0f});
        return seeds;
    }

    /// The L1 distance from a cell to a box (0 inside it).
    static openvdb::Int64 distanceL1(const Coord& c, const openvdb::CoordBBox& box)
    {
        openvdb::Int64 d = 0;
        for (int a = 0; a < 3; ++a)
            d += std::max<openvdb::Int64>({0, openvdb::Int64(box.min()[a]) - c[a], openvdb::Int64(c[a]) - box.max()[a]});
        return d;
    }

    template<typename IsGoal, typename GoalCost, typename LowerBound>
    std::optional<float> search(const std::vector<Seed>& seeds, IsGoal&& isGoal, GoalCost&& goalCost,
                                LowerBound&& lowerBound)
    {
        std::priority_queue<Entry, std::vector<Entry>, Later> queue;
        std::unordered_map<CellId, float> best;
        for (const Seed& s : seeds) {
            auto [it, fresh] = best.try_emplace(s.cell, s.cost);
            if (!fresh && !(s.cost < it->second)) continue;
            it->second = s.cost;
            queue.push({double(s.cost) + lowerBound(mCells.coord(s.cell)), s.cost, s.cell});
        }
        float found = kFar;
        while (!queue.empty()) {
            const Entry e = queue.top();
            queue.pop();
            if (!(e.bound < double(found))) break; // no path left can be cheaper
            if (best[e.cell] < e.cost) continue;   // left behind when the cell came nearer
            if (mBudget == 0) return std::nullopt;
            --mBudget;
            for (int direction = 0; direction < kFaceDirections; ++direction) {
                const CellId n = mCells.neighbour(e.cell, direction);
                if (isGoal(n)) {
                    found = std::min(found, e.cost + goalCost(n));
                    continue;
                }
                if (!mCells.open(n)) continue;
                const float cost = e.cost + 1.0f / mCells.density(n);
                if (!(cost < found)) continue;
                auto [it, fresh] = best.try_emplace(n, cost);
                if (!fresh && !(cost < it->second)) continue;
                it->second = cost;
                queue.push({double(cost) + lowerBound(mCells.coord(n)), cost, n});
            }
        }
        return found;
    }

    PathCells& mCells;
    const double mCheapestStep;
    const openvdb::CoordBBox mImmobileBox;
    std::size_t mBudget;
};

/// An upper bound of the tool's field where it meets the supports (d12's first half): the
/// cheapest straight line of open cells from a tool cell into an immobile one, summed as the
/// field sums it (from the tool on), which no lower than the field's own least sum. kFar when
/// no straight line leads there.
inline float straightToImmobile(PathCells& cells, const std::vector<CellId>& toolCells)
{
    float best = kFar;
    for (const CellId seed : toolCells)
        for (int direction = 0; direction < kFaceDirections; ++direction) {
            float sum = 0.0f;
            for (CellId n = cells.neighbour(seed, direction); sum < best; n = cells.neighbour(n, direction)) {
                if (cells.immobile(n)) {
                    best = std::min(best, sum + 1.0f / cells.density(n));
                    break;
                }
                if (!cells.open(n)) break;
                sum += 1.0f / cells.density(n);
            }
        }
    return best;
}

/// The cells of `cells` that the tool's field cannot reach: those whose clay (the cells a field
/// enters, face to face) holds no tool cell and no cell of `field`. A flood from each, up to
/// `budget` cells in all; a flood cut short counts as reaching.
inline std::vector<CellId> cutOffFromTool(PathCells& cells, const BlockArray<float>& field,
                                          const std::vector<CellId>& unreached, std::size_t budget)
{
    constexpr int kTool = 0;
    std::unordered_map<CellId, bool> pieceReaches; // by cell flooded: whether its piece reaches the tool
    std::vector<CellId> cut;
    for (const CellId start : unreached) {
        if (const auto known = pieceReaches.find(start); known != pieceReaches.end()) {
            if (!known->second) cut.push_back(start);
            continue;
        }
        std::vector<CellId> piece{start}, frontier{start};
        std::unordered_map<CellId, bool> seen{{start, true}};
        bool reaches = false;
        while (!frontier.empty() && !reaches) {
            const CellId c = frontier.back();
            frontier.pop_back();
            for (int direction = 0; direction < kFaceDirections && !reaches; ++direction) {
                const CellId n = cells.neighbour(c, direction);
                if (cells.owner(n) == kTool || field.value(n) < kFar || pieceReaches.count(n)) {
                    reaches = cells.owner(n) == kTool || field.value(n) < kFar || pieceReaches[n];
                    if (reaches) break;
                }
                if (!cells.open(n) || !seen.emplace(n, true).second) continue;
                if (piece.size() >= budget) reaches = true; // too large to tell: as if it reached
                piece.push_back(n);
                frontier.push_back(n);
            }
        }
        budget -= std::min(budget, piece.size());
        for (const CellId c : piece) pieceReaches[c] = reaches;
        if (!reaches) cut.push_back(start);
    }
    return cut;
}

/// Whether the line of clay from a cell along `direction` reaches a support: SupportLines.h's
/// rule walked cell by cell (the next cell is a support's, or at or above the border and its
/// own line reaches).
inline bool lineReachesSupport(PathCells& cells, CellId cell, int direction)
{
    for (CellId next = cells.neighbour(cell, direction);; next = cells.neighbour(next, direction)) {
        if (cells.immobile(next)) return true;
        if (!(cells.density(next) >= cells.border())) return false;
    }
}

/// A cell that fails the check (its next cell along `direction` is neither a support's nor
/// denser than the border).
struct FailingCell {
    CellId cell;
    int direction;
};

/// The cells whose line may go on: each failing cell and the cells behind it along its
/// direction, through cells at or above the border that no support holds (those denser than
/// the border); in coordinate order, once each. Empty optional: more than `most`.
inline std::optional<std::vector<CellId>> cellsBehind(PathCells& cells, const std::vector<FailingCell>& failing,
                                                      std::size_t most)
{
    std::map<Coord, CellId> found;
    for (const FailingCell& f : failing) {
        const int back = oppositeDirection(f.direction);
        for (CellId c = f.cell; !cells.immobile(c) && cells.density(c) >= cells.border();
             c = cells.neighbour(c, back)) {
            if (cells.density(c) > cells.border()) found.emplace(cells.coord(c), c);
            if (found.size() > most) return std::nullopt;
        }
    }
    std::vector<CellId> out;
    for (const auto& [coord, c] : found) out.push_back(c);
    return out;
}

/// What the moves of the cells whose pushes go on need of the step.
struct GoingOnStep {
    const MovingToolField& tool;
    double fluidity = 1.0;
    double distanceOffset = 0.0;
    bool cellSplat = true;
    int directions = 0; // the pushed directions
    /// The tool's weight at a cell from its d1, its d2 (kFar: none) and d12 (BlockDisplacer's
    /// rule for one tool and the supports).
    std::function<double(float, float, double)> weight;
};

/// The moves of a step whose pushes go on only at some cells (cellsBehind): each one's
/// displacement as the fields would give it, kept as BlockDisplacer keeps it, and under the cell
/// splat the cells next to them marked as reached, for their boxes (the other cells' boxes are
/// unit boxes).
class GoingOnMoves {
public:
    GoingOnMoves(PathCells& cells, CheapestPaths& paths, const std::vector<Coord>& toolCells,
                 const std::vector<Coord>& immobileCells, const GoingOnStep& step)
        : mCells(cells), mPaths(paths), mImmobileCells(immobileCells), mStep(step)
    {
        findTouched(toolCells);
        mBetweenAtMost = double(straightToImmobile(cells, mToolIds)) + 2.0 * step.distanceOffset;
    }

    /// Sorted by block origin. nullopt: the searches spent their budget, or the tool meets no
    /// support (a rigid carry, which the fields decide).
    std::optional<std::vector<BlockMoves>> run(const std::vector<CellId>& candidates)
    {
        if (!(mBetweenAtMost < double(kFar))) {
            const std::optional<double> exact = exactBetween();
            if (!exact || !(*exact < double(kFar))) return std::nullopt;
        }
        for (const CellId c : candidates) {
            std::optional<double> w = 1.0; // a tool's own cell: at 0 from it, and no support's field enters it
            if (mCells.owner(c) != kTool) {
                std::optional<std::optional<double>> found = weightAt(c);
                if (!found) return std::nullopt;
                w = *found;
            }
            if (w) keep(c, *w); // nullopt: no path from the tool, not reached
        }
        if (mStep.cellSplat) markNextToMoving();
        std::vector<BlockMoves> moves;
        for (auto& [origin, m] : mByOrigin) moves.push_back(std::move(m));
        return moves;
    }

private:
    static constexpr int kTool = 0;

    /// The tool's cells that clay or a support touches: paths start and end only there.
    void findTouched(const std::vector<Coord>& toolCells)
    {
        for (const Coord& c : toolCells) {
            const CellId id = mCells.idOf(c);
            bool touches = false;
            for (int direction = 0; direction < kFaceDirections && !touches; ++direction) {
                const CellId n = mCells.neighbour(id, direction);
                touches = mCells.open(n) || mCells.immobile(n);
            }
            if (!touches) continue;
            mTouched.push_back(c);
            mToolIds.push_back(id);
            mFromTool.push_back({id, 0.0f});
            mLeavingTool.push_back({id, 1.0f / mCells.density(id)});
            mToolBox.expand(c);
        }
    }

    /// d12, the least of the tool's field where it meets the supports and theirs where it meets
    /// the tool (the latter summed as the field sums it: bounded first by the search from the
    /// tool's cells, which sums its path the other way). Searched for once, when a cell needs it.
    std::optional<double> exactBetween()
    {
        if (mBetween) return mBetween;
        const std::optional<float> toolToSupports = mPaths.toImmobile(mFromTool, true);
        std::optional<float> supportsToTool = mPaths.toImmobile(mLeavingTool, false);
        if (supportsToTool && *supportsToTool < kFar)
            supportsToTool = mPaths.fromImmobileToTool(mImmobileCells, mTouched, *supportsToTool);
        if (!toolToSupports || !supportsToTool) return std::nullopt;
        mBetween = std::min(double(*toolToSupports), double(*supportsToTool)) + 2.0 * mStep.distanceOffset;
        return mBetween;
    }

    /// The tool's weight at a clay cell no source holds; nullopt inside: not reached; outer
    /// nullopt: the budget is spent. The weight shrinks with d1 and d12 and grows with d2: where
    /// bounds of the three already give the tool the whole weight (k = -1, the cell nearer the
    /// tool by d12 at least), none is needed exactly. Each exact one is searched for from its
    /// source's cells near enough, as the field sums it, after a search from the cell bounds it.
    std::optional<std::optional<double>> weightAt(CellId c)
    {
        const std::optional<float> reverse = mPaths.toTool({{c, 1.0f / mCells.density(c)}}, mToolBox);
        if (!reverse) return std::nullopt;
        if (!(*reverse < kFar)) return std::optional<double>{};
        const double least = mPaths.leastToImmobile(mCells.coord(c));
        float below = float(least); // a float no higher than the bound
        if (double(below) > least) below = std::nextafter(below, 0.0f);
        if (mBetweenAtMost < double(kFar) && mStep.weight(mPaths.atLeast(*reverse), below, mBetweenAtMost) == 1.0)
            return std::optional<double>{1.0};
        const std::optional<double> between = exactBetween();
        const std::optional<float> d1 = mPaths.fromCellsToCell(mTouched, c, *reverse);
        std::optional<float> d2 = mPaths.toImmobile({{c, 1.0f / mCells.density(c)}}, false);
        if (d2 && *d2 < kFar) d2 = mPaths.fromCellsToCell(mImmobileCells, c, *d2);
        if (!between || !d1 || !d2) return std::nullopt;
        return std::optional<double>{mStep.weight(*d1, *d2, *between)};
    }

    /// The cell's displacement at weight `w`, its pushes towards a support its line reaches
    /// stopped, kept as BlockDisplacer::keep keeps it.
    void keep(CellId c, double w)
    {
        openvdb::Vec3d delta(0.0);
        if (w != 0.0) delta += w * mStep.tool.displacementAt(mCells.coord(c).asVec3d());
        delta *= mStep.fluidity;
        for (int axis = 0; axis < 3; ++axis) {
            if (delta[axis] == 0.0) continue;
            const int direction = directionAlong(axis, delta[axis] > 0.0);
            if ((mStep.directions & directionBit(direction)) && lineReachesSupport(mCells, c, direction))
                delta[axis] = 0.0;
        }
        BlockMoves& m = movesOf(c);
        ++m.reached;
        const bool shifts = delta.lengthSqr() > 1e-14;
        if (!(shifts || mStep.cellSplat)) return;
        if (shifts && !m.displacement) {
            m.displacement = makeBlockBuffer<openvdb::Vec3d>();
            std::fill(m.displacement.get(), m.displacement.get() + kBlockCells, openvdb::Vec3d(0.0));
        }
        const int offset = offsetOf(c);
        if (m.displacement) m.displacement[offset] = delta;
        m.displaced[offset] = true;
        m.moved[offset] = shifts;
        m.movedCount += shifts;
        if (shifts) mMoving.push_back(c);
    }

    /// The cells next to a moving one that a field reaches (clay no support holds) may have
    /// their boxes stretched: they are reached, with no displacement of their own.
    void markNextToMoving()
    {
        for (const CellId c : mMoving)
            for (int direction = 0; direction < kFaceDirections; ++direction) {
                const CellId n = mCells.neighbour(c, direction);
                if (mCells.open(n) || mCells.owner(n) == kTool) movesOf(n).displaced[offsetOf(n)] = true;
            }
    }

    BlockMoves& movesOf(CellId c)
    {
        const std::uint32_t b = blockOf(c);
        BlockMoves& m = mByOrigin[mCells.blocks().block(b).origin];
        m.block = b;
        return m;
    }

    PathCells& mCells;
    CheapestPaths& mPaths;
    const std::vector<Coord>& mImmobileCells;
    const GoingOnStep& mStep;
    std::vector<Coord> mTouched;
    std::vector<CellId> mToolIds;
    std::vector<CheapestPaths::Seed> mFromTool, mLeavingTool; // the touched cells, at 0 and at their own step
    openvdb::CoordBBox mToolBox;                              // around the touched cells
    double mBetweenAtMost = double(kFar);                     // d12 at most: a straight line's sum
    std::optional<double> mBetween;                           // d12, once searched for
    std::map<Coord, BlockMoves> mByOrigin;
    std::vector<CellId> mMoving;
};

} // namespace vdbclay::detail::large_scale
