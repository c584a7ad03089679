// Layer 1, large-scale displacement (§3.1): the pipeline of its stages, and the stages that
// combine the fields (the k-rule, the fade, the cells' boxes).
#include "vdbclay/layers/large_scale_displacement/LargeScaleDisplacement.h"

#include "core/ClayBlocks.h"
#include "layers/large_scale_displacement/Attachments.h"
#include "layers/large_scale_displacement/Propagation.h"
#include "layers/large_scale_displacement/Splat.h"
#include "vdbclay/core/Errors.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <string>

namespace vdbclay {

using openvdb::Coord;
using namespace detail;
using namespace detail::large_scale;

namespace {

/// Beyond this many blocks (clay inside huge tiles) the fields are computed one after another,
/// discovering only the blocks they enter.
constexpr std::size_t kMostBlocksToDiscover = std::size_t(1) << 22;

/// 1 at pseudo-distance 0, fading smoothly to 0 at `reach` (1 everywhere for an infinite reach).
double fade(double d, double reach)
{
    if (!std::isfinite(reach)) return 1.0;
    const double s = std::clamp(d / reach, 0.0, 1.0);
    return 1.0 - s * s * (3.0 - 2.0 * s);
}

void requireParams(const LargeScaleParams& params)
{
    if (!std::isfinite(params.fluidity) || params.fluidity < 0.0 || params.fluidity > 1.0)
        throw InvalidArgument("fluidity must be in [0, 1] (1 dry, 0 fluid), got " + std::to_string(params.fluidity));
    if (!std::isfinite(params.distanceOffset) || params.distanceOffset < 0.0)
        throw InvalidArgument("distance_offset must be finite and >= 0, got " + std::to_string(params.distanceOffset));
    if (!std::isfinite(params.borderDensity) || params.borderDensity < 0.0 || params.borderDensity >= 1.0)
        throw InvalidArgument("border_density must be in [0, 1), got " + std::to_string(params.borderDensity));
    if (std::isnan(params.reach) || !(params.reach > 0.0))
        throw InvalidArgument("reach must be > 0 (infinity: no fading), got " + std::to_string(params.reach));
}

constexpr double kShortestBox = 0.25, kLongestBox = 3.0;

void requireTools(const std::vector<MovingToolField>& tools)
{
    for (std::size_t i = 0; i < tools.size(); ++i)
        if (!tools[i].density || !tools[i].displacement)
            throw InvalidArgument("moving tool " + std::to_string(i) + " has no density or displacement");
}

/// What the stages of one call share: the sources and the rules.
struct StepRules {
    StepRules(const std::vector<MovingToolField>& tools, const LargeScaleParams& params)
        : tools(tools), params(params), border(float(params.borderDensity)), moving(int(tools.size())),
          immobile(moving), local(std::isfinite(params.reach)), cellSplat(params.splat == Splat::Cell)
    {}

    const std::vector<MovingToolField>& tools;
    const LargeScaleParams& params;
    const float border;
    const int moving;   // the moving tools are the sources 0 .. moving - 1
    const int immobile; // the index of the set of supports and fixed cells
    const bool local;   // a finite reach: the propagations stop there
    const bool cellSplat;
};

/// The cells each source holds. Under a finite reach the immobile set is not attached: the
/// propagations probe it cell by cell, so that a support wider than the reach is never walked
/// as a whole (and the clay's box, a pass over its tree, is not needed).
void attachSources(Attachments& attached, const openvdb::FloatGrid& density, const openvdb::FloatGrid* staticDensity,
                   const openvdb::BoolGrid* fixedCells, const StepRules& rules)
{
    auto clay = density.getConstAccessor();
    const std::optional<openvdb::CoordBBox> clayBounds =
        rules.local ? std::nullopt : std::optional<openvdb::CoordBBox>(density.evalActiveVoxelBoundingBox());
    for (int i = 0; i < rules.moving; ++i)
        attached.attachTool(i, *rules.tools[i].density, clay, rules.border, clayBounds);
    if (rules.local) return;
    if (fixedCells) attached.attachCells(rules.immobile, *fixedCells, clay, rules.border, clayBounds);
    if (staticDensity) attached.attachTool(rules.immobile, *staticDensity, clay, rules.border, clayBounds);
}

/// The pseudo-distance field of every source, by source index.
struct Fields {
    std::vector<Propagation> of;
    bool hasImmobile = false; // the immobile set is a source (the last)

