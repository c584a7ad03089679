#include "layers/mass_conservation/WindowRelaxation.h"

#include "layers/mass_conservation/RelaxationRules.h"
#include "vdbclay/core/MemoryBudget.h"

#include <openvdb/tools/Dense.h>

#include <algorithm>
#include <cstdint>
#include <deque>

namespace vdbclay::detail {

namespace {

using openvdb::Coord;
using openvdb::CoordBBox;

constexpr std::uint8_t kQueued = 1, kWritten = 2;
constexpr int kUsesShift = 2; // the flags' upper six bits count a routed cell's uses of its route
static_assert(kRouteUses < (1 << (8 - kUsesShift)), "the uses must fit the flags' upper bits");
constexpr int kMargin = 6; // room around the seeds before the first growth

class Window {
public:
    Window(openvdb::FloatGrid& density, const openvdb::FloatGrid* tool, const openvdb::Int32Grid* directions,
           const RouteMasks* routes, const MassConservationParams& params)
        : mGrid(density)
        , mToolGrid(tool)
        , mDirectionGrid(directions)
        , mRouteMasks(routes)
        , mParams(params)
        // The clay, the step's snapshot of it, and the routes.
        , mHeldBytes(2 * density.tree().memUsage() + std::size_t(routes ? routes->bytes() : 0.0))
    {
    }

    /// Allocates the window over `box` and reads it from the grids, keeping the state of the
    /// cells the previous window held (the grids still hold their values from before the run).
    /// False when the box is beyond the budget.
    bool cover(const CoordBBox& box, std::size_t budgetCells)
    {
        if (box.volume() > budgetCells) return false;
        // The window being replaced is held until the new one has taken its cells.
        const double replaced = bytesPerCell(false) * double(mBox.empty() ? 0 : mBox.volume());
        requireMemory(mHeldBytes + std::size_t(replaced), bytesPerCell(true) * double(box.volume()),
                      "layer 2's dense window for this step (mass_conservation)");
        const Coord dim = box.dim();
        const std::size_t count = std::size_t(box.volume());
        std::vector<float> density(count), tool(mToolGrid ? count : 0);
        std::vector<std::uint8_t> directions(count, kAllDirections), flags(count, 0), routes(mRouteMasks ? count : 0, 0);
        {
            openvdb::tools::Dense<float, openvdb::tools::LayoutZYX> d(box, density.data());
            openvdb::tools::copyToDense(mGrid, d);
        }
        if (mToolGrid) {
            openvdb::tools::Dense<float, openvdb::tools::LayoutZYX> t(box, tool.data());
            openvdb::tools::copyToDense(*mToolGrid, t);
        }
        if (mDirectionGrid) {
            std::vector<std::int32_t> masks(count);
            openvdb::tools::Dense<std::int32_t, openvdb::tools::LayoutZYX> m(box, masks.data());
            openvdb::tools::copyToDense(*mDirectionGrid, m);
            for (std::size_t i = 0; i < count; ++i) directions[i] = std::uint8_t(masks[i] & kAllDirections);
        }
        if (mRouteMasks) mRouteMasks->copyInto(box, routes.data());
        if (!mBox.empty()) { // carry over the cells already relaxed, and re-index the queue
            for (int x = mBox.min().x(); x <= mBox.max().x(); ++x)
                for (int y = mBox.min().y(); y <= mBox.max().y(); ++y) {
                    const std::size_t from = index(Coord(x, y, mBox.min().z()));
                    const std::size_t to = indexIn(box, dim, Coord(x, y, mBox.min().z()));
                    std::copy_n(mDensity.begin() + from, mDim.z(), density.begin() + to);
                    std::copy_n(mFlags.begin() + from, mDim.z(), flags.begin() + to);
                }
            for (std::size_t& q : mQueue) q = indexIn(box, dim, coordOf(q));
            for (std::size_t& s : mStuck) s = indexIn(box, dim, coordOf(s));
        }
        mBox = box;
        mDim = dim;
        mStride[0] = std::ptrdiff_t(dim.y()) * dim.z();
        mStride[1] = dim.z();
        mStride[2] = 1;
        mDensity.swap(density);
        mTool.swap(tool);
        mDirections.swap(directions);
        mRoutes.swap(routes);
        mFlags.swap(flags);
        return true;
    }

    /// Whether a pop of c reads only cells of the window: its neighbours, and under fillFirst
    /// their neighbours too.
    bool interior(const Coord& c) const
    {
        for (int axis = 0; axis < 3; ++axis)
            if (c[axis] < mBox.min()[axis] + inset() || c[axis] > mBox.max()[axis] - inset()) return false;
        return true;
    }
    int inset() const { return mParams.fillFirst ? 2 : 1; }

