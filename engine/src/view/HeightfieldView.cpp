// The heightfield of §4.2 with the znear/zfar row cache of §4.3 (see HeightfieldView.h).
#include "vdbclay/view/HeightfieldView.h"

#include "vdbclay/core/Errors.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <cctype>
#include <chrono>
#include <cmath>
#include <limits>

namespace vdbclay {

namespace {

using openvdb::Coord;
using openvdb::CoordBBox;
using Accessor = openvdb::FloatGrid::ConstAccessor;
using Leaf = openvdb::FloatTree::LeafNodeType;

// Edge lengths (voxels) of the tree's levels: a value found at depth d of the tree (as
// ValueAccessor::getValueDepth counts it) is uniform over a node of kNodeDim[d + 1] cells.
// (Not Blocks.h's kBlockDim, the leaf level alone.)
using RootChild = openvdb::FloatTree::RootNodeType::ChildNodeType; // 4096^3
using InternalChild = RootChild::ChildNodeType;                    // 128^3
constexpr int kNodeDim[5] = {int(RootChild::DIM), int(RootChild::DIM), int(InternalChild::DIM), int(Leaf::DIM),
                             1};

double elapsedMs(std::chrono::steady_clock::time_point since)
{
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - since).count();
}

/// One row of cells: cell t (t = 0 nearest the camera) is start + t * dir along `axis`. Reads
/// go through leaf buffers, one accessor probe per leaf block, and skip a tile or an empty
/// region of the tree in one step: a row through empty space costs a probe per 4096 cells.
struct Row {
    const Accessor& acc;
    float iso;
    Coord start;
    int axis, dir;
    std::uint64_t& reads;

    Coord at(int t) const
    {
        Coord c = start;
        c[axis] += dir * t;
        return c;
    }
    float value(int t) const
    {
        ++reads;
        return acc.getValue(at(t));
    }
    /// Cells of the uniform block of edge `size` holding coordinate a, from a on, along dir.
    int remainingInBlock(int a, int size) const
    {
        const int inside = a & (size - 1); // also right for negative a (two's complement)
        return dir < 0 ? inside + 1 : size - inside;
    }
    /// The first t in [from, to] whose density is >= iso, or -1.
    int firstAtOrAbove(int from, int to) const
    {
        static constexpr int kStride[3] = {int(Leaf::DIM * Leaf::DIM), int(Leaf::DIM), 1};
        int t = from;
        while (t <= to) {
            const Coord c = at(t);
            const int a = c[axis];
            if (const Leaf* leaf = acc.probeConstLeaf(c)) {
                const int count = std::min(remainingInBlock(a, int(Leaf::DIM)), to - t + 1);
                const float* data = leaf->buffer().data();
                openvdb::Index offset = Leaf::coordToOffset(c);
                const int step = dir * kStride[axis];
                for (int k = 0; k < count; ++k, offset += step) {
                    ++reads;
                    if (data[offset] >= iso) return t + k;
                }
                t += count;
            } else {
                ++reads;
                if (acc.getValue(c) >= iso) return t;
                t += remainingInBlock(a, kNodeDim[acc.getValueDepth(c) + 1]);
            }
        }
        return -1;
    }
};

constexpr int kAxisIndex(ViewAxis axis)
{
    return axis == ViewAxis::PositiveX || axis == ViewAxis::NegativeX ? 0
           : axis == ViewAxis::PositiveY || axis == ViewAxis::NegativeY ? 1
                                                                        : 2;
}

/// Runs body(begin, end) over [0, count), on several threads or one; the bodies write disjoint
/// rows, so the result does not depend on the split.
template <typename Body>
void forRange(std::size_t count, bool threaded, const Body& body)
{
    if (!threaded) {
        body(std::size_t(0), count);
        return;
    }
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, count, 256),
                      [&](const tbb::blocked_range<std::size_t>& r) { body(r.begin(), r.end()); });
}

/// The index box of the active voxels and tiles (empty for an empty tree).
CoordBBox activeBounds(const openvdb::FloatTree& tree)
{
    CoordBBox box;
    tree.evalActiveVoxelBoundingBox(box);
    return box;
}

} // namespace

