// A dense reference of conserveMass (paper §3.2) for the tests: the same rules on plain arrays,
// written to be obviously right rather than fast. It seeds every cell holding excess in index
// order (x slowest, z fastest), which is the order conserveMass seeds in by default.
#pragma once

#include "vdbclay/layers/mass_conservation/MassConservation.h"

#include "layers/mass_conservation/RelaxationRules.h"

#include <openvdb/openvdb.h>

#include <algorithm>
#include <cstddef>
#include <deque>
#include <stdexcept>
#include <vector>

namespace vdbclay::reference {

/// The cells [origin, origin + dims), stored x slowest and z fastest.
struct DenseRegion {
    openvdb::Coord origin;
    openvdb::Coord dims;

    std::size_t size() const { return std::size_t(dims.x()) * dims.y() * dims.z(); }
    bool contains(const openvdb::Coord& c) const
    {
        const openvdb::Coord r = c - origin;
        return r.x() >= 0 && r.y() >= 0 && r.z() >= 0 && r.x() < dims.x() && r.y() < dims.y() && r.z() < dims.z();
    }
    std::size_t index(const openvdb::Coord& c) const
    {
        const openvdb::Coord r = c - origin;
        return (std::size_t(r.x()) * dims.y() + r.y()) * dims.z() + r.z();
    }
    openvdb::Coord coord(std::size_t i) const
    {
        const int z = int(i % dims.z());
        const int y = int(i / dims.z() % dims.y());
        const int x = int(i / dims.z() / dims.y());
        return origin + openvdb::Coord(x, y, z);
    }
};

struct DenseMassResult {
    std::size_t iterations = 0;
    bool converged = false;
};

namespace dense_mass {

/// The cells of a dense problem and the rules that read them, as conserveMass states them.
struct Cells {
    const DenseRegion& box;
    std::vector<float>& density;
    const std::vector<float>& tool;
    const std::vector<int>& directions;
    const MassConservationParams& params;

