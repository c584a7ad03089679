// Layer 1 of the deformation model, large-scale displacement (Dewaele & Cani 2003, §3.1).
//
// - §3.1: from the cells a tool holds, a pseudo-distance is propagated through the clay, each
//   step into a cell adding 1 / density, until the clay's border, fixed cells or the cells of
//   another tool. Weak (low-density) regions are far: tears happen there.
// - §3.1.1: with the pseudo-distances d1, d2 to two tools and d12 between them,
//   k = (d1 - d2) / d12 clamped to [-1, 1] and the matter of a cell moves by
//   (1 - k) / 2 * delta1 + (1 + k) / 2 * delta2. Static tools and fixed cells form one immobile
//   tool (delta 0). With more tools, a cell reached by the set R of them moves by
//   sum_i w_i delta_i with w_i = 2 / (|R| (|R| - 1)) * sum_{j != i} (1 - k_ij) / 2, which is the
//   paper's rule for two tools; a cell reached by one tool only moves rigidly with it.
// - §3.1.2: matter moves by a trilinear splat of each cell's content to the 8 cells around its
//   destination (Splat::Point). Splat::Cell, the default, spreads it instead over the cell's own
//   extent, centred on the same destination and stretched along each axis by the displacement's
//   gradient there. For a rigid motion the two are the same; where the clay is stretched the point
//   splat keeps a cell whose displacement is a whole number of voxels full while its neighbours
//   move away from it (the cell where the flow stands still, in a pulled bar), and that full
//   cell becomes a bead; the stretched cell dilutes evenly.
// - §3.1.3: fluidity alpha in [0, 1] scales the transmitted displacements (1 dry, 0 fluid);
//   the alternative adds a constant to every pseudo-distance (and twice it to d12).
// - §3.1 also names, and sets aside, a second single-tool rule: "decrease the amplitude of
//   displacement according to the pseudo-distance to the tool (this way, matter far from the
//   tool will not move)". `reach` is that rule, as an option: a moving tool's weight fades
//   smoothly to 0 at pseudo-distance `reach`, and its propagation stops there. Under the k-rule
//   alone it is what makes a local press local -- without it a finger pressed into a wide block
//   on a table moves the whole top of the block (the k-rule interpolates across the full
//   thickness) -- and it makes the cost of a step follow the tool's neighbourhood instead of
//   the clay.
// - Beyond the paper, by default: a push does not move matter towards a support through clay
//   resting on it (`pushesStopAtSupports`, SupportLines.h), so that same press dents the block
//   and raises a rim instead of sinking its whole top.
#pragma once

#include "vdbclay/tools/MovingTool.h"

#include <openvdb/openvdb.h>

#include <functional>
#include <limits>
#include <vector>

