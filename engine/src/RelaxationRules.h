// The arithmetic of one relaxation pop (§3.2), shared by the relaxation on the tree and the one
// on a dense window: both must give bit-identical results, so they call the same code.
#pragma once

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
    for (int i = 0; i < 6; ++i) count += (mask >> i) & 1;
    return count;
}

/// What a popped cell of density d and excess e gives to each of its `count` allowed
/// neighbours, and what it keeps.
struct Release {
    double share;
    float rest;
};

/// A routed cell (RoomRoutes.h) gives only towards the closest room, and exactly its excess.
inline void followRoute(int route, int& mask, bool& overMove)
{
    if (!(route & 0x40) || !(route & 0x3F)) return;
    mask = route & 0x3F;
    overMove = false;
}

inline Release releaseOf(double d, double e, int count, bool overMove)
{
    const double moved = overMove ? std::min(d, kOverMoveFactor * e) : e;
    return {moved / count, static_cast<float>(d - moved)};
}

} // namespace vdbclay::detail
