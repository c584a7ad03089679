// Layer 1, large-scale displacement (§3.1): the pipeline of its stages, and the stages that
// combine the fields (the k-rule, the fade, the cells' boxes).
#include "vdbclay/layers/large_scale_displacement/LargeScaleDisplacement.h"

#include "core/ClayBlocks.h"
#include "layers/large_scale_displacement/Attachments.h"
#include "layers/large_scale_displacement/BlockSweeps.h"
#include "layers/large_scale_displacement/EveryPushStops.h"
#include "layers/large_scale_displacement/Propagation.h"
#include "layers/large_scale_displacement/PushesGoingOn.h"
#include "layers/large_scale_displacement/Splat.h"
#include "layers/large_scale_displacement/SplatSharpening.h"
#include "layers/large_scale_displacement/SupportLines.h"
#include "vdbclay/core/Errors.h"
#include "vdbclay/core/MemoryBudget.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <optional>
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

/// Checks the memory budget for the step's working fields before any is made: per cell a field
/// may reach, each source's distance (4 bytes) and owner (4), the displacement and box (24), the
/// new density (4), its share of the block tables (8) and, when the splat is sharpened, its
/// limiter fractions, sharpened density and two flags (22). A field reaches the whole clay under
/// the paper's rule, the cells within `reach` of each moving tool under a finite reach.
void requireWorkingMemory(const openvdb::FloatGrid& density, const StepRules& rules)
{
    double cells = double(density.tree().activeVoxelCount());
    if (rules.local) {
        double nearTools = 0.0;
        for (const MovingToolField& tool : rules.tools) {
            const openvdb::CoordBBox box = tool.density->evalActiveVoxelBoundingBox();
            double around = 1.0;
            for (int a = 0; a < 3; ++a) around *= double(box.dim()[a]) + 2.0 * rules.params.reach + 2.0;
            nearTools += around;
        }
        cells = std::min(cells, nearTools);
    }
    const double sources = rules.moving + 1;
    // Held meanwhile: the clay and the step's snapshot of it.
    const double sharpening = rules.params.sharpenSplat ? 22.0 : 0.0;
    const double supportLines = rules.params.pushesStopAtSupports ? 0.75 : 0.0; // a bit a direction
    requireMemory(std::size_t(2 * density.tree().memUsage()),
                  cells * (8.0 * sources + 36.0 + sharpening + supportLines),
                  "layer 1's working fields for this step (large_scale_displacement)");
}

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

/// The cells each source holds, by source index (the immobile set's last, even when empty).
std::vector<std::vector<Coord>> heldCells(const Attachments& attached, const StepRules& rules)
{
    std::vector<std::vector<Coord>> cellsOf;
    for (int i = 0; i <= rules.moving; ++i) cellsOf.push_back(attached.cellsOf(i));
    return cellsOf;
}

