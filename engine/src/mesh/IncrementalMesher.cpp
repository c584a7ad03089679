// Incremental meshing (paper §4.1): re-mesh only the chunks a change reaches.
//
// What a full remesh computes, and what each part of it depends on. OpenVDB's volume-to-mesh
// (adaptivity 0) works on cells, the cube between voxel c and c + (1, 1, 1):
// - A cell the surface crosses gets one vertex per group of crossed edges (one, or up to four
//   in ambiguous cells), placed from its 8 corner values. An ambiguous cell also looks at the
//   cell across its ambiguous face (correctCellSigns), so a cell's vertices depend on the voxels
//   c - 1 .. c + 2.
// - A voxel edge e -> e + axis the surface crosses gets one quad joining the vertices of the
//   four cells around the edge (e, and e minus one or both of the other two axes).
// So a changed voxel v changes quads of edges starting within 2 voxels of v on either side,
// and every quad that uses a changed vertex is among them. That is the reach (kReach) by which a
// change box is grown before the chunks it touches are re-meshed.
//
// A chunk owns the quads of the edges starting at its voxels. It is meshed by a loop of our own
// over those edges, which does what VolumeToMesh does for them: the voxels [O - 2, O + S + 2)
// are copied from the leaf buffers into a dense array (a tile fills its part at once) with their
// signs (value < iso) packed as bits along z, so the crossed edges of a row of voxels come out of
// three XORs; each crossed edge gives the quad of its four cells, vertex order and orientation as
// ComputePolygons builds it and split as extractIsoSurface splits it; a cell's vertices are
// computed the first time a quad uses it with OpenVDB's own sEdgeGroupTable, sAmbiguousFace
// (the ambiguous-face correction, reading the cell beyond) and computeCellPoints, from the same
// corner values in double, then moved by the cell's index and the grid's transform as
// ComputePoints does: positions equal the full remesh's bit for bit. (Running VolumeToMesh on a
// copy of the chunk's blocks with a surface mask gives the same, but its fixed passes over
// trees, and over the cut faces of the copy that it finds and then masks out, cost about 2 ms
// of CPU for a 32^3 chunk with a 32 x 32 patch of surface: ten times the loop.)
// VolumeToMesh finds crossed edges only among those with an active end (and at active tiles'
// borders). The clay's own edits keep matter active and the void inactive at 0, so that is every
// crossed edge; a grid loaded with inactive matter (an inactive value >= iso in the chunk's copy)
// has that chunk meshed by VolumeToMesh on a copy instead, as before, whatever it makes of it.
//
// Welding: the vertex of a cell group is used by the quads of the group's crossed edges, and
// those belong to the chunks holding their start voxels; when one of them lies outside the
// chunk (possible only for a cell on the chunk's first or last cell layer) the vertex is shared.
// Every chunk using it decides so from the same signs, computed from the same values. Shared
// vertices are kept once, in a map from their exact position bits to a shared vertex that lists
// the pieces using it; interior vertices belong to their piece alone. (Deciding by the cell
// layer alone made every vertex of a face lying in a border layer shared: a million map entries
// for the top of the 512 benchmark block, whose lookups dominated the weld of a press.) Chunks
// meshed by VolumeToMesh call every vertex near their border layers shared, by a tolerance,
// which includes the truly shared ones.
//
// The mesh is kept as it is returned and edited in place. Assembling it from the pieces would
// cost a pass over every triangle (measured: 25-40 ms for 2 M triangles, more than meshing the
// few chunks of a press). Instead each element of the mesh has a holder (the piece, or the
// shared vertex, and its index there): the new pieces of an update take the places the old ones
// leave, and the places left over are swap-removed, the moved element's holder telling which
// triangles to fix. An update thus costs what it re-meshes. The price: the order of vertices and
// triangles follows the history of edits, not a canonical order (the same history gives the same
// mesh, on any number of threads).
#include "vdbclay/mesh/IncrementalMesher.h"

#include "core/Validate.h"
#include "vdbclay/core/Blocks.h"

#include <openvdb/tools/VolumeToMesh.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstring>
#include <functional>
#include <limits>

namespace vdbclay {

namespace {

using openvdb::Coord;
using openvdb::CoordBBox;
using openvdb::Index32;
using openvdb::Vec3I;
using openvdb::Vec3s;
using FloatTree = openvdb::FloatTree;
using FloatLeaf = FloatTree::LeafNodeType;

/// How far (in voxels, on either side) a changed voxel reaches into the quads of a full
/// remesh: see the top of this file.
constexpr int kReach = 2;
constexpr Index32 kUnset = std::numeric_limits<Index32>::max();
/// A change box spanning more chunks than this is first clipped to where the clay or its
/// surface is (edits log whole 128^3 or 4096^3 regions when they write tiles).
constexpr std::int64_t kClipChunks = 4096;

double milliseconds(std::chrono::steady_clock::time_point since)
{
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - since).count();
}

/// The origin of the chunk holding coordinate c (floor, also for negative c).
inline Coord chunkOf(const Coord& c, int size)
{
    const int mask = ~(size - 1);
    return Coord(c.x() & mask, c.y() & mask, c.z() & mask);
}

/// Appends the origins of the chunks a box touches.
void appendChunks(const CoordBBox& box, int size, std::vector<Coord>& out)
{
    const Coord lo = chunkOf(box.min(), size), hi = chunkOf(box.max(), size);
    for (int x = lo.x(); x <= hi.x(); x += size)
        for (int y = lo.y(); y <= hi.y(); y += size)
            for (int z = lo.z(); z <= hi.z(); z += size) out.emplace_back(x, y, z);
}

std::int64_t chunkCount(const CoordBBox& box, int size)
{
    const Coord lo = chunkOf(box.min(), size), hi = chunkOf(box.max(), size);
    std::int64_t n = 1;
    for (int a = 0; a < 3; ++a) n *= (std::int64_t(hi[a]) - lo[a]) / size + 1;
    return n;
}

inline std::uint32_t bitsOf(float v)
{
    std::uint32_t b;
    std::memcpy(&b, &v, sizeof b);
    return b;
}

} // namespace