ViewAxis parseViewAxis(const std::string& text)
{
    std::string t;
    for (char c : text) t += char(std::tolower(static_cast<unsigned char>(c)));
    const bool negative = t.size() == 2 && t[0] == '-';
    if (t.size() == 2 && (t[0] == '+' || t[0] == '-')) t = t.substr(1);
    if (t == "x") return negative ? ViewAxis::NegativeX : ViewAxis::PositiveX;
    if (t == "y") return negative ? ViewAxis::NegativeY : ViewAxis::PositiveY;
    if (t == "z") return negative ? ViewAxis::NegativeZ : ViewAxis::PositiveZ;
    throw InvalidArgument("axis must be one of x, y, z, +x, -x, +y, -y, +z, -z (the side the camera looks from), got '"
                          + text + "'");
}

std::string toString(ViewAxis axis)
{
    switch (axis) {
    case ViewAxis::PositiveX: return "+x";
    case ViewAxis::NegativeX: return "-x";
    case ViewAxis::PositiveY: return "+y";
    case ViewAxis::NegativeY: return "-y";
    case ViewAxis::PositiveZ: return "+z";
    case ViewAxis::NegativeZ: return "-z";
    }
    return "?";
}

HeightfieldView::HeightfieldView(const Clay& clay, ViewAxis axis, const HeightfieldSettings& settings)
    : mClay(clay), mAxis(axis), mSettings(settings)
{
    if (settings.margin < 1 || settings.margin > 1024)
        throw InvalidArgument("margin must be in [1, 1024] cells, got " + std::to_string(settings.margin));
    if (!std::isfinite(settings.maxJump) || settings.maxJump <= 0.0)
        throw InvalidArgument("max_jump must be finite and > 0 (voxels), got " + std::to_string(settings.maxJump));
    if (settings.refine < 1 || settings.refine > 16)
        throw InvalidArgument("refine must be in [1, 16] rays per cell side, got " + std::to_string(settings.refine));
    mAxisIndex = kAxisIndex(axis);
    // Up is y for the z views and z otherwise; right = forward x up, forward = -axis side.
    mRightIndex = mAxisIndex == 0 ? 1 : 0;
    mUpIndex = mAxisIndex == 2 ? 1 : 2;
    mFromPositive = axis == ViewAxis::PositiveX || axis == ViewAxis::PositiveY || axis == ViewAxis::PositiveZ;
    const bool yView = mAxisIndex == 1;
    mRightSign = (mFromPositive != yView) ? 1 : -1;
    mLog = clay.watchChanges();
}

void HeightfieldView::setDomain(const CoordBBox& domain)
{
    mDomain = domain;
    if (domain.empty()) {
        mWidth = mHeight = mLength = 0;
    } else {
        const Coord extent = domain.dim();
        mWidth = extent[mRightIndex];
        mHeight = extent[mUpIndex];
        mLength = extent[mAxisIndex];
        const std::uint64_t rows = std::uint64_t(mWidth) * std::uint64_t(mHeight);
        // 2^28 rows (16384 x 16384 cells across the axis) already take 2 GB of row cache.
        if (rows > (std::uint64_t(1) << 28))
            throw BudgetExceeded("the heightfield would have " + std::to_string(rows)
                                 + " rows; the clay's extent across the axis is too large");
    }
    const std::size_t rows = std::size_t(mWidth) * std::size_t(mHeight);
    mFirst.assign(rows, mLength);
    mDepth.assign(rows, std::numeric_limits<float>::quiet_NaN());
}

Coord HeightfieldView::rowStart(int px, int py) const
{
    Coord c;
    c[mRightIndex] = mRightSign > 0 ? mDomain.min()[mRightIndex] + px : mDomain.max()[mRightIndex] - px;
    c[mUpIndex] = mDomain.max()[mUpIndex] - py;
    c[mAxisIndex] = mFromPositive ? mDomain.max()[mAxisIndex] : mDomain.min()[mAxisIndex];
    return c;
}

Coord HeightfieldView::rowStep() const
{
    Coord step(0);
    step[mAxisIndex] = mFromPositive ? -1 : 1;
    return step;
}

namespace {

/// The world coordinate along the axis where the row crosses iso, between its first node and
/// the one before (linear interpolation, §4.2); the first node itself when it is cell 0.
float crossingDepth(const Row& row, int first, const VoxelFrame& frame)
{
    const double v1 = row.value(first);
    double t = first;
    if (first > 0) {
        const double v0 = row.value(first - 1); // < iso: the node is the row's first
        t = (first - 1) + (row.iso - v0) / (v1 - v0);
    }
    return float(frame.world(row.start[row.axis] + row.dir * t, row.axis));
}

} // namespace