    /// d_ij: the lowest pseudo-distance between the cells of two sources, from either side.
    double between(int i, int j, double offset) const
    {
        return std::min(of[i].toSource[j], of[j].toSource[i]) + 2.0 * offset;
    }
};

/// Under a finite reach: the moving tools first, each stopping at its reach; then the immobile
/// set from the supporting cells they met, only where they reached.
Fields propagateLocally(const Attachments& attached, Owners& ownerOf, ClayBlocks& blocks, const StepRules& rules)
{
    Fields fields;
    PropagationLimits limits;
    limits.maxDistance = float(rules.params.reach);
    limits.recordImmobile = true;
    std::vector<Coord> met;
    for (int i = 0; i < rules.moving; ++i) {
        fields.of.push_back(propagate(i, rules.moving + 1, rules.immobile, attached.cellsOf(i), ownerOf, blocks,
                                      rules.border, limits));
        met.insert(met.end(), fields.of.back().metImmobile.begin(), fields.of.back().metImmobile.end());
    }
    std::sort(met.begin(), met.end());
    met.erase(std::unique(met.begin(), met.end()), met.end());
    fields.hasImmobile = !met.empty();
    if (!fields.hasImmobile) {
        for (Propagation& f : fields.of) f.toSource.resize(rules.moving);
        return fields;
    }
    PropagationLimits within;
    within.within = &fields.of;
    within.withinCount = fields.of.size();
    fields.of.push_back(
        propagate(rules.immobile, rules.moving + 1, rules.immobile, met, ownerOf, blocks, rules.border, within));
    return fields;
}

/// The paper's rule: the sources' fields are independent. With the blocks of the clay
/// discovered beforehand they are computed side by side, each with its own owner cache; each
/// field is the same as computed alone.
Fields propagateEverywhere(const openvdb::FloatGrid& density, const Attachments& attached, Owners& ownerOf,
                           ClayBlocks& blocks, const StepRules& rules)
{
    Fields fields;
    const std::vector<Coord> immobileCells = attached.cellsOf(rules.immobile);
    fields.hasImmobile = !immobileCells.empty();
    const int sources = rules.moving + (fields.hasImmobile ? 1 : 0);
    fields.of.resize(sources);
    const auto field = [&](int s, Owners& owners) {
        fields.of[s] = propagate(s, sources, rules.immobile, s == rules.immobile ? immobileCells : attached.cellsOf(s),
                                 owners, blocks, rules.border, PropagationLimits{});
    };
    if (sources > 1 && blocks.discoverAll(density, kMostBlocksToDiscover)) {
        tbb::parallel_for(0, sources, [&](int s) {
            Owners owners(blocks, attached, nullptr, rules.immobile);
            field(s, owners);
        });
        blocks.unseal(); // the splat may land in blocks beyond the clay's face neighbours
    } else {
        for (int s = 0; s < sources; ++s) field(s, ownerOf);
    }
    return fields;
}

/// The blocks some moving tool reached, in coordinate order: the order the splat adds matter
/// in, whatever the order the propagations met them.
std::vector<std::uint32_t> reachedBlocks(const Fields& fields, const ClayBlocks& blocks, const StepRules& rules)
{
    std::vector<std::uint32_t> reached;
    std::vector<char> seen(blocks.size(), 0);
    for (int i = 0; i < rules.moving; ++i)
        for (std::uint32_t b : fields.of[i].distance.blocks())
            if (!seen[b]) {
                seen[b] = 1;
                reached.push_back(b);
            }
    std::sort(reached.begin(), reached.end(),
              [&](std::uint32_t a, std::uint32_t b) { return blocks.block(a).origin < blocks.block(b).origin; });
    return reached;
}

/// Each reached cell's displacement (§3.1.1) for the blocks one thread is given: the k-rule's
/// weights over the sources that reach the cell. Its scratch vectors are kept from cell to cell.
class BlockDisplacer {
public:
    BlockDisplacer(const Fields& fields, const StepRules& rules)
        : mFields(fields), mRules(rules), mSources(int(fields.of.size())), mDistance(mSources)
    {}

    void displace(BlockMoves& out, std::uint32_t b, const ClayBlocks::Block& block)
    {
        out.block = b;
        for (int s = 0; s < mSources; ++s) mDistance[s] = mFields.of[s].distance.find(b);
        for (int offset = 0; offset < kBlockCells; ++offset) {
            if (!reachedByTool(offset)) continue;
            ++out.reached;
            gatherReaching(offset);
            openvdb::Vec3d delta = weightedDisplacement((block.origin + blockOffsetCoord(offset)).asVec3d());
            delta *= mRules.params.fluidity;
            keep(out, offset, delta, block.density[offset]);
        }
    }

private:
    bool reachedByTool(int offset) const
    {
        bool reached = false;
        for (int s = 0; s < mRules.moving; ++s) reached = reached || (mDistance[s] && mDistance[s][offset] < kFar);
        return reached;
    }

