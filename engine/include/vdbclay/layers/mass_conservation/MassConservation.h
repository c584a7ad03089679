// Layer 2 of the deformation model, mass conservation (Dewaele & Cani 2003, §3.2): matter in
// excess of what a cell can hold is pushed to its six neighbours, which pass on what they cannot
// hold in turn, until it reaches cells with room, usually at the clay's border. This is what
// makes the rim around a print and keeps the volume of the clay constant.
//
// - §3.2.1: a cell holds excess when its density exceeds what it can hold (1 in free space).
// - §3.2.2: a tool takes room: the capacity of a cell is 1 minus the tools' density there, so all
//   matter under a full tool is excess; inside a tool matter may only leave in the allowed
//   (outward) directions, so that a tool pushes matter in front of it instead of through itself.
// - §3.2.3: a FIFO queue of the cells that may hold excess, a flag per cell keeping a cell from
//   being queued twice; the 1.01 convergence threshold; a cap on iterations whose leftover is
//   carried to the next call, never lost; moving more than the excess since a sixth comes back.
//
// The function works on grids alone, so the layer is testable without a scene.
#pragma once

#include "vdbclay/core/Blocks.h"

#include <openvdb/openvdb.h>

#include <array>
#include <cstddef>
#include <vector>

namespace vdbclay {

struct MassConservationParams {
    /// A cell holds excess when density > excessThreshold * capacity (§3.2.3: "a threshold a bit
    /// higher than 1"). Finite and >= 1; larger converges faster but lets the clay swell a little.
    double excessThreshold = 1.01;
    /// Queue pops per call, > 0. The cells still queued keep their excess; the next call finds it.
    /// A guard against a relaxation that would run for minutes (about 2 s at 5 M pops/s), not a
    /// speed setting: a capped step carries its excess into the next, which then pays for it
    /// again (docs/design.md, "the cap").
    std::size_t maxIterations = 10000000;
    /// §3.2.3: move min(density, 6/5 * excess) instead of the excess, since a sixth of what a cell
    /// gives comes back to it from its neighbours; fewer round trips, faster convergence.
    bool overMove = true;
    /// Plastic flow to the closest free surface: within this many steps of the cells holding
    /// excess, a full cell sends its excess only towards the closest cells with room (and
    /// exactly the excess: nothing comes back), instead of to all six neighbours alike, which
    /// makes it random-walk through full clay (layers/mass_conservation/RoomRoutes.h). 0: the paper's rule
    /// everywhere. In [0, 64].
    int routeRadius = 16;
    /// Beyond the paper, on by default: a cell whose excess follows no route (none within
    /// routeRadius, or its route used up) gives it whole to the neighbour with room that has most
    /// neighbours holding matter, and among those the one nearest to full, instead of 6/5 of it
    /// to all six alike, which spreads faint matter over the surface: a press's rim then rises as
    /// full cells, not as a haze below the iso value (layers/mass_conservation/RelaxationRules.h).
    /// With no neighbour with room, the paper's rule. false: the paper's rule always.
    bool fillFirst = true;
    /// The pops run on a dense copy of a box around the excess (several times faster than on
    /// the tree), which grows as the excess spreads, up to this many cells (11 bytes each and a
    /// queue entry, checked against the memory budget before each growth); beyond, and with 0,
    /// they run on the tree. Both give bit-identical results.
    std::size_t windowCells = std::size_t(16) << 20;
    /// As a pipeline stage: run once more at the end of a sub-step when the layers after it
    /// changed cells, near those changes, so that what surface tension gives to full cells is
    /// relaxed in the same step (LayerTraits::settlesLaterChanges). false: the paper's single run.
    bool settleLaterChanges = true;
};

struct MassConservationStats {
    std::size_t iterations = 0;   ///< queue pops
    std::size_t cellsTouched = 0; ///< distinct cells whose density changed
    /// Excess (density - capacity, summed over the cells above the threshold) held by the seeded
    /// cells at the start, and by the cells still queued or stuck (no allowed direction) at the end.
    double excessBefore = 0, excessLeft = 0;
    bool converged = false; ///< the queue ran empty before maxIterations pops
    /// Wall time of the call's two parts: finding the excess (without seeds) and its routes to
    /// room; the pops, with the dense window's copies in and out.
    struct {
        double routes = 0, relax = 0;
    } milliseconds;
};

/// Pushes the excess of matter out of the cells that cannot hold it (§3.2), in place.
///
/// density: the clay, a fog volume (background 0, values >= 0; a voxel is active iff its value is
///   > 0). Active tiles are allowed; those written to become leaves. On return the invariant holds
///   again: cells emptied are inactive with value 0, cells receiving matter are active.
/// toolDensity: the summed density of all tools in the clay's index space (nullptr: no tools); the
///   capacity of a cell is max(0, 1 - tool density).
/// allowedDirections: per-cell 6-bit masks (see kAllDirections; background kAllDirections) of the
///   directions in which matter may leave a cell, meant to restrict cells inside tools (nullptr:
///   all allowed). The mask is read at every cell, so it can also pin matter (mask 0). A cell with
///   excess and no allowed direction keeps its matter and counts in excessLeft; masks built by the
///   60 degree rule of §3.2.2 always allow at least one direction.
/// seeds: the cells that may hold excess, queued in the given order (nullptr: the clay's voxels
///   above the threshold, the clay's tiles above it and every active cell of the tool, in
///   lexicographic (x, then y, then z) order). Explicit seeds must cover the excess left by a
///   capped earlier call.
///
/// Each pop takes the cell at the front of the queue; if it holds excess e = density - capacity,
/// it moves e (or min(density, 1.2 e) with overMove) to its allowed neighbours in equal parts and
/// queues each receiver that now holds excess and is not queued yet. Mass is conserved up to float
/// rounding. Serial and deterministic: the same input gives bit-identical output.
///
/// changed, when given, receives every cell whose density was written (for the layers after).
///
/// Throws InvalidArgument, before touching the grid, when excessThreshold is not finite or is
/// below 1, or maxIterations is 0.
/// Throws BudgetExceeded when its working memory would pass the memory budget
/// (core/MemoryBudget.h), naming "layer 2's dense window", "layer 2's routes to room" or "layer
/// 2's relaxation on the tree"; the grid is then the same tree as before the call, bit for bit:
/// the window writes only once it has finished, and the pops on the tree put back what they wrote.
MassConservationStats conserveMass(openvdb::FloatGrid& density, const openvdb::FloatGrid* toolDensity,
                                   const openvdb::Int32Grid* allowedDirections,
                                   const MassConservationParams& params,
                                   const std::vector<openvdb::Coord>* seeds = nullptr,
                                   std::vector<openvdb::Coord>* changed = nullptr);

} // namespace vdbclay
