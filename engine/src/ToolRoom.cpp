#include "ToolRoom.h"

#include <openvdb/tools/Prune.h>

#include <algorithm>

namespace vdbclay::detail {

ToolRoom::ToolRoom() = default;

namespace {

/// Adds one tool to the room: density summed and clamped, directions from the fullest tool.
template<typename Visit>
void addTool(const PlacedTool& tool, openvdb::FloatGrid::Accessor& density, openvdb::FloatGrid::Accessor& best,
             openvdb::Int32Grid::Accessor& directions, Visit&& beforeWrite)
{
    auto toolDirections = tool.directions->getConstAccessor();
    for (auto it = tool.density->cbeginValueOn(); it; ++it) {
        const float v = *it;
        if (!(v > 0.0f)) continue;
        const openvdb::Coord c = it.getCoord();
        beforeWrite(c);
        density.setValueOn(c, std::min(1.0f, density.getValue(c) + v));
        if (v > best.getValue(c)) {
            best.setValueOn(c, v);
            directions.setValueOn(c, toolDirections.getValue(c));
        }
    }
}

} // namespace

void ToolRoom::setSupports(const std::vector<const PlacedTool*>& supports)
{
    if (mBuilt && supports == mSupports) return;
    mDensity = openvdb::FloatGrid::create(0.0f);
    mBest = openvdb::FloatGrid::create(0.0f);
    mSupport = openvdb::FloatGrid::create(0.0f);
    mDirections = openvdb::Int32Grid::create(kAllToolDirections);
    auto d = mDensity->getAccessor();
    auto b = mBest->getAccessor();
    auto m = mDirections->getAccessor();
    auto s = mSupport->getAccessor();
    for (const PlacedTool* tool : supports) {
        addTool(*tool, d, b, m, [](const openvdb::Coord&) {});
        for (auto it = tool->density->cbeginValueOn(); it; ++it)
            if (*it > 0.0f) s.setValueOn(it.getCoord(), std::min(1.0f, s.getValue(it.getCoord()) + *it));
    }
    mSupports = supports;
    mBuilt = true;
    mAnySupport = mSupport->activeVoxelCount() > 0;
    mSupportLeaves = mDensity->tree().leafCount();
}

ToolRoom::Overlay::Overlay(ToolRoom& room, const std::vector<const PlacedTool*>& moving) : mRoom(room)
{
    auto d = room.mDensity->getAccessor();
    auto b = room.mBest->getAccessor();
    auto m = room.mDirections->getAccessor();
    for (const PlacedTool* tool : moving)
        addTool(*tool, d, b, m, [&](const openvdb::Coord& c) {
            Saved s;
            s.cell = c;
            s.densityOn = d.probeValue(c, s.density);
            s.bestOn = b.probeValue(c, s.best);
            s.directionsOn = m.probeValue(c, s.directions);
            mSaved.push_back(s);
        });
}

ToolRoom::Overlay::~Overlay()
{
    auto d = mRoom.mDensity->getAccessor();
    auto b = mRoom.mBest->getAccessor();
    auto m = mRoom.mDirections->getAccessor();
    // Newest first: a cell two tools cover gets back the value from before the first.
    for (auto s = mSaved.rbegin(); s != mSaved.rend(); ++s) {
        if (s->densityOn) d.setValueOn(s->cell, s->density);
        else d.setValueOff(s->cell, s->density);
        if (s->bestOn) b.setValueOn(s->cell, s->best);
        else b.setValueOff(s->cell, s->best);
        if (s->directionsOn) m.setValueOn(s->cell, s->directions);
        else m.setValueOff(s->cell, s->directions);
    }
    // The leaves the moving tools made stay behind, empty; drop them once they outnumber the
    // supports' own, so that a tool wandering far does not grow the room for ever.
    if (mRoom.mDensity->tree().leafCount() > 2 * mRoom.mSupportLeaves + 256) {
        openvdb::tools::pruneInactive(mRoom.mDensity->tree());
        openvdb::tools::pruneInactive(mRoom.mBest->tree());
        openvdb::tools::pruneInactive(mRoom.mDirections->tree());
    }
}

} // namespace vdbclay::detail
