#include "ToolRoom.h"

#include <openvdb/tools/Prune.h>

#include <algorithm>
#include <deque>

namespace vdbclay {
namespace detail {

ToolRoom::ToolRoom() = default;

namespace {

using openvdb::Coord;

constexpr int kForbiddenShift = 6; // the state's forbidden directions, above its allowed ones
/// The state of a cell no tool covers: every direction allowed, none forbidden.
constexpr int kFreeState = kAllToolDirections;

/// The neighbour along direction bit i (+x, -x, +y, -y, +z, -z).
Coord neighbourAlong(const Coord& c, int i)
{
    Coord n = c;
    n[i / 2] += i & 1 ? -1 : 1;
    return n;
}

/// The directions opposite to those of `mask` (+x <-> -x, ...).
int mirrored(int mask) { return ((mask & 0x15) << 1) | ((mask >> 1) & 0x15); }

/// What a tool forbids at a cell where it allows `mask`: the directions into it (within 60
/// degrees of its inward direction). Where it allows all six it knows no outward direction and
/// forbids nothing.
int forbiddenBy(int mask) { return mask == kAllToolDirections ? 0 : mirrored(mask); }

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
        const int mask = toolDirections.getValue(c) & kAllToolDirections;
        const int s = state.getValue(c);
        const int allowed = s & kAllToolDirections & mask;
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
        return state.probeValue(c, s) && !(s & kAllToolDirections);
    };
    const auto candidates = [&](const Coord& c) { return ~(state.getValue(c) >> kForbiddenShift) & kAllToolDirections; };
    openvdb::Int32Tree steps(0);
    openvdb::tree::ValueAccessor<openvdb::Int32Tree> stepAcc(steps);
    std::deque<Coord> queue;
    for (const Coord& c : blocked) {
        const int free = candidates(c);
        for (int i = 0; i < 6; ++i)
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
        for (int i = 0; i < 6; ++i) {
            const Coord n = neighbourAlong(c, i);
            // n may step to c along the opposite direction.
            if (isBlocked(n) && !stepAcc.isValueOn(n) && ((candidates(n) >> (i ^ 1)) & 1)) {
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
            for (int i = 0; i < 6; ++i) {
                if (!((free >> i) & 1)) continue;
                const Coord n = neighbourAlong(c, i);
                if (!isBlocked(n) || (stepAcc.isValueOn(n) && stepAcc.getValue(n) < here)) mask |= 1 << i;
            }
        } else {
            mask = free ? free : kAllToolDirections;
        }
        beforeWrite(c);
        directions.setValueOn(c, mask);
    }
}

void sortUnique(std::vector<Coord>& cells)
{
    std::sort(cells.begin(), cells.end());
    cells.erase(std::unique(cells.begin(), cells.end()), cells.end());
}

} // namespace

void ToolRoom::setSupports(const std::vector<const PlacedTool*>& supports)
{
    if (mBuilt && supports == mSupports) return;
    mDensity = openvdb::FloatGrid::create(0.0f);
    mState = openvdb::Int32Grid::create(kFreeState);
    mSupport = openvdb::FloatGrid::create(0.0f);
    mDirections = openvdb::Int32Grid::create(kAllToolDirections);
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
        const int allowed = *it & kAllToolDirections;
        if (allowed) m.setValueOn(it.getCoord(), allowed);
        else mSupportBlocked.push_back(it.getCoord());
    }
    resolveBlocked(mSupportBlocked, st, m, [](const Coord&) {});
    mSupports = supports;
    mBuilt = true;
    mAnySupport = mSupport->activeVoxelCount() > 0;
    mSupportLeaves = mDensity->tree().leafCount();
}

PlacedTool ToolRoom::combined() const
{
    PlacedTool out;
    out.density = mDensity;
    out.directions = mDirections;
    return out;
}

ToolRoom::Overlay::Overlay(ToolRoom& room, const std::vector<const PlacedTool*>& moving) : mRoom(room)
{
    auto d = room.mDensity->getAccessor();
    auto st = room.mState->getAccessor();
    auto m = room.mDirections->getAccessor();
    const auto save = [&](const Coord& c) {
        Saved s;
        s.cell = c;
        s.densityOn = d.probeValue(c, s.density);
        s.stateOn = st.probeValue(c, s.state);
        s.directionsOn = m.probeValue(c, s.directions);
        mSaved.push_back(s);
    };
    std::vector<Coord> touched;
    for (const PlacedTool* tool : moving)
        addTool(*tool, d, st, [&](const Coord& c) {
            save(c);
            touched.push_back(c);
        });
    sortUnique(touched);
    // A tool added to a cell only narrows what its tools allow and widens what they forbid, so
    // the supports' blocked cells stay blocked; the search runs again when a moving tool covers a
    // blocked cell, since the paths through the contact may then change.
    std::vector<Coord> blocked;
    for (const Coord& c : touched) {
        const int allowed = st.getValue(c) & kAllToolDirections;
        if (allowed) m.setValueOn(c, allowed);
        else blocked.push_back(c);
    }
    if (blocked.empty()) return;
    blocked.insert(blocked.end(), room.mSupportBlocked.begin(), room.mSupportBlocked.end());
    sortUnique(blocked);
    resolveBlocked(blocked, st, m, save);
}

ToolRoom::Overlay::~Overlay()
{
    auto d = mRoom.mDensity->getAccessor();
    auto st = mRoom.mState->getAccessor();
    auto m = mRoom.mDirections->getAccessor();
    // Newest first: a cell written several times gets back the value from before the first.
    for (auto s = mSaved.rbegin(); s != mSaved.rend(); ++s) {
        if (s->densityOn) d.setValueOn(s->cell, s->density);
        else d.setValueOff(s->cell, s->density);
        if (s->stateOn) st.setValueOn(s->cell, s->state);
        else st.setValueOff(s->cell, s->state);
        if (s->directionsOn) m.setValueOn(s->cell, s->directions);
        else m.setValueOff(s->cell, s->directions);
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

PlacedTool overlayTools(const std::vector<const PlacedTool*>& tools)
{
    detail::ToolRoom room;
    room.setSupports(tools);
    return room.combined();
}

} // namespace vdbclay