/// One chunk freshly meshed: the vertices its quads use and its triangles into them.
struct IncrementalMesher::Meshed {
    bool byVolumeToMesh = false;
    std::vector<Vec3s> points;
    std::vector<bool> shared;
    std::vector<Vec3I> triangles;
};

/// One chunk's share of the mesh: its triangles in local vertex numbers, where each local
/// vertex and triangle sits in the mesh, and which triangles use each vertex (to fix them when
/// a vertex moves).
struct IncrementalMesher::Piece {
    std::vector<Vec3I> triangles;          ///< local vertex indices
    std::vector<Index32> vertex;           ///< local vertex -> index in the mesh's vertices
    std::vector<Index32> shared;           ///< local vertex -> shared vertex, kUnset when interior
    std::vector<Index32> trianglePosition; ///< local triangle -> index in the mesh's triangles
    std::vector<Index32> useStart, uses;   ///< local vertex v is used by triangles uses[useStart[v] .. useStart[v + 1])
};

std::size_t IncrementalMesher::PositionHash::operator()(const PositionKey& k) const
{
    std::uint64_t h = k.x * 0x9E3779B97F4A7C15ull;
    h ^= (h >> 29) + k.y * 0xBF58476D1CE4E5B9ull;
    h ^= (h >> 31) + k.z * 0x94D049BB133111EBull;
    return std::size_t(h ^ (h >> 32));
}

IncrementalMesher::IncrementalMesher(const Clay& clay, std::optional<double> iso, int chunkSize)
    : mClay(clay), mIso(iso.value_or(clay.iso())), mChunkSize(chunkSize)
{
    detail::requireIso(mIso);
    if (chunkSize < 8 || chunkSize > 256 || (chunkSize & (chunkSize - 1)) != 0) {
        throw InvalidArgument("IncrementalMesher: chunk size must be a power of two in [8, 256] (voxels along a "
                              "chunk's edge, aligned with the grid's 8^3 blocks), got "
                              + std::to_string(chunkSize));
    }
    mLog = clay.watchChanges(); // from now on every change lands here
}

IncrementalMesher::~IncrementalMesher() = default;

const TriangleMesh& IncrementalMesher::update() { return run(false); }

const TriangleMesh& IncrementalMesher::fullRemesh() { return run(true); }

std::vector<Coord> IncrementalMesher::dirtyChunks(bool everything) const
{
    const FloatTree& tree = mClay.grid().tree();
    const int size = mChunkSize;
    std::vector<Coord> chunks;
    if (everything) {
        // Surface lies only where values differ between neighbours: in or beside a leaf, or on
        // the border of an active tile (a tile's inside is uniform).
        for (auto leaf = tree.cbeginLeaf(); leaf; ++leaf) {
            CoordBBox box = CoordBBox::createCube(leaf->origin(), kBlockDim);
            box.expand(kReach);
            appendChunks(box, size, chunks);
        }
        for (auto it = tree.cbeginValueOn(); it; ++it) {
            if (it.isVoxelValue()) continue;
            const CoordBBox tile = it.getBoundingBox();
            CoordBBox box = tile;
            box.expand(kReach);
            const Coord lo = chunkOf(box.min(), size), hi = chunkOf(box.max(), size);
            for (int x = lo.x(); x <= hi.x(); x += size)
                for (int y = lo.y(); y <= hi.y(); y += size)
                    for (int z = lo.z(); z <= hi.z(); z += size) {
                        // A chunk's edges read its voxels and the next layer above them: inside
                        // the tile, none of them is crossed.
                        const CoordBBox read(Coord(x, y, z).offsetBy(-kReach), Coord(x, y, z).offsetBy(size + kReach));
                        if (!tile.isInside(read)) chunks.emplace_back(x, y, z);
                    }
        }
    } else {
        std::optional<CoordBBox> limit;
        for (CoordBBox box : mLog->boxes()) {
            box.expand(kReach);
            if (chunkCount(box, size) > kClipChunks) {
                if (!limit) {
                    // Where the clay is now, and where its surface was (the pieces held).
                    CoordBBox where;
                    tree.evalActiveVoxelBoundingBox(where);
                    for (const auto& piece : mPieces) {
                        where.expand(piece.first);
                        where.expand(piece.first.offsetBy(size - 1));
                    }
                    where.expand(kReach + 1);
                    limit = where;
                }
                box.intersect(*limit);
                if (box.empty()) continue;
            }
            appendChunks(box, size, chunks);
        }
    }
    std::sort(chunks.begin(), chunks.end());
    chunks.erase(std::unique(chunks.begin(), chunks.end()), chunks.end());
    return chunks;
}

