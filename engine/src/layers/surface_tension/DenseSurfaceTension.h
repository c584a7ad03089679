// A plain dense-array implementation of the surface-tension layer (§3.3), the reference the
// sparse layer is checked against. Faint cells: every decision from a snapshot, a breadth-first
// search per faint cell for the closest cells of the clay, shares in proportion to density
// times 1 + k^4, k the cell's 6-neighbours in the clay (or, with none in reach, the closest denser
// cells, shares in proportion to their densities).
// Crumbs: all 6-connected components of cells >= iso labelled once, every decision from a
// snapshot of the densities the faint pass left, then applied.
#pragma once

#include "core/DenseBox.h"

#include <cmath>
#include <vector>

namespace vdbclay::reference {

/// One pass over `clay` in place; returns the number of cells that gave their matter away.
inline std::size_t denseFaintCellPass(const DenseBox& box, std::vector<float>& clay, const std::vector<float>& tool,
                                      double lowDensity, double targetGradient, int searchRadius, double iso)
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
                // Level by level through cells under no tool, until a level holds cells of the
                // clay (>= iso); with none within the radius, the first level holding denser cells.
                for (std::size_t m : marked) seen[m] = 0;
                marked.clear();
                std::vector<std::size_t> level{c}, takers, denser;
                seen[c] = 1;
                marked.push_back(c);
                for (int l = 1; l <= searchRadius && !level.empty() && takers.empty(); ++l) {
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
                    const bool hadDenser = !denser.empty();
                    for (std::size_t n : next) {
                        if (before[n] >= iso) takers.push_back(n);
                        else if (before[n] > d && !hadDenser) denser.push_back(n);
                    }
                    level = std::move(next);
                }
                std::vector<double> weight;
                for (std::size_t n : takers) {
                    const openvdb::Coord at = box.coords(n);
                    int k = 0;
                    for (const auto& s : steps)
                        if (value(at.x() + s[0], at.y() + s[1], at.z() + s[2]) >= iso) ++k;
                    weight.push_back(double(before[n]) * double(1 + k * k * k * k));
                }
                if (takers.empty()) {
                    takers = denser;
                    for (std::size_t n : takers) weight.push_back(before[n]);
                }
                double total = 0.0;
                for (double w : weight) total += w;
                if (total > 0.0) {
                    for (std::size_t i = 0; i < takers.size(); ++i) received[takers[i]] += d * weight[i] / total;
                    gave[c] = 1;
                    ++givers;
                }
            }
    for (std::size_t c = 0; c < box.size(); ++c)
        clay[c] = float((gave[c] ? 0.0 : double(before[c])) + received[c]);
    return givers;
}

struct DenseCrumbStats {
    std::size_t crumbs = 0;
    double massReturned = 0.0, massDropped = 0.0;
    /// Removed crumbs sharing an eater or a neighbouring cell 0 < d < iso with another removed
    /// crumb. The sparse layer removes crumbs one after another, so for these its shares (or
    /// where that neighbour goes) may differ; for the others it must agree.
    std::size_t interacting = 0;
};

