#include "layers/mass_conservation/RoomRoutes.h"

#include "vdbclay/layers/mass_conservation/MassConservation.h"

#include "core/GrowthCheck.h"
#include "layers/mass_conservation/RelaxationRules.h"

#include <openvdb/tools/Dense.h>

#include <cstddef>
#include <cstdint>
#include <optional>
#include <utility>

namespace vdbclay::detail {
namespace {

using openvdb::Coord;

/// Beyond this many cells in the box around the excess (about 17 bytes each), or beyond the
/// memory budget, the routes are found on the trees; within both, on dense copies of the box,
/// which is several times faster.
constexpr std::size_t kMostWindowCells = std::size_t(8) << 20;

/// What the route finder reads and marks, cell by cell, through the trees' accessors. A cell is
/// named by its coordinate.
class TreeCells {
public:
    using Cell = Coord;
    TreeCells(const openvdb::FloatGrid& density, const openvdb::FloatGrid* toolDensity,
              const openvdb::Int32Grid* allowedDirections)
        : mClay(density.getConstAccessor()), mRegionAcc(mRegion.getAccessor()), mDistanceAcc(mDistance.getAccessor())
    {
        if (toolDensity) mTool.emplace(toolDensity->getConstAccessor());
        if (allowedDirections) mAllowed.emplace(allowedDirections->getConstAccessor());
    }
    Cell cell(const Coord& c) const { return c; }
    Coord coord(const Cell& c) const { return c; }
    Cell neighbour(const Cell& c, int direction) const { return c + faceStep(direction); }
    Cell backward(const Cell& c, int direction) const { return c - faceStep(direction); }
    float clay(const Coord& c) const { return mClay.getValue(c); }
    float tool(const Coord& c) const { return mTool ? mTool->getValue(c) : 0.0f; }
    bool hasTool() const { return bool(mTool); }
    int allowed(const Coord& c) const { return mAllowed ? mAllowed->getValue(c) : kAllDirections; }
    int region(const Coord& c) { return mRegionAcc.getValue(c); }
    void setRegion(const Coord& c, int v) { mRegionAcc.setValue(c, v); }
    int distance(const Coord& c) { return mDistanceAcc.getValue(c); }
    void setDistance(const Coord& c, int d) { mDistanceAcc.setValue(c, d); }
    /// The marks' trees, which grow with the region.
    double bytes() const { return nodeBytes(mRegion.tree()) + nodeBytes(mDistance.tree()); }

private:
    openvdb::FloatGrid::ConstAccessor mClay;
    std::optional<openvdb::FloatGrid::ConstAccessor> mTool;
    std::optional<openvdb::Int32Grid::ConstAccessor> mAllowed;
    openvdb::Int32Grid mRegion{0}, mDistance{-1};
    openvdb::Int32Grid::Accessor mRegionAcc, mDistanceAcc;
};

/// The same on dense copies of a box that holds every cell the walks can reach. A cell is named
/// by its offset in the copies, and a step is an addition: the walks never leave the box, so no
/// step needs a bounds check or a coordinate.
class WindowCells {
public:
    using Cell = std::ptrdiff_t;
    /// What the copies of a box take: the clay's, the tools' and the masks' values, the region
    /// marks and the distances, per cell.
    static double bytesFor(const openvdb::CoordBBox& box, bool tool, bool allowed)
    {
        const double perCell = sizeof(float) * (tool ? 2.0 : 1.0) + (allowed ? sizeof(std::int32_t) : 0.0)
                             + sizeof(std::int8_t) + sizeof(std::int32_t);
        return perCell * double(box.volume());
    }

