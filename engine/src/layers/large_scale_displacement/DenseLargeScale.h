// A plain dense-array implementation of the large-scale displacement layer (§3.1), the
// reference the sparse layer is checked against: the same rules, written the obvious way
// (a textbook Dijkstra with a binary heap, arrays instead of trees), one named step after
// another. The heap orders by (distance, cell index), the order a scan for the nearest
// unsettled cell would settle cells in, so it stays the obvious algorithm while the benchmarks
// can run it on whole scenes.
#pragma once

#include "core/DenseBox.h"
#include "layers/large_scale_displacement/Sharpening.h"
#include "vdbclay/core/Blocks.h"
#include "vdbclay/layers/large_scale_displacement/LargeScaleDisplacement.h"

#include <openvdb/openvdb.h>

#include <algorithm>
#include <array>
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

namespace dense {

inline constexpr float kFar = std::numeric_limits<float>::infinity();
inline constexpr int kNoSource = -1;

/// Whether the cell is in the box and in the clay (denser than the border).
inline bool isClay(const DenseBox& box, const std::vector<float>& clay, float border, int x, int y, int z)
{
    return box.inside(x, y, z) && clay[box.at(x, y, z)] > border;
}

/// Which source holds each cell (kNoSource: none): the clay cells a tool covers and their six
/// neighbours, and the fixed clay cells. The moving tools claim first, then the fixed cells,
/// then the static tool; a cell keeps the first source that claims it.
inline std::vector<int> claimCells(const DenseBox& box, const std::vector<float>& clay,
                                   const std::vector<DenseMovingTool>& tools, const std::vector<float>& staticTool,
                                   const std::vector<char>& fixed, float border)
{
    const int immobile = int(tools.size());
    std::vector<int> owner(box.size(), kNoSource);
    const auto claim = [&](int source, int x, int y, int z) {
        if (isClay(box, clay, border, x, y, z) && owner[box.at(x, y, z)] == kNoSource) owner[box.at(x, y, z)] = source;
    };
    const auto claimAround = [&](int source, const std::vector<float>& tool) {
        for (int x = 0; x < box.nx; ++x)
            for (int y = 0; y < box.ny; ++y)
                for (int z = 0; z < box.nz; ++z) {
                    if (!(tool[box.at(x, y, z)] > 0.0f)) continue;
                    claim(source, x, y, z);
                    for (const auto& s : kFaceOffsets) claim(source, x + s[0], y + s[1], z + s[2]);
                }
    };
    for (int i = 0; i < immobile; ++i) claimAround(i, tools[i].density);
    for (int x = 0; x < box.nx; ++x)
        for (int y = 0; y < box.ny; ++y)
            for (int z = 0; z < box.nz; ++z)
                if (fixed[box.at(x, y, z)]) claim(immobile, x, y, z);
    claimAround(immobile, staticTool);
    return owner;
}

/// One source's pseudo-distance field, and the distance at which it met each source's cells.
struct Field {
    std::vector<float> dist;
    std::vector<double> toSource;
};

/// Dijkstra from the cells of `source`, each step into a clay cell adding 1 / density,
/// stopping at the border and at the cells of the other sources.
inline Field propagate(int source, int sources, const DenseBox& box, const std::vector<float>& clay,
                       const std::vector<int>& owner, float border)
{
    Field f{std::vector<float>(box.size(), kFar), std::vector<double>(sources, double(kFar))};
    std::vector<char> settled(box.size(), 0);
    using Entry = std::pair<float, std::size_t>; // (distance, cell): ties settle in index order
    std::priority_queue<Entry, std::vector<Entry>, std::greater<Entry>> heap;
    for (std::size_t c = 0; c < box.size(); ++c)
        if (owner[c] == source) {
            f.dist[c] = 0.0f;
            heap.push({0.0f, c});
        }
    while (!heap.empty()) {
        const auto [d, best] = heap.top();
        heap.pop();
        if (settled[best] || d != f.dist[best]) continue; // a stale entry: the cell got closer
        settled[best] = 1;
        const openvdb::Coord at = box.coords(best);
        for (const auto& st : kFaceOffsets) {
            const int a = at.x() + st[0], b = at.y() + st[1], c = at.z() + st[2];
            if (!isClay(box, clay, border, a, b, c)) continue;
            const std::size_t n = box.at(a, b, c);
            const float nd = f.dist[best] + 1.0f / clay[n];
            if (owner[n] == source) continue;
            if (owner[n] != kNoSource) {
                f.toSource[owner[n]] = std::min(f.toSource[owner[n]], double(nd));
                continue;
            }
            if (nd < f.dist[n]) {
                f.dist[n] = nd;
                heap.push({nd, n});
            }
        }
    }
    return f;
}

/// The k-rule (§3.1.1) at one cell reached by the sources `r` at pseudo-distances `d` (offset
/// included): sum_i w_i delta_i, w_i = 2 / (|R| (|R| - 1)) * sum_{j != i} (1 - k_ij) / 2, the
/// immobile set moving by 0.
inline openvdb::Vec3d kRule(const std::vector<int>& r, const std::vector<double>& d, const std::vector<Field>& fields,
                            const std::vector<DenseMovingTool>& tools, bool hasImmobile, double offset)
{
    const int immobile = int(tools.size());
    openvdb::Vec3d delta(0.0);
    for (std::size_t a = 0; a < r.size(); ++a) {
        if (r[a] == immobile && hasImmobile) continue;
        double w = 1.0;
        if (r.size() > 1) {
            w = 0.0;
            for (std::size_t b = 0; b < r.size(); ++b) {
                if (b == a) continue;
                const double dab =
                    std::min(fields[r[a]].toSource[r[b]], fields[r[b]].toSource[r[a]]) + 2.0 * offset;
                const double k = dab > 0.0 && dab < double(kFar) ? std::clamp((d[a] - d[b]) / dab, -1.0, 1.0)
                                                                 : (d[a] < d[b] ? -1.0 : 1.0);
                w += 0.5 * (1.0 - k);
            }
            w *= 2.0 / double(r.size() * (r.size() - 1));
        }
        delta += w * tools[r[a]].displacement;
    }
    return delta;
}

/// Whether the line of clay from cell c, one face step at a time along `direction`, reaches a
/// support (a cell of the immobile field at pseudo-distance 0) before it leaves the clay: walked
/// cell by cell, where the layer sweeps blocks.
inline bool lineReachesSupport(const DenseBox& box, const std::vector<float>& clay, const Field& toSupports,
                               float border, std::size_t c, int direction)
{
    const std::array<int, 3>& step = kFaceOffsets[std::size_t(direction)];
    openvdb::Coord at = box.coords(c);
    for (;;) {
        at += openvdb::Coord(step[0], step[1], step[2]);
        if (!box.inside(at.x(), at.y(), at.z())) return false;
        const std::size_t n = box.at(at.x(), at.y(), at.z());
        if (toSupports.dist[n] == 0.0f) return true;
        if (!(clay[n] >= border)) return false;
    }
}

/// Each cell's displacement (0 where no tool reaches) and whether it moves.
struct Displacements {
    std::vector<openvdb::Vec3d> displacement;
    std::vector<char> displaced, moved;
};

/// The displacement of every clay cell some moving tool reaches, scaled by the fluidity.
/// With `stopPushes`, a component of the displacement along a direction of `pushed` is 0 where
/// the cell's line of clay that way reaches a support (LargeScaleParams::pushesStopAtSupports).
inline Displacements displace(const DenseBox& box, const std::vector<float>& clay, const std::vector<Field>& fields,
                              const std::vector<DenseMovingTool>& tools, bool hasImmobile, double fluidity,
                              double offset, float border, bool stopPushes, int pushed)
{
    const int moving = int(tools.size()), sources = int(fields.size());
    Displacements out{std::vector<openvdb::Vec3d>(box.size(), openvdb::Vec3d(0.0)), std::vector<char>(box.size(), 0),
                      std::vector<char>(box.size(), 0)};
    for (std::size_t c = 0; c < box.size(); ++c) {
        bool reachedByTool = false;
        for (int i = 0; i < moving; ++i) reachedByTool = reachedByTool || fields[i].dist[c] < kFar;
        if (!reachedByTool) continue;
        std::vector<int> r;
        std::vector<double> d;
        for (int s = 0; s < sources; ++s)
            if (fields[s].dist[c] < kFar) {
                r.push_back(s);
                d.push_back(fields[s].dist[c] + (fields[s].dist[c] > 0.0f ? offset : 0.0));
            }
        openvdb::Vec3d delta = kRule(r, d, fields, tools, hasImmobile, offset);
        delta *= fluidity;
        if (stopPushes && hasImmobile)
            for (int axis = 0; axis < 3; ++axis) {
                const int direction = directionAlong(axis, delta[axis] > 0.0);
                if (delta[axis] != 0.0 && (pushed & directionBit(direction))
                    && lineReachesSupport(box, clay, fields[std::size_t(moving)], border, c, direction))
                    delta[axis] = 0.0;
            }
        if (clay[c] > 0.0f) {
            out.displacement[c] = delta;
            out.displaced[c] = 1;
            out.moved[c] = delta.lengthSqr() > 1e-14;
        }
    }
    return out;
}

/// A cell whose matter moves: to where, and (Splat::Cell) its box's length along each axis.
struct Move {
    std::size_t cell;
    float matter;
    openvdb::Vec3d to;
    float length[3];
};

/// Splat::Cell: a cell's box length along `axis`, 1 + the displacement's derivative there
/// (central difference over the neighbours in the clay, else one-sided), clamped to [0.25, 3].
inline float boxLength(const DenseBox& box, const std::vector<float>& clay, const Displacements& u, float border,
                       std::size_t c, int axis)
{
    const openvdb::Coord at = box.coords(c);
    openvdb::Coord up = at, down = at;
    up[axis] += 1;
    down[axis] -= 1;
    const bool hasUp = isClay(box, clay, border, up.x(), up.y(), up.z());
    const bool hasDown = isClay(box, clay, border, down.x(), down.y(), down.z());
    const double own = u.displacement[c][axis];
    const double uUp = hasUp ? u.displacement[box.at(up.x(), up.y(), up.z())][axis] : 0.0;
    const double uDown = hasDown ? u.displacement[box.at(down.x(), down.y(), down.z())][axis] : 0.0;
    const double gradient = hasUp && hasDown ? 0.5 * (uUp - uDown)
                            : hasUp          ? uUp - own
                            : hasDown        ? own - uDown
                                             : 0.0;
    return float(std::clamp(1.0 + gradient, 0.25, 3.0));
}

/// The cells whose matter moves: those displaced, and under Splat::Cell also those whose box
/// is not the unit box, even if their displacement is 0.
inline std::vector<Move> movesOf(const DenseBox& box, const std::vector<float>& clay, const Displacements& u,
                                 float border, Splat splat)
{
    std::vector<Move> moves;
    for (std::size_t c = 0; c < box.size(); ++c) {
        if (!u.displaced[c] || (splat == Splat::Point && !u.moved[c])) continue;
        Move m{c, clay[c], box.coords(c).asVec3d() + u.displacement[c], {1.0f, 1.0f, 1.0f}};
        if (splat == Splat::Cell)
            for (int axis = 0; axis < 3; ++axis) m.length[axis] = boxLength(box, clay, u, border, c, axis);
        const bool unitBox = m.length[0] == 1.0f && m.length[1] == 1.0f && m.length[2] == 1.0f;
        if (u.moved[c] || !unitBox) moves.push_back(m);
    }
    return moves;
}

/// Splat::Point: the matter shared trilinearly by the 8 cells around its destination.
inline void splatPoint(const Move& m, const DenseBox& box, std::vector<float>& clay, std::vector<char>& written)
{
    const int bx = int(std::floor(m.to[0])), by = int(std::floor(m.to[1])), bz = int(std::floor(m.to[2]));
    const double fx = m.to[0] - bx, fy = m.to[1] - by, fz = m.to[2] - bz;
    for (int corner = 0; corner < 8; ++corner) {
        const int dx = corner & 1, dy = (corner >> 1) & 1, dz = (corner >> 2) & 1;
        const double w = (dx ? fx : 1.0 - fx) * (dy ? fy : 1.0 - fy) * (dz ? fz : 1.0 - fz);
        if (w <= 0.0) continue;
        const std::size_t n = box.at(bx + dx, by + dy, bz + dz);
        clay[n] = clay[n] + float(m.matter * w);
        written[n] = 1;
    }
}

/// Splat::Cell: each cell near the destination receives the fraction of the box it overlaps.
inline void splatBox(const Move& m, const DenseBox& box, std::vector<float>& clay, std::vector<char>& written)
{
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
                written[n] = 1;
            }
}

