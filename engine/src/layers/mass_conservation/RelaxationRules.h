// The arithmetic of one relaxation pop (§3.2), shared by the relaxation on the tree and the one
// on a dense window: both must give bit-identical results, so they call the same code.
#pragma once

#include "vdbclay/core/Blocks.h"

#include <algorithm>

namespace vdbclay::detail {

/// §3.2.3: a sixth of what a cell gives to its six neighbours comes back to it.
constexpr double kOverMoveFactor = 6.0 / 5.0;

/// Room for matter in a cell where the tools' density is `tool` (§3.2.2).
inline double capacityUnder(float tool) { return std::max(0.0, 1.0 - double(tool)); }

/// density - capacity if the cell holds excess (density above threshold * capacity), else 0.
/// Under a full tool (capacity 0) any matter is excess.
inline double excessOf(double density, double capacity, double threshold)
{
    return density > threshold * capacity ? density - capacity : 0.0;
}

/// Number of directions a 6-bit mask allows.
inline int allowedCount(int mask)
{
    int count = 0;
    for (int i = 0; i < kFaceDirections; ++i) count += (mask >> i) & 1;
    return count;
}

/// What a popped cell of density d and excess e gives to each of its `count` allowed
/// neighbours, and what it keeps.
struct Release {
    double share;
    float rest;
};

/// Marks a routed cell in a route mask (RoomRoutes.h); the low six bits are its directions.
constexpr int kRouted = 0x40;
constexpr int kDirectionBits = kAllDirections;

/// How much room a cell needs to end a route (RoomRoutes.h): a tenth of a cell, or the smallest
/// excess the relaxation moves (threshold - 1) if that is more. A deformed block's interior
/// holds cells a little under full (0.98, where the splat rounds); when those counted as room,
/// the routes led to them, they filled at once, and the excess wandered from one such pocket to
/// the next: pressing at 128^3 spent whole 300,000-pop steps so, and carried its excess on
/// until a cell held over 170 times its capacity.
inline double roomMargin(double threshold) { return std::max(0.1, threshold - 1.0); }

/// How many of its pops a routed cell gives along its route; after that the paper's rule. The
/// routes are found once per call, so the room they lead to may fill up; where all of it lies in
/// a pocket (a cavity inside the clay), matter would circle between the pocket and the cells
/// routed to it for ever. The bound keeps the relaxation a finite walk, whatever the routes.
constexpr int kRouteUses = 16;

/// A routed cell gives only towards the closest room, and exactly its excess (nothing comes
/// back), for its first kRouteUses pops (`uses` counts them). Returns whether it does.
inline bool followRoute(int route, int& uses, int& mask, bool& overMove)
{
    if (!(route & kRouted) || !(route & kDirectionBits) || uses >= kRouteUses) return false;
    ++uses;
    mask = route & kDirectionBits;
    overMove = false;
    return true;
}

/// MassConservationParams::fillFirst, for a cell whose excess follows no route: among the
/// directions of `mask`, those to the neighbours with room that have most neighbours holding
/// matter (the deepest hollow of the surface next to the cell), and among those the ones
/// nearest to full (the least room left, capacity - density); 0 when no neighbour has room.
/// roomLeft(i, left): false when neighbour i has no room (RoomRoutes.h's rule) or lies under a
/// tool, else its room left; held(i): how many of neighbour i's other five neighbours hold
/// matter. The excess then goes there whole (nothing comes back): each pop fills room, so the
/// walk ends.
template<typename RoomLeft, typename Held>
int fillFirstDirections(int mask, const RoomLeft& roomLeft, const Held& held)
{
    int most = -1, chosen = 0;
    double least = 0.0;
    for (int i = 0; i < kFaceDirections; ++i) {
        double left;
        if (!((mask >> i) & 1) || !roomLeft(i, left)) continue;
        const int h = held(i);
        if (h < most || (h == most && left > least)) continue;
        if (h > most || left < least) chosen = 0;
        most = h;
        least = left;
        chosen |= directionBit(i);
    }
    return chosen;
}

/// Whether a neighbour of density `clay` and capacity `capacity` has room (RoomRoutes.h's
/// rule), and its room left.
inline bool roomLeftIn(double clay, double capacity, double threshold, double& left)
{
    left = capacity - clay;
    return clay < capacity - roomMargin(threshold);
}

inline Release releaseOf(double d, double e, int count, bool overMove)
{
    const double moved = overMove ? std::min(d, kOverMoveFactor * e) : e;
    return {moved / count, static_cast<float>(d - moved)};
}

} // namespace vdbclay::detail
