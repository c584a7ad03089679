// A dense reference of conserveMass (paper §3.2) for the tests: the same rules on plain arrays,
// written to be obviously right rather than fast. It seeds every cell holding excess in index
// order (x slowest, z fastest), which is the order conserveMass seeds in by default.
#pragma once

#include "vdbclay/layers/mass_conservation/MassConservation.h"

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

/// density, tool and directions hold one value per cell of box (tool: 0 where there is none;
/// directions: kAllDirections where unrestricted). Throws std::out_of_range when matter would
/// leave the box: the caller must give a box with room around the clay.
inline DenseMassResult denseConserveMass(const DenseRegion& box, std::vector<float>& density,
                                         const std::vector<float>& tool, const std::vector<int>& directions,
                                         const MassConservationParams& params)
{
    auto capacity = [&](std::size_t i) { return std::max(0.0, 1.0 - double(tool[i])); };
    auto excess = [&](std::size_t i) {
        const double d = density[i];
        return d > params.excessThreshold * capacity(i) ? d - capacity(i) : 0.0;
    };

    // Routes (params.routeRadius > 0): from the cells holding excess, walks of up to routeRadius
    // steps in allowed directions through full cells, never into a cell under a tool; a cell
    // with room (density < capacity - max(0.1, threshold - 1): a tenth of the cell free, or the
    // smallest excess moved) ends a walk. Then the distance to the closest such room cell,
    // backwards, and each full cell's allowed directions one step closer.
    const double margin = std::max(0.1, params.excessThreshold - 1.0);
    auto hasRoom = [&](std::size_t i) { return double(density[i]) < capacity(i) - margin; };
    std::vector<int> route(box.size(), 0); // 0: not routed; else the directions to take
    if (params.routeRadius > 0) {
        std::vector<int> region(box.size(), 0); // 1 full, 2 room
        std::vector<std::size_t> level, room;
        for (std::size_t i = 0; i < box.size(); ++i)
            if (excess(i) > 0.0) {
                region[i] = 1;
                level.push_back(i);
            }
        for (int step = 0; step < params.routeRadius; ++step) {
            std::vector<std::size_t> next;
            for (std::size_t i : level)
                for (int b = 0; b < 6; ++b) {
                    if (!(directions[i] & (1 << b))) continue;
                    const openvdb::Coord n = box.coord(i).offsetBy(kNeighbourOffsets[b][0], kNeighbourOffsets[b][1],
                                                                   kNeighbourOffsets[b][2]);
                    if (!box.contains(n)) continue;
                    const std::size_t j = box.index(n);
                    if (region[j] || tool[j] > 0.0f) continue;
                    region[j] = hasRoom(j) ? 2 : 1;
                    (region[j] == 2 ? room : next).push_back(j);
                }
            level = next;
        }
        std::vector<int> distance(box.size(), -1);
        for (std::size_t r : room) distance[r] = 0;
        level = room;
        for (int d = 1; !level.empty(); ++d) {
            std::vector<std::size_t> next;
            for (std::size_t j : level)
                for (int b = 0; b < 6; ++b) {
                    const openvdb::Coord c = box.coord(j).offsetBy(-kNeighbourOffsets[b][0], -kNeighbourOffsets[b][1],
                                                                   -kNeighbourOffsets[b][2]);
                    if (!box.contains(c)) continue;
                    const std::size_t i = box.index(c);
                    if (region[i] != 1 || distance[i] >= 0 || !(directions[i] & (1 << b))) continue;
                    distance[i] = d;
                    next.push_back(i);
                }
            level = next;
        }
        for (std::size_t i = 0; i < box.size(); ++i) {
            if (distance[i] <= 0) continue;
            for (int b = 0; b < 6; ++b) {
                if (!(directions[i] & (1 << b))) continue;
                const openvdb::Coord n =
                    box.coord(i).offsetBy(kNeighbourOffsets[b][0], kNeighbourOffsets[b][1], kNeighbourOffsets[b][2]);
                if (box.contains(n) && distance[box.index(n)] == distance[i] - 1) route[i] |= 1 << b;
            }
        }
    }

    std::vector<int> routeUses(box.size(), 0);
    std::deque<std::size_t> queue;
    std::vector<bool> queued(box.size(), false);
    for (std::size_t i = 0; i < box.size(); ++i) {
        if (excess(i) > 0.0) {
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

        const double e = excess(i);
        if (e <= 0.0) continue;
        // A routed cell gives only towards the closest room, and exactly its excess, for its
        // first 16 pops; after that, and elsewhere, the paper's rule.
        const bool routed = route[i] && routeUses[i] < 16;
        if (routed) ++routeUses[i];
        const int mask = routed ? route[i] : directions[i];
        const bool overMove = params.overMove && !routed;
        int count = 0;
        for (int b = 0; b < 6; ++b)
            if (mask & (1 << b)) ++count;
        if (count == 0) continue;

        const double d = density[i];
        const double moved = overMove ? std::min(d, 1.2 * e) : e;
        const double share = moved / count;
        density[i] = std::max(0.0f, float(d - moved));

        const openvdb::Coord c = box.coord(i);
        for (int b = 0; b < 6; ++b) {
            if (!(mask & (1 << b))) continue;
            const openvdb::Coord n =
                c.offsetBy(kNeighbourOffsets[b][0], kNeighbourOffsets[b][1], kNeighbourOffsets[b][2]);
            if (!box.contains(n)) throw std::out_of_range("matter reached the border of the dense box");
            const std::size_t j = box.index(n);
            density[j] = float(double(density[j]) + share);
            if (!queued[j] && excess(j) > 0.0) {
                queue.push_back(j);
                queued[j] = true;
            }
        }
    }
    result.converged = queue.empty();
    return result;
}

} // namespace vdbclay::reference