/// The paper's rule: the sources' fields are independent, each relaxed block by block
/// (BlockSweeps.h). With the blocks of the clay discovered beforehand they are computed side
/// by side, each with its own owner cache; each field is the same as computed alone. Then the
/// distances at which they meet the other sources.
Fields propagateEverywhere(const openvdb::FloatGrid& density, const Attachments& attached,
                           std::vector<std::vector<Coord>> cellsOf, Owners& ownerOf, ClayBlocks& blocks,
                           const StepRules& rules)
{
    Fields fields;
    fields.hasImmobile = !cellsOf.back().empty();
    if (!fields.hasImmobile) cellsOf.pop_back();
    const int sources = int(cellsOf.size());
    fields.of.resize(std::size_t(sources));
    const auto field = [&](int s, Owners& owners) {
        fields.of[std::size_t(s)] = BlockSweeps(s, sources, owners, blocks, rules.border).run(cellsOf[std::size_t(s)]);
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
    meetSources(fields.of, cellsOf, blocks);
    return fields;
}

/// The memory asked again where something changed: the tools attached as always, the immobile
/// set only around the blocks asked (within a block of them, so that their cells and the cells
/// next to them are held as a whole attachment would hold them). `toolCells` receives the
/// tools' cells, by source, and the immobile set's as an empty last entry.
bool stopsAgain(PushStopMemory& memory, const openvdb::FloatGrid& density, const openvdb::FloatGrid* staticDensity,
                const openvdb::BoolGrid* fixedCells, const StepRules& rules, std::vector<std::vector<Coord>>& toolCells,
                std::size_t& blocksAsked)
{
    std::vector<Coord> blocks;
    openvdb::CoordBBox near = memory.blocksToAsk(blocks);
    blocksAsked = blocks.size();
    Attachments attached;
    auto clay = density.getConstAccessor();
    for (int i = 0; i < rules.moving; ++i) attached.attachTool(i, *rules.tools[i].density, clay, rules.border, std::nullopt);
    if (!near.empty()) {
        near.expand(kBlockDim);
        if (fixedCells) attached.attachCells(rules.immobile, *fixedCells, clay, rules.border, near);
        if (staticDensity) attached.attachTool(rules.immobile, *staticDensity, clay, rules.border, near);
    }
    for (int i = 0; i < rules.moving; ++i) toolCells.push_back(attached.cellsOf(i));
    toolCells.emplace_back();
    const EveryPushStops check(density, attached, rules.immobile, rules.border, memory.key().directions);
    return memory.askAgain(check, blocks);
}

/// The whole clay asked whether every push stops, and the memory told the answer.
bool stopsWhole(const EveryPushStops& check, const std::vector<std::vector<Coord>>& cellsOf,
                const PushStopMemory::Key& key, PushStopMemory* memory)
{
    const bool stops = !cellsOf.back().empty() && check();
    if (memory) memory->rememberWhole(key, stops);
    return stops;
}

/// The whole clay asked which leaf blocks hold a push that goes on (nullopt: a tile's face too),
/// and the memory told the answer: one pass, where asking whether all stop and then which do
/// not would be two.
std::optional<std::vector<Coord>> failingWhole(const EveryPushStops& check, const PushStopMemory::Key& key,
                                               PushStopMemory* memory)
{
    std::optional<std::vector<Coord>> failing = check.failingBlocks();
    if (memory) {
        if (failing) memory->rememberFailing(key, *failing);
        else memory->rememberWhole(key, false);
    }
    return failing;
}

/// By moving tool, when every push stops at a support: whether it holds clay cells. Its field
/// then meets another source (EveryPushStops.h), and a tool holding none carries
/// nothing but its own motion.
std::vector<bool> touchingClay(const std::vector<std::vector<Coord>>& cellsOf, const StepRules& rules)
{
    std::vector<bool> touching(std::size_t(rules.moving));
    for (int i = 0; i < rules.moving; ++i) touching[std::size_t(i)] = !cellsOf[std::size_t(i)].empty();
    return touching;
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

/// A block's displacements, all 0 to begin with.
BlockBuffer<openvdb::Vec3d> zeroDisplacements()
{
    BlockBuffer<openvdb::Vec3d> buffer = makeBlockBuffer<openvdb::Vec3d>();
    std::fill(buffer.get(), buffer.get() + kBlockCells, openvdb::Vec3d(0.0));
    return buffer;
}

/// By source: the whole-voxel shift of the piece a tool carries rigidly this step, if it does.
using WholeShifts = std::vector<std::optional<openvdb::Vec3d>>;

/// By moving tool: whether its field met another source.
std::vector<bool> meetingOthers(const Fields& fields, const StepRules& rules)
{
    std::vector<bool> meets(std::size_t(rules.moving), false);
    for (int i = 0; i < rules.moving; ++i)
        for (int s = 0; s < int(fields.of.size()); ++s)
            if (s != i && std::min(fields.of[i].toSource[s], fields.of[s].toSource[i]) < double(kFar)) meets[i] = true;
    return meets;
}

/// Whether moving tool i carries its piece rigidly: it translates, and under the paper's rule
/// its field met no other source (then every cell it reached moves by its motion, k-rule weight
/// 1, and no other field reached them: §3.1.1 for a cell one tool reaches).
bool carriesRigidly(const std::vector<bool>& meetsOthers, const StepRules& rules, int i)
{
    const MovingToolField& tool = rules.tools[std::size_t(i)];
    return !rules.local && tool.translation && tool.id && !meetsOthers[std::size_t(i)];
}

/// The step's whole-voxel shifts: along each axis of the motion delta (the tool's, times the
/// fluidity), the matter moves by the whole number that keeps it ahead of where the splat would
/// put it by less than a voxel: lead' = lead + shift - delta in [0, 1) moving up the axis,
/// (-1, 0] moving down, the lead continued from the carry that ended where the tool starts.
WholeShifts carriedShifts(const std::vector<bool>& meetsOthers, std::size_t sources, const StepRules& rules,
                          RigidCarry* carry)
{
    WholeShifts shifts(sources);
    if (!carry || !rules.params.rigidWholeVoxels) return shifts;
    constexpr double kSlack = 1e-9; // sums of motions are rounded: 1 - 1e-12 voxels is a voxel
    for (int i = 0; i < rules.moving; ++i) {
        if (!carriesRigidly(meetsOthers, rules, i)) continue;
        const MovingToolField& tool = rules.tools[std::size_t(i)];
        // Continuing a carry, the motion counts from where it ended: the tool may have caught up
        // with the matter ahead of it without touching it first.
        openvdb::Vec3d start = tool.translation->from, lead(0.0), shift(0.0);
        carry->continueFrom(*tool.id, rules.params.fluidity, start, lead);
        const openvdb::Vec3d delta = rules.params.fluidity * (tool.translation->to - start);
        for (int a = 0; a < 3; ++a) {
            const double owed = delta[a] - lead[a]; // how far the splat's position is ahead of the matter
            shift[a] = delta[a] > 0.0 ? std::ceil(owed - kSlack) : delta[a] < 0.0 ? std::floor(owed + kSlack) : 0.0;
            if (delta[a] != 0.0) lead[a] = shift[a] - owed;
        }
        carry->note(*tool.id, tool.translation->to, lead);
        shifts[std::size_t(i)] = shift;
    }
    return shifts;
}

/// A step whose every push stops: no field is computed and nothing moves; the tools' carries
/// are noted as the fields would have had them (`cellsOf`: the sources' cells).
LargeScaleStats stoppedStep(const std::vector<std::vector<Coord>>& cellsOf, const StepRules& rules, RigidCarry* carry,
                            const LargeScaleStats& asked, const LargeScaleStats::Stages& ms)
{
    carriedShifts(touchingClay(cellsOf, rules), std::size_t(rules.moving + 1), rules, carry);
    LargeScaleStats stats = asked;
    stats.pushesStoppedEverywhere = true;
    stats.milliseconds = ms;
    return stats;
}

/// k_ab = (d_a - d_b) / d_ab clamped to [-1, 1] (§3.1.1); -1 or 1 by which is nearer when the
/// sources touch or never meet.
double kRule(double da, double db, double dab)
{
    return dab > 0.0 && dab < double(kFar) ? std::clamp((da - db) / dab, -1.0, 1.0) : (da < db ? -1.0 : 1.0);
}

/// The weight of the one moving tool at a cell with the immobile set as the other source:
/// (1 - k) / 2 (its factor 2 / (2 * 1) is 1), and 1 where the supports' field does not reach.
double toolWeight(float toTool, float toSupports, double offset, double between)
{
    return toSupports < kFar ? 0.5 * (1.0 - kRule(toTool + (toTool > 0.0f ? offset : 0.0),
                                                  toSupports + (toSupports > 0.0f ? offset : 0.0), between))
                             : 1.0;
}

/// Each reached cell's displacement (§3.1.1) for the blocks one thread is given: the k-rule's
/// weights over the sources that reach the cell. The pseudo-distances between sources are
/// looked up once per step, and the scratch arrays are kept from cell to cell.
class BlockDisplacer {
public:
    BlockDisplacer(const Fields& fields, const StepRules& rules, const WholeShifts& shifts, const SupportLines* lines)
        : mLines(lines), mRules(rules), mShifts(shifts), mSources(int(fields.of.size())),
          mImmobile(fields.hasImmobile ? rules.immobile : -1),
          mDistance(mSources), mBetween(std::size_t(mSources) * std::size_t(mSources), 0.0), mReaching(mSources),
          mD(mSources), mRaw(mSources)
    {
        for (int s = 0; s < mSources; ++s)
            for (int t = 0; t < mSources; ++t)
                if (s != t) mBetween[std::size_t(s * mSources + t)] = fields.between(s, t, rules.params.distanceOffset);
        for (int s = 0; s < mSources; ++s) mField.push_back(&fields.of[s].distance);
    }

    void displace(BlockMoves& out, std::uint32_t b, const ClayBlocks::Block& block)
    {
        out.block = b;
        bool anyTool = false;
        for (int s = 0; s < mSources; ++s) {
            mDistance[s] = mField[s]->find(b);
            anyTool = anyTool || (s < mRules.moving && mDistance[s]);
        }
        if (!anyTool) return;
        if (mSources == 2 && mImmobile == 1) return displaceByToolAndSupports(out, block);
        for (int offset = 0; offset < kBlockCells; ++offset) {
            if (!gatherReaching(offset)) continue;
            ++out.reached;
            if (mCount == 1 && mShifts[std::size_t(mReaching[0])]) { // carried rigidly: whole voxels
                keep(out, offset, *mShifts[std::size_t(mReaching[0])], block.density[offset]);
                continue;
            }
            openvdb::Vec3d delta = weightedDisplacement((block.origin + blockOffsetCoord(offset)).asVec3d());
            delta *= mRules.params.fluidity;
            if (mLines) mLines->stopPushes(delta, b, offset);
            keep(out, offset, delta, block.density[offset]);
        }
    }

private:
    /// The common case, one moving tool and the immobile set: the same sums as the general
    /// rule, without its loops. A cell whose tool weight is 0 (k = 1: the supports hold it)
    /// is not asked its displacement, which 0 times would leave 0.
    void displaceByToolAndSupports(BlockMoves& out, const ClayBlocks::Block& block)
    {
        const double offset = mRules.params.distanceOffset, between = mBetween[1];
        const float* toTool = mDistance[0];
        const float* toSupports = mDistance[1];
        for (int at = 0; at < kBlockCells; ++at) {
            const float d0 = toTool[at], d1 = toSupports ? toSupports[at] : kFar;
            if (!(d0 < kFar)) continue;
            ++out.reached;
            const double w = toolWeight(d0, d1, offset, between);
            openvdb::Vec3d delta(0.0);
            if (mShifts[0] && !(d1 < kFar)) {
                delta = *mShifts[0]; // a piece the tool carries rigidly: whole voxels
            } else {
                if (w != 0.0) {
                    const openvdb::Vec3d p = (block.origin + blockOffsetCoord(at)).asVec3d();
                    delta += w * fade(d0, mRules.params.reach) * mRules.tools[0].displacementAt(p);
                }
                delta *= mRules.params.fluidity;
                if (mLines) mLines->stopPushes(delta, out.block, at);
            }
            keep(out, at, delta, block.density[at]);
        }
    }

    /// The sources that reach the cell, with their pseudo-distances with and without the
    /// constant offset (§3.1.3); false when no moving tool reaches it.
    bool gatherReaching(int offset)
    {
        mCount = 0;
        bool byTool = false;
        for (int s = 0; s < mSources; ++s) {
            const float ds = mDistance[s] ? mDistance[s][offset] : kFar;
            if (!(ds < kFar)) continue;
            byTool = byTool || s < mRules.moving;
            mReaching[mCount] = s;
            mRaw[mCount] = ds;
            mD[mCount] = ds + (ds > 0.0f ? mRules.params.distanceOffset : 0.0);
            ++mCount;
        }
        return byTool;
    }

    /// sum_i w_i delta_i over the reaching moving tools, each faded by its reach.
    openvdb::Vec3d weightedDisplacement(const openvdb::Vec3d& p) const
    {
        openvdb::Vec3d delta(0.0);
        for (int a = 0; a < mCount; ++a) {
            if (mReaching[a] == mImmobile) continue; // the immobile set moves by 0
            const double w = weight(a);
            delta += w * fade(mRaw[a], mRules.params.reach) * mRules.tools[mReaching[a]].displacementAt(p);
        }
        return delta;
    }

    /// w_a = 2 / (|R| (|R| - 1)) * sum_{b != a} (1 - k_ab) / 2; 1 for a cell one source reaches.
    double weight(int a) const
    {
        const int r = mCount;
        if (r <= 1) return 1.0;
        const double* between = &mBetween[std::size_t(mReaching[a] * mSources)];
        double w = 0.0;
        for (int b = 0; b < r; ++b) {
            if (b == a) continue;
            w += 0.5 * (1.0 - kRule(mD[a], mD[b], between[mReaching[b]]));
        }
        w *= 2.0 / double(std::size_t(r) * std::size_t(r - 1));
        return w;
    }

    /// A cell that does not move may still be stretched (where a pulled bar's flow stands
    /// still): under the cell splat its displacement is kept for its box. A block none of whose
    /// cells shifts gets no buffer (its displacements are 0): under the paper's rule most of a
    /// large press's clay is held still by the supports (k = 1), and only such blocks next to
    /// moving ones are given their zeros, for their boxes (giveStillBordersZeros).
    void keep(BlockMoves& out, int offset, const openvdb::Vec3d& delta, float density) const
    {
        const bool shifts = delta.lengthSqr() > 1e-14;
        if (!(density > 0.0f && (shifts || mRules.cellSplat))) return;
        if (shifts && !out.displacement) out.displacement = zeroDisplacements();
        if (out.displacement) out.displacement[offset] = delta;
        out.displaced[offset] = true;
        out.moved[offset] = shifts;
        out.movedCount += shifts;
    }

    const SupportLines* mLines; // nullptr: pushes are not stopped at supports (the paper's rule)
    const StepRules& mRules;
    const WholeShifts& mShifts;
    const int mSources;
    const int mImmobile; // the immobile set's source index, -1 when it is no source
    std::vector<const BlockArray<float>*> mField;
    std::vector<const float*> mDistance; // each source's distances in the block (nullptr: none)
    std::vector<double> mBetween;        // d_ij by source pair, i * sources + j
    std::vector<int> mReaching;          // the sources reaching the cell, mCount of them
    std::vector<double> mD, mRaw;        // their pseudo-distances with and without the constant offset
    int mCount = 0;
};

/// Each reached cell's displacement, block by block in parallel: all reads.
std::vector<BlockMoves> computeDisplacements(const std::vector<std::uint32_t>& reached, const ClayBlocks& blocks,
                                             const Fields& fields, const StepRules& rules, const WholeShifts& shifts,
                                             const SupportLines* lines)
{
    std::vector<BlockMoves> moves(reached.size());
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, reached.size()), [&](const auto& range) {
        BlockDisplacer displacer(fields, rules, shifts, lines);
        for (std::size_t i = range.begin(); i != range.end(); ++i)
            displacer.displace(moves[i], reached[i], blocks.block(reached[i]));
    });
    return moves;
}

