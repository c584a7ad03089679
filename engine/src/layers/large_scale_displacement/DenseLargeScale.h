// A plain dense-array implementation of the large-scale displacement layer (§3.1), the
// reference the sparse layer is checked against: the same rules, written the obvious way
// (a textbook Dijkstra with a binary heap, arrays instead of trees). The heap orders by
// (distance, cell index), the order a scan for the nearest unsettled cell would settle cells
// in, so it stays the obvious algorithm while the benchmarks can run it on whole scenes.
#pragma once

#include "core/DenseBox.h"
#include "vdbclay/layers/large_scale_displacement/LargeScaleDisplacement.h"

#include <openvdb/openvdb.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <queue>
#include <utility>
#include <vector>

namespace vdbclay::reference {

struct DenseMovingTool {
    std::vector<float> density;
    openvdb::Vec3d displacement; // constant: a translating tool
};

/// Moves the matter of `clay` in place. Sources: each moving tool, then one immobile source made
/// of the fixed cells and the static tool. Cells on the box's faces must be empty (and, for
/// Splat::Cell, the boxes must stay inside: the box's second layer of cells empty too).
inline void denseLargeScale(const DenseBox& box, std::vector<float>& clay, const std::vector<DenseMovingTool>& tools,
                            const std::vector<float>& staticTool, const std::vector<char>& fixed, double fluidity,
                            double offset, float border, Splat splat = Splat::Cell)
{
    const int moving = int(tools.size()), immobile = moving;
    const int steps[6][3] = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
    std::vector<int> owner(box.size(), -1);
    auto claim = [&](int source, int x, int y, int z) {
        if (box.inside(x, y, z) && clay[box.at(x, y, z)] > border && owner[box.at(x, y, z)] == -1)
            owner[box.at(x, y, z)] = source;
    };
    auto claimAround = [&](int source, const std::vector<float>& tool) {
        for (int x = 0; x < box.nx; ++x)
            for (int y = 0; y < box.ny; ++y)
                for (int z = 0; z < box.nz; ++z) {
                    if (!(tool[box.at(x, y, z)] > 0.0f)) continue;
                    claim(source, x, y, z);
                    for (const auto& s : steps) claim(source, x + s[0], y + s[1], z + s[2]);
                }
    };
    for (int i = 0; i < moving; ++i) claimAround(i, tools[i].density);
    for (int x = 0; x < box.nx; ++x)
        for (int y = 0; y < box.ny; ++y)
            for (int z = 0; z < box.nz; ++z)
                if (fixed[box.at(x, y, z)]) claim(immobile, x, y, z);
    claimAround(immobile, staticTool);
    const bool hasImmobile = std::count(owner.begin(), owner.end(), immobile) > 0;
    const int sources = moving + (hasImmobile ? 1 : 0);

    const float far = std::numeric_limits<float>::infinity();
    std::vector<std::vector<float>> dist(sources, std::vector<float>(box.size(), far));
    std::vector<std::vector<double>> toSource(sources, std::vector<double>(sources, double(far)));
    for (int s = 0; s < sources; ++s) {
        std::vector<char> settled(box.size(), 0);
        using Entry = std::pair<float, std::size_t>; // (distance, cell): ties settle in index order
        std::priority_queue<Entry, std::vector<Entry>, std::greater<Entry>> heap;
        for (std::size_t c = 0; c < box.size(); ++c)
            if (owner[c] == s) {
                dist[s][c] = 0.0f;
                heap.push({0.0f, c});
            }
        while (!heap.empty()) {
            const auto [d, best] = heap.top();
            heap.pop();
            if (settled[best] || d != dist[s][best]) continue; // a stale entry: the cell got closer
            settled[best] = 1;
            const openvdb::Coord at = box.coords(best);
            const int x = at.x(), y = at.y(), z = at.z();
            for (const auto& st : steps) {
                const int a = x + st[0], b = y + st[1], c = z + st[2];
                if (!box.inside(a, b, c)) continue;
                const std::size_t n = box.at(a, b, c);
                if (!(clay[n] > border)) continue;
                const float nd = dist[s][best] + 1.0f / clay[n];
                if (owner[n] == s) continue;
                if (owner[n] != -1) {
                    toSource[s][owner[n]] = std::min(toSource[s][owner[n]], double(nd));
                    continue;
                }
                if (nd < dist[s][n]) {
                    dist[s][n] = nd;
                    heap.push({nd, n});
                }
            }
        }
    }

    // Each cell's displacement (0 where no tool reaches), then the moves.
    std::vector<openvdb::Vec3d> displacement(box.size(), openvdb::Vec3d(0.0));
    std::vector<char> displaced(box.size(), 0), moved(box.size(), 0);
    for (int x = 0; x < box.nx; ++x)
        for (int y = 0; y < box.ny; ++y)
            for (int z = 0; z < box.nz; ++z) {
                const std::size_t c = box.at(x, y, z);
                bool reachedByTool = false;
                for (int i = 0; i < moving; ++i) reachedByTool = reachedByTool || dist[i][c] < far;
                if (!reachedByTool) continue;
                std::vector<int> r;
                std::vector<double> d;
                for (int s = 0; s < sources; ++s)
                    if (dist[s][c] < far) {
                        r.push_back(s);
                        d.push_back(dist[s][c] + (dist[s][c] > 0.0f ? offset : 0.0));
                    }
                openvdb::Vec3d delta(0.0);
                for (std::size_t a = 0; a < r.size(); ++a) {
                    if (r[a] == immobile && hasImmobile) continue;
                    double w = 1.0;
                    if (r.size() > 1) {
                        w = 0.0;
                        for (std::size_t b = 0; b < r.size(); ++b) {
                            if (b == a) continue;
                            const double dab = std::min(toSource[r[a]][r[b]], toSource[r[b]][r[a]]) + 2.0 * offset;
                            const double k = dab > 0.0 && dab < double(far) ? std::clamp((d[a] - d[b]) / dab, -1.0, 1.0)
                                                                            : (d[a] < d[b] ? -1.0 : 1.0);
                            w += 0.5 * (1.0 - k);
                        }
                        w *= 2.0 / double(r.size() * (r.size() - 1));
                    }
                    delta += w * tools[r[a]].displacement;
                }
                delta *= fluidity;
                if (clay[c] > 0.0f) {
                    displacement[c] = delta;
                    displaced[c] = 1;
                    moved[c] = delta.lengthSqr() > 1e-14;
                }
            }

    // Each moved cell's matter goes to the cells its box overlaps: Splat::Point, a unit box
    // shared trilinearly; Splat::Cell, the box stretched along each axis by the displacement's
    // derivative (central difference over the neighbours in the clay, else one-sided), and a
    // cell whose box is not the unit box moves even if its displacement is 0.
    struct Move {
        std::size_t cell;
        float matter;
        openvdb::Vec3d to;
        float length[3];
    };
    std::vector<Move> moves;
    for (std::size_t c = 0; c < box.size(); ++c) {
        if (!displaced[c] || (splat == Splat::Point && !moved[c])) continue;
        const openvdb::Coord at = box.coords(c);
        Move m{c, clay[c], at.asVec3d() + displacement[c], {1.0f, 1.0f, 1.0f}};
        if (splat == Splat::Cell)
            for (int axis = 0; axis < 3; ++axis) {
                openvdb::Coord up = at, down = at;
                up[axis] += 1;
                down[axis] -= 1;
                const bool hasUp = box.inside(up.x(), up.y(), up.z()) && clay[box.at(up.x(), up.y(), up.z())] > border;
                const bool hasDown =
                    box.inside(down.x(), down.y(), down.z()) && clay[box.at(down.x(), down.y(), down.z())] > border;
                const double u = displacement[c][axis];
                const double uUp = hasUp ? displacement[box.at(up.x(), up.y(), up.z())][axis] : 0.0;
                const double uDown = hasDown ? displacement[box.at(down.x(), down.y(), down.z())][axis] : 0.0;
                const double gradient = hasUp && hasDown ? 0.5 * (uUp - uDown)
                                        : hasUp          ? uUp - u
                                        : hasDown        ? u - uDown
                                                         : 0.0;
                m.length[axis] = float(std::clamp(1.0 + gradient, 0.25, 3.0));
            }
        const bool unitBox = m.length[0] == 1.0f && m.length[1] == 1.0f && m.length[2] == 1.0f;
        if (moved[c] || !unitBox) moves.push_back(m);
    }
    for (const Move& m : moves) clay[m.cell] = 0.0f;
    for (const Move& m : moves) {
        if (splat == Splat::Point) {
            const int bx = int(std::floor(m.to[0])), by = int(std::floor(m.to[1])), bz = int(std::floor(m.to[2]));
            const double fx = m.to[0] - bx, fy = m.to[1] - by, fz = m.to[2] - bz;
            for (int corner = 0; corner < 8; ++corner) {
                const int dx = corner & 1, dy = (corner >> 1) & 1, dz = (corner >> 2) & 1;
                const double w = (dx ? fx : 1.0 - fx) * (dy ? fy : 1.0 - fy) * (dz ? fz : 1.0 - fz);
                if (w <= 0.0) continue;
                const std::size_t n = box.at(bx + dx, by + dy, bz + dz);
                clay[n] = clay[n] + float(m.matter * w);
            }
            continue;
        }
        // The overlap of [centre - length / 2, centre + length / 2] with cell i's [i - 1/2, i + 1/2].
        const auto share = [&](int axis, int i) {
            const double length = m.length[axis], lo = m.to[axis] - 0.5 * length, hi = m.to[axis] + 0.5 * length;
            return std::max(0.0, std::min(hi, i + 0.5) - std::max(lo, i - 0.5)) / length;
        };
        const openvdb::Coord centre(int(std::floor(m.to[0] + 0.5)), int(std::floor(m.to[1] + 0.5)),
                                    int(std::floor(m.to[2] + 0.5)));
        for (int x = centre.x() - 2; x <= centre.x() + 2; ++x)
            for (int y = centre.y() - 2; y <= centre.y() + 2; ++y)
                for (int z = centre.z() - 2; z <= centre.z() + 2; ++z) {
                    const double w = share(0, x) * share(1, y) * share(2, z);
                    if (w <= 0.0 || !box.inside(x, y, z)) continue;
                    const std::size_t n = box.at(x, y, z);
                    clay[n] = clay[n] + float(m.matter * w);
                }
    }
}

} // namespace vdbclay::reference
