// The FIFO relaxation of §3.2.3. Serial by nature: each pop reads what earlier pops wrote, so
// the order is part of the result. Each grid has one cached ValueAccessor; a cell costs one probe
// per grid, after which its leaf is read and written by offset (about 5 M pops/s here).
#include "vdbclay/layers/mass_conservation/MassConservation.h"

#include "vdbclay/core/Errors.h"

#include "core/CellJournal.h"
#include "core/GrowthCheck.h"
#include "tools/ClayUnderTool.h"
#include "layers/mass_conservation/RelaxationRules.h"
#include "layers/mass_conservation/RoomRoutes.h"
#include "layers/mass_conservation/WindowRelaxation.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <deque>
#include <unordered_map>
#include <optional>
#include <string>

namespace vdbclay {
namespace {


void validate(const MassConservationParams& params)
{
    if (!std::isfinite(params.excessThreshold) || params.excessThreshold < 1.0)
        throw InvalidArgument("excessThreshold must be a finite number >= 1, got "
                              + std::to_string(params.excessThreshold));
    if (params.maxIterations == 0) throw InvalidArgument("maxIterations must be > 0, got 0");
    if (params.routeRadius < 0 || params.routeRadius > 64)
        throw InvalidArgument("routeRadius must be in [0, 64], got " + std::to_string(params.routeRadius));
}

/// What the relaxation on the tree grows as it pops, charged against the memory budget every
/// kPopsPerCheck pops (a counter compare a pop): the leaves the pops make in the clay, the flags,
/// the queue, the stuck cells, the routed cells' counts and the journal of the cells written.
constexpr const char* kTreeRelaxation = "layer 2's relaxation on the tree for this step (mass_conservation)";
/// A check counts the two trees' nodes, as long as about 130 pops where the clay spans the
/// origin; every 8192 pops it adds under 2 %. What 8192 pops make between two checks passes
/// unchecked: at most 7 leaves of the clay and 7 of the flags a pop, in practice one new leaf
/// every few hundred pops (as the excess reaches new blocks), a few MB at most.
constexpr unsigned kPopsPerCheck = 8192;

class Relaxation {
    using FloatLeaf = openvdb::FloatTree::LeafNodeType;
    using FlagLeaf = openvdb::BoolTree::LeafNodeType;
    static_assert(FloatLeaf::DIM == FlagLeaf::DIM, "a cell's offset must be the same in both leaves");

public:
    /// heldBytes: what the budget counts as held meanwhile (the clay, the step's snapshot, the routes).
    Relaxation(openvdb::FloatGrid& density, const openvdb::FloatGrid* tool, const openvdb::Int32Grid* directions,
               const detail::RouteMasks* routes, const MassConservationParams& params, std::size_t heldBytes = 0)
        : mParams(params)
        , mDensityTree(density.tree())
        , mDensity(density.tree())
        , mDensityBytesBefore(detail::nodeBytes(density.tree()))
        , mJournal(density.tree())
        , mGrowth(heldBytes, kTreeRelaxation, kPopsPerCheck)
        , mFlags(false)
        , mFlagAcc(mFlags)
    {
        if (tool) {
            mToolTree = &tool->constTree();
            mTool.emplace(tool->constTree());
        }
        if (directions) mDirections.emplace(directions->constTree());
        if (routes) mRoutes.emplace(*routes);
    }

    /// Queues the given cells that hold excess, in order; returns the excess they hold.
    double seed(const std::vector<openvdb::Coord>& cells)
    {
        mGrowth.require(workingBytes() + double(cells.size()) * sizeof(openvdb::Coord)); // the queue
        double total = 0.0;
        for (const openvdb::Coord& c : cells) {
            if (queued(c)) continue;
            const double e = excess(c, mDensity.getValue(c));
            if (e > 0.0) {
                push(c);
                total += e;
            }
        }
        return total;
    }