HeightfieldStats HeightfieldView::fullScan(CoordBBox domain)
{
    const auto started = std::chrono::steady_clock::now();
    setDomain(domain);
    HeightfieldStats stats;
    stats.fullScan = true;
    stats.rows = mFirst.size();
    stats.rowsTouched = stats.rows;
    const float iso = float(mClay.iso());
    const auto& grid = mClay.grid();
    std::atomic<std::uint64_t> reads{0};
    std::atomic<std::size_t> found{0};
    forRange(mFirst.size(), mSettings.threaded, [&](std::size_t begin, std::size_t end) {
        Accessor acc = grid.getConstAccessor();
        std::uint64_t localReads = 0;
        std::size_t localFound = 0;
        for (std::size_t i = begin; i < end; ++i) {
            const Row row{acc, iso, rowStart(int(i % mWidth), int(i / mWidth)), mAxisIndex, mFromPositive ? -1 : 1,
                          localReads};
            const int first = row.firstAtOrAbove(0, mLength - 1);
            if (first >= 0) {
                mFirst[i] = first;
                mDepth[i] = crossingDepth(row, first, mClay.frame());
                ++localFound;
            }
        }
        reads += localReads;
        found += localFound;
    });
    stats.cellsRead = reads;
    stats.rowsSearched = stats.rows;
    stats.rowsChanged = found;
    mScanned = true;
    mLog->clear();
    stats.milliseconds = elapsedMs(started);
    return stats;
}

CoordBBox HeightfieldView::domainHolding(const CoordBBox& bounds) const
{
    // Kept while every cell holding matter lies inside it, one cell in from its border (the
    // row's first cell stays empty for the interpolation); otherwise grown to hold the clay with
    // the margin again. Never shrunk: a view's picture keeps its size while the clay is worked.
    CoordBBox inner = mDomain;
    if (!inner.empty()) inner.expand(-1);
    if (bounds.empty() || (!inner.empty() && inner.isInside(bounds))) return mDomain;
    CoordBBox grown = bounds;
    grown.expand(mSettings.margin);
    if (!mDomain.empty()) grown.expand(mDomain);
    return grown;
}

HeightfieldStats HeightfieldView::rebuild()
{
    const auto started = std::chrono::steady_clock::now();
    HeightfieldStats stats = fullScan(domainHolding(activeBounds(mClay.grid().tree())));
    stats.milliseconds = elapsedMs(started);
    return stats;
}

/// For each row some box crosses, the hull along the row of the boxes crossing it. A hull may
/// cover unchanged cells, which only costs reads.
struct HeightfieldView::RowChanges {
    std::vector<std::int32_t> lo, hi; // per row; hi < 0: untouched
    std::vector<std::size_t> touched; // the touched rows, in increasing order
};

CoordBBox HeightfieldView::domainAfter(const std::vector<CoordBBox>& boxes) const
{
    // Matter can only have reached the domain's rim inside a box that reaches it; then the
    // clay's bounds decide whether the domain must grow (and every row be scanned again).
    CoordBBox inner = mDomain;
    if (!inner.empty()) inner.expand(-1);
    const bool reachesRim = std::any_of(boxes.begin(), boxes.end(), [&](const CoordBBox& b) {
        return inner.empty() || !inner.isInside(b);
    });
    return reachesRim ? domainHolding(activeBounds(mClay.grid().tree())) : mDomain;
}

HeightfieldView::RowChanges HeightfieldView::rowChanges(const std::vector<CoordBBox>& boxes) const
{
    const std::size_t rows = mFirst.size();
    RowChanges changes;
    changes.lo.assign(rows, std::numeric_limits<std::int32_t>::max());
    changes.hi.assign(rows, -1);
    const Coord& lo = mDomain.min();
    const Coord& hi = mDomain.max();
    const int r = mRightIndex, u = mUpIndex, a = mAxisIndex;
    for (const CoordBBox& box : boxes) {
        CoordBBox b = box;
        b.intersect(mDomain);
        if (b.empty()) continue;
        const int px0 = mRightSign > 0 ? b.min()[r] - lo[r] : hi[r] - b.max()[r];
        const int px1 = mRightSign > 0 ? b.max()[r] - lo[r] : hi[r] - b.min()[r];
        const int py0 = hi[u] - b.max()[u], py1 = hi[u] - b.min()[u];
        const int t0 = mFromPositive ? hi[a] - b.max()[a] : b.min()[a] - lo[a];
        const int t1 = mFromPositive ? hi[a] - b.min()[a] : b.max()[a] - lo[a];
        for (int py = py0; py <= py1; ++py) {
            for (int px = px0; px <= px1; ++px) {
                const std::size_t i = std::size_t(py) * mWidth + px;
                if (changes.hi[i] < 0) changes.touched.push_back(i);
                changes.lo[i] = std::min(changes.lo[i], t0);
                changes.hi[i] = std::max(changes.hi[i], t1);
            }
        }
    }
    std::sort(changes.touched.begin(), changes.touched.end());
    return changes;
}