/// The displacement of a clay cell, for the boxes' derivatives: 0 where no tool reached.
/// False where the cell is not clay (at or below the border).
inline bool clayDisplacement(const BlockMoves* m, const float* density, int offset, float border, openvdb::Vec3d& u)
{
    if (!(density[offset] > border)) return false;
    u = m && m->displacement && m->displaced[offset] ? m->displacement[offset] : openvdb::Vec3d(0.0);
    return true;
}

/// Which entry of the moves holds each block's displacements.
struct MovesIndex {
    MovesIndex(const std::vector<BlockMoves>& moves, const ClayBlocks& blocks, float border)
        : moves(moves), blocks(blocks), border(border), of(blocks.size(), -1)
    {
        for (std::size_t i = 0; i < moves.size(); ++i) of[moves[i].block] = std::int32_t(i);
    }
    const BlockMoves* find(std::uint32_t b) const { return of[b] < 0 ? nullptr : &moves[std::size_t(of[b])]; }

    const std::vector<BlockMoves>& moves;
    const ClayBlocks& blocks;
    const float border;
    std::vector<std::int32_t> of; // by block: its index in moves, -1 if none
};

/// The displacements of one block's cells and of the cells just beyond its six faces, in a
/// padded 10^3 array read once per block, so that each cell's derivatives are two lookups.
class BlockNeighbourhood {
public:
    explicit BlockNeighbourhood(const MovesIndex& index) : mIndex(index) {}

