#include "layers/mass_conservation/RoomRoutes.h"

#include "vdbclay/layers/mass_conservation/MassConservation.h"

#include "vdbclay/core/Blocks.h"

#include "core/GrowthCheck.h"
#include "layers/mass_conservation/RelaxationRules.h"

#include <openvdb/tools/Dense.h>

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <utility>

namespace vdbclay::detail {
namespace {

using openvdb::Coord;

/// Beyond this many cells in the box around the excess (6 bytes each), or beyond the memory
/// budget, the routes are found on the trees; within both, on flat arrays over the box, which is
/// several times faster.
constexpr std::size_t kMostWindowCells = std::size_t(8) << 20;

/// The index of cell c in a flat array over `box` (x slowest, z fastest).
std::size_t flatIndex(const openvdb::CoordBBox& box, const Coord& c)
{
    const Coord dim = box.dim(), o = c - box.min();
    return (std::size_t(o.x()) * dim.y() + std::size_t(o.y())) * dim.z() + std::size_t(o.z());
}

/// The distances' marks before a cell is measured: outside the region, or in it.
constexpr std::int32_t kOutside = -2, kUnmeasured = -1;

/// Whether a cell has room: its density below capacity - margin (RoomRoutes.h), capacity the
/// room its tool leaves.
bool roomIn(float clay, float tool, bool hasTool, double margin)
{
    const double capacity = hasTool ? capacityUnder(tool) : 1.0;
    return double(clay) < capacity - margin;
}

/// What the route finder reads and marks, cell by cell, through the trees' accessors. A cell is
/// named by its coordinate.
class TreeCells {
public:
    using Cell = Coord;
    TreeCells(const openvdb::FloatGrid& density, const openvdb::FloatGrid* toolDensity,
              const openvdb::Int32Grid* allowedDirections, double margin)
        : mClay(density.getConstAccessor())
        , mMargin(margin)
        , mDistanceAcc(mDistance.getAccessor())
        , mRoutes(openvdb::Int32Grid::create(0))
        , mRoutesAcc(mRoutes->getAccessor())
    {
        if (toolDensity) mTool.emplace(toolDensity->getConstAccessor());
        if (allowedDirections) mAllowed.emplace(allowedDirections->getConstAccessor());
    }
    Cell cell(const Coord& c) const { return c; }
    Cell neighbour(const Cell& c, int direction) const { return c + faceStep(direction); }
    Cell backward(const Cell& c, int direction) const { return c - faceStep(direction); }
    int directions(const Coord& c) const { return (mAllowed ? mAllowed->getValue(c) : kAllDirections) & kAllDirections; }
    bool hasRoom(const Coord& c) const { return roomIn(mClay.getValue(c), tool(c), bool(mTool), mMargin); }
    bool underTool(const Coord& c) const { return tool(c) > 0.0f; }
    int distance(const Coord& c) { return mDistanceAcc.getValue(c); }
    void setDistance(const Coord& c, int d) { mDistanceAcc.setValue(c, d); }
    void setRoute(const Coord& c, int mask) { mRoutesAcc.setValue(c, mask); }
    RouteMasks takeRoutes() { return RouteMasks(mRoutes); }
    /// The marks' and the routes' trees, which grow with the region.
    double bytes() const { return nodeBytes(mDistance.tree()) + nodeBytes(mRoutes->tree()); }

private:
    float tool(const Coord& c) const { return mTool ? mTool->getValue(c) : 0.0f; }

    openvdb::FloatGrid::ConstAccessor mClay;
    std::optional<openvdb::FloatGrid::ConstAccessor> mTool;
    std::optional<openvdb::Int32Grid::ConstAccessor> mAllowed;
    double mMargin;
    openvdb::Int32Grid mDistance{kOutside};
    openvdb::Int32Grid::Accessor mDistanceAcc;
    openvdb::Int32Grid::Ptr mRoutes;
    openvdb::Int32Grid::Accessor mRoutesAcc;
};

/// The same on flat arrays over a box that holds every cell the walks can reach. All the walks
/// ask of a cell (its directions, whether it has room, whether a tool covers it) is worked out
/// once, as the box is filled, into one byte: the walks' reads stay in one small array. A cell is
/// named by its offset in the arrays, and a step is an addition: the walks never leave the box,
/// so no step needs a bounds check or a coordinate.
class WindowCells {
public:
    using Cell = std::ptrdiff_t;
    /// Per cell: the state byte, the distance and the route.
    static double bytesFor(const openvdb::CoordBBox& box)
    {
        return (2.0 * sizeof(std::uint8_t) + sizeof(std::int32_t)) * double(box.volume());
    }