namespace {

/// §4.3 on one row of n cells whose cached first node is `first` and whose cells [c0, c1]
/// changed, c0 <= first: the row's new first node (n: none). `searched` tells whether the
/// search between znear and zfar ran.
int firstNodeAfterEvents(const Row& row, int first, int c0, int c1, int n, bool& searched)
{
    // The cache between updates: znear = zfar = the first node; every cell before znear is
    // below iso and the one at zfar is at or above it (when zfar < n).
    int znear = first, zfar = first;
    bool zfarAbove = first < n;
    // Event 1: a changed cell closer than znear reached iso -- the first such one is the new
    // closest cell (cells before it are unchanged, hence below, or checked below).
    int risen = c0 < znear ? row.firstAtOrAbove(c0, std::min(c1, znear - 1)) : -1;
    if (risen >= 0) {
        znear = zfar = risen;
        zfarAbove = true;
    } else if (first < n && c0 <= first && first <= c1 && row.value(first) < row.iso) {
        // Event 3: the cell at zfar fell below iso. Cells up to it are now below; a changed
        // cell further on that reached iso is the new zfar (event 2), otherwise zfar goes to
        // the row's last cell.
        znear = first + 1;
        const int rose = row.firstAtOrAbove(first + 1, std::min(c1, n - 1));
        zfar = rose >= 0 ? rose : n - 1;
        zfarAbove = rose >= 0;
    }
    // The search between znear and zfar; then both reset to the node found.
    searched = false;
    if (znear == first && zfar == first) return first;
    if (zfarAbove && znear == zfar) return zfar;
    searched = true;
    const int found = znear <= zfar ? row.firstAtOrAbove(znear, zfar) : -1;
    return found >= 0 ? found : n;
}

} // namespace

void HeightfieldView::updateRows(const RowChanges& changes, HeightfieldStats& stats)
{
    const float iso = float(mClay.iso());
    const auto& grid = mClay.grid();
    const int n = mLength;
    std::atomic<std::uint64_t> reads{0};
    std::atomic<std::size_t> searched{0}, moved{0};
    const std::vector<std::size_t>& touched = changes.touched;
    forRange(touched.size(), mSettings.threaded, [&](std::size_t begin, std::size_t end) {
        Accessor acc = grid.getConstAccessor();
        std::uint64_t localReads = 0;
        std::size_t localSearched = 0, localMoved = 0;
        for (std::size_t k = begin; k < end; ++k) {
            const std::size_t i = touched[k];
            const Row row{acc, iso, rowStart(int(i % mWidth), int(i / mWidth)), mAxisIndex, mFromPositive ? -1 : 1,
                          localReads};
            const int first = mFirst[i]; // n: the row holds no node (every cell below iso)
            // Changes only beyond the node leave the row as it was, its crossing included (§4.3:
            // nothing changed between znear and the camera).
            if (changes.lo[i] > first) continue;
            bool rowSearched = false;
            const int node = firstNodeAfterEvents(row, first, changes.lo[i], changes.hi[i], n, rowSearched);
            if (rowSearched) ++localSearched;
            if (node != first) ++localMoved;
            mFirst[i] = node;
            // The crossing reads the node and the cell before it, either of which may have changed.
            mDepth[i] = node < n ? crossingDepth(row, node, mClay.frame()) : std::numeric_limits<float>::quiet_NaN();
        }
        reads += localReads;
        searched += localSearched;
        moved += localMoved;
    });
    stats.cellsRead = reads;
    stats.rowsSearched = searched;
    stats.rowsChanged = moved;
}

