// A plain dense-array implementation of the surface-tension layer (§3.3), the reference the
// sparse layer is checked against. Faint cells: every decision from a snapshot, a breadth-first
// search per faint cell for the closest cells of the clay, shares in proportion to density
// times 1 + k^4, k the cell's 6-neighbours in the clay (or, with none in reach, the closest denser
// cells, shares in proportion to their densities).
// Crumbs: all 6-connected components of cells >= iso labelled once, every decision from a
// snapshot of the densities the faint pass left, then applied.
#pragma once

#include "core/DenseBox.h"
#include "vdbclay/core/Blocks.h"

#include <cmath>
#include <vector>

namespace vdbclay::reference {

namespace dense_tension {

/// The densities before a pass (every decision reads these) and the tool, over a dense box.
struct Snapshot {
    const DenseBox& box;
    const std::vector<float> before;
    const std::vector<float>& tool;

    /// The density at (x, y, z), 0 outside the box.
    double value(int x, int y, int z) const { return box.inside(x, y, z) ? double(before[box.at(x, y, z)]) : 0.0; }
    /// The face neighbours of cell c inside the box, in the order of the face directions.
    std::vector<std::size_t> neighbours(std::size_t c) const
    {
        std::vector<std::size_t> out;
        const openvdb::Coord at = box.coords(c);
        for (const auto& s : kFaceOffsets)
            if (box.inside(at.x() + s[0], at.y() + s[1], at.z() + s[2]))
                out.push_back(box.at(at.x() + s[0], at.y() + s[1], at.z() + s[2]));
        return out;
    }
};

/// Whether cell (x, y, z) gives: 0 < d < lowDensity, under no tool, and the magnitude of its
/// central-difference gradient below targetGradient.
inline bool givesAway(const Snapshot& snap, int x, int y, int z, double lowDensity, double targetGradient)
{
    const std::size_t c = snap.box.at(x, y, z);
    const double d = snap.before[c];
    if (!(d > 0.0 && d < lowDensity) || snap.tool[c] > 0.0f) return false;
    const double gx = 0.5 * (snap.value(x + 1, y, z) - snap.value(x - 1, y, z));
    const double gy = 0.5 * (snap.value(x, y + 1, z) - snap.value(x, y - 1, z));
    const double gz = 0.5 * (snap.value(x, y, z + 1) - snap.value(x, y, z - 1));
    return std::sqrt(gx * gx + gy * gy + gz * gz) < targetGradient;
}

/// The cells a faint cell c of density d gives to, and their weights: level by level through
/// cells under no tool, until a level holds cells of the clay (>= iso), weighted by density
/// times 1 + k^4 (k: their 6-neighbours in the clay); with none within the radius, the first
/// level holding denser cells, weighted by density.
/// One visited mask for all searches, reset through the list of cells each search marked:
/// the searches stay independent and the pass costs what it visits, not a box per faint cell.
struct SearchMarks {
    std::vector<char> seen;
    std::vector<std::size_t> marked;