namespace {

namespace vtm = openvdb::tools::volume_to_mesh_internal;

/// Voxels of margin below and above a chunk that its quads read: a cell's corners reach c + 1,
/// the ambiguous-face correction the cell beyond, so the cells [O - 1, O + S - 1] around the
/// chunk's edges read the voxels [O - 2, O + S + 1].
constexpr int kMargin = 2;
/// The start voxel of each of a cell's edges (OpenVDB's edge numbers 1 .. 12, between its
/// corners 0 (0,0,0), 1 (1,0,0), 2 (1,0,1), 3 (0,0,1), 4 (0,1,0), 5 (1,1,0), 6 (1,1,1), 7 (0,1,1)),
/// relative to the cell: the voxel whose chunk owns the edge's quad.
constexpr int kEdgeStart[13][3] = {{0, 0, 0}, {0, 0, 0}, {1, 0, 0}, {0, 0, 1}, {0, 0, 0}, {0, 1, 0}, {1, 1, 0},
                                   {0, 1, 1}, {0, 1, 0}, {0, 0, 0}, {1, 0, 0}, {1, 0, 1}, {0, 0, 1}};

/// A surface cell's vertices (one per edge group), and their numbers in the chunk once used.
struct CellVertices {
    std::uint8_t signs = 0; ///< after the ambiguous-face correction
    std::array<Vec3s, 4> points;
    std::array<Index32, 4> local{kUnset, kUnset, kUnset, kUnset};
};

/// The voxels [O - 2, O + S + 2) of a chunk at O, copied densely (x slowest, z fastest), with
/// their signs packed as bits along z. One per thread, kept from chunk to chunk: fresh arrays
/// for each chunk cost more than meshing its patch of surface.
struct ChunkScratch {
    int dim = 0, words = 0;            ///< voxels along an edge (S + 4); 64-bit words per row of signs
    std::vector<float> values;         ///< dim^3
    std::vector<std::uint64_t> inside; ///< row (x, y), bit z: value < iso (OpenVDB's "inside": the void)
    std::vector<Index32> firstPoint;   ///< a cell's place in `cells`, kUnset until a quad uses it
    std::vector<CellVertices> cells;
    std::vector<Index32> touched;      ///< cells whose firstPoint was set (to reset them)
    std::vector<Vec3s> points;         ///< the chunk's vertices and triangles, copied out at the end
    std::vector<bool> shared;
    std::vector<Vec3I> triangles;

    void resize(int d)
    {
        if (dim == d) return;
        dim = d;
        words = (d + 63) / 64;
        const std::size_t n = std::size_t(d) * d * d;
        values.assign(n, 0.0f);
        inside.assign(std::size_t(d) * d * words, 0);
        firstPoint.assign(n, kUnset);
    }
    const std::uint64_t* row(int x, int y) const { return inside.data() + (std::size_t(x) * dim + y) * words; }
    std::uint64_t* row(int x, int y) { return inside.data() + (std::size_t(x) * dim + y) * words; }
    unsigned bit(int x, int y, int z) const { return unsigned(row(x, y)[z >> 6] >> (z & 63)) & 1u; }
    /// The cell at local (x, y, z): its corners' inside bits in computeSignFlags' order.
    std::uint8_t signs(int x, int y, int z) const
    {
        return std::uint8_t(bit(x, y, z) | bit(x + 1, y, z) << 1 | bit(x + 1, y, z + 1) << 2 | bit(x, y, z + 1) << 3
                            | bit(x, y + 1, z) << 4 | bit(x + 1, y + 1, z) << 5 | bit(x + 1, y + 1, z + 1) << 6
                            | bit(x, y + 1, z + 1) << 7);
    }
};

/// ORs the low n bits of m into a row of bits at bit `pos`.
inline void setBits(std::uint64_t* row, int pos, int n, std::uint64_t m)
{
    const int w = pos >> 6, b = pos & 63;
    row[w] |= m << b;
    if (b + n > 64) row[w + 1] |= m >> (64 - b);
}

/// What copying a region of the grid found.
struct RegionFill {
    bool anyActive = false;      ///< an active voxel or tile lies in (or beside) the region
    bool inactiveMatter = false; ///< an inactive value not below the iso (see meshChunk)
};

/// Copies the voxels [lo, lo + dim) of the tree into the scratch arrays, values and sign bits,
/// through the leaf buffers (one probe per 8^3 block; a tile fills its part at once).
RegionFill copyRegion(const FloatTree& tree, const Coord& lo, float iso, ChunkScratch& scratch)
{
    const int dim = scratch.dim;
    float* out = scratch.values.data();
    std::fill(scratch.inside.begin(), scratch.inside.end(), 0);
    RegionFill fill;
    fill.inactiveMatter = !(tree.background() < iso);
    openvdb::tree::ValueAccessor<const FloatTree> acc(tree);
    const Coord hi = lo.offsetBy(dim - 1);
    const Coord firstBlock = blockOrigin(lo);
    for (int bx = firstBlock.x(); bx <= hi.x(); bx += kBlockDim) {
        const int x0 = std::max(bx, lo.x()), x1 = std::min(bx + kBlockDim - 1, hi.x());
        for (int by = firstBlock.y(); by <= hi.y(); by += kBlockDim) {
            const int y0 = std::max(by, lo.y()), y1 = std::min(by + kBlockDim - 1, hi.y());
            for (int bz = firstBlock.z(); bz <= hi.z(); bz += kBlockDim) {
                const int z0 = std::max(bz, lo.z()), z1 = std::min(bz + kBlockDim - 1, hi.z());
                const int n = z1 - z0 + 1, pos = z0 - lo.z();
                const Coord block(bx, by, bz);
                if (const FloatLeaf* leaf = acc.probeConstLeaf(block)) {
                    const float* data = leaf->buffer().data();
                    const auto& mask = leaf->getValueMask();
                    fill.anyActive = fill.anyActive || !mask.isOff();
                    for (int x = x0; x <= x1; ++x)
                        for (int y = y0; y <= y1; ++y) {
                            // The leaf's row (x, y): its z run is one byte of the value mask.
                            const int rowStart = blockOffset(x - bx, y - by, 0), leafRow = rowStart / kBlockDim;
                            const float* src = data + rowStart + (z0 - bz);
                            float* dst = out + (std::size_t(x - lo.x()) * dim + (y - lo.y())) * dim + pos;
                            std::memcpy(dst, src, sizeof(float) * n);
                            std::uint64_t m = 0;
                            for (int z = 0; z < n; ++z) m |= std::uint64_t(src[z] < iso) << z;
                            if (m) setBits(scratch.row(x - lo.x(), y - lo.y()), pos, n, m);
                            const unsigned on = unsigned(mask.getWord<std::uint8_t>(leafRow)) >> (z0 - bz);
                            const unsigned all = (1u << n) - 1;
                            // Inactive voxels that are not inside: (~on & ~m) over the row.
                            if (~on & ~unsigned(m) & all) fill.inactiveMatter = true;
                        }
                } else {
                    float value = 0.0f;
                    const bool on = acc.probeValue(block, value);
                    fill.anyActive = fill.anyActive || on;
                    const bool in = value < iso;
                    if (!on && !in) fill.inactiveMatter = true;
                    const std::uint64_t m = in ? (std::uint64_t(1) << n) - 1 : 0;
                    for (int x = x0; x <= x1; ++x)
                        for (int y = y0; y <= y1; ++y) {
                            float* dst = out + (std::size_t(x - lo.x()) * dim + (y - lo.y())) * dim + pos;
                            std::fill(dst, dst + n, value);
                            if (m) setBits(scratch.row(x - lo.x(), y - lo.y()), pos, n, m);
                        }
                }
            }
        }
    }
    return fill;
}

/// A chunk's cells over the scratch copy of its voxels (local (x, y, z) = lo + (x, y, z)): their
/// vertices, computed the first time a quad uses a cell, and the chunk's quads over its edges.
/// A plain class with inline members so the edge loop calls no function through a pointer.
class ChunkCells {
public:
    ChunkCells(ChunkScratch& scratch, const Coord& lo, int size, double iso, const openvdb::math::Transform& xform)
        : mScratch(scratch), mValues(scratch.values.data()), mFirstPoint(scratch.firstPoint.data()),
          mX(std::size_t(scratch.dim) * scratch.dim), mY(std::size_t(scratch.dim)), mLo(lo), mSize(size), mIso(iso),
          mXform(xform)
    {
        scratch.touched.clear();
        scratch.cells.clear();
        scratch.points.clear();
        scratch.shared.clear();
        scratch.triangles.clear();
    }