HeightfieldStats HeightfieldView::update()
{
    const auto started = std::chrono::steady_clock::now();
    if (!mScanned || mLog->everything()) {
        // A replaced clay may lie anywhere: the domain starts again from its bounds.
        mDomain = CoordBBox();
        return rebuild();
    }
    const std::vector<CoordBBox>& boxes = mLog->boxes();
    const CoordBBox domain = domainAfter(boxes);
    if (domain != mDomain) {
        HeightfieldStats stats = fullScan(domain);
        stats.boxes = boxes.size();
        stats.milliseconds = elapsedMs(started);
        return stats;
    }
    HeightfieldStats stats;
    stats.rows = mFirst.size();
    stats.boxes = boxes.size();
    if (!mFirst.empty()) {
        const RowChanges changes = rowChanges(boxes);
        stats.rowsTouched = changes.touched.size();
        updateRows(changes, stats);
    }
    mLog->clear();
    stats.milliseconds = elapsedMs(started);
    return stats;
}

// --- The mesh: triangles between nearby points, extra rays where the depth jumps -------------

/// mesh()'s state: the mesh so far, the vertices made for the rows' own points, and the
/// scratch of the extra rays. Picture coordinates are fractional for the extra rays.
class HeightfieldView::MeshBuilder {
public:
    explicit MeshBuilder(const HeightfieldView& view)
        : v(view), h(view.mClay.voxelSize()), iso(float(view.mClay.iso())), jump(view.mSettings.maxJump * h),
          n(view.mLength), s(view.mSettings.refine), dir(view.mFromPositive ? -1 : 1),
          acc(view.mClay.grid().getConstAccessor()), c0(view.rowStart(0, 0)), baseVertex(view.mFirst.size(), -1),
          sub(std::size_t(s + 1) * (s + 1))
    {
    }

    TriangleMesh build()
    {
        for (int py = 0; py + 1 < v.mHeight; ++py)
            for (int px = 0; px + 1 < v.mWidth; ++px) quad(px, py);
        return std::move(mesh);
    }

private:
    // A point of the heightfield: whether its ray hit, its depth, its vertex once made.
    struct Point {
        bool hit;
        double depth;
        std::int64_t vertex; // -1 until made
        double px, py;
    };

    openvdb::Vec3s position(double px, double py, double depth) const
    {
        openvdb::Vec3s p;
        const VoxelFrame& frame = v.mClay.frame();
        p[v.mRightIndex] = float(frame.world(c0[v.mRightIndex] + v.mRightSign * px, v.mRightIndex));
        p[v.mUpIndex] = float(frame.world(c0[v.mUpIndex] - py, v.mUpIndex));
        p[v.mAxisIndex] = float(depth);
        return p;
    }
    /// The vertex of row (px, py)'s own point, shared by the quads around it.
    openvdb::Index32 base(int px, int py)
    {
        const std::size_t i = std::size_t(py) * v.mWidth + px;
        if (baseVertex[i] < 0) {
            baseVertex[i] = std::int64_t(mesh.vertices.size());
            mesh.vertices.push_back(position(px, py, v.mDepth[i]));
        }
        return openvdb::Index32(baseVertex[i]);
    }
    openvdb::Index32 vertexOf(Point& p, bool isBase)
    {
        if (isBase) return base(int(p.px), int(p.py));
        if (p.vertex < 0) {
            p.vertex = std::int64_t(mesh.vertices.size());
            mesh.vertices.push_back(position(p.px, p.py, p.depth));
        }
        return openvdb::Index32(p.vertex);
    }
    /// A point at whole picture coordinates is a row's own.
    openvdb::Index32 subVertexOf(Point& p)
    {
        const bool isBase = (p.px == std::floor(p.px)) && (p.py == std::floor(p.py));
        return vertexOf(p, isBase);
    }
    /// Whether the triangle joins three points that hit and lie within the jump of each other.
    bool near3(const Point& a, const Point& b, const Point& c) const
    {
        if (!a.hit || !b.hit || !c.hit) return false;
        const double lo = std::min({a.depth, b.depth, c.depth}), hi = std::max({a.depth, b.depth, c.depth});
        return hi - lo <= jump;
    }