    /// Reads the block of `m` and the face planes next to it.
    void load(const BlockMoves& m)
    {
        mClay.fill(false);
        const ClayBlocks::Block& block = mIndex.blocks.block(m.block);
        for (int offset = 0; offset < kBlockCells; ++offset) {
            const Coord c = blockOffsetCoord(offset);
            read(&m, block.density, offset, padded(c.x(), c.y(), c.z()));
        }
        for (int dir = 0; dir < kFaceDirections; ++dir) {
            const std::uint32_t nb = block.next[dir];
            if (nb == kNoBlock) continue; // not clay
            const int axis = directionAxis(dir);
            const bool up = isPositiveDirection(dir);
            const BlockMoves* nm = mIndex.find(nb);
            const float* density = mIndex.blocks.block(nb).density;
            for (int i = 0; i < kBlockDim; ++i)
                for (int j = 0; j < kBlockDim; ++j) {
                    // The neighbour's cell on its face plane against this block.
                    Coord inside(i, j, 0), outside(i, j, 0);
                    const int o = up ? 0 : kBlockMask, p = up ? kBlockDim : -1;
                    if (axis == 0) inside = Coord(o, i, j), outside = Coord(p, i, j);
                    if (axis == 1) inside = Coord(i, o, j), outside = Coord(i, p, j);
                    if (axis == 2) inside = Coord(i, j, o), outside = Coord(i, j, p);
                    read(nm, density, blockOffset(inside), padded(outside.x(), outside.y(), outside.z()));
                }
        }
    }