    /// The chunk's edges, those starting at its voxels, found a row of 64 at a time from the
    /// sign bits: an edge is crossed where its two ends differ.
    void meshEdges()
    {
        for (int x = kMargin; x < kMargin + mSize; ++x)
            for (int y = kMargin; y < kMargin + mSize; ++y)
                for (int w = 0; w < mScratch.words; ++w) meshWord(x, y, w);
        for (const Index32 c : mScratch.touched) mFirstPoint[c] = kUnset;
    }

private:
    /// The edges starting at the voxels of word w of row (x, y) that lie in the chunk.
    void meshWord(int x, int y, int w)
    {
        const int words = mScratch.words;
        const std::uint64_t* r = mScratch.row(x, y);
        const std::uint64_t* rx = mScratch.row(x + 1, y);
        const std::uint64_t* ry = mScratch.row(x, y + 1);
        const int first = std::max(kMargin - 64 * w, 0), last = std::min(kMargin + mSize - 64 * w, 64);
        if (first >= last) return;
        const std::uint64_t range =
            (last == 64 ? ~std::uint64_t(0) : (std::uint64_t(1) << last) - 1) & ~((std::uint64_t(1) << first) - 1);
        const std::uint64_t above = (r[w] >> 1) | (w + 1 < words ? r[w + 1] << 63 : 0);
        const std::uint64_t crossX = (r[w] ^ rx[w]) & range, crossY = (r[w] ^ ry[w]) & range,
                            crossZ = (r[w] ^ above) & range;
        // A fog volume's orientation is inverted (the grid is never a level set here), so
        // "inside" is the void side.
        for (std::uint64_t any = crossX | crossY | crossZ; any; any &= any - 1) {
            const int b = __builtin_ctzll(any), z = 64 * w + b;
            const std::uint64_t m = std::uint64_t(1) << b;
            const bool isInside = !((r[w] >> b) & 1u);
            if (crossX & m) // cells e, e - y, e - y - z, e - z
                addQuad(vertexOf(x, y, z, 1), vertexOf(x, y - 1, z, 5), vertexOf(x, y - 1, z - 1, 7),
                        vertexOf(x, y, z - 1, 3), isInside);
            if (crossY & m) // cells e, e - z, e - x - z, e - x
                addQuad(vertexOf(x, y, z, 9), vertexOf(x, y, z - 1, 12), vertexOf(x - 1, y, z - 1, 11),
                        vertexOf(x - 1, y, z, 10), isInside);
            if (crossZ & m) // cells e, e - y, e - x - y, e - x
                addQuad(vertexOf(x, y, z, 4), vertexOf(x, y - 1, z, 8), vertexOf(x - 1, y - 1, z, 6),
                        vertexOf(x - 1, y, z, 2), !isInside);
        }
    }

