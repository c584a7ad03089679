#include "layers/mass_conservation/RoomRoutes.h"

#include "vdbclay/layers/mass_conservation/MassConservation.h"

#include "layers/mass_conservation/RelaxationRules.h"

#include <utility>
#include <optional>

namespace vdbclay::detail {

openvdb::Int32Grid::Ptr routesToRoom(const openvdb::FloatGrid& density, const openvdb::FloatGrid* toolDensity,
                                     const openvdb::Int32Grid* allowedDirections, double threshold, int radius,
                                     const std::vector<openvdb::Coord>& seeds)
{
    using openvdb::Coord;
    auto routes = openvdb::Int32Grid::create(0);
    auto clay = density.getConstAccessor();
    std::optional<openvdb::FloatGrid::ConstAccessor> tool;
    if (toolDensity) tool.emplace(toolDensity->getConstAccessor());
    std::optional<openvdb::Int32Grid::ConstAccessor> allowed;
    if (allowedDirections) allowed.emplace(allowedDirections->getConstAccessor());
    const auto directions = [&](const Coord& c) { return allowed ? allowed->getValue(c) & kAllDirections : kAllDirections; };
    const double margin = roomMargin(threshold);
    const auto capacity = [&](const Coord& c) { return tool ? capacityUnder(tool->getValue(c)) : 1.0; };
    const auto hasRoom = [&](const Coord& c) { return double(clay.getValue(c)) < capacity(c) - margin; };
    const auto underTool = [&](const Coord& c) { return tool && tool->getValue(c) > 0.0f; };
    const auto neighbour = [](const Coord& c, int i) {
        return c.offsetBy(kNeighbourOffsets[i][0], kNeighbourOffsets[i][1], kNeighbourOffsets[i][2]);
    };

    // The region: walks of up to `radius` steps from the seeds, through full cells; the cells
    // with room met on the way end the walks. Values: 1 a full cell of the region, 2 a room cell.
    openvdb::Int32Grid region(0);
    auto inRegion = region.getAccessor();
    std::vector<Coord> level, next, room;
    for (const Coord& s : seeds) {
        // Only the cells holding excess: the region is then the same whichever superset of
        // them the caller seeds with.
        if (inRegion.getValue(s) || excessOf(clay.getValue(s), capacity(s), threshold) <= 0.0) continue;
        inRegion.setValue(s, 1);
        level.push_back(s);
    }
    for (int step = 0; step < radius && !level.empty(); ++step) {
        next.clear();
        for (const Coord& c : level) {
            const int mask = directions(c);
            for (int i = 0; i < 6; ++i) {
                if (!((mask >> i) & 1)) continue;
                const Coord n = neighbour(c, i);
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
        std::swap(level, next);
    }
    if (room.empty()) return routes;

    // Distances to room, backwards from the room cells over the region's full cells: a cell one
    // step closer is a neighbour n of c that c may give to.
    openvdb::Int32Grid distance(-1);
    auto toRoom = distance.getAccessor();
    for (const Coord& r : room) toRoom.setValue(r, 0);
    level = room;
    for (int d = 1; !level.empty(); ++d) {
        next.clear();
        for (const Coord& n : level)
            for (int i = 0; i < 6; ++i) {
                // c = n - step i gives to n along direction i.
                const Coord c = n.offsetBy(-kNeighbourOffsets[i][0], -kNeighbourOffsets[i][1], -kNeighbourOffsets[i][2]);
                if (inRegion.getValue(c) != 1 || toRoom.getValue(c) >= 0) continue;
                if (!((directions(c) >> i) & 1)) continue;
                toRoom.setValue(c, d);
                next.push_back(c);
            }
        std::swap(level, next);
    }

    auto out = routes->getAccessor();
    for (auto it = distance.cbeginValueOn(); it; ++it) {
        const int d = *it;
        if (d <= 0) continue;
        const Coord c = it.getCoord();
        const int mask = directions(c);
        int down = 0;
        for (int i = 0; i < 6; ++i)
            if (((mask >> i) & 1) && toRoom.getValue(neighbour(c, i)) == d - 1) down |= 1 << i;
        out.setValue(c, down | kRouted);
    }
    return routes;
}

} // namespace vdbclay::detail