    /// Every cell holding excess, in lexicographic order. Outside tools only a density above the
    /// threshold is excess, so the clay's voxels and tiles are checked against the threshold
    /// alone; under the tools, every cell the clay holds matter in (its tiles included) is asked.
    std::vector<openvdb::Coord> findExcessCells()
    {
        std::vector<openvdb::Coord> cells;
        for (auto leaf = mDensityTree.cbeginLeaf(); leaf; ++leaf) {
            // The raw buffer, since this pass sees every voxel of the clay; inactive values are 0.
            const float* values = leaf->buffer().data();
            for (openvdb::Index i = 0; i < FloatLeaf::SIZE; ++i)
                if (double(values[i]) > mParams.excessThreshold && leaf->isValueOn(i))
                    cells.push_back(leaf->offsetToGlobalCoord(i));
        }
        detail::forEachActiveTile(mDensityTree, [&](float value, const openvdb::Coord& origin, int dim) {
            if (!(double(value) > mParams.excessThreshold)) return;
            const auto box = openvdb::CoordBBox::createCube(origin, dim);
            for (auto c = box.begin(); c; ++c) cells.push_back(*c);
        });
        // Under a tool, matter below the threshold can be excess too; a cell without matter never
        // is, so only the cells the tool and the clay share are asked.
        if (mToolTree)
            detail::forEachClayCellUnderTool(*mToolTree, mDensityTree, [&](const openvdb::Coord& c, float d) {
                if (excess(c, d) > 0.0) cells.push_back(c);
            });
        std::sort(cells.begin(), cells.end());
        cells.erase(std::unique(cells.begin(), cells.end()), cells.end());
        return cells;
    }

    /// Pops until the queue is empty or the cap is reached. Refused by the memory budget half-way,
    /// it puts every cell it wrote back (the journal) before rethrowing: the clay is as it was.
    void run(MassConservationStats& stats, std::vector<openvdb::Coord>* changed)
    {
        try {
            while (!mQueue.empty() && stats.iterations < mParams.maxIterations) {
                const openvdb::Coord c = mQueue.front();
                mQueue.pop_front();
                mFlagAcc.setValueOnly(c, false);
                ++stats.iterations;
                relax(c);
                mGrowth.grew([this] { return workingBytes(); });
            }
        } catch (...) {
            mJournal.restore();
            throw;
        }
        stats.converged = mQueue.empty();
        stats.cellsTouched = static_cast<std::size_t>(mFlags.activeVoxelCount());
        if (changed)
            for (auto it = mFlags.cbeginValueOn(); it; ++it) changed->push_back(it.getCoord());
        stats.excessLeft = excessLeft();
    }

private:
    /// What the relaxation holds beyond the clay as it came (see kTreeRelaxation). Not inlined:
    /// it runs once in kPopsPerCheck pops, and kept out of the pop's loop it leaves that small.
    [[gnu::noinline]] double workingBytes() const
    {
        const double routeUses = detail::hashedBytes(mRouteUses.size(), mRouteUses.bucket_count(),
                                                     sizeof(openvdb::Coord) + sizeof(std::uint8_t));
        return detail::nodeBytes(mDensityTree) - mDensityBytesBefore + detail::nodeBytes(mFlags)
             + double(mQueue.size() + mStuck.capacity()) * sizeof(openvdb::Coord) + routeUses + mJournal.bytes();
    }

    /// Records c before its first write; the journal's growth (it doubles) is charged before it
    /// grows. Once per cell written, so kept out of the pop's loop.
    [[gnu::noinline]] void journal(const openvdb::Coord& c)
    {
        if (mJournal.size() == mJournal.capacity()) {
            mGrowth.require(workingBytes() + mJournal.bytesWith(1) - mJournal.bytes());
            mJournal.reserve(1);
        }
        mJournal.record(mDensity, c);
    }

    double capacity(const openvdb::Coord& c)
    {
        return mTool ? detail::capacityUnder(mTool->getValue(c)) : 1.0;
    }

    /// density - capacity if the cell holds excess, else 0. Under a full tool (capacity 0) any
    /// matter is excess.
    double excess(const openvdb::Coord& c, double d)
    {
        return detail::excessOf(d, capacity(c), mParams.excessThreshold);
    }

