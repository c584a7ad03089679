#include "tools/ToolRoom.h"

#include <openvdb/tools/Prune.h>

#include <algorithm>
#include <bitset>
#include <deque>
#include <unordered_map>

namespace vdbclay {
namespace detail {

ToolRoom::ToolRoom() = default;

namespace {

using openvdb::Coord;

constexpr int kForbiddenShift = 6; // the state's forbidden directions, above its allowed ones
/// The state of a cell no tool covers: every direction allowed, none forbidden.
constexpr int kFreeState = kAllDirections;

/// The neighbour along direction bit i (+x, -x, +y, -y, +z, -z).
Coord neighbourAlong(const Coord& c, int i)
{
    return c + faceStep(i);
}

/// The directions opposite to those of `mask` (+x <-> -x, ...).
int mirrored(int mask)
{
    constexpr int kPositive = directionBit(kPlusX) | directionBit(kPlusY) | directionBit(kPlusZ);
    static_assert(oppositeDirection(kPlusX) == kPlusX + 1, "each - direction is the bit above its +");
    return ((mask & kPositive) << 1) | ((mask >> 1) & kPositive);
}

/// What a tool forbids at a cell where it allows `mask`: the directions into it (within 60
/// degrees of its inward direction). Where it allows all six it knows no outward direction and
/// forbids nothing.
int forbiddenBy(int mask) { return mask == kAllDirections ? 0 : mirrored(mask); }

/// Adds one tool to the room: density summed and clamped; in the state, the directions allowed
/// by all covering tools so far and those forbidden by any.
template<typename Visit>
void addTool(const PlacedTool& tool, openvdb::FloatGrid::Accessor& density, openvdb::Int32Grid::Accessor& state,
             Visit&& beforeWrite)
{
    auto toolDirections = tool.directions->getConstAccessor();
    for (auto it = tool.density->cbeginValueOn(); it; ++it) {
        const float v = *it;
        if (!(v > 0.0f)) continue;
        const Coord c = it.getCoord();
        beforeWrite(c);
        density.setValueOn(c, std::min(1.0f, density.getValue(c) + v));
        const int mask = toolDirections.getValue(c) & kAllDirections;
        const int s = state.getValue(c);
        const int allowed = s & kAllDirections & mask;
        const int forbidden = (s >> kForbiddenShift) | forbiddenBy(mask);
        state.setValueOn(c, allowed | (forbidden << kForbiddenShift));
    }
}

/// Writes the directions of the blocked cells (a tool cell of the state with no direction
/// allowed by all its tools): those no covering tool forbids that step towards the nearest cell
/// that is not blocked, by a breadth-first count of steps through blocked cells; with no such
/// path, all those not forbidden, or all six if none is left. Unweighted shortest steps do not
/// depend on the order of the cells.
template<typename Visit>
void resolveBlocked(const std::vector<Coord>& blocked, openvdb::Int32Grid::Accessor& state,
                    openvdb::Int32Grid::Accessor& directions, Visit&& beforeWrite)
{
    if (blocked.empty()) return;
    const auto isBlocked = [&](const Coord& c) {
        int s;
        return state.probeValue(c, s) && !(s & kAllDirections);
    };
    const auto candidates = [&](const Coord& c) { return ~(state.getValue(c) >> kForbiddenShift) & kAllDirections; };
    openvdb::Int32Tree steps(0);
    openvdb::tree::ValueAccessor<openvdb::Int32Tree> stepAcc(steps);
    std::deque<Coord> queue;
    for (const Coord& c : blocked) {
        const int free = candidates(c);
        for (int i = 0; i < kFaceDirections; ++i)
            if (((free >> i) & 1) && !isBlocked(neighbourAlong(c, i))) {
                stepAcc.setValue(c, 1);
                queue.push_back(c);
                break;
            }
    }
    while (!queue.empty()) {
        const Coord c = queue.front();
        queue.pop_front();
        const int through = stepAcc.getValue(c) + 1;
        for (int i = 0; i < kFaceDirections; ++i) {
            const Coord n = neighbourAlong(c, i);
            // n may step to c along the opposite direction.
            if (isBlocked(n) && !stepAcc.isValueOn(n) && ((candidates(n) >> oppositeDirection(i)) & 1)) {
                stepAcc.setValue(n, through);
                queue.push_back(n);
            }
        }
    }
    for (const Coord& c : blocked) {
        const int free = candidates(c);
        int mask = 0;
        if (stepAcc.isValueOn(c)) {
            const int here = stepAcc.getValue(c);
            for (int i = 0; i < kFaceDirections; ++i) {
                if (!((free >> i) & 1)) continue;
                const Coord n = neighbourAlong(c, i);
                if (!isBlocked(n) || (stepAcc.isValueOn(n) && stepAcc.getValue(n) < here)) mask |= directionBit(i);
            }
        } else {
            mask = free ? free : kAllDirections;
        }
        beforeWrite(c);
        directions.setValueOn(c, mask);
    }
}

/// Of the directions `mask`, those whose neighbour is a full cell of the supports.
int walledDirections(const openvdb::FloatGrid::ConstAccessor& support, const Coord& c, int mask)
{
    int walled = 0;
    for (int i = 0; i < kFaceDirections; ++i)
        if (((mask >> i) & 1) && support.getValue(neighbourAlong(c, i)) >= 1.0f) walled |= directionBit(i);
    return walled;
}

void sortUnique(std::vector<Coord>& cells)
{
    std::sort(cells.begin(), cells.end());
    cells.erase(std::unique(cells.begin(), cells.end()), cells.end());
}

} // namespace

bool ToolRoom::setSupports(const std::vector<const PlacedTool*>& supports)
{
    if (mBuilt && supports == mSupports) return false;
    mDensity = openvdb::FloatGrid::create(0.0f);
    mState = openvdb::Int32Grid::create(kFreeState);
    mSupport = openvdb::FloatGrid::create(0.0f);
    mDirections = openvdb::Int32Grid::create(kAllDirections);
    auto d = mDensity->getAccessor();
    auto st = mState->getAccessor();
    auto m = mDirections->getAccessor();
    auto s = mSupport->getAccessor();
    for (const PlacedTool* tool : supports) {
        addTool(*tool, d, st, [](const Coord&) {});
        for (auto it = tool->density->cbeginValueOn(); it; ++it)
            if (*it > 0.0f) s.setValueOn(it.getCoord(), std::min(1.0f, s.getValue(it.getCoord()) + *it));
    }
    mSupportBlocked.clear();
    for (auto it = mState->cbeginValueOn(); it; ++it) {
        const int allowed = *it & kAllDirections;
        if (allowed) m.setValueOn(it.getCoord(), allowed);
        else mSupportBlocked.push_back(it.getCoord());
    }
    resolveBlocked(mSupportBlocked, st, m, [](const Coord&) {});
    mSupports = supports;
    mBuilt = true;
    mAnySupport = mSupport->activeVoxelCount() > 0;
    mSupportNear = mAnySupport ? mSupport->evalActiveVoxelBoundingBox() : openvdb::CoordBBox();
    mSupportNear.expand(1);
    mSupportLeaves = mDensity->tree().leafCount();
    return true;
}

PlacedTool ToolRoom::combined() const
{
    PlacedTool out;
    out.density = mDensity;
    out.directions = mDirections;
    return out;
}

namespace {

template<typename GridT>
using LeafOf = typename GridT::TreeType::LeafNodeType;

template<typename GridT, typename SavedT>
void saveBlock(typename GridT::Accessor& acc, const Coord& origin, SavedT& saved)
{
    if (const auto* leaf = acc.probeConstLeaf(origin)) saved.leaf = std::make_unique<LeafOf<GridT>>(*leaf);
    else saved.on = acc.probeValue(origin, saved.value);
}

template<typename GridT, typename SavedT>
void restoreBlock(typename GridT::Accessor& acc, const Coord& origin, const SavedT& saved)
{
    auto* leaf = acc.touchLeaf(origin);
    if (saved.leaf) {
        leaf->buffer() = saved.leaf->buffer();
        leaf->setValueMask(saved.leaf->getValueMask());
    } else {
        leaf->fill(saved.value, saved.on);
    }
}

} // namespace

void ToolRoom::Overlay::save(const Coord& cell)
{
    const Coord origin = blockOrigin(cell);
    if (origin == mLastSaved) return;
    mLastSaved = origin;
    if (!mSavedAt.emplace(origin, mSaved.size()).second) return;
    Saved s;
    s.origin = origin;
    auto d = mRoom.mDensity->getAccessor();
    auto st = mRoom.mState->getAccessor();
    auto m = mRoom.mDirections->getAccessor();
    saveBlock<openvdb::FloatGrid>(d, origin, s.density);
    saveBlock<openvdb::Int32Grid>(st, origin, s.state);
    saveBlock<openvdb::Int32Grid>(m, origin, s.directions);
    mSaved.push_back(std::move(s));
}

/// The directions of the cells the moving tools covered (`touchedBlocks`: by block, in the
/// order first written), from their state; returns the cells left with none (blocked).
std::vector<Coord> ToolRoom::Overlay::writeDirections(
    const ToolRoom& room, const std::vector<std::pair<Coord, std::bitset<kBlockCells>>>& touchedBlocks,
    openvdb::Int32Grid::Accessor& st, openvdb::Int32Grid::Accessor& m)
{
    std::vector<Coord> blocked;
    auto support = room.mSupport->getConstAccessor();
    for (const auto& [origin, cells] : touchedBlocks) {
        auto* stateLeaf = st.probeLeaf(origin);
        auto* directionLeaf = m.touchLeaf(origin);
        // Only a block within a cell of the supports can touch their full cells.
        const bool nearSupports = room.mSupportNear.hasOverlap(openvdb::CoordBBox::createCube(origin, kBlockDim));
        for (openvdb::Index i = 0; i < openvdb::Index(kBlockCells); ++i) {
            if (!cells[i]) continue;
            const Coord c = directionLeaf->offsetToGlobalCoord(i);
            const int s = stateLeaf->getValue(i);
            // A moving tool pressed against a support: its outward directions into the support's
            // full cells lead nowhere (no clay fits there, ever), so they are forbidden, and a
            // cell left with none is blocked: its matter leaves along the contact, as where
            // tools overlap, instead of piling up against the support.
            const int walled = nearSupports ? walledDirections(support, c, s & kAllDirections) : 0;
            const int allowed = s & kAllDirections & ~walled;
            if (walled) stateLeaf->setValueOn(i, allowed | (((s >> kForbiddenShift) | walled) << kForbiddenShift));
            if (allowed) directionLeaf->setValueOn(i, allowed);
            else blocked.push_back(c);
        }
    }
    return blocked;
}

ToolRoom::Overlay::Overlay(ToolRoom& room, const std::vector<const PlacedTool*>& moving) : mRoom(room)
{
    // Block by block: each block of the room is saved whole before its first write, and a tool's
    // leaf is written through the room's leaves. The arithmetic per cell is addTool's.
    auto d = room.mDensity->getAccessor();
    auto st = room.mState->getAccessor();
    auto m = room.mDirections->getAccessor();
    const auto saveCell = [&](const Coord& c) { save(c); };
    std::vector<std::pair<Coord, std::bitset<kBlockCells>>> touchedBlocks; // in the order first written
    std::unordered_map<Coord, std::size_t> touchedAt;
    const auto touchedIn = [&](const Coord& origin) -> std::bitset<kBlockCells>& {
        const auto [at, fresh] = touchedAt.emplace(origin, touchedBlocks.size());
        if (fresh) touchedBlocks.emplace_back(origin, std::bitset<kBlockCells>());
        return touchedBlocks[at->second].second;
    };
    for (const PlacedTool* tool : moving) {
        if (tool->density->tree().activeTileCount() > 0) { // placed tools have leaves only; others cell by cell
            addTool(*tool, d, st, [&](const Coord& c) {
                save(c);
                touchedIn(blockOrigin(c))[openvdb::FloatTree::LeafNodeType::coordToOffset(c)] = true;
            });
            continue;
        }
        auto toolDirections = tool->directions->getConstAccessor();
        for (auto leaf = tool->density->tree().cbeginLeaf(); leaf; ++leaf) {
            const Coord origin = leaf->origin();
            const auto* directionLeaf = toolDirections.probeConstLeaf(origin);
            auto* densityLeaf = static_cast<openvdb::FloatTree::LeafNodeType*>(nullptr);
            auto* stateLeaf = static_cast<openvdb::Int32Tree::LeafNodeType*>(nullptr);
            std::bitset<kBlockCells>* touched = nullptr;
            for (auto v = leaf->cbeginValueOn(); v; ++v) {
                const float value = *v;
                if (!(value > 0.0f)) continue;
                if (!touched) {
                    save(origin);
                    densityLeaf = d.touchLeaf(origin);
                    stateLeaf = st.touchLeaf(origin);
                    touched = &touchedIn(origin);
                }
                const openvdb::Index i = v.pos();
                densityLeaf->setValueOn(i, std::min(1.0f, densityLeaf->getValue(i) + value));
                const int mask = (directionLeaf ? directionLeaf->getValue(i) : toolDirections.getValue(v.getCoord()))
                                 & kAllDirections;
                const int s = stateLeaf->getValue(i);
                const int allowed = s & kAllDirections & mask;
                const int forbidden = (s >> kForbiddenShift) | forbiddenBy(mask);
                stateLeaf->setValueOn(i, allowed | (forbidden << kForbiddenShift));
                (*touched)[i] = true;
            }
        }
    }
    // A tool added to a cell only narrows what its tools allow and widens what they forbid, so
    // the supports' blocked cells stay blocked; the search runs again when a moving tool covers a
    // blocked cell, since the paths through the contact may then change.
    std::vector<Coord> blocked = writeDirections(room, touchedBlocks, st, m);
    if (blocked.empty()) return;
    blocked.insert(blocked.end(), room.mSupportBlocked.begin(), room.mSupportBlocked.end());
    sortUnique(blocked);
    resolveBlocked(blocked, st, m, saveCell);
}

std::vector<Coord> ToolRoom::Overlay::blocks() const
{
    std::vector<Coord> origins;
    origins.reserve(mSaved.size());
    for (const Saved& s : mSaved) origins.push_back(s.origin);
    return origins;
}

ToolRoom::Overlay::~Overlay()
{
    auto d = mRoom.mDensity->getAccessor();
    auto st = mRoom.mState->getAccessor();
    auto m = mRoom.mDirections->getAccessor();
    for (const Saved& s : mSaved) {
        restoreBlock<openvdb::FloatGrid>(d, s.origin, s.density);
        restoreBlock<openvdb::Int32Grid>(st, s.origin, s.state);
        restoreBlock<openvdb::Int32Grid>(m, s.origin, s.directions);
    }
    // The leaves the moving tools made stay behind, empty; drop them once they outnumber the
    // supports' own, so that a tool wandering far does not grow the room for ever.
    if (mRoom.mDensity->tree().leafCount() > 2 * mRoom.mSupportLeaves + 256) {
        openvdb::tools::pruneInactive(mRoom.mDensity->tree());
        openvdb::tools::pruneInactive(mRoom.mState->tree());
        openvdb::tools::pruneInactive(mRoom.mDirections->tree());
    }
}

} // namespace detail

PlacedTool overlayTools(const std::vector<const PlacedTool*>& tools, std::size_t supports)
{
    detail::ToolRoom room;
    if (supports == 0 || supports >= tools.size()) {
        room.setSupports(tools);
        return room.combined();
    }
    const auto moving = tools.begin() + std::ptrdiff_t(supports);
    room.setSupports({tools.begin(), moving});
    const detail::ToolRoom::Overlay overlay(room, {moving, tools.end()});
    PlacedTool out; // copies: the overlay is taken off the room when it goes
    out.density = room.density()->deepCopy();
    out.directions = room.directions()->deepCopy();
    return out;
}

} // namespace vdbclay
