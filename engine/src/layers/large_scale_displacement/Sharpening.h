// Layer 1's splat, made less diffusive (beyond the paper): flux-corrected transport (Boris & Book
// 1973; Zalesak 1979). Splatting matter moved by a fraction f of a voxel shares it between two
// cells along each axis: the first-order (upwind) remap, whose numerical diffusion is f (1 - f) / 2
// a step. Over many sub-voxel steps it widens every surface and blurs every piece that moves.
// After the splat, each face between two cells the splat wrote takes that diffusion back: an
// anti-diffusive flux f (1 - f) / 2 times the density difference across the face (the remap's
// Lax-Wendroff correction), limited so that no cell passes the densest or falls below the
// faintest of itself and its written neighbours, before and after the splat (Zalesak's
// limiter). So the correction makes no new extreme (nothing above the densest, nothing below 0,
// no ripple), and a linear ramp, which the remap moves exactly, is left as it is. Cells under a
// tool or a support take no part: the tools push matter out of them. Matter only crosses faces,
// each face's flux the same on both sides: mass is kept.
//
// The kernel works on one cell's stencil, so that the sparse layer and the dense reference
// compute the same bits.
#pragma once

#include "vdbclay/core/Blocks.h"

#include <algorithm>
#include <array>
#include <cmath>

namespace vdbclay::detail::large_scale {

/// A face neighbour as the sharpening sees it: whether the splat wrote it (gave or received
/// matter), its densities after and before the splat, whether it was displaced and its
/// displacement along the face's axis (voxels), and, in the second pass, its limiter fractions.
struct SharpeningFace {
    bool written = false, displaced = false;
    double now = 0.0, before = 0.0, along = 0.0;
    double raise = 0.0, lower = 0.0;
};

/// A written cell and its six face neighbours (Blocks.h's direction order).
struct SharpeningStencil {
    double now = 0.0, before = 0.0;
    bool displaced = false;
    double displacement[3] = {0.0, 0.0, 0.0};
    std::array<SharpeningFace, kFaceDirections> face;
};

/// The displacement of the matter across face d: the mean of the two cells' where both were
/// displaced, else the one's that was (an empty cell receiving matter moves with it: a piece
/// carried by a whole voxel has no fraction to take back at its front).
inline double faceDisplacement(const SharpeningStencil& s, int d)
{
    const SharpeningFace& n = s.face[std::size_t(d)];
    const double own = s.displacement[directionAxis(d)];
    if (s.displaced && n.displaced) return 0.5 * (own + n.along);
    return s.displaced ? own : n.displaced ? n.along : 0.0;
}

/// Faces across which the densities differ by no more than this carry no flux: inside the clay
/// the splat leaves cells apart by float rounding and the boxes' stretch (at P(256) 8775 of the
/// 14036 blocks it writes lie within this of their neighbours), and their fluxes would move
/// nothing a user sees (at most 1/8 of this) while costing the pass most of its time: the inside
/// of a pressed block is then skipped block by block.
constexpr double kLevelDifference = 1e-2;

/// Whether face d carries no flux (see kLevelDifference).
inline bool levelFace(const SharpeningStencil& s, int d)
{
    return std::abs(s.now - s.face[std::size_t(d)].now) <= kLevelDifference;
}

/// The anti-diffusive flux into the cell from its neighbour across face d, before the limiter:
/// the remap's diffusion coefficient there times the difference, so that matter goes up the
/// gradient. Only the face displacement's fraction of a voxel diffused.
inline double antiDiffusiveFlux(const SharpeningStencil& s, int d)
{
    if (levelFace(s, d)) return 0.0;
    const SharpeningFace& n = s.face[std::size_t(d)];
    const double u = std::abs(faceDisplacement(s, d));
    const double f = u - std::floor(u);
    return 0.5 * f * (1.0 - f) * (s.now - n.now);
}

/// Zalesak's fraction of a cell's incoming (or outgoing) fluxes that keeps it within its bound.
inline double limiterFraction(double room, double flux)
{
    return flux > 0.0 ? std::min(1.0, std::max(0.0, room) / flux) : 0.0;
}

/// Pass 1: the fractions of its incoming and outgoing fluxes the cell can take, so that it ends
/// between the faintest and the densest of itself and its written neighbours, before and after
/// the splat.
inline void sharpeningLimits(const SharpeningStencil& s, double& raise, double& lower)
{
    double highest = std::max(s.now, s.before), lowest = std::min(s.now, s.before), in = 0.0, out = 0.0;
    for (int d = 0; d < kFaceDirections; ++d) {
        const SharpeningFace& n = s.face[std::size_t(d)];
        if (!n.written) continue;
        highest = std::max({highest, n.now, n.before});
        lowest = std::min({lowest, n.now, n.before});
        const double f = antiDiffusiveFlux(s, d);
        (f > 0.0 ? in : out) += std::abs(f);
    }
    raise = limiterFraction(highest - s.now, in);
    lower = limiterFraction(s.now - lowest, out);
}

/// Pass 2: the cell's density with its limited fluxes (the neighbours' fractions in s.face). A
/// face's flux is limited by the receiver's raise and the giver's lower on both sides alike.
inline float sharpenedDensity(const SharpeningStencil& s, double raise, double lower)
{
    double change = 0.0;
    for (int d = 0; d < kFaceDirections; ++d) {
        const SharpeningFace& n = s.face[std::size_t(d)];
        if (!n.written) continue;
        const double f = antiDiffusiveFlux(s, d);
        change += f * (f > 0.0 ? std::min(raise, n.lower) : std::min(lower, n.raise));
    }
    return float(std::max(0.0, s.now + change));
}

} // namespace vdbclay::detail::large_scale
