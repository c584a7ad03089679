// Layer 3 of the deformation model, surface tension (Dewaele & Cani 2003, §3.3): keeps the clay
// compact. After the first two layers, matter tends to spread into faint cells that the user does
// not see (the surface is the iso-surface at 0.6) and the border gets softer and softer; a tool
// then pushes invisible matter in front of it, and clay "pops from nowhere" when it crosses the
// iso-value. This layer
// - moves the matter of every faint cell (density below 0.3, the paper's footnote) whose density
//   gradient is flat (below the gradient wanted near the surface) to the closest cells of the
//   clay (the paper: "to closest cells with higher ones"; to any denser cell would let a faint
//   cell a little denser than its neighbours gather them and grow a spike). A neck stretched
//   until its density falls below the threshold thereby loses its matter to the two sides: the
//   object separates into two compact parts;
// - removes crumbs, the small sets of neighbouring cells above the iso-value that broke off the
//   main block, returning their matter to the closest dense cell ("as if the crumb had been eaten
//   up by the clay") so that the mass is kept, or dropping it if the caller asks.
//
// The function works on grids alone, so the layer is testable without a scene.
#pragma once

#include <openvdb/openvdb.h>

#include <cstddef>
#include <vector>

namespace vdbclay {

struct SurfaceTensionParams {
    /// Cells with 0 < density < lowDensity are candidates (the paper's threshold, 0.3). In (0, 1).
    double lowDensity = 0.3;
    /// A candidate gives its matter away when the magnitude of its central-difference gradient,
    /// (d(x+1) - d(x-1)) / 2 per axis (density per voxel), is below this: the border is soft
    /// there. The soft edge of freshly sculpted clay has a gradient of about 0.5 and is left
    /// alone. Finite and >= 0 (0: no cell gives).
    double targetGradient = 0.25;
    /// The surface. Crumbs are components of cells >= iso. In (0, 1).
    double iso = 0.6;
    /// A 6-connected component of at most this many cells >= iso is a crumb. >= 1.
    std::size_t crumbMaxCells = 8;
    /// true: a crumb's matter goes to the closest dense cells (mass kept); false: it is dropped.
    bool returnCrumbs = true;
    /// How far, in 6-neighbour steps, a giving cell looks for the closest cells of the clay, or
    /// denser than itself (1: its six neighbours only). A faint haze detached from the clay needs the reach of its
    /// distance to the clay's border. In [1, 16].
    std::size_t searchRadius = 8;
    /// How far, in 6-neighbour steps from a crumb, the dense cell that takes its matter is looked
    /// for; a crumb with no dense cell within reach is kept as it is. >= 1.
    std::size_t returnRadius = 32;
};

struct SurfaceTensionStats {
    std::size_t cellsMoved = 0;    ///< faint cells that gave their matter away
    std::size_t crumbsRemoved = 0; ///< crumbs returned or dropped
    std::size_t faintLeavesScanned = 0; ///< leaves the faint-cell pass looked at
    /// Matter of the removed crumbs, in density units (sum of densities), given back to the clay
    /// or dropped.
    double crumbMassReturned = 0, crumbMassDropped = 0;
};

/// Applies one pass of surface tension (§3.3) to the clay, in place.
///
/// density: the clay, a fog volume (background 0; a voxel is active iff its value is > 0). Active
///   tiles are allowed (faint tiles are split into leaves first). On return the invariant holds:
///   cells emptied are inactive with value exactly 0.
/// toolDensity: the summed density of all tools in the clay's index space (nullptr: no tools).
///   Cells under a tool (tool density > 0) are left to the tools and to mass conservation: they
///   neither give nor receive, the searches below do not pass through them (matter never jumps
///   through a tool), and a crumb touching a tool is kept (the tool holds it).
/// seeds: cells near which matter changed this step (nullptr: the whole clay). The crumb search
///   starts only from the cells >= iso among the seeds, the cells this pass changed, and their 6
///   face neighbours (a piece that became a crumb holds such a cell), so it costs what changed.
/// faintNear: boxes of cells near which a faint cell's decision may have changed since the last
///   call (the cells changed since, and where the tools' room changed); nullptr: anywhere. A
///   faint cell decides from the densities within searchRadius + 1 steps and the tools within
///   searchRadius, and the givers of the last call were emptied by it: so only the leaves within
///   searchRadius + 1 cells of these boxes can hold a giver, and only they are scanned (in the
///   tree's leaf order, as the whole scan would), with the same result. Faint tiles are then
///   not looked for either: only edits and files make tiles, and a call after them has no
///   faintNear.
///
/// Faint cells (Jacobi: every decision is made from the densities before the pass, so the result
/// does not depend on traversal order or threads). A cell under no tool with 0 < d < lowDensity
/// and |grad d| < targetGradient looks for the closest cells of the clay (density >= iso), level
/// by level of a 6-neighbour breadth-first search up to searchRadius steps; its whole matter goes
/// to the cells of the first level holding any, in proportion to density times 1 + k^4, k the cell's
/// 6-neighbours in the clay (the denser side takes more, and a hollow far more than a tip: fed
/// in proportion to density alone, tips grew into spikes). With none within reach (a haze far from the clay), it goes the same way to the
/// cells of density > d at the first level holding any, so the haze gathers on its densest
/// cells. A cell that finds neither keeps its matter. A giver
/// may receive in the same pass: its new density is what it received. Mass is conserved up to
/// float rounding. Receivers may exceed 1; the mass-conservation layer spreads that excess.
///
/// Crumbs: a 6-connected component of at most crumbMaxCells cells >= iso, found by a search
/// abandoned after crumbMaxCells + 1 cells; each cell is explored once per call. A crumb's matter
/// is its cells plus its halo: the cells 0 < d < iso adjacent to it that touch no other cell >= iso
/// (the soft rim that would otherwise stay as invisible matter). The crumb is removed only if a
/// cell >= iso of a larger component lies within returnRadius steps (through cells under no tool);
/// with returnCrumbs its matter goes to the cells >= iso of larger components at the closest such
/// level, in proportion to their densities. Otherwise it is kept and not counted, so a clay made
/// of small pieces only is never erased. Crumbs are removed one after another in the order they
/// are found, each seeing the clay the earlier ones left: when two crumbs share an eater, the later
/// one's shares use the eater's density after the earlier one fed it, and a faint cell between
/// two crumbs goes with the later one. Independent crumbs (no shared eater, no shared halo
/// neighbour) come out as if all were decided at once (tested against the dense reference).
///
/// Deterministic: the same input gives bit-identical output with any number of threads.
///
/// changed, when given, receives every cell whose density this call wrote (for the layers
/// after, and the relaxation of the next step: a receiver may be over-full).
///
/// Throws InvalidArgument, before touching the grid, when a parameter is out of range. Throws
/// BudgetExceeded when its working memory would pass the memory budget (core/MemoryBudget.h),
/// naming "layer 3's scratch" or "layer 3's crumb search"; the grid is then the same tree as
/// before the call, bit for bit: what the call wrote is put back (changed is left as it was).
SurfaceTensionStats applySurfaceTension(openvdb::FloatGrid& density, const openvdb::FloatGrid* toolDensity,
                                        const SurfaceTensionParams& params,
                                        const std::vector<openvdb::Coord>* seeds = nullptr,
                                        std::vector<openvdb::Coord>* changed = nullptr,
                                        const std::vector<openvdb::CoordBBox>* faintNear = nullptr);

} // namespace vdbclay