    /// A quad q0..q3 as ComputePolygons builds it (reversed when `reverse`), split into two
    /// triangles as extractIsoSurface splits it.
    void addQuad(Index32 q0, Index32 q1, Index32 q2, Index32 q3, bool reverse)
    {
        if (!reverse) {
            mScratch.triangles.emplace_back(q3, q2, q1);
            mScratch.triangles.emplace_back(q3, q1, q0);
        } else {
            mScratch.triangles.emplace_back(q0, q1, q2);
            mScratch.triangles.emplace_back(q0, q2, q3);
        }
    }

    /// The chunk's number of the vertex of cell (x, y, z) on `edge`. Each vertex joins the
    /// chunk's vertices when a quad uses it, numbered in order of first use. (A cell on the
    /// chunk's border may have a vertex only a neighbour uses.)
    Index32 vertexOf(int x, int y, int z, int edge)
    {
        const std::size_t c = std::size_t(x) * mX + std::size_t(y) * mY + std::size_t(z);
        if (mFirstPoint[c] == kUnset) addCell(c, x, y, z);
        CellVertices& cell = mScratch.cells[mFirstPoint[c]];
        const std::uint8_t s = cell.signs;
        const int group = groupOf(s, edge);
        if (cell.local[group] == kUnset) {
            cell.local[group] = Index32(mScratch.points.size());
            mScratch.points.push_back(cell.points[group]);
            mScratch.shared.push_back(isShared(x, y, z, s, group));
        }
        return cell.local[group];
    }

    static int groupOf(std::uint8_t signs, int edge)
    {
        return vtm::sEdgeGroupTable[signs][0] > 1 ? vtm::sEdgeGroupTable[signs][edge] - 1 : 0;
    }

    /// The cell's corner signs after correctCellSigns: an ambiguous face is decided with the
    /// cell across it.
    std::uint8_t correctedSigns(int x, int y, int z) const
    {
        const std::uint8_t s = mScratch.signs(x, y, z);
        bool flip = false;
        switch (int(vtm::sAmbiguousFace[s])) {
        case 1: flip = vtm::sAmbiguousFace[mScratch.signs(x, y, z - 1)] == 3; break;
        case 2: flip = vtm::sAmbiguousFace[mScratch.signs(x + 1, y, z)] == 4; break;
        case 3: flip = vtm::sAmbiguousFace[mScratch.signs(x, y, z + 1)] == 1; break;
        case 4: flip = vtm::sAmbiguousFace[mScratch.signs(x - 1, y, z)] == 2; break;
        case 5: flip = vtm::sAmbiguousFace[mScratch.signs(x, y - 1, z)] == 6; break;
        case 6: flip = vtm::sAmbiguousFace[mScratch.signs(x, y + 1, z)] == 5; break;
        default: break;
        }
        return flip ? std::uint8_t(~s) : s;
    }

    /// Computes the vertices of cell c = (x, y, z) as ComputePoints does (the same corner
    /// values in double, the same corrected signs, the same functions).
    void addCell(std::size_t c, int x, int y, int z)
    {
        const std::size_t X = mX, Y = mY, Z = 1;
        const float* values = mValues;
        std::array<double, 8> corners;
        corners[0] = values[c];
        corners[1] = values[c + X];
        corners[2] = values[c + X + Z];
        corners[3] = values[c + Z];
        corners[4] = values[c + Y];
        corners[5] = values[c + X + Y];
        corners[6] = values[c + X + Y + Z];
        corners[7] = values[c + Y + Z];
        CellVertices cell;
        cell.signs = correctedSigns(x, y, z);
        std::array<openvdb::Vec3d, 4> cellPoints;
        const std::size_t n = vtm::computeCellPoints(cellPoints, corners, cell.signs, mIso);
        const openvdb::Vec3d ijk(mLo.x() + x, mLo.y() + y, mLo.z() + z);
        for (std::size_t i = 0; i < n; ++i) {
            const openvdb::Vec3d p = mXform.indexToWorld(cellPoints[i] + ijk);
            cell.points[i] = Vec3s(float(p[0]), float(p[1]), float(p[2]));
        }
        mFirstPoint[c] = Index32(mScratch.cells.size());
        mScratch.cells.push_back(cell);
        mScratch.touched.push_back(Index32(c));
    }

    /// The vertex is used by the quads of its group's crossed edges, which belong to the chunks
    /// holding their start voxels: it is shared when one of them lies outside. Every chunk
    /// using it computes the same signs from the same values, so they all call it shared. Only
    /// a cell on the chunk's first or last layer can be.
    bool isShared(int x, int y, int z, std::uint8_t s, int group) const
    {
        const int at[3] = {x, y, z};
        bool onBorder = false;
        for (int a = 0; a < 3; ++a) onBorder = onBorder || at[a] == kMargin - 1 || at[a] == kMargin + mSize - 1;
        if (!onBorder) return false;
        for (int k = 1; k <= 12; ++k) {
            if (vtm::sEdgeGroupTable[s][k] == 0 || groupOf(s, k) != group) continue;
            for (int a = 0; a < 3; ++a) {
                const int start = at[a] + kEdgeStart[k][a];
                if (start < kMargin || start >= kMargin + mSize) return true;
            }
        }
        return false;
    }