/// The splat's sharpening (Sharpening.h) over the cells it wrote and no tool covers: `before`
/// the densities before the splat, `written` those cells, `gave` those whose matter moved.
inline void sharpen(const DenseBox& box, std::vector<float>& clay, const std::vector<float>& before,
                    const std::vector<char>& written, const std::vector<char>& gave, const Displacements& u)
{
    using namespace vdbclay::detail::large_scale;
    const auto along = [&](std::size_t c, int axis) { return gave[c] ? u.displacement[c][axis] : 0.0; };
    const auto stencil = [&](std::size_t c, const std::vector<double>* raise, const std::vector<double>* lower) {
        SharpeningStencil s;
        s.now = clay[c];
        s.before = before[c];
        s.displaced = gave[c];
        for (int axis = 0; axis < 3; ++axis) s.displacement[axis] = along(c, axis);
        const openvdb::Coord at = box.coords(c);
        for (int d = 0; d < kFaceDirections; ++d) {
            const auto& step = kFaceOffsets[std::size_t(d)];
            const int x = at.x() + step[0], y = at.y() + step[1], z = at.z() + step[2];
            SharpeningFace& f = s.face[std::size_t(d)];
            f.written = box.inside(x, y, z) && written[box.at(x, y, z)];
            if (!f.written) continue;
            const std::size_t n = box.at(x, y, z);
            f.now = clay[n];
            f.before = before[n];
            f.displaced = gave[n];
            f.along = along(n, directionAxis(d));
            if (raise) {
                f.raise = (*raise)[n];
                f.lower = (*lower)[n];
            }
        }
        return s;
    };
    std::vector<double> raise(box.size(), 0.0), lower(box.size(), 0.0);
    for (std::size_t c = 0; c < box.size(); ++c)
        if (written[c]) sharpeningLimits(stencil(c, nullptr, nullptr), raise[c], lower[c]);
    std::vector<float> sharpened = clay;
    for (std::size_t c = 0; c < box.size(); ++c)
        if (written[c]) sharpened[c] = sharpenedDensity(stencil(c, &raise, &lower), raise[c], lower[c]);
    clay.swap(sharpened);
}

} // namespace dense