    /// A cell's box length along `axis`, 1 + the derivative of the displacement's component
    /// there. Neighbours outside the clay have no displacement of their own: the difference is
    /// taken on the other side.
    float boxLength(const Coord& c, const openvdb::Vec3d& own, int axis) const
    {
        const int at = padded(c.x(), c.y(), c.z()), stride = kStride[axis];
        const bool hasUp = mClay[std::size_t(at + stride)], hasDown = mClay[std::size_t(at - stride)];
        const double up = mU[axis][std::size_t(at + stride)], down = mU[axis][std::size_t(at - stride)];
        const double gradient = hasUp && hasDown ? 0.5 * (up - down)
                                : hasUp          ? up - own[axis]
                                : hasDown        ? own[axis] - down
                                                 : 0.0;
        return float(std::clamp(1.0 + gradient, kShortestBox, kLongestBox));
    }

private:
    static constexpr int kSide = kBlockDim + 2;
    static constexpr int kStride[3] = {kSide * kSide, kSide, 1};
    static int padded(int x, int y, int z) { return ((x + 1) * kSide + (y + 1)) * kSide + (z + 1); }

    void read(const BlockMoves* m, const float* density, int offset, int at)
    {
        openvdb::Vec3d u;
        if (!clayDisplacement(m, density, offset, mIndex.border, u)) return;
        mClay[std::size_t(at)] = true;
        for (int axis = 0; axis < 3; ++axis) mU[axis][std::size_t(at)] = u[axis];
    }

