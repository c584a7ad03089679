// A plain dense-array implementation of the faint-cell rule of the surface-tension layer
// (§3.3), the reference the sparse layer is checked against: every decision from a snapshot,
// a breadth-first search per faint cell for the closest denser cells, shares in proportion to
// their densities. (Crumbs are left out: the reference cases hold one dense piece only.)
#pragma once

#include "vdbclay/reference/DenseLargeScale.h"

#include <cmath>
#include <vector>

namespace vdbclay::reference {

/// One pass over `clay` in place; returns the number of cells that gave their matter away.
inline std::size_t denseFaintCellPass(const DenseBox& box, std::vector<float>& clay, const std::vector<float>& tool,
                                      double lowDensity, double targetGradient, int searchRadius)
{
    const std::vector<float> before = clay;
    const int steps[6][3] = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
    auto value = [&](int x, int y, int z) { return box.inside(x, y, z) ? double(before[box.at(x, y, z)]) : 0.0; };
    std::vector<double> received(box.size(), 0.0);
    std::vector<char> gave(box.size(), 0);
    std::size_t givers = 0;
    // One visited mask for all searches, reset through the list of cells each search marked:
    // the searches stay independent and the pass costs what it visits, not a box per faint cell.
    std::vector<char> seen(box.size(), 0);
    std::vector<std::size_t> marked;
    for (int x = 0; x < box.nx; ++x)
        for (int y = 0; y < box.ny; ++y)
            for (int z = 0; z < box.nz; ++z) {
                const std::size_t c = box.at(x, y, z);
                const double d = before[c];
                if (!(d > 0.0 && d < lowDensity) || tool[c] > 0.0f) continue;
                const double gx = 0.5 * (value(x + 1, y, z) - value(x - 1, y, z));
                const double gy = 0.5 * (value(x, y + 1, z) - value(x, y - 1, z));
                const double gz = 0.5 * (value(x, y, z + 1) - value(x, y, z - 1));
                if (!(std::sqrt(gx * gx + gy * gy + gz * gz) < targetGradient)) continue;
                // Level by level through cells under no tool, until a level holds denser cells.
                for (std::size_t m : marked) seen[m] = 0;
                marked.clear();
                std::vector<std::size_t> level{c};
                seen[c] = 1;
                marked.push_back(c);
                for (int l = 1; l <= searchRadius && !level.empty(); ++l) {
                    std::vector<std::size_t> next;
                    for (std::size_t cell : level) {
                        const openvdb::Coord at = box.coords(cell);
                        const int cx = at.x(), cy = at.y(), cz = at.z();
                        for (const auto& s : steps) {
                            const int a = cx + s[0], b = cy + s[1], e = cz + s[2];
                            if (!box.inside(a, b, e)) continue;
                            const std::size_t n = box.at(a, b, e);
                            if (seen[n] || tool[n] > 0.0f) continue;
                            seen[n] = 1;
                            marked.push_back(n);
                            next.push_back(n);
                        }
                    }
                    double total = 0.0;
                    for (std::size_t n : next)
                        if (before[n] > d) total += before[n];
                    if (total > 0.0) {
                        for (std::size_t n : next)
                            if (before[n] > d) received[n] += d * before[n] / total;
                        gave[c] = 1;
                        ++givers;
                        break;
                    }
                    level = std::move(next);
                }
            }
    for (std::size_t c = 0; c < box.size(); ++c)
        clay[c] = float((gave[c] ? 0.0 : double(before[c])) + received[c]);
    return givers;
}

} // namespace vdbclay::reference
