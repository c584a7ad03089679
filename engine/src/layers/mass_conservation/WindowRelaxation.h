// The FIFO relaxation of §3.2.3 on a dense copy of a box around the excess. The sparse queue
// pays one tree probe per grid per cell (about 5 M pops/s here); on flat arrays the same pops
// run several times faster. The box grows whenever the queue reaches its border, so the result
// is the same, pop for pop and bit for bit, as the sparse relaxation's.
#pragma once

#include "vdbclay/layers/mass_conservation/MassConservation.h"

#include "layers/mass_conservation/RoomRoutes.h"

#include <openvdb/openvdb.h>

#include <optional>
#include <vector>

namespace vdbclay::detail {

/// Runs the relaxation from `seeds` (queued in order, duplicates and cells without excess
/// skipped) on a dense window, then writes the changed cells back into `density`. Returns
/// nullopt, with `density` untouched, when the window would exceed `budgetCells` cells: the
/// caller then relaxes on the tree itself.
std::optional<MassConservationStats> relaxInWindow(openvdb::FloatGrid& density, const openvdb::FloatGrid* toolDensity,
                                                   const openvdb::Int32Grid* allowedDirections,
                                                   const RouteMasks* routes,
                                                   const MassConservationParams& params,
                                                   const std::vector<openvdb::Coord>& seeds, std::size_t budgetCells,
                                                   std::vector<openvdb::Coord>* changed);

} // namespace vdbclay::detail