    /// The box grown so that `c` and a margin around it are inside, by at least half again.
    CoordBBox grownToHold(const Coord& c) const
    {
        CoordBBox box = mBox;
        const Coord m = Coord::maxComponent(mDim, Coord(2 * kMargin));
        const Coord grow(m.x() / 2, m.y() / 2, m.z() / 2);
        for (int axis = 0; axis < 3; ++axis) {
            if (c[axis] < box.min()[axis] + inset()) box.min()[axis] -= grow[axis];
            if (c[axis] > box.max()[axis] - inset()) box.max()[axis] += grow[axis];
        }
        return box;
    }

    double seed(const std::vector<Coord>& cells)
    {
        double total = 0.0;
        for (const Coord& c : cells) {
            const std::size_t i = index(c);
            if (mFlags[i] & kQueued) continue;
            const double e = excess(i, mDensity[i]);
            if (e > 0.0) {
                mFlags[i] |= kQueued;
                mQueue.push_back(i);
                total += e;
            }
        }
        return total;
    }

    /// Pops until the queue is empty or the cap is reached; false when a queued cell lies on
    /// the window's border (its neighbours are outside): the caller grows the window and calls
    /// again, and the run continues where it stopped.
    bool run(MassConservationStats& stats, Coord& escaped)
    {
        while (!mQueue.empty() && stats.iterations < mParams.maxIterations) {
            const std::size_t c = mQueue.front();
            const Coord cc = coordOf(c);
            if (!interior(cc)) {
                escaped = cc;
                return false;
            }
            mQueue.pop_front();
            mFlags[c] &= std::uint8_t(~kQueued);
            ++stats.iterations;
            relax(c);
        }
        stats.converged = mQueue.empty();
        return true;
    }

    /// Writes the changed cells back, leaf block by leaf block, and fills in the figures.
    void finish(MassConservationStats& stats, std::vector<Coord>* changed)
    {
        using LeafT = openvdb::FloatTree::LeafNodeType;
        openvdb::FloatGrid::Accessor acc = mGrid.getAccessor();
        std::size_t written = 0;
        for (int x = mBox.min().x(); x <= mBox.max().x(); ++x)
            for (int y = mBox.min().y(); y <= mBox.max().y(); ++y) {
                std::size_t i = index(Coord(x, y, mBox.min().z()));
                LeafT* leaf = nullptr;
                for (int z = mBox.min().z(); z <= mBox.max().z(); ++z, ++i) {
                    if (!(mFlags[i] & kWritten)) continue;
                    ++written;
                    const Coord c(x, y, z);
                    if (changed) changed->push_back(c);
                    if (!leaf || blockOrigin(c).z() != leaf->origin().z()) leaf = acc.touchLeaf(c);
                    const openvdb::Index offset = LeafT::coordToOffset(c);
                    if (mDensity[i] > 0.0f) leaf->setValueOn(offset, mDensity[i]);
                    else leaf->setValueOff(offset, 0.0f);
                }
            }
        stats.cellsTouched = written;
        std::vector<std::size_t> left(mQueue.begin(), mQueue.end());
        left.insert(left.end(), mStuck.begin(), mStuck.end());
        std::sort(left.begin(), left.end(), [&](std::size_t a, std::size_t b) { return coordOf(a) < coordOf(b); });
        left.erase(std::unique(left.begin(), left.end()), left.end());
        double total = 0.0;
        for (std::size_t i : left) total += excess(i, mDensity[i]);
        stats.excessLeft = total;
    }

private:
    /// A window's bytes per cell: its density, tool density, direction, route and flag arrays,
    /// and a queue entry (a cell is queued at most once at a time); while it is filled, one
    /// grid's int32 masks besides.
    double bytesPerCell(bool filling) const
    {
        const double arrays = sizeof(float) * (mToolGrid ? 2.0 : 1.0) + 3.0 * sizeof(std::uint8_t);
        const double masks = filling && (mDirectionGrid || mRouteMasks) ? sizeof(std::int32_t) : 0.0;
        return arrays + sizeof(std::size_t) + masks;
    }

    static std::size_t indexIn(const CoordBBox& box, const Coord& dim, const Coord& c)
    {
        return (std::size_t(c.x() - box.min().x()) * dim.y() + std::size_t(c.y() - box.min().y())) * dim.z()
             + std::size_t(c.z() - box.min().z());
    }
    std::size_t index(const Coord& c) const { return indexIn(mBox, mDim, c); }
    Coord coordOf(std::size_t i) const
    {
        const int z = int(i % mDim.z());
        const int y = int((i / mDim.z()) % mDim.y());
        const int x = int(i / (std::size_t(mDim.z()) * mDim.y()));
        return mBox.min() + Coord(x, y, z);
    }