    const MovesIndex& mIndex;
    std::array<bool, kSide * kSide * kSide> mClay;
    std::array<std::array<double, kSide * kSide * kSide>, 3> mU; // by axis: the component along it
};

/// The blocks that keep cells but shifted none (no displacement buffer) and touch a block that
/// shifted some get their zeros: their face cells' boxes may be stretched by that neighbour.
/// The others keep none: all their cells and those around them stand still, so every box is
/// the unit box and nothing of theirs moves.
void giveStillBordersZeros(std::vector<BlockMoves>& moves, const MovesIndex& index)
{
    std::vector<char> borders(moves.size(), 0);
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, moves.size()), [&](const auto& range) {
        for (std::size_t i = range.begin(); i != range.end(); ++i) {
            if (moves[i].displacement || std::none_of(moves[i].displaced.begin(), moves[i].displaced.end(),
                                                      [](bool d) { return d; }))
                continue;
            for (const std::uint32_t nb : index.blocks.block(moves[i].block).next) {
                const BlockMoves* m = nb == kNoBlock ? nullptr : index.find(nb);
                if (m && m->displacement) borders[i] = 1;
            }
        }
    });
    for (std::size_t i = 0; i < moves.size(); ++i)
        if (borders[i]) moves[i].displacement = zeroDisplacements();
}

/// Splat::Cell: each displaced cell's box, and a cell moves if its box is not the unit box,
/// even where its displacement is 0. Each block writes only its own lengths and moves, and
/// reads its neighbours' displacements, so the blocks are done in parallel.
void stretchBoxes(std::vector<BlockMoves>& moves, const ClayBlocks& blocks, float border)
{
    const MovesIndex index(moves, blocks, border);
    giveStillBordersZeros(moves, index);
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, moves.size()), [&](const auto& range) {
        auto near = std::make_unique<BlockNeighbourhood>(index); // 28 kB: off the stack
        for (std::size_t i = range.begin(); i != range.end(); ++i) {
            BlockMoves& m = moves[i];
            if (!m.displacement) continue;
            near->load(m);
            m.length = makeBlockBuffer<openvdb::Vec3f>();
            for (int offset = 0; offset < kBlockCells; ++offset) {
                if (!m.displaced[offset]) continue;
                const Coord c = blockOffsetCoord(offset);
                for (int axis = 0; axis < 3; ++axis)
                    m.length[offset][axis] = near->boxLength(c, m.displacement[offset], axis);
                if (!m.moved[offset] && m.length[offset] != openvdb::Vec3f(1.0f)) {
                    m.moved[offset] = true;
                    ++m.movedCount;
                }
            }
        }
    });
}