    WindowCells(const openvdb::CoordBBox& box, const openvdb::FloatGrid& density, const openvdb::FloatGrid* toolDensity,
                const openvdb::Int32Grid* allowedDirections, double margin)
        : mBox(box), mState(box.volume()), mDistance(box.volume(), kOutside), mRoutes(box.volume(), 0)
    {
        const Coord dim = box.dim();
        mStride[0] = std::ptrdiff_t(dim.y()) * dim.z();
        mStride[1] = dim.z();
        mStride[2] = 1;
        for (int i = 0; i < kFaceDirections; ++i) {
            const Coord step = faceStep(i);
            mStep[i] = step.x() * mStride[0] + step.y() * mStride[1] + step.z() * mStride[2];
        }
        fillStates(density, toolDensity, allowedDirections, margin);
    }
    Cell cell(const Coord& c) const
    {
        const Coord o = c - mBox.min();
        return o.x() * mStride[0] + o.y() * mStride[1] + o.z();
    }
    Cell neighbour(Cell c, int direction) const { return c + mStep[direction]; }
    Cell backward(Cell c, int direction) const { return c - mStep[direction]; }
    int directions(Cell c) const { return mState[std::size_t(c)] & kAllDirections; }
    bool hasRoom(Cell c) const { return mState[std::size_t(c)] & kRoomBit; }
    bool underTool(Cell c) const { return mState[std::size_t(c)] & kToolBit; }
    int distance(Cell c) const { return mDistance[std::size_t(c)]; }
    void setDistance(Cell c, int d) { mDistance[std::size_t(c)] = d; }
    void setRoute(Cell c, int mask) { mRoutes[std::size_t(c)] = std::uint8_t(mask); }
    /// The routes as found, over the box in the arrays' order: the relaxation's window copies
    /// them from there.
    RouteMasks takeRoutes() { return RouteMasks(mBox, std::move(mRoutes)); }
    double bytes() const { return bytesFor(mBox); }

private:
    static constexpr std::uint8_t kRoomBit = 1 << kFaceDirections, kToolBit = 2 << kFaceDirections;
    static_assert((kToolBit | kRoomBit | kAllDirections) <= 0xff, "a cell's state must fit a byte");

    using FloatLeaf = openvdb::FloatTree::LeafNodeType;
    using MaskLeaf = openvdb::Int32Tree::LeafNodeType;

    /// Leaf block by leaf block: one probe per grid and block, then the block's cells in the box
    /// from its buffer (or its tile's or the background's value).
    void fillStates(const openvdb::FloatGrid& density, const openvdb::FloatGrid* toolDensity,
                    const openvdb::Int32Grid* allowedDirections, double margin)
    {
        const Coord lo = blockOrigin(mBox.min()), hi = mBox.max();
        for (int bx = lo.x(); bx <= hi.x(); bx += kBlockDim)
            for (int by = lo.y(); by <= hi.y(); by += kBlockDim)
                for (int bz = lo.z(); bz <= hi.z(); bz += kBlockDim) {
                    const Coord origin(bx, by, bz);
                    const FloatLeaf* clay = density.tree().probeConstLeaf(origin);
                    const float clayValue = clay ? 0.0f : density.tree().getValue(origin);
                    const FloatLeaf* tool = toolDensity ? toolDensity->tree().probeConstLeaf(origin) : nullptr;
                    const float toolValue = toolDensity && !tool ? toolDensity->tree().getValue(origin) : 0.0f;
                    const MaskLeaf* allowed = allowedDirections ? allowedDirections->tree().probeConstLeaf(origin) : nullptr;
                    const int allowedValue = allowedDirections && !allowed ? allowedDirections->tree().getValue(origin)
                                                                            : kAllDirections;
                    openvdb::CoordBBox cells(origin, origin + Coord(kBlockDim - 1));
                    cells.intersect(mBox);
                    const int z0 = cells.min().z(), z1 = cells.max().z();
                    for (int x = cells.min().x(); x <= cells.max().x(); ++x)
                        for (int y = cells.min().y(); y <= cells.max().y(); ++y) {
                            std::uint8_t* row = mState.data() + cell(Coord(x, y, z0));
                            const openvdb::Index rowOffset = FloatLeaf::coordToOffset(Coord(x, y, z0));
                            for (int z = z0; z <= z1; ++z) {
                                const openvdb::Index offset = rowOffset + openvdb::Index(z - z0);
                                const float t = tool ? tool->getValue(offset) : toolValue;
                                const float d = clay ? clay->getValue(offset) : clayValue;
                                const int a = (allowed ? allowed->getValue(offset) : allowedValue) & kAllDirections;
                                *row++ = std::uint8_t(a | (roomIn(d, t, toolDensity, margin) ? kRoomBit : 0)
                                                      | (t > 0.0f ? kToolBit : 0));
                            }
                        }
                }
    }