    /// The sources that reach the cell, with their pseudo-distances with and without the
    /// constant offset (§3.1.3).
    void gatherReaching(int offset)
    {
        mReaching.clear();
        mD.clear();
        mRaw.clear();
        for (int s = 0; s < mSources; ++s) {
            const float ds = mDistance[s] ? mDistance[s][offset] : kFar;
            if (ds < kFar) {
                mReaching.push_back(s);
                mRaw.push_back(ds);
                mD.push_back(ds + (ds > 0.0f ? mRules.params.distanceOffset : 0.0));
            }
        }
    }

    /// sum_i w_i delta_i over the reaching moving tools, each faded by its reach.
    openvdb::Vec3d weightedDisplacement(const openvdb::Vec3d& p) const
    {
        openvdb::Vec3d delta(0.0);
        for (std::size_t a = 0; a < mReaching.size(); ++a) {
            if (mReaching[a] == mRules.immobile && mFields.hasImmobile) continue; // the immobile set moves by 0
            const double w = weight(a);
            delta += w * fade(mRaw[a], mRules.params.reach) * mRules.tools[mReaching[a]].displacement(p);
        }
        return delta;
    }

    /// w_a = 2 / (|R| (|R| - 1)) * sum_{b != a} (1 - k_ab) / 2; 1 for a cell one source reaches.
    double weight(std::size_t a) const
    {
        const std::size_t r = mReaching.size();
        if (r <= 1) return 1.0;
        double w = 0.0;
        for (std::size_t b = 0; b < r; ++b) {
            if (b == a) continue;
            const double dab = mFields.between(mReaching[a], mReaching[b], mRules.params.distanceOffset);
            const double k = dab > 0.0 && dab < double(kFar) ? std::clamp((mD[a] - mD[b]) / dab, -1.0, 1.0)
                                                             : (mD[a] < mD[b] ? -1.0 : 1.0);
            w += 0.5 * (1.0 - k);
        }
        w *= 2.0 / double(r * (r - 1));
        return w;
    }

    /// A cell that does not move may still be stretched (where a pulled bar's flow stands
    /// still): under the cell splat its displacement is kept for its box.
    void keep(BlockMoves& out, int offset, const openvdb::Vec3d& delta, float density) const
    {
        const bool shifts = delta.lengthSqr() > 1e-14;
        if (!(density > 0.0f && (shifts || mRules.cellSplat))) return;
        if (!out.displacement) out.displacement = std::make_unique<openvdb::Vec3d[]>(kBlockCells);
        out.displacement[offset] = delta;
        out.displaced[offset] = true;
        out.moved[offset] = shifts;
        out.movedCount += shifts;
    }

    const Fields& mFields;
    const StepRules& mRules;
    const int mSources;
    std::vector<const float*> mDistance; // each source's distances in the block (nullptr: none)
    std::vector<int> mReaching;
    std::vector<double> mD, mRaw; // pseudo-distances with and without the constant offset
};

/// Each reached cell's displacement, block by block in parallel: all reads.
std::vector<BlockMoves> computeDisplacements(const std::vector<std::uint32_t>& reached, const ClayBlocks& blocks,
                                             const Fields& fields, const StepRules& rules)
{
    std::vector<BlockMoves> moves(reached.size());
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, reached.size()), [&](const auto& range) {
        BlockDisplacer displacer(fields, rules);
        for (std::size_t i = range.begin(); i != range.end(); ++i)
            displacer.displace(moves[i], reached[i], blocks.block(reached[i]));
    });
    return moves;
}

/// The displacement of any clay cell, for the boxes' derivatives: 0 where no tool reached.
class ClayDisplacements {
public:
    ClayDisplacements(const std::vector<BlockMoves>& moves, const ClayBlocks& blocks, float border)
        : mMoves(moves), mBlocks(blocks), mBorder(border), mMovesOf(blocks.size(), -1)
    {
        for (std::size_t i = 0; i < moves.size(); ++i) mMovesOf[moves[i].block] = std::int32_t(i);
    }
    /// False where the cell is not clay (outside the grid's blocks, or at or below the border).
    bool operator()(CellId cell, openvdb::Vec3d& u) const
    {
        if (cell == kNoCell) return false;
        const std::uint32_t b = blockOf(cell);
        const int offset = offsetOf(cell);
        const auto& block = mBlocks.block(b);
        if (!(block.density[offset] > mBorder)) return false;
        const BlockMoves* m = mMovesOf[b] >= 0 ? &mMoves[mMovesOf[b]] : nullptr;
        u = m && m->displaced[offset] ? m->displacement[offset] : openvdb::Vec3d(0.0);
        return true;
    }

private:
    const std::vector<BlockMoves>& mMoves;
    const ClayBlocks& mBlocks;
    const float mBorder;
    std::vector<std::int32_t> mMovesOf; // by block: its index in mMoves, -1 if none
};

