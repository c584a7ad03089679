// A dense reference of conserveMass (paper §3.2) for the tests: the same rules on plain arrays,
// written to be obviously right rather than fast. It seeds every cell holding excess in index
// order (x slowest, z fastest), which is the order conserveMass seeds in by default.
#pragma once

#include "vdbclay/MassConservation.h"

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
        const int mask = directions[i];
        int count = 0;
        for (int b = 0; b < 6; ++b)
            if (mask & (1 << b)) ++count;
        if (count == 0) continue;

        const double d = density[i];
        const double moved = params.overMove ? std::min(d, 1.2 * e) : e;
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