    openvdb::CoordBBox mBox;
    std::vector<std::uint8_t> mState;
    std::vector<std::int32_t> mDistance;
    std::vector<std::uint8_t> mRoutes;
    std::ptrdiff_t mStride[3] = {0, 0, 0};
    std::ptrdiff_t mStep[kFaceDirections];
};

/// What routesToRoom does, on either kind of cells. Its three phases (the region, the distances
/// to room, the routes) are separate functions so that each reads as its own walk. Each cell a
/// phase adds to its lists, marks or routes is a growth step of the budget's check.
template<typename Cells>
class RouteFinder {
    using Cell = typename Cells::Cell;

public:
    RouteFinder(Cells& cells, GrowthCheck& growth) : mCells(cells), mGrowth(growth) {}

    /// The region: walks of up to `radius` steps from the seeds that hold excess, through full
    /// cells; the cells with room met on the way end the walks. The region's full cells get the
    /// distance kUnmeasured, its room cells 0. Returns the room cells in the order met.
    const std::vector<Cell>& walkRegion(const std::vector<Coord>& excess, int radius)
    {
        for (const Coord& e : excess) {
            const Cell s = mCells.cell(e);
            if (mCells.distance(s) != kOutside) continue;
            mCells.setDistance(s, kUnmeasured);
            mLevel.push_back(s);
            grew();
        }
        for (int step = 0; step < radius && !mLevel.empty(); ++step) {
            mNext.clear();
            for (const Cell& c : mLevel) stepOutOf(c);
            std::swap(mLevel, mNext);
        }
        return mRoom;
    }

    /// Distances to room, backwards from the room cells over the region's full cells: a cell
    /// one step closer is a neighbour n of c that c may give to. Returns the cells measured.
    const std::vector<Cell>& measureDistances()
    {
        mLevel = mRoom;
        for (int d = 1; !mLevel.empty(); ++d) {
            mNext.clear();
            for (const Cell& n : mLevel)
                for (int i = 0; i < kFaceDirections; ++i) {
                    // c = n - step i gives to n along direction i.
                    const Cell c = mCells.backward(n, i);
                    if (mCells.distance(c) != kUnmeasured) continue; // outside, or measured
                    if (!((directions(c) >> i) & 1)) continue;
                    mCells.setDistance(c, d);
                    mNext.push_back(c);
                    mMeasured.push_back(c);
                    grew();
                }
            std::swap(mLevel, mNext);
        }
        return mMeasured;
    }

    /// Each cell at distance d > 0 gets kRouted and its allowed directions to cells at d - 1.
    void writeRoutes()
    {
        for (const Cell& c : mMeasured) {
            const int d = mCells.distance(c);
            const int mask = directions(c);
            int down = 0;
            for (int i = 0; i < kFaceDirections; ++i)
                if (((mask >> i) & 1) && mCells.distance(mCells.neighbour(c, i)) == d - 1) down |= directionBit(i);
            mCells.setRoute(c, down | kRouted);
            grew();
        }
    }

private:
    /// One step of the region's walks out of c, in the directions c allows.
    void stepOutOf(const Cell& c)
    {
        const int mask = directions(c);
        for (int i = 0; i < kFaceDirections; ++i) {
            if (!((mask >> i) & 1)) continue;
            const Cell n = mCells.neighbour(c, i);
            // The walks leave the tools and never enter one: excess is not sent into a tool.
            if (mCells.distance(n) != kOutside || underTool(n)) continue;
            if (hasRoom(n)) {
                mCells.setDistance(n, 0);
                mRoom.push_back(n);
            } else {
                mCells.setDistance(n, kUnmeasured);
                mNext.push_back(n);
            }
            grew();
        }
    }

    void grew()
    {
        mGrowth.grew([this] {
            const double lists = double(mLevel.capacity() + mNext.capacity() + mRoom.capacity() + mMeasured.capacity());
            return mCells.bytes() + lists * sizeof(Cell);
        });
    }

    int directions(const Cell& c) const { return mCells.directions(c); }
    bool hasRoom(const Cell& c) const { return mCells.hasRoom(c); }
    bool underTool(const Cell& c) const { return mCells.underTool(c); }

