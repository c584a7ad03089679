// Routes for the relaxation (§3.2): which way the closest room lies from each full cell near the
// excess.
//
// Under the paper's rule a cell with excess gives it to its six neighbours alike. Inside full
// clay every neighbour is full, so the excess random-walks: from under a finger it spreads
// through the whole block like a pressure, leaves by every face, and much of it stays as the
// 1% compression the threshold allows. A print's rim then holds a third of the dent's volume.
// Plastic clay flows to the closest free surface instead. So, near the excess, each full cell
// gets the directions that lead, step by step, to the closest cells with room; the relaxation
// sends the excess of such a cell down these only (for its first kRouteUses pops, since the
// room may fill up), and nothing comes back.
#pragma once

#include <openvdb/openvdb.h>

#include <cstddef>
#include <cstdint>
#include <optional>
#include <vector>

namespace vdbclay::detail {

/// A step's route masks (kRouted and the directions, RelaxationRules.h; 0: not routed), kept as
/// the search found them: dense over the box its walks ran in, or, where that box was beyond the
/// budget, in a tree.
class RouteMasks {
public:
    RouteMasks() = default;
    /// Masks over `box`, one byte a cell, x slowest and z fastest.
    RouteMasks(const openvdb::CoordBBox& box, std::vector<std::uint8_t> masks);
    explicit RouteMasks(openvdb::Int32Grid::Ptr masks);

    /// Reads masks cell by cell (through an accessor when they are a tree).
    class Reader {
    public:
        explicit Reader(const RouteMasks& routes);
        int at(const openvdb::Coord& c);

    private:
        const RouteMasks& mRoutes;
        std::optional<openvdb::Int32Grid::ConstAccessor> mTree;
    };

    /// Fills `out` with the masks of the cells of `box` (x slowest, z fastest), 0 where none.
    void copyInto(const openvdb::CoordBBox& box, std::uint8_t* out) const;
    double bytes() const;

private:
    openvdb::CoordBBox mBox;
    std::vector<std::uint8_t> mDense;
    openvdb::Int32Grid::Ptr mTree;
};

/// Route masks for the cells within `radius` 6-neighbour steps of the seeds that hold excess,
/// walking only in the directions each cell allows and never into a cell under a tool. A cell
/// has room when its density is below capacity - roomMargin(threshold) (RelaxationRules.h),
/// capacity = 1 - tool density: at least a tenth of a cell is free. Each full cell from which a
/// cell with room is reached, within the region, gets kRouted and the allowed directions to its
/// neighbours one step closer to room (the closest-room distance is the length of the shortest
/// walk). Cells with room, and cells from which no room is reached, are not routed: the paper's
/// rule applies there.
///
/// What the search holds (flat arrays over the box around the excess, made only when they fit
/// the budget, else the same search runs on trees; the trees' marks and routes and its lists of
/// cells, checked as they grow) is charged against the memory budget, `heldBytes` counted as
/// held meanwhile: beyond it, BudgetExceeded naming "layer 2's routes to room". It only reads
/// the grids. onTrees: the search on the trees even where flat arrays would fit (the two give
/// the same masks; the tests compare them).
RouteMasks routesToRoom(const openvdb::FloatGrid& density, const openvdb::FloatGrid* toolDensity,
                        const openvdb::Int32Grid* allowedDirections, double threshold, int radius,
                        const std::vector<openvdb::Coord>& seeds, std::size_t heldBytes, bool onTrees = false);

} // namespace vdbclay::detail