/// Under pushesStopAtSupports, with the pushes going on only in the `failing` blocks: the moves
/// from the fields asked only at the cells that can move (PushesGoingOn.h); nullopt where the
/// whole fields must be computed. `cellsAsked` receives how many cells were asked, when they were.
std::optional<std::vector<BlockMoves>> movesOnlyWherePushesGoOn(const openvdb::FloatGrid& density,
                                                                const std::vector<Coord>& failing,
                                                                const EveryPushStops& check, ClayBlocks& blocks,
                                                                Owners& ownerOf,
                                                                const std::vector<std::vector<Coord>>& cellsOf,
                                                                const StepRules& rules, int directions,
                                                                std::size_t& cellsAsked)
{
    // With a border of 0 the empty cells beyond the clay would lead lines on without end: the
    // whole fields end them where the clay's blocks end.
    if (rules.moving != 1 || cellsOf.back().empty() || !(rules.border > 0.0f)) return std::nullopt;
    PathCells cells(blocks, ownerOf, rules.border, rules.immobile);
    std::vector<FailingCell> failingCells;
    for (const Coord& origin : failing) {
        const std::uint32_t b = blocks.at(origin);
        check.visitFailing(origin, [&](int offset, int direction) {
            failingCells.push_back({cellId(b, offset), direction});
            return true;
        });
    }
    // The searches may expand about half as many cells as the clay holds: beyond that, the
    // two fields' sweeps over the whole clay cost less.
    const std::size_t budget = std::max<std::size_t>(4096, std::size_t(density.tree().activeVoxelCount() / 2));
    const std::optional<std::vector<CellId>> candidates = cellsBehind(cells, failingCells, budget / 16);
    if (!candidates) return std::nullopt;
    if (candidates->empty()) return std::vector<BlockMoves>{};
    openvdb::CoordBBox immobileBox;
    for (const Coord& c : cellsOf.back()) immobileBox.expand(c);
    // A little below 1 / the densest cell: the searches' float sums round.
    const double cheapestStep = (1.0 / double(densestValue(density.tree()))) * (1.0 - 1e-4);
    CheapestPaths paths(cells, cheapestStep, immobileBox, budget);
    const double offset = rules.params.distanceOffset;
    const GoingOnStep step{rules.tools[0], rules.params.fluidity, offset, rules.cellSplat, directions,
                           [offset](float d1, float d2, double between) { return toolWeight(d1, d2, offset, between); }};
    std::optional<std::vector<BlockMoves>> moves = GoingOnMoves(cells, paths, cellsOf[0], cellsOf.back(), step).run(*candidates);
    if (moves) cellsAsked = candidates->size();
    return moves;
}

/// Adds the wall time since the last lap to a stage.
struct StageClock {
    std::chrono::steady_clock::time_point lap = std::chrono::steady_clock::now();
    void operator()(double& stage)
    {
        const auto now = std::chrono::steady_clock::now();
        stage += std::chrono::duration<double, std::milli>(now - lap).count();
        lap = now;
    }
};

/// The moves from the fields, computed over the whole clay (or within the reach).
std::vector<BlockMoves> movesFromFields(const openvdb::FloatGrid& density, const Attachments& attached,
                                        std::vector<std::vector<Coord>> cellsOf, Owners& ownerOf, ClayBlocks& blocks,
                                        const StepRules& rules, RigidCarry* carry, StageClock& time,
                                        LargeScaleStats::Stages& ms)
{
    const Fields fields = rules.local ? propagateLocally(attached, ownerOf, blocks, rules)
                                      : propagateEverywhere(density, attached, std::move(cellsOf), ownerOf, blocks, rules);
    time(ms.propagate);
    const WholeShifts shifts = carriedShifts(meetingOthers(fields, rules), fields.of.size(), rules, carry);
    std::optional<SupportLines> lines;
    if (rules.params.pushesStopAtSupports && fields.hasImmobile)
        lines.emplace(blocks, fields.of[std::size_t(rules.immobile)].distance, rules.border,
                      pushedDirections(rules.tools));
    return computeDisplacements(reachedBlocks(fields, blocks, rules), blocks, fields, rules, shifts,
                                lines ? &*lines : nullptr);
}