    bool queued(const openvdb::Coord& c) { return mFlagAcc.getValue(c); }

    void push(const openvdb::Coord& c)
    {
        mFlagAcc.setValueOnly(c, true);
        mQueue.push_back(c);
    }

    int directions(const openvdb::Coord& c)
    {
        return mDirections ? mDirections->getValue(c) & kAllDirections : kAllDirections;
    }

    /// fillFirst: the directions to the hollow of the surface next to c, then to the neighbour
    /// nearest to full (fillFirstDirections, RelaxationRules.h); 0 when no neighbour has room.
    [[gnu::noinline]] int fillFirstMask(const openvdb::Coord& c, int mask)
    {
        const auto roomLeft = [&](int d, double& left) {
            const openvdb::Coord n = c + faceStep(d);
            if (mTool && mTool->getValue(n) > 0.0f) return false;
            return detail::roomLeftIn(mDensity.getValue(n), capacity(n), mParams.excessThreshold, left);
        };
        const auto held = [&](int d) {
            const openvdb::Coord n = c + faceStep(d);
            int count = 0;
            for (int k = 0; k < kFaceDirections; ++k)
                if (k != oppositeDirection(d) && mDensity.getValue(n + faceStep(k)) > 0.0f) ++count;
            return count;
        };
        return detail::fillFirstDirections(mask, roomLeft, held);
    }

    // Inlined into run's loop: once the budget's checks and the journal came in, GCC kept it
    // (and the flag accessor's touchLeaf) out of line, at 10 % more instructions a pop (callgrind).
    [[gnu::always_inline]] void relax(const openvdb::Coord& c)
    {
        // One probe per grid and cell: the leaf is fetched once and read and written by offset.
        // touchLeaf densifies a tile into a leaf with the tile's value, so tiles just work. A
        // cell not written yet (its flag inactive) is journaled before its leaf is touched.
        const openvdb::Index offset = FloatLeaf::coordToOffset(c);
        FlagLeaf* flags = mFlagAcc.touchLeaf(c);
        if (!flags->isValueMaskOn(offset)) journal(c);
        FloatLeaf* leaf = mDensity.touchLeaf(c);
        const double d = leaf->getValue(offset);
        const double e = excess(c, d);
        // A queued cell only gains matter until it is popped, so this holds unless the tool
        // grid aliases the clay.
        if (e <= 0.0) return;
        int mask = directions(c);
        bool overMove = mParams.overMove, followed = false;
        // Only routed cells get a count: a lookup for every pop would fill the map with them all.
        if (const int route = mRoutes ? mRoutes->at(c) : 0; route & detail::kRouted) {
            std::uint8_t& used = mRouteUses[c];
            int uses = used;
            followed = detail::followRoute(route, uses, mask, overMove);
            used = std::uint8_t(uses);
        }
        if (!followed && mParams.fillFirst) {
            if (const int fill = fillFirstMask(c, mask)) {
                mask = fill;
                overMove = false;
            }
        }
        const int count = detail::allowedCount(mask);
        if (count == 0) {
            // Pinned matter stays (nothing is lost); it is reported in excessLeft.
            mStuck.push_back(c);
            return;
        }
        const auto [share, rest] = detail::releaseOf(d, e, count, overMove);
        if (rest > 0.0f) {
            leaf->setValueOn(offset, rest);
        } else {
            leaf->setValueOff(offset, 0.0f);
        }
        flags->setActiveState(offset, true);
        for (int i = 0; i < kFaceDirections; ++i) {
            if (!((mask >> i) & 1)) continue;
            const auto& o = kFaceOffsets[i];
            const openvdb::Coord n = c.offsetBy(o[0], o[1], o[2]);
            const openvdb::Index nOffset = FloatLeaf::coordToOffset(n);
            FlagLeaf* nFlags = mFlagAcc.touchLeaf(n);
            if (!nFlags->isValueMaskOn(nOffset)) journal(n);
            FloatLeaf* nLeaf = mDensity.touchLeaf(n);
            const float value = static_cast<float>(double(nLeaf->getValue(nOffset)) + share);
            // Only a share below the smallest float can round to 0; keep the cell void then.
            if (!(value > 0.0f)) continue;
            nLeaf->setValueOn(nOffset, value);
            nFlags->setActiveState(nOffset, true);
            if (!nFlags->getValue(nOffset) && excess(n, value) > 0.0) {
                nFlags->setValueOnly(nOffset, true);
                mQueue.push_back(n);
            }
        }
    }