    ChunkScratch& mScratch;
    const float* mValues;
    Index32* mFirstPoint;
    const std::size_t mX, mY; // index strides of x and y in the scratch (z: 1)
    const Coord mLo;
    const int mSize;
    const double mIso;
    const openvdb::math::Transform& mXform;
};

/// Copies the grid's blocks over the chunk at `origin` and one block around it into `tree`, as
/// they are: leaves copied whole, a block inside a larger tile as a leaf-sized tile of the same
/// value and state. Returns whether any of them is active.
bool copyBlocksAround(const openvdb::FloatGrid& grid, const Coord& origin, int size, FloatTree& tree)
{
    auto acc = grid.getConstAccessor();
    bool anyActive = false;
    // One block of margin covers the reach of the chunk's quads.
    for (int x = origin.x() - kBlockDim; x < origin.x() + size + kBlockDim; x += kBlockDim)
        for (int y = origin.y() - kBlockDim; y < origin.y() + size + kBlockDim; y += kBlockDim)
            for (int z = origin.z() - kBlockDim; z < origin.z() + size + kBlockDim; z += kBlockDim) {
                const Coord c(x, y, z);
                if (const FloatLeaf* leaf = acc.probeConstLeaf(c)) {
                    tree.addLeaf(new FloatLeaf(*leaf));
                    anyActive = anyActive || !leaf->isEmpty();
                } else {
                    float value;
                    const bool on = acc.probeValue(c, value);
                    if (on || value != grid.background()) tree.addTile(1, c, value, on);
                    anyActive = anyActive || on;
                }
            }
    return anyActive;
}

/// The mesher's polygons as triangles into the vertices they use (masked cells may hold
/// vertices that only the neighbour's quads use), numbered in order of first use; reversed and
/// split as extractIsoSurface does, so the triangles are the same too.
void collectTriangles(openvdb::tools::VolumeToMesh& mesher, std::vector<Vec3s>& points,
                      std::vector<Vec3I>& triangles)
{
    const Vec3s* all = mesher.pointList().get();
    std::vector<Index32> local(mesher.pointListSize(), kUnset);
    auto use = [&](Index32 p) {
        if (local[p] == kUnset) {
            local[p] = Index32(points.size());
            points.push_back(all[p]);
        }
        return local[p];
    };
    const auto& pools = mesher.polygonPoolList();
    for (std::size_t n = 0; n < mesher.polygonPoolListSize(); ++n) {
        const openvdb::tools::PolygonPool& pool = pools[n];
        for (std::size_t i = 0; i < pool.numTriangles(); ++i) {
            const Vec3I& t = pool.triangle(i);
            triangles.emplace_back(use(t[2]), use(t[1]), use(t[0]));
        }
        for (std::size_t i = 0; i < pool.numQuads(); ++i) {
            const openvdb::Vec4I& q = pool.quad(i);
            const Index32 a = use(q[3]), b = use(q[2]), c = use(q[1]), d = use(q[0]);
            triangles.emplace_back(a, b, c);
            triangles.emplace_back(a, c, d);
        }
    }
}

/// Border vertices: those of the cells of the chunk's last layer (cube [K1, K1 + 1]) and of
/// the layer just below it (cube [K0 - 1, K0]) along some axis.
std::vector<bool> borderVertices(const std::vector<Vec3s>& points, const openvdb::math::Transform& xform,
                                 const Coord& origin, int size)
{
    std::vector<bool> shared(points.size());
    for (std::size_t v = 0; v < points.size(); ++v) {
        const openvdb::Vec3d q = xform.worldToIndex(openvdb::Vec3d(points[v]));
        bool border = false;
        for (int a = 0; a < 3 && !border; ++a) {
            const double tol = 0.01 + 1e-6 * std::abs(q[a]);
            border = q[a] <= origin[a] + tol || q[a] >= origin[a] + size - 1 - tol;
        }
        shared[v] = border;
    }
    return shared;
}

} // namespace

IncrementalMesher::Meshed IncrementalMesher::meshChunk(const Coord& origin) const
{
    const openvdb::FloatGrid& grid = mClay.grid();
    const int size = mChunkSize;
    const int dim = size + 2 * kMargin;
    const Coord lo = origin.offsetBy(-kMargin);
    // Each thread keeps its arrays for chunks up to 64^3 (2.5 MB); those of larger chunks
    // (up to 260^3 voxels, 140 MB) are freed after each chunk.
    thread_local ChunkScratch kept;
    ChunkScratch fresh;
    ChunkScratch& scratch = size <= 64 ? kept : fresh;
    scratch.resize(dim);

    const RegionFill fill = copyRegion(grid.tree(), lo, float(mIso), scratch);
    if (!fill.anyActive) return Meshed{}; // no matter near: no surface
    // OpenVDB finds the crossed edges among those with an active end (and at active tiles'
    // borders); the clay keeps its matter active and its void at 0, so that is every crossed
    // edge, which is what the cell loop meshes. A grid given with inactive matter (a loaded
    // file) is meshed by OpenVDB's own code, whatever it makes of such values.
    if (fill.inactiveMatter) return meshChunkWithVolumeToMesh(origin);

    ChunkCells(scratch, lo, size, mIso, grid.transform()).meshEdges();
    Meshed out;
    out.points.assign(scratch.points.begin(), scratch.points.end());
    out.shared.assign(scratch.shared.begin(), scratch.shared.end());
    out.triangles.assign(scratch.triangles.begin(), scratch.triangles.end());
    return out;
}