    // The same rules as the relaxation on the tree (RelaxationRules.h), so the floats agree.
    double capacity(std::size_t i) const { return mToolGrid ? capacityUnder(mTool[i]) : 1.0; }
    double excess(std::size_t i, double d) const { return excessOf(d, capacity(i), mParams.excessThreshold); }

    /// fillFirst: the directions to the hollow of the surface next to c, then to the neighbour
    /// nearest to full (fillFirstDirections, RelaxationRules.h); 0 when no neighbour has room.
    int fillFirstMask(std::size_t c, int mask) const
    {
        const auto at = [&](std::size_t i, int d) { return std::size_t(std::ptrdiff_t(i) + step(d)); };
        const auto roomLeft = [&](int d, double& left) {
            const std::size_t n = at(c, d);
            if (mToolGrid && mTool[n] > 0.0f) return false;
            return roomLeftIn(mDensity[n], capacity(n), mParams.excessThreshold, left);
        };
        const auto held = [&](int d) {
            const std::size_t n = at(c, d);
            int count = 0;
            for (int k = 0; k < kFaceDirections; ++k)
                if (k != oppositeDirection(d) && mDensity[at(n, k)] > 0.0f) ++count;
            return count;
        };
        return fillFirstDirections(mask, roomLeft, held);
    }
    std::ptrdiff_t step(int d) const { return (d & 1 ? -1 : 1) * mStride[d / 2]; }

    void relax(std::size_t c)
    {
        const double d = mDensity[c];
        const double e = excess(c, d);
        if (e <= 0.0) return;
        int mask = mDirections[c];
        bool overMove = mParams.overMove, followed = false;
        if (mRouteMasks) {
            int uses = mFlags[c] >> kUsesShift;
            followed = followRoute(mRoutes[c], uses, mask, overMove);
            mFlags[c] = std::uint8_t((mFlags[c] & ((1 << kUsesShift) - 1)) | (uses << kUsesShift));
        }
        if (!followed && mParams.fillFirst) {
            if (const int fill = fillFirstMask(c, mask)) {
                mask = fill;
                overMove = false;
            }
        }
        const int count = allowedCount(mask);
        if (count == 0) {
            mStuck.push_back(c);
            return;
        }
        const auto [share, rest] = releaseOf(d, e, count, overMove);
        mDensity[c] = rest > 0.0f ? rest : 0.0f;
        mFlags[c] |= kWritten;
        for (int i = 0; i < kFaceDirections; ++i) {
            if (!((mask >> i) & 1)) continue;
            const std::size_t n = std::size_t(std::ptrdiff_t(c) + step(i));
            const float value = static_cast<float>(double(mDensity[n]) + share);
            if (!(value > 0.0f)) continue;
            mDensity[n] = value;
            mFlags[n] |= kWritten;
            if (!(mFlags[n] & kQueued) && excess(n, value) > 0.0) {
                mFlags[n] |= kQueued;
                mQueue.push_back(n);
            }
        }
    }

    openvdb::FloatGrid& mGrid;
    const openvdb::FloatGrid* mToolGrid;
    const openvdb::Int32Grid* mDirectionGrid;
    const RouteMasks* mRouteMasks;
    const MassConservationParams& mParams;
    std::size_t mHeldBytes;
    CoordBBox mBox;
    Coord mDim;
    std::ptrdiff_t mStride[3] = {0, 0, 0};
    std::vector<float> mDensity, mTool;
    std::vector<std::uint8_t> mDirections, mRoutes, mFlags;
    std::deque<std::size_t> mQueue;
    std::vector<std::size_t> mStuck;
};

} // namespace

std::optional<MassConservationStats> relaxInWindow(openvdb::FloatGrid& density, const openvdb::FloatGrid* toolDensity,
                                                   const openvdb::Int32Grid* allowedDirections,
                                                   const RouteMasks* routes,
                                                   const MassConservationParams& params,
                                                   const std::vector<Coord>& seeds, std::size_t budgetCells,
                                                   std::vector<Coord>* changed)
{
    MassConservationStats stats;
    if (seeds.empty()) {
        stats.converged = true;
        return stats;
    }
    CoordBBox box;
    for (const Coord& c : seeds) box.expand(c);
    box.expand(kMargin);
    Window window(density, toolDensity, allowedDirections, routes, params);
    if (!window.cover(box, budgetCells)) return std::nullopt;
    stats.excessBefore = window.seed(seeds);
    Coord escaped;
    while (!window.run(stats, escaped))
        if (!window.cover(window.grownToHold(escaped), budgetCells)) return std::nullopt;
    window.finish(stats, changed);
    return stats;
}

} // namespace vdbclay::detail