    /// The quad between rows (px, py) and (px + 1, py + 1): two triangles where it is smooth,
    /// the extra rays' sub-quads where its depth jumps. Counter-clockwise seen from the camera
    /// is (p00, p01, p10) in picture coordinates, whose rows run downwards.
    void quad(int px, int py)
    {
        const std::size_t i00 = std::size_t(py) * v.mWidth + px, i10 = i00 + 1, i01 = i00 + v.mWidth, i11 = i01 + 1;
        const std::size_t corner[4] = {i00, i10, i01, i11};
        int hits = 0, tMin = n, tMax = -1;
        double dMin = std::numeric_limits<double>::infinity(), dMax = -dMin;
        for (std::size_t c : corner) {
            if (v.mFirst[c] >= n) continue;
            ++hits;
            tMin = std::min(tMin, int(v.mFirst[c]));
            tMax = std::max(tMax, int(v.mFirst[c]));
            dMin = std::min(dMin, double(v.mDepth[c]));
            dMax = std::max(dMax, double(v.mDepth[c]));
        }
        if (hits == 0) return;
        Point p00{v.mFirst[i00] < n, v.mDepth[i00], -1, double(px), double(py)};
        Point p10{v.mFirst[i10] < n, v.mDepth[i10], -1, double(px + 1), double(py)};
        Point p01{v.mFirst[i01] < n, v.mDepth[i01], -1, double(px), double(py + 1)};
        Point p11{v.mFirst[i11] < n, v.mDepth[i11], -1, double(px + 1), double(py + 1)};
        const bool smooth = hits == 4 && dMax - dMin <= jump;
        if (smooth || s == 1) {
            if (near3(p00, p01, p10))
                mesh.triangles.emplace_back(vertexOf(p00, true), vertexOf(p01, true), vertexOf(p10, true));
            if (near3(p10, p01, p11))
                mesh.triangles.emplace_back(vertexOf(p10, true), vertexOf(p01, true), vertexOf(p11, true));
            return;
        }
        // Extra rays (§4.2), searched over the stretch where the four rows meet the surface
        // (one cell more on each side).
        const int t0 = std::max(0, tMin - 1), t1 = std::min(n - 1, tMax + 1);
        readColumns(px, py, t0, t1);
        const Point* corners[4] = {&p00, &p10, &p01, &p11};
        castSubRays(px, py, t0, t1, corners);
        emitSubQuads();
    }

    /// The densities of the quad's four rows over [t0, t1], row c at (px + (c & 1), py + (c >> 1)).
    void readColumns(int px, int py, int t0, int t1)
    {
        for (int c = 0; c < 4; ++c) {
            const Row row{acc, iso, v.rowStart(px + (c & 1), py + (c >> 1)), v.mAxisIndex, dir, reads};
            column[c].resize(std::size_t(t1 - t0 + 1));
            for (int t = t0; t <= t1; ++t) column[c][std::size_t(t - t0)] = row.value(t);
        }
    }

    /// The s x s sub-quads' points: the corners are the rows' own (p00, p10, p01, p11); the
    /// inner points are rays through the bilinear blend of the four rows' densities. A ray that
    /// does not cross iso within [t0, t1] is taken as a miss: it lies where no row met the
    /// surface either.
    void castSubRays(int px, int py, int t0, int t1, const Point* const corners[4])
    {
        const double startA = v.rowStart(px, py)[v.mAxisIndex];
        for (int j = 0; j <= s; ++j) {
            for (int k = 0; k <= s; ++k) {
                Point& p = sub[std::size_t(j) * (s + 1) + k];
                p.vertex = -1;
                p.px = px + double(k) / s;
                p.py = py + double(j) / s;
                const bool isCorner = (k == 0 || k == s) && (j == 0 || j == s);
                if (isCorner) {
                    const Point& c = *corners[(k == 0 ? 0 : 1) + (j == 0 ? 0 : 2)];
                    p.hit = c.hit;
                    p.depth = c.depth;
                    continue;
                }
                castSubRay(p, double(k) / s, double(j) / s, t0, t1, startA);
            }
        }
    }

    /// The ray at fractions (fx, fy) across the quad.
    void castSubRay(Point& p, double fx, double fy, int t0, int t1, double startA) const
    {
        const double w[4] = {(1 - fx) * (1 - fy), fx * (1 - fy), (1 - fx) * fy, fx * fy};
        p.hit = false;
        double previous = 0.0;
        for (int t = t0; t <= t1; ++t) {
            const std::size_t q = std::size_t(t - t0);
            const double value = w[0] * column[0][q] + w[1] * column[1][q] + w[2] * column[2][q] + w[3] * column[3][q];
            if (value >= iso) {
                const double at = t > t0 ? (t - 1) + (iso - previous) / (value - previous) : t;
                p.hit = true;
                p.depth = v.mClay.frame().world(startA + dir * at, v.mAxisIndex);
                return;
            }
            previous = value;
        }
    }