    Cells& mCells;
    GrowthCheck& mGrowth;
    std::vector<Cell> mLevel, mNext, mRoom, mMeasured;
};

template<typename Cells>
RouteMasks findRoutes(Cells& cells, int radius, const std::vector<Coord>& excess, GrowthCheck& growth)
{
    RouteFinder<Cells> finder(cells, growth);
    if (finder.walkRegion(excess, radius).empty()) return {};
    finder.measureDistances();
    finder.writeRoutes();
    return cells.takeRoutes();
}

} // namespace

RouteMasks::RouteMasks(const openvdb::CoordBBox& box, std::vector<std::uint8_t> masks)
    : mBox(box), mDense(std::move(masks))
{
}

RouteMasks::RouteMasks(openvdb::Int32Grid::Ptr masks) : mTree(std::move(masks)) {}

RouteMasks::Reader::Reader(const RouteMasks& routes) : mRoutes(routes)
{
    if (routes.mTree) mTree.emplace(routes.mTree->getConstAccessor());
}

int RouteMasks::Reader::at(const Coord& c)
{
    if (mTree) return mTree->getValue(c);
    return mRoutes.mBox.isInside(c) ? mRoutes.mDense[flatIndex(mRoutes.mBox, c)] : 0;
}

void RouteMasks::copyInto(const openvdb::CoordBBox& box, std::uint8_t* out) const
{
    std::fill_n(out, box.volume(), std::uint8_t(0));
    if (mTree) {
        std::vector<std::int32_t> masks(box.volume());
        openvdb::tools::Dense<std::int32_t, openvdb::tools::LayoutZYX> dense(box, masks.data());
        openvdb::tools::copyToDense(*mTree, dense);
        for (std::size_t i = 0; i < masks.size(); ++i) out[i] = std::uint8_t(masks[i] & (kRouted | kDirectionBits));
        return;
    }
    openvdb::CoordBBox both = box;
    both.intersect(mBox);
    if (mDense.empty() || both.empty()) return;
    // Row by row along z, the masks' and the window's fastest axis.
    const std::size_t rowLength = std::size_t(both.dim().z());
    for (int x = both.min().x(); x <= both.max().x(); ++x)
        for (int y = both.min().y(); y <= both.max().y(); ++y) {
            const Coord first(x, y, both.min().z());
            std::copy_n(mDense.begin() + std::ptrdiff_t(flatIndex(mBox, first)), rowLength, out + flatIndex(box, first));
        }
}

double RouteMasks::bytes() const
{
    return double(mDense.capacity()) + (mTree ? double(mTree->tree().memUsage()) : 0.0);
}

RouteMasks routesToRoom(const openvdb::FloatGrid& density, const openvdb::FloatGrid* toolDensity,
                        const openvdb::Int32Grid* allowedDirections, double threshold, int radius,
                        const std::vector<openvdb::Coord>& seeds, std::size_t heldBytes, bool onTrees)
{
    // Checked every 8192 cells: a check counts up to three trees' nodes.
    GrowthCheck growth(heldBytes, "layer 2's routes to room for this step (mass_conservation)", 8192);
    // Only the seeds holding excess start walks: the region is then the same whichever
    // superset of them the caller gives.
    std::vector<Coord> excess;
    openvdb::CoordBBox box;
    {
        const auto clay = density.getConstAccessor();
        std::optional<openvdb::FloatGrid::ConstAccessor> tool;
        if (toolDensity) tool.emplace(toolDensity->getConstAccessor());
        for (const Coord& s : seeds) {
            const double capacity = tool ? capacityUnder(tool->getValue(s)) : 1.0;
            if (excessOf(clay.getValue(s), capacity, threshold) <= 0.0) continue;
            excess.push_back(s);
            box.expand(s);
        }
    }
    if (excess.empty()) return {};
    // Every cell the walks may ask about lies within radius + 1 steps of an excess cell.
    box.expand(radius + 1);
    const openvdb::Coord dim = box.dim(); // in double: a box of spread seeds overflows 64 bits
    // Copies the budget cannot hold are not made: the trees give the same routes in less memory.
    const double margin = roomMargin(threshold);
    if (!onTrees && double(dim.x()) * double(dim.y()) * double(dim.z()) <= double(kMostWindowCells)
        && growth.fits(WindowCells::bytesFor(box))) {
        WindowCells cells(box, density, toolDensity, allowedDirections, margin);
        return findRoutes(cells, radius, excess, growth);
    }
    TreeCells cells(density, toolDensity, allowedDirections, margin);
    return findRoutes(cells, radius, excess, growth);
}

} // namespace vdbclay::detail