IncrementalMesher::Meshed IncrementalMesher::meshChunkWithVolumeToMesh(const Coord& origin) const
{
    const openvdb::FloatGrid& grid = mClay.grid();
    const int size = mChunkSize;
    Meshed out;
    out.byVolumeToMesh = true;

    auto copy = openvdb::FloatGrid::create(grid.background());
    copy->setTransform(grid.transform().copy());
    copy->setGridClass(openvdb::GRID_FOG_VOLUME);
    if (!copyBlocksAround(grid, origin, size, copy->tree())) return out; // no matter near: no surface

    auto mask = openvdb::BoolGrid::create(false);
    mask->setTransform(grid.transform().copy());
    mask->tree().fill(CoordBBox(origin, origin.offsetBy(size - 1)), true, true);

    openvdb::tools::VolumeToMesh mesher(mIso, 0.0);
    mesher.setSurfaceMask(mask, false);
    mesher(*copy);
    collectTriangles(mesher, out.points, out.triangles);
    out.shared = borderVertices(out.points, grid.transform(), origin, size);
    return out;
}

Index32 IncrementalMesher::placeVertex(const Vec3s& position, Holder holder)
{
    if (!mFreeVertices.empty()) { // a place a dropped piece left
        const Index32 at = mFreeVertices.back();
        mFreeVertices.pop_back();
        mMesh.vertices[at] = position;
        mVertexHolders[at] = holder;
        return at;
    }
    if (mMesh.vertices.size() >= std::size_t(kUnset))
        throw BudgetExceeded("IncrementalMesher: the mesh would exceed 2^32 - 1 vertices");
    mMesh.vertices.push_back(position);
    mVertexHolders.push_back(holder);
    return Index32(mMesh.vertices.size() - 1);
}

void IncrementalMesher::rewriteTrianglesOf(Piece& piece, Index32 localVertex)
{
    for (Index32 k = piece.useStart[localVertex]; k < piece.useStart[localVertex + 1]; ++k) {
        const Index32 t = piece.uses[k];
        const Vec3I& local = piece.triangles[t];
        mMesh.triangles[piece.trianglePosition[t]] =
            Vec3I(piece.vertex[local[0]], piece.vertex[local[1]], piece.vertex[local[2]]);
    }
}

void IncrementalMesher::removeVertex(Index32 index)
{
    // Swap-remove: the last vertex fills the hole, and the triangles using it are fixed.
    const Index32 last = Index32(mMesh.vertices.size() - 1);
    if (index != last) {
        mMesh.vertices[index] = mMesh.vertices[last];
        const Holder holder = mVertexHolders[last];
        mVertexHolders[index] = holder;
        if (holder.piece) {
            holder.piece->vertex[holder.local] = index;
            rewriteTrianglesOf(*holder.piece, holder.local);
        } else {
            SharedVertex& shared = mShared[holder.local];
            shared.index = index;
            for (const auto& [user, local] : shared.users) {
                user->vertex[local] = index;
                rewriteTrianglesOf(*user, local);
            }
        }
    }
    mMesh.vertices.pop_back();
    mVertexHolders.pop_back();
}

void IncrementalMesher::removeTriangle(Index32 index)
{
    const Index32 last = Index32(mMesh.triangles.size() - 1);
    if (index != last) {
        mMesh.triangles[index] = mMesh.triangles[last];
        const Holder holder = mTriangleHolders[last];
        mTriangleHolders[index] = holder;
        holder.piece->trianglePosition[holder.local] = index;
    }
    mMesh.triangles.pop_back();
    mTriangleHolders.pop_back();
}

void IncrementalMesher::detachPiece(Piece& piece)
{
    // Its places in the mesh become free for the new pieces; its shared vertices stay where
    // they are until the end of the update, for a new piece may use them again.
    mFreeTriangles.insert(mFreeTriangles.end(), piece.trianglePosition.begin(), piece.trianglePosition.end());
    for (Index32 v = 0; v < Index32(piece.vertex.size()); ++v) {
        if (piece.shared[v] == kUnset) {
            mFreeVertices.push_back(piece.vertex[v]);
            continue;
        }
        const Index32 id = piece.shared[v];
        auto& users = mShared[id].users;
        users.erase(std::find(users.begin(), users.end(), std::make_pair(&piece, v)));
        if (users.empty()) mOrphans.push_back(id);
    }
}

void IncrementalMesher::removeLeftovers()
{
    // Free places no new piece took, and shared vertices no piece uses any more, are removed
    // from the highest index down: the last element that fills a hole is then never one that
    // is itself waiting for removal.
    std::vector<Index32> vertices = std::move(mFreeVertices);
    for (const Index32 id : mOrphans) {
        if (!mShared[id].users.empty()) continue; // used again by a new piece
        const Vec3s p = mMesh.vertices[mShared[id].index];
        mSharedByPosition.erase(PositionKey{bitsOf(p[0]), bitsOf(p[1]), bitsOf(p[2])});
        vertices.push_back(mShared[id].index);
        mFreeShared.push_back(id);
    }
    std::sort(vertices.begin(), vertices.end(), std::greater<>());
    for (const Index32 v : vertices) removeVertex(v);
    std::sort(mFreeTriangles.begin(), mFreeTriangles.end(), std::greater<>());
    for (const Index32 t : mFreeTriangles) removeTriangle(t);
    mFreeVertices.clear();
    mFreeTriangles.clear();
    mOrphans.clear();
}