/// The crumb pass over `clay` in place. A crumb is a 6-connected component of at most maxCells
/// cells >= iso, none under a tool. Its eaters are the cells >= iso of larger components at the
/// first level of a breadth-first search from all its cells (through cells under no tool, at
/// most returnRadius levels) that holds any; with none it is kept. Its matter is its cells and its
/// halo: the cells 0 < d < iso under no tool next to it (6-neighbours) none of whose own
/// 6-neighbours outside the crumb is >= iso. The matter is cleared, and with returnCrumbs given
/// to the eaters in proportion to their densities. Cells on the box's faces must be empty (the
/// sparse search may pass outside the box; with empty faces that is never shorter).
inline DenseCrumbStats denseCrumbPass(const DenseBox& box, std::vector<float>& clay, const std::vector<float>& tool,
                                      double iso, std::size_t maxCells, std::size_t returnRadius, bool returnCrumbs)
{
    const std::vector<float> before = clay;
    const int steps[6][3] = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
    auto dense = [&](std::size_t c) { return double(before[c]) >= iso; };
    auto neighbours = [&](std::size_t c) {
        std::vector<std::size_t> out;
        const openvdb::Coord at = box.coords(c);
        for (const auto& s : steps)
            if (box.inside(at.x() + s[0], at.y() + s[1], at.z() + s[2]))
                out.push_back(box.at(at.x() + s[0], at.y() + s[1], at.z() + s[2]));
        return out;
    };

    // Label the components of the cells >= iso.
    std::vector<int> label(box.size(), -1);
    std::vector<std::vector<std::size_t>> components;
    for (std::size_t c = 0; c < box.size(); ++c) {
        if (!dense(c) || label[c] >= 0) continue;
        const int id = int(components.size());
        components.emplace_back(1, c);
        label[c] = id;
        for (std::size_t i = 0; i < components[id].size(); ++i)
            for (std::size_t n : neighbours(components[id][i]))
                if (dense(n) && label[n] < 0) {
                    label[n] = id;
                    components[id].push_back(n);
                }
    }
    auto large = [&](std::size_t c) { return dense(c) && components[label[c]].size() > maxCells; };

    DenseCrumbStats stats;
    // For the interaction count: which removed crumb each eater and each faint neighbour belongs
    // to (-1: none yet, -2: several).
    std::vector<int> eaterOf(box.size(), -1), besideOf(box.size(), -1);
    std::vector<std::vector<std::size_t>> touchedBy;
    auto note = [](std::vector<int>& owner, std::size_t c, int id) {
        owner[c] = owner[c] == -1 || owner[c] == id ? id : -2;
    };
    std::vector<char> cleared(box.size(), 0);
    std::vector<double> received(box.size(), 0.0);
    for (const std::vector<std::size_t>& crumb : components) {
        if (crumb.size() > maxCells) continue;
        bool held = false;
        for (std::size_t c : crumb) held = held || tool[c] > 0.0f;
        if (held) continue;
        const int id = label[crumb.front()];
        // Eaters: the first level of the search from the crumb holding cells of larger pieces.
        std::vector<char> seen(box.size(), 0);
        for (std::size_t c : crumb) seen[c] = 1;
        std::vector<std::size_t> level = crumb, eaters;
        for (std::size_t l = 1; l <= returnRadius && eaters.empty() && !level.empty(); ++l) {
            std::vector<std::size_t> next;
            for (std::size_t p : level)
                for (std::size_t n : neighbours(p)) {
                    if (seen[n] || tool[n] > 0.0f) continue;
                    seen[n] = 1;
                    if (large(n)) eaters.push_back(n);
                    else next.push_back(n);
                }
            level = std::move(next);
        }
        if (eaters.empty()) continue;
        // Its matter: its cells and its halo.
        std::vector<std::size_t> matter = crumb;
        std::vector<char> inMatter(box.size(), 0);
        for (std::size_t c : crumb) inMatter[c] = 1;
        for (std::size_t c : crumb)
            for (std::size_t n : neighbours(c)) {
                if (inMatter[n] || !(before[n] > 0.0f) || dense(n) || tool[n] > 0.0f) continue;
                bool heldElsewhere = false;
                for (std::size_t m : neighbours(n)) heldElsewhere = heldElsewhere || (label[m] != id && dense(m));
                if (heldElsewhere) continue;
                inMatter[n] = 1;
                matter.push_back(n);
            }
        std::vector<std::size_t> touched = eaters;
        for (std::size_t e : eaters) note(eaterOf, e, id);
        for (std::size_t c : crumb)
            for (std::size_t n : neighbours(c))
                if (label[n] != id && before[n] > 0.0f && !dense(n)) {
                    note(besideOf, n, id);
                    touched.push_back(n);
                }
        touchedBy.push_back(std::move(touched));
        double mass = 0.0, total = 0.0;
        for (std::size_t c : matter) {
            mass += before[c];
            cleared[c] = 1;
        }
        ++stats.crumbs;
        if (!returnCrumbs) {
            stats.massDropped += mass;
            continue;
        }
        for (std::size_t e : eaters) total += before[e];
        for (std::size_t e : eaters) received[e] += mass * before[e] / total;
        stats.massReturned += mass;
    }
    for (const std::vector<std::size_t>& touched : touchedBy) {
        bool shared = false;
        for (std::size_t c : touched) shared = shared || eaterOf[c] == -2 || besideOf[c] == -2;
        stats.interacting += shared;
    }
    for (std::size_t c = 0; c < box.size(); ++c)
        clay[c] = float((cleared[c] ? 0.0 : double(before[c])) + received[c]);
    return stats;
}

} // namespace vdbclay::reference