    double excessLeft()
    {
        std::vector<openvdb::Coord> cells(mQueue.begin(), mQueue.end());
        cells.insert(cells.end(), mStuck.begin(), mStuck.end());
        std::sort(cells.begin(), cells.end());
        cells.erase(std::unique(cells.begin(), cells.end()), cells.end());
        double total = 0.0;
        for (const openvdb::Coord& c : cells) total += excess(c, mDensity.getValue(c));
        return total;
    }

    const MassConservationParams& mParams;
    const openvdb::FloatTree& mDensityTree;
    openvdb::FloatGrid::Accessor mDensity;
    double mDensityBytesBefore;
    detail::CellJournal mJournal; // each cell written, as it was before its first write
    detail::GrowthCheck mGrowth;
    const openvdb::FloatTree* mToolTree = nullptr;
    std::optional<openvdb::FloatGrid::ConstAccessor> mTool;
    std::optional<openvdb::Int32Grid::ConstAccessor> mDirections;
    std::optional<detail::RouteMasks::Reader> mRoutes;
    std::unordered_map<openvdb::Coord, std::uint8_t> mRouteUses; // routed pops per cell; lookups only, so order-free
    // The flags' active states record the cells written, their values the cells queued.
    openvdb::BoolTree mFlags;
    openvdb::tree::ValueAccessor<openvdb::BoolTree> mFlagAcc;
    std::deque<openvdb::Coord> mQueue;
    std::vector<openvdb::Coord> mStuck;
};

} // namespace

MassConservationStats conserveMass(openvdb::FloatGrid& density, const openvdb::FloatGrid* toolDensity,
                                   const openvdb::Int32Grid* allowedDirections,
                                   const MassConservationParams& params,
                                   const std::vector<openvdb::Coord>* seeds,
                                   std::vector<openvdb::Coord>* changed)
{
    validate(params);
    const auto since = [](std::chrono::steady_clock::time_point t) {
        return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t).count();
    };
    const auto start = std::chrono::steady_clock::now();
    MassConservationStats stats;
    std::vector<openvdb::Coord> found;
    if (!seeds) found = Relaxation(density, toolDensity, allowedDirections, nullptr, params).findExcessCells();
    const std::vector<openvdb::Coord>& queued = seeds ? *seeds : found;
    // Held while the routes are found and the pops run: the clay and the step's snapshot of it.
    const std::size_t held = 2 * density.tree().memUsage();
    // The routes are found once, before the first pop, from the densities the relaxation starts from.
    std::optional<detail::RouteMasks> routes;
    if (params.routeRadius > 0)
        routes = detail::routesToRoom(density, toolDensity, allowedDirections, params.excessThreshold,
                                      params.routeRadius, queued, held);
    const double routesMs = since(start);
    const auto relaxStart = std::chrono::steady_clock::now();
    // The same pops on flat arrays when the excess fits the window budget; the tree otherwise
    // (the tree's relaxation, which measures the tree and journals it, is made only then).
    std::optional<MassConservationStats> windowed;
    if (params.windowCells > 0)
        windowed = detail::relaxInWindow(density, toolDensity, allowedDirections, routes ? &*routes : nullptr, params, queued,
                                         params.windowCells, changed);
    if (windowed) {
        stats = *windowed;
    } else {
        Relaxation relaxation(density, toolDensity, allowedDirections, routes ? &*routes : nullptr, params,
                              held + std::size_t(routes ? routes->bytes() : 0.0));
        stats.excessBefore = relaxation.seed(queued);
        relaxation.run(stats, changed);
    }
    stats.milliseconds.routes = routesMs;
    stats.milliseconds.relax = since(relaxStart);
    return stats;
}

} // namespace vdbclay