    double capacity(std::size_t i) const { return std::max(0.0, 1.0 - double(tool[i])); }
    double excess(std::size_t i) const
    {
        const double d = density[i];
        return d > params.excessThreshold * capacity(i) ? d - capacity(i) : 0.0;
    }
    /// Room: density < capacity - max(0.1, threshold - 1), a tenth of the cell free, or the
    /// smallest excess moved.
    bool hasRoom(std::size_t i) const
    {
        const double margin = std::max(0.1, params.excessThreshold - 1.0);
        return double(density[i]) < capacity(i) - margin;
    }
    bool allows(std::size_t i, int b) const { return (directions[i] & directionBit(b)) != 0; }
    /// The index of the neighbour of cell i along direction b, or none outside the box.
    bool neighbour(std::size_t i, int b, std::size_t& j) const
    {
        const openvdb::Coord n = box.coord(i) + faceStep(b);
        if (!box.contains(n)) return false;
        j = box.index(n);
        return true;
    }
};

/// The route region: walks of up to routeRadius steps from the cells holding excess, in
/// allowed directions through full cells, never into a cell under a tool; a cell with room
/// ends a walk. region: 1 full, 2 room. Returns the room cells.
inline std::vector<std::size_t> routeRegion(const Cells& cells, std::vector<int>& region)
{
    std::vector<std::size_t> level, room;
    for (std::size_t i = 0; i < cells.box.size(); ++i)
        if (cells.excess(i) > 0.0) {
            region[i] = 1;
            level.push_back(i);
        }
    for (int step = 0; step < cells.params.routeRadius; ++step) {
        std::vector<std::size_t> next;
        for (std::size_t i : level)
            for (int b = 0; b < kFaceDirections; ++b) {
                std::size_t j;
                if (!cells.allows(i, b) || !cells.neighbour(i, b, j)) continue;
                if (region[j] || cells.tool[j] > 0.0f) continue;
                region[j] = cells.hasRoom(j) ? 2 : 1;
                (region[j] == 2 ? room : next).push_back(j);
            }
        level = next;
    }
    return room;
}

/// The distance of each full cell of the region to the closest room cell, backwards from the
/// room cells along the directions the cells allow (-1: room not reached).
inline std::vector<int> roomDistances(const Cells& cells, const std::vector<int>& region,
                                      const std::vector<std::size_t>& room)
{
    std::vector<int> distance(cells.box.size(), -1);
    for (std::size_t r : room) distance[r] = 0;
    std::vector<std::size_t> level = room;
    for (int d = 1; !level.empty(); ++d) {
        std::vector<std::size_t> next;
        for (std::size_t j : level)
            for (int b = 0; b < kFaceDirections; ++b) {
                // Cell i, one step back along b, gives to j along b.
                std::size_t i;
                if (!cells.neighbour(j, oppositeDirection(b), i)) continue;
                if (region[i] != 1 || distance[i] >= 0 || !cells.allows(i, b)) continue;
                distance[i] = d;
                next.push_back(i);
            }
        level = next;
    }
    return distance;
}

/// Routes (params.routeRadius > 0): each full cell's allowed directions one step closer to
/// room; 0: not routed.
inline std::vector<int> routes(const Cells& cells)
{
    std::vector<int> route(cells.box.size(), 0);
    if (cells.params.routeRadius <= 0) return route;
    std::vector<int> region(cells.box.size(), 0);
    const std::vector<int> distance = roomDistances(cells, region, routeRegion(cells, region));
    for (std::size_t i = 0; i < cells.box.size(); ++i) {
        if (distance[i] <= 0) continue;
        for (int b = 0; b < kFaceDirections; ++b) {
            std::size_t j;
            if (cells.allows(i, b) && cells.neighbour(i, b, j) && distance[j] == distance[i] - 1)
                route[i] |= directionBit(b);
        }
    }
    return route;
}

/// fillFirst, for cell i whose excess follows no route: the allowed directions to the
/// neighbours with room that have most other neighbours holding matter, and among those the
/// ones nearest to full (the choice itself: detail::fillFirstDirections); 0 when none has room.
inline int fillFirstMask(const Cells& cells, std::size_t i)
{
    const auto roomLeft = [&](int b, double& left) {
        std::size_t j;
        if (!cells.neighbour(i, b, j) || cells.tool[j] > 0.0f || !cells.hasRoom(j)) return false;
        left = cells.capacity(j) - double(cells.density[j]);
        return true;
    };
    const auto held = [&](int b) {
        std::size_t j, m;
        cells.neighbour(i, b, j); // asked only of a neighbour roomLeft found in the box
        int count = 0;
        for (int k = 0; k < kFaceDirections; ++k)
            if (k != oppositeDirection(b) && cells.neighbour(j, k, m) && cells.density[m] > 0.0f) ++count;
        return count;
    };
    return detail::fillFirstDirections(cells.directions[i], roomLeft, held);
}

/// One pop of cell i: its excess (or min(density, 1.2 excess) with overMove) goes in equal
/// shares to the neighbours of `mask`; each receiver now holding excess is queued.
inline void give(Cells& cells, std::size_t i, double e, int mask, bool overMove, std::deque<std::size_t>& queue,
                 std::vector<bool>& queued)
{
    int count = 0;
    for (int b = 0; b < kFaceDirections; ++b)
        if (mask & directionBit(b)) ++count;
    if (count == 0) return;
    std::vector<float>& density = cells.density;
    const double d = density[i];
    const double moved = overMove ? std::min(d, 1.2 * e) : e;
    const double share = moved / count;
    density[i] = std::max(0.0f, float(d - moved));
    for (int b = 0; b < kFaceDirections; ++b) {
        if (!(mask & directionBit(b))) continue;
        std::size_t j;
        if (!cells.neighbour(i, b, j)) throw std::out_of_range("matter reached the border of the dense box");
        density[j] = float(double(density[j]) + share);
        if (!queued[j] && cells.excess(j) > 0.0) {
            queue.push_back(j);
            queued[j] = true;
        }
    }
}

} // namespace dense_mass

/// density, tool and directions hold one value per cell of box (tool: 0 where there is none;
/// directions: kAllDirections where unrestricted). Throws std::out_of_range when matter would
/// leave the box: the caller must give a box with room around the clay.
inline DenseMassResult denseConserveMass(const DenseRegion& box, std::vector<float>& density,
                                         const std::vector<float>& tool, const std::vector<int>& directions,
                                         const MassConservationParams& params)
{
    dense_mass::Cells cells{box, density, tool, directions, params};
    const std::vector<int> route = dense_mass::routes(cells);
    std::vector<int> routeUses(box.size(), 0);
    std::deque<std::size_t> queue;
    std::vector<bool> queued(box.size(), false);
    for (std::size_t i = 0; i < box.size(); ++i) {
        if (cells.excess(i) > 0.0) {
            queue.push_back(i);
            queued[i] = true;
        }
    }
    DenseMassResult result;
    while (!queue.empty() && result.iterations < params.maxIterations) {
        const std::size_t i = queue.front();
        queue.pop_front();
        queued[i] = false;
        ++result.iterations;
        const double e = cells.excess(i);
        if (e <= 0.0) continue;
        // A routed cell gives only towards the closest room, and exactly its excess, for its
        // first 16 pops; after that, and elsewhere, the paper's rule.
        const bool routed = route[i] && routeUses[i] < 16;
        if (routed) ++routeUses[i];
        // fillFirst: a cell following no route gives its excess whole to the hollow of the
        // surface next to it (then the neighbour nearest to full), if a neighbour has room.
        const int fill = !routed && params.fillFirst ? dense_mass::fillFirstMask(cells, i) : 0;
        const int mask = routed ? route[i] : fill ? fill : directions[i];
        dense_mass::give(cells, i, e, mask, params.overMove && !routed && !fill, queue, queued);
    }
    result.converged = queue.empty();
    return result;
}

} // namespace vdbclay::reference
