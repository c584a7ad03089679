#include "layers/mass_conservation/RoomRoutes.h"

#include "vdbclay/layers/mass_conservation/MassConservation.h"

#include "layers/mass_conservation/RelaxationRules.h"

#include <utility>
#include <optional>

namespace vdbclay::detail {
namespace {

using openvdb::Coord;

/// The grids routesToRoom reads, and what it asks of a cell. Its three phases (the region, the
/// distances to room, the routes) are separate functions so that each reads as its own walk.
class RouteFinder {
public:
    RouteFinder(const openvdb::FloatGrid& density, const openvdb::FloatGrid* toolDensity,
                const openvdb::Int32Grid* allowedDirections, double threshold)
        : mClay(density.getConstAccessor()), mThreshold(threshold), mMargin(roomMargin(threshold))
    {
        if (toolDensity) mTool.emplace(toolDensity->getConstAccessor());
        if (allowedDirections) mAllowed.emplace(allowedDirections->getConstAccessor());
    }

    /// The region: walks of up to `radius` steps from the seeds, through full cells; the cells
    /// with room met on the way end the walks. Values: 1 a full cell of the region, 2 a room
    /// cell. Returns the room cells in the order met.
    std::vector<Coord> walkRegion(const std::vector<Coord>& seeds, int radius, openvdb::Int32Grid& region)
    {
        auto inRegion = region.getAccessor();
        std::vector<Coord> level, next, room;
        for (const Coord& s : seeds) {
            // Only the cells holding excess: the region is then the same whichever superset of
            // them the caller seeds with.
            if (inRegion.getValue(s) || excessOf(mClay.getValue(s), capacity(s), mThreshold) <= 0.0) continue;
            inRegion.setValue(s, 1);
            level.push_back(s);
        }
        for (int step = 0; step < radius && !level.empty(); ++step) {
            next.clear();
            for (const Coord& c : level) stepOutOf(c, inRegion, next, room);
            std::swap(level, next);
        }
        return room;
    }

    /// Distances to room, backwards from the room cells over the region's full cells: a cell
    /// one step closer is a neighbour n of c that c may give to.
    void measureDistances(const std::vector<Coord>& room, openvdb::Int32Grid& region, openvdb::Int32Grid& distance)
    {
        auto inRegion = region.getAccessor();
        auto toRoom = distance.getAccessor();
        for (const Coord& r : room) toRoom.setValue(r, 0);
        std::vector<Coord> level = room, next;
        for (int d = 1; !level.empty(); ++d) {
            next.clear();
            for (const Coord& n : level)
                for (int i = 0; i < kFaceDirections; ++i) {
                    // c = n - step i gives to n along direction i.
                    const Coord c = n - faceStep(i);
                    if (inRegion.getValue(c) != 1 || toRoom.getValue(c) >= 0) continue;
                    if (!((directions(c) >> i) & 1)) continue;
                    toRoom.setValue(c, d);
                    next.push_back(c);
                }
            std::swap(level, next);
        }
    }

    /// Each cell at distance d > 0 gets kRouted and its allowed directions to cells at d - 1.
    void writeRoutes(const openvdb::Int32Grid& distance, openvdb::Int32Grid& routes)
    {
        auto out = routes.getAccessor();
        auto toRoom = distance.getConstAccessor();
        for (auto it = distance.cbeginValueOn(); it; ++it) {
            const int d = *it;
            if (d <= 0) continue;
            const Coord c = it.getCoord();
            const int mask = directions(c);
            int down = 0;
            for (int i = 0; i < kFaceDirections; ++i)
                if (((mask >> i) & 1) && toRoom.getValue(c + faceStep(i)) == d - 1) down |= directionBit(i);
            out.setValue(c, down | kRouted);
        }
    }

private:
    /// One step of the region's walks out of c, in the directions c allows.
    void stepOutOf(const Coord& c, openvdb::Int32Grid::Accessor& inRegion, std::vector<Coord>& next,
                   std::vector<Coord>& room)
    {
        const int mask = directions(c);
        for (int i = 0; i < kFaceDirections; ++i) {
            if (!((mask >> i) & 1)) continue;
            const Coord n = c + faceStep(i);
            // The walks leave the tools and never enter one: excess is not sent into a tool.
            if (inRegion.getValue(n) || underTool(n)) continue;
            if (hasRoom(n)) {
                inRegion.setValue(n, 2);
                room.push_back(n);
            } else {
                inRegion.setValue(n, 1);
                next.push_back(n);
            }
        }
    }

    int directions(const Coord& c) const { return mAllowed ? mAllowed->getValue(c) & kAllDirections : kAllDirections; }
    double capacity(const Coord& c) const { return mTool ? capacityUnder(mTool->getValue(c)) : 1.0; }
    bool hasRoom(const Coord& c) const { return double(mClay.getValue(c)) < capacity(c) - mMargin; }
    bool underTool(const Coord& c) const { return mTool && mTool->getValue(c) > 0.0f; }

    openvdb::FloatGrid::ConstAccessor mClay;
    std::optional<openvdb::FloatGrid::ConstAccessor> mTool;
    std::optional<openvdb::Int32Grid::ConstAccessor> mAllowed;
    double mThreshold, mMargin;
};

} // namespace

openvdb::Int32Grid::Ptr routesToRoom(const openvdb::FloatGrid& density, const openvdb::FloatGrid* toolDensity,
                                     const openvdb::Int32Grid* allowedDirections, double threshold, int radius,
                                     const std::vector<openvdb::Coord>& seeds)
{
    auto routes = openvdb::Int32Grid::create(0);
    RouteFinder finder(density, toolDensity, allowedDirections, threshold);
    openvdb::Int32Grid region(0);
    const std::vector<Coord> room = finder.walkRegion(seeds, radius, region);
    if (room.empty()) return routes;
    openvdb::Int32Grid distance(-1);
    finder.measureDistances(room, region, distance);
    finder.writeRoutes(distance, *routes);
    return routes;
}

} // namespace vdbclay::detail