void IncrementalMesher::addPiece(const Coord& origin, Meshed&& meshed)
{
    auto owned = std::make_unique<Piece>();
    Piece& piece = *owned;
    const std::size_t n = meshed.points.size();
    piece.vertex.resize(n);
    piece.shared.assign(n, kUnset);
    for (Index32 v = 0; v < Index32(n); ++v) {
        const Vec3s& p = meshed.points[v];
        if (!meshed.shared[v]) {
            piece.vertex[v] = placeVertex(p, Holder{&piece, v});
            continue;
        }
        auto [it, added] = mSharedByPosition.try_emplace(PositionKey{bitsOf(p[0]), bitsOf(p[1]), bitsOf(p[2])}, 0);
        if (added) {
            if (mFreeShared.empty()) {
                it->second = Index32(mShared.size());
                mShared.emplace_back();
            } else {
                it->second = mFreeShared.back();
                mFreeShared.pop_back();
            }
            mShared[it->second].index = placeVertex(p, Holder{nullptr, it->second});
        }
        SharedVertex& shared = mShared[it->second];
        shared.users.emplace_back(&piece, v);
        piece.vertex[v] = shared.index;
        piece.shared[v] = it->second;
    }

    piece.triangles = std::move(meshed.triangles);
    const std::size_t count = piece.triangles.size();
    if (mMesh.triangles.size() + count >= std::size_t(kUnset))
        throw BudgetExceeded("IncrementalMesher: the mesh would exceed 2^32 - 1 triangles");
    piece.trianglePosition.resize(count);
    piece.useStart.assign(n + 1, 0);
    for (Index32 t = 0; t < Index32(count); ++t) {
        const Vec3I& local = piece.triangles[t];
        const Vec3I global(piece.vertex[local[0]], piece.vertex[local[1]], piece.vertex[local[2]]);
        if (mFreeTriangles.empty()) {
            piece.trianglePosition[t] = Index32(mMesh.triangles.size());
            mMesh.triangles.push_back(global);
            mTriangleHolders.push_back(Holder{&piece, t});
        } else {
            const Index32 at = mFreeTriangles.back();
            mFreeTriangles.pop_back();
            piece.trianglePosition[t] = at;
            mMesh.triangles[at] = global;
            mTriangleHolders[at] = Holder{&piece, t};
        }
        for (int c = 0; c < 3; ++c) ++piece.useStart[local[c] + 1];
    }
    for (std::size_t v = 0; v < n; ++v) piece.useStart[v + 1] += piece.useStart[v];
    piece.uses.resize(3 * count);
    std::vector<Index32> next(piece.useStart.begin(), piece.useStart.end() - 1);
    for (Index32 t = 0; t < Index32(count); ++t)
        for (int c = 0; c < 3; ++c) piece.uses[next[piece.triangles[t][c]]++] = t;
    mPieces[origin] = std::move(owned);
}

void IncrementalMesher::clearAll()
{
    mPieces.clear();
    mShared.clear();
    mFreeShared.clear();
    mSharedByPosition.clear();
    mVertexHolders.clear();
    mTriangleHolders.clear();
    mFreeVertices.clear();
    mFreeTriangles.clear();
    mOrphans.clear();
    mMesh.vertices.clear();
    mMesh.triangles.clear();
}

const TriangleMesh& IncrementalMesher::run(bool everything)
{
    const auto start = std::chrono::steady_clock::now();
    IncrementalMeshStats stats;
    stats.full = everything || mNeedsFull || mLog->everything();
    stats.dirtyBoxes = stats.full ? 0 : mLog->boxes().size();
    if (stats.full) clearAll();
    const std::vector<Coord> chunks = dirtyChunks(stats.full);
    // From here on the log is consumed: if anything below throws, the pieces are no longer
    // trusted and the next update re-meshes everything.
    mLog->clear();
    mNeedsFull = true;

    // Chunks are independent: meshed in parallel, each result in its own slot, then welded in
    // serially in chunk order -- so threaded and serial runs give the same mesh.
    std::vector<Meshed> meshed(chunks.size());
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, chunks.size(), 1),
                      [&](const tbb::blocked_range<std::size_t>& range) {
                          for (std::size_t i = range.begin(); i < range.end(); ++i) meshed[i] = meshChunk(chunks[i]);
                      });
    stats.meshMilliseconds = milliseconds(start);

    const auto weldStart = std::chrono::steady_clock::now();
    // The new pieces take the places the old ones leave, so a chunk whose surface hardly
    // changed is rewritten where it was and little else in the mesh moves.
    std::vector<std::unique_ptr<Piece>> old;
    for (const Coord& c : chunks) {
        auto it = mPieces.find(c);
        if (it == mPieces.end()) continue;
        detachPiece(*it->second);
        old.push_back(std::move(it->second));
        mPieces.erase(it);
    }
    stats.chunksKept = mPieces.size();
    for (const Meshed& m : meshed) stats.chunksByVolumeToMesh += m.byVolumeToMesh ? 1 : 0;
    for (std::size_t i = 0; i < chunks.size(); ++i)
        if (!meshed[i].triangles.empty()) addPiece(chunks[i], std::move(meshed[i]));
    removeLeftovers();
    old.clear();
    if (stats.full) {
        // Room to grow: a press adds triangles, and a vector of millions grown past its capacity
        // is copied whole (measured: 36 ms at 2 M triangles, ten updates' worth). Reserved pages
        // cost nothing until they are written.
        auto roomy = [](auto& v) {
            const std::size_t want = v.size() + v.size() / 4 + 1024;
            if (v.capacity() < want) v.reserve(want);
        };
        roomy(mMesh.vertices);
        roomy(mMesh.triangles);
        roomy(mVertexHolders);
        roomy(mTriangleHolders);
    }
    mNeedsFull = false;

    stats.chunksRemeshed = chunks.size();
    stats.chunks = mPieces.size();
    stats.vertices = mMesh.vertices.size();
    stats.triangles = mMesh.triangles.size();
    stats.sharedVertices = mSharedByPosition.size();
    stats.weldMilliseconds = milliseconds(weldStart);
    stats.totalMilliseconds = milliseconds(start);
    mStats = stats;
    return mMesh;
}

} // namespace vdbclay