    void reset()
    {
        for (std::size_t m : marked) seen[m] = 0;
        marked.clear();
    }
    void mark(std::size_t c)
    {
        seen[c] = 1;
        marked.push_back(c);
    }
};

inline void faintTakers(const Snapshot& snap, std::size_t c, double d, int searchRadius, double iso,
                        SearchMarks& marks, std::vector<std::size_t>& takers, std::vector<double>& weight)
{
    marks.reset();
    std::vector<std::size_t> level{c}, denser;
    marks.mark(c);
    for (int l = 1; l <= searchRadius && !level.empty() && takers.empty(); ++l) {
        std::vector<std::size_t> next;
        for (std::size_t cell : level)
            for (std::size_t n : snap.neighbours(cell)) {
                if (marks.seen[n] || snap.tool[n] > 0.0f) continue;
                marks.mark(n);
                next.push_back(n);
            }
        const bool hadDenser = !denser.empty();
        for (std::size_t n : next) {
            if (snap.before[n] >= iso) takers.push_back(n);
            else if (snap.before[n] > d && !hadDenser) denser.push_back(n);
        }
        level = std::move(next);
    }
    for (std::size_t n : takers) {
        const openvdb::Coord at = snap.box.coords(n);
        int k = 0;
        for (const auto& s : kFaceOffsets)
            if (snap.value(at.x() + s[0], at.y() + s[1], at.z() + s[2]) >= iso) ++k;
        weight.push_back(double(snap.before[n]) * double(1 + k * k * k * k));
    }
    if (takers.empty()) {
        takers = denser;
        for (std::size_t n : takers) weight.push_back(snap.before[n]);
    }
}

} // namespace dense_tension

/// One pass over `clay` in place; returns the number of cells that gave their matter away.
inline std::size_t denseFaintCellPass(const DenseBox& box, std::vector<float>& clay, const std::vector<float>& tool,
                                      double lowDensity, double targetGradient, int searchRadius, double iso)
{
    const dense_tension::Snapshot snap{box, clay, tool};
    std::vector<double> received(box.size(), 0.0);
    std::vector<char> gave(box.size(), 0);
    std::size_t givers = 0;
    dense_tension::SearchMarks marks{std::vector<char>(box.size(), 0), {}};
    for (int x = 0; x < box.nx; ++x)
        for (int y = 0; y < box.ny; ++y)
            for (int z = 0; z < box.nz; ++z) {
                if (!dense_tension::givesAway(snap, x, y, z, lowDensity, targetGradient)) continue;
                const std::size_t c = box.at(x, y, z);
                const double d = snap.before[c];
                std::vector<std::size_t> takers;
                std::vector<double> weight;
                dense_tension::faintTakers(snap, c, d, searchRadius, iso, marks, takers, weight);
                double total = 0.0;
                for (double w : weight) total += w;
                if (total > 0.0) {
                    for (std::size_t i = 0; i < takers.size(); ++i) received[takers[i]] += d * weight[i] / total;
                    gave[c] = 1;
                    ++givers;
                }
            }
    for (std::size_t c = 0; c < box.size(); ++c)
        clay[c] = float((gave[c] ? 0.0 : double(snap.before[c])) + received[c]);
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

namespace dense_tension {

/// The 6-connected components of the cells >= iso, labelled once.
struct Components {
    std::vector<int> label; ///< per cell: its component, -1 below iso
    std::vector<std::vector<std::size_t>> cells;
};

inline bool isDense(const Snapshot& snap, std::size_t c, double iso) { return double(snap.before[c]) >= iso; }

inline Components labelComponents(const Snapshot& snap, double iso)
{
    Components out;
    out.label.assign(snap.box.size(), -1);
    for (std::size_t c = 0; c < snap.box.size(); ++c) {
        if (!isDense(snap, c, iso) || out.label[c] >= 0) continue;
        const int id = int(out.cells.size());
        out.cells.emplace_back(1, c);
        out.label[c] = id;
        for (std::size_t i = 0; i < out.cells[id].size(); ++i)
            for (std::size_t n : snap.neighbours(out.cells[id][i]))
                if (isDense(snap, n, iso) && out.label[n] < 0) {
                    out.label[n] = id;
                    out.cells[id].push_back(n);
                }
    }
    return out;
}

/// A crumb's eaters: the first level of the search from its cells (through cells under no
/// tool, at most returnRadius levels) holding cells of larger pieces.
inline std::vector<std::size_t> crumbEaters(const Snapshot& snap, const Components& pieces,
                                            const std::vector<std::size_t>& crumb, double iso, std::size_t maxCells,
                                            std::size_t returnRadius)
{
    auto large = [&](std::size_t c) { return isDense(snap, c, iso) && pieces.cells[pieces.label[c]].size() > maxCells; };
    std::vector<char> seen(snap.box.size(), 0);
    for (std::size_t c : crumb) seen[c] = 1;
    std::vector<std::size_t> level = crumb, eaters;
    for (std::size_t l = 1; l <= returnRadius && eaters.empty() && !level.empty(); ++l) {
        std::vector<std::size_t> next;
        for (std::size_t p : level)
            for (std::size_t n : snap.neighbours(p)) {
                if (seen[n] || snap.tool[n] > 0.0f) continue;
                seen[n] = 1;
                if (large(n)) eaters.push_back(n);
                else next.push_back(n);
            }
        level = std::move(next);
    }
    return eaters;
}

/// A crumb's matter: its cells and its halo (the cells 0 < d < iso under no tool next to it
/// none of whose own 6-neighbours outside the crumb is >= iso).
inline std::vector<std::size_t> crumbMatter(const Snapshot& snap, const Components& pieces,
                                            const std::vector<std::size_t>& crumb, int id, double iso)
{
    std::vector<std::size_t> matter = crumb;
    std::vector<char> inMatter(snap.box.size(), 0);
    for (std::size_t c : crumb) inMatter[c] = 1;
    for (std::size_t c : crumb)
        for (std::size_t n : snap.neighbours(c)) {
            if (inMatter[n] || !(snap.before[n] > 0.0f) || isDense(snap, n, iso) || snap.tool[n] > 0.0f) continue;
            bool heldElsewhere = false;
            for (std::size_t m : snap.neighbours(n))
                heldElsewhere = heldElsewhere || (pieces.label[m] != id && isDense(snap, m, iso));
            if (heldElsewhere) continue;
            inMatter[n] = 1;
            matter.push_back(n);
        }
    return matter;
}

/// For the interaction count: which removed crumb each eater and each faint neighbour belongs
/// to (-1: none yet, -2: several), and the cells each removed crumb touched.
struct Interactions {
    std::vector<int> eaterOf, besideOf;
    std::vector<std::vector<std::size_t>> touchedBy;

    static void note(std::vector<int>& owner, std::size_t c, int id) { owner[c] = owner[c] == -1 || owner[c] == id ? id : -2; }

    void noteCrumb(const Snapshot& snap, const Components& pieces, const std::vector<std::size_t>& crumb, int id,
                   const std::vector<std::size_t>& eaters, double iso)
    {
        std::vector<std::size_t> touched = eaters;
        for (std::size_t e : eaters) note(eaterOf, e, id);
        for (std::size_t c : crumb)
            for (std::size_t n : snap.neighbours(c))
                if (pieces.label[n] != id && snap.before[n] > 0.0f && !isDense(snap, n, iso)) {
                    note(besideOf, n, id);
                    touched.push_back(n);
                }
        touchedBy.push_back(std::move(touched));
    }

    std::size_t interacting() const
    {
        std::size_t count = 0;
        for (const std::vector<std::size_t>& touched : touchedBy) {
            bool shared = false;
            for (std::size_t c : touched) shared = shared || eaterOf[c] == -2 || besideOf[c] == -2;
            count += shared;
        }
        return count;
    }
};

} // namespace dense_tension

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
    const dense_tension::Snapshot snap{box, clay, tool};
    const std::vector<float>& before = snap.before;
    const dense_tension::Components pieces = dense_tension::labelComponents(snap, iso);
    DenseCrumbStats stats;
    dense_tension::Interactions interactions{std::vector<int>(box.size(), -1), std::vector<int>(box.size(), -1), {}};
    std::vector<char> cleared(box.size(), 0);
    std::vector<double> received(box.size(), 0.0);
    for (const std::vector<std::size_t>& crumb : pieces.cells) {
        if (crumb.size() > maxCells) continue;
        bool held = false;
        for (std::size_t c : crumb) held = held || tool[c] > 0.0f;
        if (held) continue;
        const int id = pieces.label[crumb.front()];
        const std::vector<std::size_t> eaters = dense_tension::crumbEaters(snap, pieces, crumb, iso, maxCells, returnRadius);
        if (eaters.empty()) continue;
        const std::vector<std::size_t> matter = dense_tension::crumbMatter(snap, pieces, crumb, id, iso);
        interactions.noteCrumb(snap, pieces, crumb, id, eaters, iso);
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
    stats.interacting = interactions.interacting();
    for (std::size_t c = 0; c < box.size(); ++c)
        clay[c] = float((cleared[c] ? 0.0 : double(before[c])) + received[c]);
    return stats;
}

} // namespace vdbclay::reference