/// The splat's limited anti-diffusion, the tools' and the supports' cells left out.
void sharpen(const std::vector<BlockMoves>& moves, ClayBlocks& blocks, NewDensities& densities,
             const StepRules& rules, const openvdb::FloatGrid* staticDensity)
{
    std::vector<const openvdb::FloatGrid*> toolGrids;
    for (const MovingToolField& tool : rules.tools) toolGrids.push_back(tool.density);
    if (staticDensity) toolGrids.push_back(staticDensity);
    SplatSharpening(moves, blocks, densities, std::move(toolGrids)).run();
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

void RigidCarry::continueFrom(std::size_t tool, double fluidity, openvdb::Vec3d& from, openvdb::Vec3d& lead) const
{
    constexpr double kSlack = 1e-9;
    for (auto e = mRecent.rbegin(); e != mRecent.rend(); ++e) {
        if (e->tool != tool) continue;
        bool caughtUp = true; // from lies between the carry's end and the matter ahead of it
        for (int a = 0; a < 3; ++a) {
            const double free = fluidity * (from[a] - e->position[a]);
            caughtUp = caughtUp && free * e->lead[a] >= 0.0 && std::abs(free) <= std::abs(e->lead[a]) + kSlack
                       && (e->lead[a] != 0.0 || free == 0.0);
        }
        if (!caughtUp) continue;
        from = e->position;
        lead = e->lead;
        return;
    }
}

void RigidCarry::note(std::size_t tool, const openvdb::Vec3d& position, const openvdb::Vec3d& lead)
{
    if (mRecent.size() == kKept) mRecent.erase(mRecent.begin());
    mRecent.push_back({tool, position, lead});
}

LargeScaleStats displaceLargeScale(openvdb::FloatGrid& density, const std::vector<MovingToolField>& tools,
                                   const openvdb::FloatGrid* staticDensity, const openvdb::BoolGrid* fixedCells,
                                   const LargeScaleParams& params, std::vector<Coord>* touched, RigidCarry* carry,
                                   const BlocksInstead* blocksInstead, PushStopMemory* stopMemory)
{
    requireParams(params);
    requireTools(tools);
    if (tools.empty() || params.fluidity == 0.0) return LargeScaleStats{};
    const StepRules rules(tools, params);
    requireWorkingMemory(density, rules);
    LargeScaleStats::Stages ms;
    StageClock time;

    const bool asksStops = params.pushesStopAtSupports && !rules.local;
    const PushStopMemory::Key key{pushedDirections(tools), rules.border, fixedCells,
                                  fixedCells ? fixedCells->tree().activeVoxelCount() : 0};
    LargeScaleStats asked; // how the stops were asked
    const auto stopped = [&](const std::vector<std::vector<Coord>>& cellsOf) { // no field is needed: nothing moves
        time(ms.attach);
        return stoppedStep(cellsOf, rules, carry, asked, ms);
    };
    const bool memoryKnows = asksStops && stopMemory && stopMemory->knows(key);
    if (memoryKnows) {
        std::vector<std::vector<Coord>> toolCells;
        if (stopsAgain(*stopMemory, density, staticDensity, fixedCells, rules, toolCells, asked.stopBlocksAsked))
            return stopped(toolCells);
    }
    Attachments attached;
    attachSources(attached, density, staticDensity, fixedCells, rules);
    ClayBlocks blocks(density);
    const ImmobileProbe probe(staticDensity, fixedCells);
    Owners ownerOf(blocks, attached, rules.local ? &probe : nullptr, rules.immobile);
    std::vector<std::vector<Coord>> cellsOf;
    if (!rules.local) cellsOf = heldCells(attached, rules);
    // Where some push goes on, the blocks holding it, when known (the memory's, or a whole check's).
    std::optional<std::vector<Coord>> failing;
    const bool askOnlyWhereGoingOn = asksStops && params.fieldsOnlyWherePushesGoOn;
    const EveryPushStops check(density, attached, rules.immobile, rules.border, key.directions);
    if (askOnlyWhereGoingOn && memoryKnows) failing = stopMemory->failingBlocks();
    if (asksStops && !memoryKnows) { // a memory that knows answered no: some push goes on
        asked.stopsAskedWhole = true;
        if (askOnlyWhereGoingOn && !cellsOf.back().empty()) {
            failing = failingWhole(check, key, stopMemory);
            if (failing && failing->empty()) return stopped(cellsOf);
        } else if (stopsWhole(check, cellsOf, key, stopMemory)) {
            return stopped(cellsOf);
        }
    }
    time(ms.attach);
    std::optional<std::vector<BlockMoves>> movesAlone;
    if (failing)
        movesAlone = movesOnlyWherePushesGoOn(density, *failing, check, blocks, ownerOf, cellsOf, rules, key.directions,
                                              asked.cellsWherePushesGoOn);
    std::vector<BlockMoves> moves;
    if (movesAlone) {
        moves = std::move(*movesAlone);
        asked.fieldsOnlyWherePushesGoOn = true;
        time(ms.propagate);
    } else {
        moves = movesFromFields(density, attached, std::move(cellsOf), ownerOf, blocks, rules, carry, time, ms);
    }
    if (rules.cellSplat) stretchBoxes(moves, blocks, rules.border);
    time(ms.displace);
    NewDensities densities(blocks);
    splatMatter(moves, blocks, densities);
    time(ms.splat);
    if (params.sharpenSplat) sharpen(moves, blocks, densities, rules, staticDensity);
    time(ms.sharpen);
    writeDensities(density, blocks, densities, touched, blocksInstead);
    time(ms.write);
    LargeScaleStats stats = countCells(moves);
    stats.stopBlocksAsked = asked.stopBlocksAsked;
    stats.stopsAskedWhole = asked.stopsAskedWhole;
    stats.fieldsOnlyWherePushesGoOn = asked.fieldsOnlyWherePushesGoOn;
    stats.cellsWherePushesGoOn = asked.cellsWherePushesGoOn;
    stats.milliseconds = ms;
    return stats;
}

} // namespace vdbclay