    void emitSubQuads()
    {
        for (int j = 0; j < s; ++j) {
            for (int k = 0; k < s; ++k) {
                const std::size_t a = std::size_t(j) * (s + 1) + k;
                Point& q00 = sub[a];
                Point& q10 = sub[a + 1];
                Point& q01 = sub[a + s + 1];
                Point& q11 = sub[a + s + 2];
                if (near3(q00, q01, q10))
                    mesh.triangles.emplace_back(subVertexOf(q00), subVertexOf(q01), subVertexOf(q10));
                if (near3(q10, q01, q11))
                    mesh.triangles.emplace_back(subVertexOf(q10), subVertexOf(q01), subVertexOf(q11));
            }
        }
    }

    const HeightfieldView& v;
    const double h;
    const float iso;
    const double jump; // world units
    const int n, s, dir;
    Accessor acc;
    std::uint64_t reads = 0;
    const Coord c0; // the row at picture (0, 0)
    TriangleMesh mesh;
    std::vector<std::int64_t> baseVertex; // per row: its point's vertex, -1 until made
    std::vector<Point> sub;
    std::vector<float> column[4];
};

TriangleMesh HeightfieldView::mesh() const
{
    if (mFirst.empty()) return TriangleMesh();
    return MeshBuilder(*this).build();
}

// --- The shaded image -------------------------------------------------------------------------

std::vector<std::uint8_t> HeightfieldView::image() const
{
    std::vector<std::uint8_t> rgb(std::size_t(mWidth) * mHeight * 3, 0);
    const double h = mClay.voxelSize();
    const double jump = mSettings.maxJump * h;
    const double toward = mFromPositive ? 1.0 : -1.0; // depth grows towards the camera
    // Light from the viewer's upper left, in the camera frame (right, up, towards the camera).
    openvdb::Vec3d light(-0.45, 0.55, 0.7);
    light.normalize();
    const openvdb::Vec3d clay(0.85, 0.55, 0.40), background(0.92, 0.92, 0.92);
    auto nearness = [&](int px, int py, double& value) {
        if (px < 0 || py < 0 || px >= mWidth || py >= mHeight) return false;
        const std::size_t i = std::size_t(py) * mWidth + px;
        if (mFirst[i] >= mLength) return false;
        value = toward * mDepth[i];
        return true;
    };
    // The slope along one picture direction from the neighbours within the jump: a silhouette
    // is not a slope.
    auto slope = [&](int px, int py, int dx, int dy, double here) {
        double a = 0.0, b = 0.0;
        const bool hasA = nearness(px - dx, py - dy, a) && std::abs(a - here) <= jump;
        const bool hasB = nearness(px + dx, py + dy, b) && std::abs(b - here) <= jump;
        if (hasA && hasB) return (b - a) / (2.0 * h);
        if (hasB) return (b - here) / h;
        if (hasA) return (here - a) / h;
        return 0.0;
    };
    forRange(std::size_t(mHeight), mSettings.threaded, [&](std::size_t begin, std::size_t end) {
        for (std::size_t y = begin; y < end; ++y) {
            const int py = int(y);
            for (int px = 0; px < mWidth; ++px) {
                double here = 0.0;
                openvdb::Vec3d colour = background;
                if (nearness(px, py, here)) {
                    // Picture rows run down, the camera's up runs up.
                    openvdb::Vec3d normal(-slope(px, py, 1, 0, here), slope(px, py, 0, 1, here), 1.0);
                    normal.normalize();
                    const double lambert = std::max(0.0, normal.dot(light));
                    colour = clay * (0.25 + 0.75 * lambert);
                }
                std::uint8_t* out = &rgb[(std::size_t(py) * mWidth + px) * 3];
                for (int c = 0; c < 3; ++c) out[c] = std::uint8_t(std::lround(std::clamp(colour[c], 0.0, 1.0) * 255.0));
            }
        }
    });
    return rgb;
}

} // namespace vdbclay