namespace vdbclay {

namespace detail::large_scale {
class PushStopMemory; // layers/large_scale_displacement/EveryPushStops.h
}

/// How a moved cell's matter is spread over the cells around its destination (§3.1.2).
enum class Splat {
    /// The paper's rule: the matter as a point, shared trilinearly by the 8 closest cells.
    Point,
    /// The matter as the cell's unit box, centred on the destination, its length along each
    /// axis 1 + the displacement's derivative along that axis (central differences with the
    /// neighbours in the clay, one-sided at the border, clamped to [0.25, 3]); each cell
    /// receives the fraction of the box it overlaps. A box of length 1 gives the point weights.
    Cell,
};

struct LargeScaleParams {
    /// Fraction of the tools' displacement transmitted, in [0, 1] (§3.1.3).
    double fluidity = 1.0;
    /// Constant added to every pseudo-distance, >= 0 (§3.1.3, the other mode).
    double distanceOffset = 0.0;
    /// Cells below this density are outside the clay for the propagation (its border).
    double borderDensity = 0.05;
    /// Pseudo-distance (voxels through full clay) at which a moving tool's influence fades to
    /// 0, > 0; infinity (the default) is the paper's rule, with no fading. The weight of a tool
    /// at pseudo-distance d is multiplied by 1 - 3 s^2 + 2 s^3, s = d / reach (smooth at both
    /// ends). With a finite reach, the supports' and fixed cells' field is computed only where
    /// some moving tool reaches, from the supporting cells that tool met.
    double reach = std::numeric_limits<double>::infinity();
    /// How moved matter lands (§3.1.2).
    Splat splat = Splat::Cell;
    /// Beyond the paper: a piece that moves rigidly with one translating tool (no other tool and
    /// no support or fixed cell reaches it, under the paper's rule) moves by whole voxels instead
    /// of being splatted by a fraction of a voxel each step, which blurs it; the matter then leads
    /// where the splat would have put it by less than a voxel along each axis of the motion (the
    /// lead is kept in a RigidCarry). Used only when the caller keeps one (the layer does);
    /// false: the paper's splat.
    bool rigidWholeVoxels = true;
    /// Beyond the paper: the splat's numerical diffusion (a move by a fraction f of a voxel
    /// shares matter between two cells, f (1 - f) / 2 of diffusion a step) is taken back after
    /// it by a limited anti-diffusion (flux-corrected transport), so that a surface moved by
    /// sub-voxel steps stays as sharp as it was and the clay makes no new extreme. false: the
    /// paper's splat alone.
    bool sharpenSplat = true;
    /// Beyond the paper: clay is incompressible, so a push does not move matter towards a support
    /// through clay resting on it. Each component of a cell's displacement along an axis is set
    /// to 0 where the cell's line of clay in that direction reaches a support (a fixed cell or a
    /// cell a static tool holds); the tool's own cells are then emptied outwards by mass
    /// conservation, and a press raises a rim beside the tool at any fluidity. false: the
    /// paper's k-rule, which moves every cell of a slab on a table down by a share of the push.
    bool pushesStopAtSupports = true;
    /// With pushesStopAtSupports, in a step where some pushes go on: only the cells whose line
    /// goes on can move, so the fields are asked only there (cheapest paths to those cells, to
    /// the supports and between the tool and the supports) instead of computed over the whole
    /// clay. The same displacements bit for bit; for one moving tool that meets a support,
    /// within a budget of cells searched (beyond it, and otherwise, the whole fields).
    /// false: the whole fields always.
    bool fieldsOnlyWherePushesGoOn = true;
};

/// What layer 1 keeps between steps for the pieces tools carry rigidly: the lead of each recent
/// carry (how far, per axis, the matter's whole-voxel position is ahead of where the splat would
/// have put it), by tool and by the tool's position at its end. A step continues the newest carry
/// of its tool that ended where the tool meets the clay now, or behind it by no more than the
/// lead (the tool caught up with the matter ahead of it). A step that failed, or was undone, left
/// its carry ahead of where the tool starts again: the next step continues the one before, as if
/// it had not been tried.
class RigidCarry {
public:
    /// Finds the carry a tool meeting the clay at `from` continues: then `from` becomes the
    /// position it ended at and `lead` its lead; with none, both are left as they are.
    void continueFrom(std::size_t tool, double fluidity, openvdb::Vec3d& from, openvdb::Vec3d& lead) const;
    /// Notes a carry that ended with the tool at `position` and the matter ahead by `lead`.
    void note(std::size_t tool, const openvdb::Vec3d& position, const openvdb::Vec3d& lead);

private:
    struct Entry {
        std::size_t tool;
        openvdb::Vec3d position, lead;
    };
    static constexpr std::size_t kKept = 64; // carries remembered, newest last
    std::vector<Entry> mRecent;
};

struct LargeScaleStats {
    std::size_t cellsReached = 0; ///< cells some moving tool's propagation reached
    std::size_t cellsMoved = 0;   ///< cells whose matter was moved
    /// Every push of the step stopped at a support (pushesStopAtSupports): no field was
    /// computed and no matter moved.
    bool pushesStoppedEverywhere = false;
    /// The blocks the stopped pushes' memory asked again (stopMemory); 0 when it asked none or
    /// the whole clay was asked instead (stopsAskedWhole).
    std::size_t stopBlocksAsked = 0;
    bool stopsAskedWhole = false;
    /// Some pushes went on and the fields were asked only at the cells whose pushes go on
    /// (fieldsOnlyWherePushesGoOn): this many of them.
    bool fieldsOnlyWherePushesGoOn = false;
    std::size_t cellsWherePushesGoOn = 0;
    /// Wall time of each stage, in milliseconds: where a step's cost goes (the profile the
    /// benchmarks report).
    struct Stages {
        double attach = 0, propagate = 0, displace = 0, splat = 0, sharpen = 0, write = 0;
    } milliseconds;
};

/// Moves the clay's matter by the displacement field the tools induce (§3.1), in place; the
/// mass is kept to float rounding. staticDensity: the supports' density (nullptr: none);
/// fixedCells: cells whose matter never moves (nullptr: none). touched, when given, receives, once each,
/// every cell whose density changed. Deterministic: the same result with any number of threads
/// (the propagations, displacements and splat run in parallel; each cell sums its shares in
/// one fixed order). Throws InvalidArgument for parameters out of range, before touching the grid.
/// carry, when given (with params.rigidWholeVoxels), is read and noted for the tools that carry
/// a piece rigidly. blocksInstead, when given, is asked the number of cells changed before they
/// go to `touched`: when it says they are too many, the origins of the leaf blocks holding them
/// go to its `blocks` instead (in the order the cells would have been listed), and `touched`
/// gets none.
struct BlocksInstead {
    std::function<bool(std::size_t)> tooManyCells;
    std::vector<openvdb::Coord>* blocks = nullptr;
};
/// stopMemory, when given, keeps between calls which blocks have a push that does not stop
/// (pushesStopAtSupports): the caller tells it where the clay or the tools changed since the
/// last call, or makes it forget (the layer does, from the scene's record of changes).
LargeScaleStats displaceLargeScale(openvdb::FloatGrid& density, const std::vector<MovingToolField>& tools,
                                   const openvdb::FloatGrid* staticDensity, const openvdb::BoolGrid* fixedCells,
                                   const LargeScaleParams& params, std::vector<openvdb::Coord>* touched = nullptr,
                                   RigidCarry* carry = nullptr, const BlocksInstead* blocksInstead = nullptr,
                                   detail::large_scale::PushStopMemory* stopMemory = nullptr);

} // namespace vdbclay