/// Moves the matter of `clay` in place. Sources: each moving tool, then one immobile source made
/// of the fixed cells and the static tool. Cells on the box's faces must be empty (and, for
/// Splat::Cell, the boxes must stay inside: the box's second layer of cells empty too).
inline void denseLargeScale(const DenseBox& box, std::vector<float>& clay, const std::vector<DenseMovingTool>& tools,
                            const std::vector<float>& staticTool, const std::vector<char>& fixed, double fluidity,
                            double offset, float border, Splat splat = Splat::Cell, bool sharpenSplat = true,
                            bool stopPushes = true, int pushedDirections = kAllDirections)
{
    const int immobile = int(tools.size());
    const std::vector<int> owner = dense::claimCells(box, clay, tools, staticTool, fixed, border);
    const bool hasImmobile = std::count(owner.begin(), owner.end(), immobile) > 0;
    const int sources = immobile + (hasImmobile ? 1 : 0);
    std::vector<dense::Field> fields;
    for (int s = 0; s < sources; ++s) fields.push_back(dense::propagate(s, sources, box, clay, owner, border));
    const dense::Displacements u =
        dense::displace(box, clay, fields, tools, hasImmobile, fluidity, offset, border, stopPushes, pushedDirections);
    // Every moved cell gives all its matter, then the cells around its destination receive it.
    const std::vector<dense::Move> moves = dense::movesOf(box, clay, u, border, splat);
    const std::vector<float> before = clay;
    std::vector<char> written(box.size(), 0), gave(box.size(), 0);
    for (const dense::Move& m : moves) {
        clay[m.cell] = 0.0f;
        written[m.cell] = gave[m.cell] = 1;
    }
    for (const dense::Move& m : moves) {
        if (splat == Splat::Point) dense::splatPoint(m, box, clay, written);
        else dense::splatBox(m, box, clay, written);
    }
    if (sharpenSplat) {
        for (std::size_t c = 0; c < box.size(); ++c) {
            bool covered = staticTool[c] > 0.0f;
            for (const DenseMovingTool& t : tools) covered = covered || t.density[c] > 0.0f;
            if (covered) written[c] = 0;
        }
        dense::sharpen(box, clay, before, written, gave, u);
    }
}

} // namespace vdbclay::reference