    WindowCells(const openvdb::CoordBBox& box, const openvdb::FloatGrid& density, const openvdb::FloatGrid* toolDensity,
                const openvdb::Int32Grid* allowedDirections)
        : mBox(box), mClay(box, 0.0f), mRegion(box.volume(), 0), mDistance(box.volume(), -1)
    {
        openvdb::tools::copyToDense(density, mClay);
        if (toolDensity) {
            mTool.emplace(box, 0.0f);
            openvdb::tools::copyToDense(*toolDensity, *mTool);
        }
        if (allowedDirections) {
            mAllowed.emplace(box, 0);
            openvdb::tools::copyToDense(*allowedDirections, *mAllowed);
        }
        const Coord dim = box.dim();
        const std::ptrdiff_t stride[3] = {std::ptrdiff_t(dim.y()) * dim.z(), dim.z(), 1};
        for (int i = 0; i < kFaceDirections; ++i) {
            const Coord step = faceStep(i);
            mStep[i] = step.x() * stride[0] + step.y() * stride[1] + step.z() * stride[2];
        }
    }
    Cell cell(const Coord& c) const { return Cell(mClay.coordToOffset(c)); }
    Coord coord(Cell c) const
    {
        const Coord dim = mBox.dim();
        const std::ptrdiff_t yz = std::ptrdiff_t(dim.y()) * dim.z();
        return mBox.min() + Coord(int(c / yz), int(c % yz / dim.z()), int(c % dim.z()));
    }
    Cell neighbour(Cell c, int direction) const { return c + mStep[direction]; }
    Cell backward(Cell c, int direction) const { return c - mStep[direction]; }
    float clay(Cell c) const { return mClay.data()[c]; }
    float tool(Cell c) const { return mTool ? mTool->data()[c] : 0.0f; }
    bool hasTool() const { return bool(mTool); }
    int allowed(Cell c) const { return mAllowed ? mAllowed->data()[c] : kAllDirections; }
    int region(Cell c) const { return mRegion[std::size_t(c)]; }
    void setRegion(Cell c, int v) { mRegion[std::size_t(c)] = std::int8_t(v); }
    int distance(Cell c) const { return mDistance[std::size_t(c)]; }
    void setDistance(Cell c, int d) { mDistance[std::size_t(c)] = d; }
    double bytes() const { return bytesFor(mBox, bool(mTool), bool(mAllowed)); }

private:
    openvdb::CoordBBox mBox;
    openvdb::tools::Dense<float, openvdb::tools::LayoutZYX> mClay;
    std::optional<openvdb::tools::Dense<float, openvdb::tools::LayoutZYX>> mTool;
    std::optional<openvdb::tools::Dense<std::int32_t, openvdb::tools::LayoutZYX>> mAllowed;
    std::vector<std::int8_t> mRegion;
    std::vector<std::int32_t> mDistance;
    std::ptrdiff_t mStep[kFaceDirections];
};

/// What routesToRoom does, on either kind of cells. Its three phases (the region, the distances
/// to room, the routes) are separate functions so that each reads as its own walk. Each cell a
/// phase adds to its lists, marks or routes is a growth step of the budget's check.
template<typename Cells>
class RouteFinder {
    using Cell = typename Cells::Cell;

public:
    RouteFinder(Cells& cells, double threshold, GrowthCheck& growth, const openvdb::Int32Grid& routes)
        : mCells(cells), mMargin(roomMargin(threshold)), mGrowth(growth), mRoutes(routes)
    {
    }