/// A cell's box length along `axis`, 1 + the derivative of the displacement's component there.
/// Neighbours outside the clay have no displacement of their own: the difference is taken on
/// the other side.
float boxLength(const ClayDisplacements& displacementOf, const ClayBlocks& blocks, CellId cell,
                const openvdb::Vec3d& own, int axis)
{
    openvdb::Vec3d up, down;
    const bool hasUp = displacementOf(blocks.linkedNeighbour(cell, 2 * axis), up);
    const bool hasDown = displacementOf(blocks.linkedNeighbour(cell, 2 * axis + 1), down);
    const double gradient = hasUp && hasDown ? 0.5 * (up[axis] - down[axis])
                            : hasUp          ? up[axis] - own[axis]
                            : hasDown        ? own[axis] - down[axis]
                                             : 0.0;
    return float(std::clamp(1.0 + gradient, kShortestBox, kLongestBox));
}

/// Splat::Cell: each displaced cell's box, and a cell moves if its box is not the unit box,
/// even where its displacement is 0. Each block writes only its own lengths and moves, and
/// reads its neighbours' displacements, so the blocks are done in parallel.
void stretchBoxes(std::vector<BlockMoves>& moves, const ClayBlocks& blocks, float border)
{
    const ClayDisplacements displacementOf(moves, blocks, border);
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, moves.size()), [&](const auto& range) {
        for (std::size_t i = range.begin(); i != range.end(); ++i) {
            BlockMoves& m = moves[i];
            if (!m.displacement) continue;
            m.length = std::make_unique<openvdb::Vec3f[]>(kBlockCells);
            for (int offset = 0; offset < kBlockCells; ++offset) {
                if (!m.displaced[offset]) continue;
                const CellId cell = cellId(m.block, offset);
                for (int axis = 0; axis < 3; ++axis)
                    m.length[offset][axis] = boxLength(displacementOf, blocks, cell, m.displacement[offset], axis);
                if (!m.moved[offset] && m.length[offset] != openvdb::Vec3f(1.0f)) {
                    m.moved[offset] = true;
                    ++m.movedCount;
                }
            }
        }
    });
}

LargeScaleStats countCells(const std::vector<BlockMoves>& moves)
{
    LargeScaleStats stats;
    for (const BlockMoves& m : moves) {
        stats.cellsReached += m.reached;
        stats.cellsMoved += m.movedCount;
    }
    return stats;
}

} // namespace

LargeScaleStats displaceLargeScale(openvdb::FloatGrid& density, const std::vector<MovingToolField>& tools,
                                   const openvdb::FloatGrid* staticDensity, const openvdb::BoolGrid* fixedCells,
                                   const LargeScaleParams& params, std::vector<Coord>* touched)
{
    requireParams(params);
    requireTools(tools);
    if (tools.empty() || params.fluidity == 0.0) return LargeScaleStats{};
    const StepRules rules(tools, params);
    LargeScaleStats::Stages ms;
    auto lap = std::chrono::steady_clock::now();
    const auto time = [&lap](double& stage) {
        const auto now = std::chrono::steady_clock::now();
        stage += std::chrono::duration<double, std::milli>(now - lap).count();
        lap = now;
    };

    Attachments attached;
    attachSources(attached, density, staticDensity, fixedCells, rules);
    ClayBlocks blocks(density);
    const ImmobileProbe probe(staticDensity, fixedCells);
    Owners ownerOf(blocks, attached, rules.local ? &probe : nullptr, rules.immobile);
    time(ms.attach);
    const Fields fields = rules.local ? propagateLocally(attached, ownerOf, blocks, rules)
                                      : propagateEverywhere(density, attached, ownerOf, blocks, rules);
    time(ms.propagate);
    std::vector<BlockMoves> moves = computeDisplacements(reachedBlocks(fields, blocks, rules), blocks, fields, rules);
    if (rules.cellSplat) stretchBoxes(moves, blocks, rules.border);
    time(ms.displace);
    NewDensities densities(blocks);
    splatMatter(moves, blocks, densities);
    time(ms.splat);
    writeDensities(density, blocks, densities, touched);
    time(ms.write);
    LargeScaleStats stats = countCells(moves);
    stats.milliseconds = ms;
    return stats;
}

} // namespace vdbclay