    /// The region: walks of up to `radius` steps from the seeds that hold excess, through full
    /// cells; the cells with room met on the way end the walks. Region values: 1 a full cell of
    /// the region, 2 a room cell. Returns the room cells in the order met.
    const std::vector<Cell>& walkRegion(const std::vector<Coord>& excess, int radius)
    {
        for (const Coord& e : excess) {
            const Cell s = mCells.cell(e);
            if (mCells.region(s)) continue;
            mCells.setRegion(s, 1);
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
        for (const Cell& r : mRoom) mCells.setDistance(r, 0);
        mLevel = mRoom;
        for (int d = 1; !mLevel.empty(); ++d) {
            mNext.clear();
            for (const Cell& n : mLevel)
                for (int i = 0; i < kFaceDirections; ++i) {
                    // c = n - step i gives to n along direction i.
                    const Cell c = mCells.backward(n, i);
                    if (mCells.region(c) != 1 || mCells.distance(c) >= 0) continue;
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
    void writeRoutes(openvdb::Int32Grid& routes)
    {
        auto out = routes.getAccessor();
        for (const Cell& c : mMeasured) {
            const int d = mCells.distance(c);
            const int mask = directions(c);
            int down = 0;
            for (int i = 0; i < kFaceDirections; ++i)
                if (((mask >> i) & 1) && mCells.distance(mCells.neighbour(c, i)) == d - 1) down |= directionBit(i);
            out.setValue(mCells.coord(c), down | kRouted);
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
            if (mCells.region(n) || underTool(n)) continue;
            if (hasRoom(n)) {
                mCells.setRegion(n, 2);
                mRoom.push_back(n);
            } else {
                mCells.setRegion(n, 1);
                mNext.push_back(n);
            }
            grew();
        }
    }

    void grew()
    {
        mGrowth.grew([this] {
            const double lists = double(mLevel.capacity() + mNext.capacity() + mRoom.capacity() + mMeasured.capacity());
            return mCells.bytes() + lists * sizeof(Cell) + nodeBytes(mRoutes.tree());
        });
    }

    int directions(const Cell& c) const { return mCells.allowed(c) & kAllDirections; }
    double capacity(const Cell& c) const { return mCells.hasTool() ? capacityUnder(mCells.tool(c)) : 1.0; }
    bool hasRoom(const Cell& c) const { return double(mCells.clay(c)) < capacity(c) - mMargin; }
    bool underTool(const Cell& c) const { return mCells.hasTool() && mCells.tool(c) > 0.0f; }

    Cells& mCells;
    double mMargin;
    GrowthCheck& mGrowth;
    const openvdb::Int32Grid& mRoutes;
    std::vector<Cell> mLevel, mNext, mRoom, mMeasured;
};

template<typename Cells>
void findRoutes(Cells& cells, double threshold, int radius, const std::vector<Coord>& excess,
                openvdb::Int32Grid& routes, GrowthCheck& growth)
{
    RouteFinder<Cells> finder(cells, threshold, growth, routes);
    if (finder.walkRegion(excess, radius).empty()) return;
    finder.measureDistances();
    finder.writeRoutes(routes);
}

} // namespace

openvdb::Int32Grid::Ptr routesToRoom(const openvdb::FloatGrid& density, const openvdb::FloatGrid* toolDensity,
                                     const openvdb::Int32Grid* allowedDirections, double threshold, int radius,
                                     const std::vector<openvdb::Coord>& seeds, std::size_t heldBytes)
{
    // Checked every 8192 cells: a check counts up to three trees' nodes.
    GrowthCheck growth(heldBytes, "layer 2's routes to room for this step (mass_conservation)", 8192);
    auto routes = openvdb::Int32Grid::create(0);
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
    if (excess.empty()) return routes;
    // Every cell the walks may ask about lies within radius + 1 steps of an excess cell.
    box.expand(radius + 1);
    const openvdb::Coord dim = box.dim(); // in double: a box of spread seeds overflows 64 bits
    // Copies the budget cannot hold are not made: the trees give the same routes in less memory.
    if (double(dim.x()) * double(dim.y()) * double(dim.z()) <= double(kMostWindowCells)
        && growth.fits(WindowCells::bytesFor(box, toolDensity, allowedDirections))) {
        WindowCells cells(box, density, toolDensity, allowedDirections);
        findRoutes(cells, threshold, radius, excess, *routes, growth);
    } else {
        TreeCells cells(density, toolDensity, allowedDirections);
        findRoutes(cells, threshold, radius, excess, *routes, growth);
    }
    return routes;
}

} // namespace vdbclay::detail
