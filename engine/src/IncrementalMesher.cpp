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
// A chunk owns the quads of the edges starting at its voxels. It is meshed with OpenVDB's own
// VolumeToMesh on a copy of the grid's leaf blocks (and leaf-sized tiles) over the chunk and one
// block around it, with a surface mask of the chunk: masked cells still get their vertices,
// only their edges get no quad, so the chunk's quads come out with the vertices they use. The
// copy holds the true values of every voxel those vertices read (the block of margin covers the
// reach), and the same code computes them from the same values: positions equal the full
// remesh's bit for bit. Meshing the whole grid with a mask instead would scan every leaf of the
// clay for each chunk (the intersection pass is not masked), which is the cost we avoid.
//
// Welding: a vertex of a cell on a chunk's upper face layer is used by the chunk above too
// (and one in the layer just below a chunk by the chunk below). Such border vertices are found
// by position -- a cell's vertices lie in its unit cube, so a vertex within a small tolerance of
// the chunk's first or last cell layer may be shared -- and are kept once, in a map from their
// exact position bits to a shared vertex that lists the pieces using it. Interior vertices
// belong to their piece alone. Misjudging an interior vertex as a border one only costs a map
// entry; the tolerance errs that way.
//
// The mesh is kept as it is returned and edited in place. Assembling it from the pieces would
// cost a pass over every triangle (measured: 25-40 ms for 2 M triangles, more than meshing the
// few chunks of a press). Instead each element of the mesh has a holder (the piece, or the
// shared vertex, and its index there): the new pieces of an update take the places the old ones
// leave, and the places left over are swap-removed, the moved element's holder telling which
// triangles to fix. An update thus costs what it re-meshes. The price: the order of vertices and
// triangles follows the history of edits, not a canonical order (the same history gives the same
// mesh, on any number of threads).
#include "vdbclay/IncrementalMesher.h"

#include "Validate.h"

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
/// Leaf blocks of margin copied around a chunk: one block covers the reach.
constexpr int kLeafDim = int(FloatLeaf::DIM);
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
            CoordBBox box = CoordBBox::createCube(leaf->origin(), kLeafDim);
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

/// One thread's arrays for meshing chunks, kept from chunk to chunk (a chunk of 32^3 needs
/// 36^3 voxels: fresh allocations and zeroing for each chunk cost more than the meshing of a
/// flat patch of surface). Dense, x slowest and z fastest, over [O - 2, O + S + 2).
struct ChunkScratch {
    std::vector<float> values;
    std::vector<std::uint8_t> inside; ///< value < iso (OpenVDB's "inside" of a fog volume: void)
    std::vector<std::uint8_t> signs;  ///< the cell at each voxel: its corners' inside bits
    std::vector<std::uint8_t> corrected; ///< its signs after the ambiguous-face correction
    std::vector<Index32> firstPoint;  ///< the cell's first local vertex, kUnset before it is used
    std::vector<Index32> touched;     ///< cells whose firstPoint was set (to reset them)

    void resize(std::size_t n)
    {
        if (values.size() == n) return;
        values.assign(n, 0.0f);
        inside.assign(n, 0);
        signs.assign(n, 0);
        corrected.assign(n, 0);
        firstPoint.assign(n, kUnset);
    }
};

/// What copying a region of the grid found.
struct RegionFill {
    bool anyActive = false;     ///< an active voxel or tile lies in (or beside) the region
    bool inactiveMatter = false; ///< an inactive value not below the iso (see meshChunk)
};

/// Copies the values of the voxels [lo, lo + dim) into `out` (dim^3, x slowest) through the leaf
/// buffers, one probe per 8^3 block.
RegionFill copyRegion(const FloatTree& tree, const Coord& lo, int dim, float iso, float* out)
{
    RegionFill fill;
    fill.inactiveMatter = !(tree.background() < iso);
    openvdb::tree::ValueAccessor<const FloatTree> acc(tree);
    const Coord hi = lo.offsetBy(dim - 1);
    const int blockMask = ~(kLeafDim - 1);
    for (int bx = lo.x() & blockMask; bx <= hi.x(); bx += kLeafDim) {
        const int x0 = std::max(bx, lo.x()), x1 = std::min(bx + kLeafDim - 1, hi.x());
        for (int by = lo.y() & blockMask; by <= hi.y(); by += kLeafDim) {
            const int y0 = std::max(by, lo.y()), y1 = std::min(by + kLeafDim - 1, hi.y());
            for (int bz = lo.z() & blockMask; bz <= hi.z(); bz += kLeafDim) {
                const int z0 = std::max(bz, lo.z()), z1 = std::min(bz + kLeafDim - 1, hi.z());
                const int n = z1 - z0 + 1;
                const Coord block(bx, by, bz);
                if (const FloatLeaf* leaf = acc.probeConstLeaf(block)) {
                    const float* data = leaf->buffer().data();
                    const auto& mask = leaf->getValueMask();
                    fill.anyActive = fill.anyActive || !mask.isOff();
                    for (int x = x0; x <= x1; ++x)
                        for (int y = y0; y <= y1; ++y) {
                            const int row = ((x - bx) << 3) | (y - by);
                            const float* src = data + (row << 3) + (z0 - bz);
                            float* dst = out + (std::size_t(x - lo.x()) * dim + (y - lo.y())) * dim + (z0 - lo.z());
                            std::memcpy(dst, src, sizeof(float) * n);
                            const unsigned on = mask.getWord<std::uint8_t>(row);
                            if (on == 0xFF) continue;
                            for (int z = 0; z < n; ++z)
                                if (!((on >> (z0 - bz + z)) & 1u) && !(src[z] < iso)) fill.inactiveMatter = true;
                        }
                } else {
                    float value = 0.0f;
                    const bool on = acc.probeValue(block, value);
                    fill.anyActive = fill.anyActive || on;
                    if (!on && !(value < iso)) fill.inactiveMatter = true;
                    for (int x = x0; x <= x1; ++x)
                        for (int y = y0; y <= y1; ++y) {
                            float* dst = out + (std::size_t(x - lo.x()) * dim + (y - lo.y())) * dim + (z0 - lo.z());
                            std::fill(dst, dst + n, value);
                        }
                }
            }
        }
    }
    return fill;
}

} // namespace

IncrementalMesher::Meshed IncrementalMesher::meshChunk(const Coord& origin) const
{
    const openvdb::FloatGrid& grid = mClay.grid();
    const int size = mChunkSize;
    const int dim = size + 2 * kMargin;
    const float isoF = float(mIso);
    const Coord lo = origin.offsetBy(-kMargin);
    thread_local ChunkScratch scratch;
    scratch.resize(std::size_t(dim) * dim * dim);

    const RegionFill fill = copyRegion(grid.tree(), lo, dim, isoF, scratch.values.data());
    if (!fill.anyActive) return Meshed{}; // no matter near: no surface
    // OpenVDB finds the crossed edges among those with an active end (and at active tiles'
    // borders); the clay keeps its matter active and its void at 0, so that is every crossed
    // edge, which is what the cell loop below meshes. A grid given with inactive matter (a
    // loaded file) is meshed by OpenVDB's own code, whatever it makes of such values.
    if (fill.inactiveMatter) return meshChunkWithVolumeToMesh(origin);

    const std::size_t X = std::size_t(dim) * dim, Y = std::size_t(dim), Z = 1;
    const float* values = scratch.values.data();
    std::uint8_t* inside = scratch.inside.data();
    std::uint8_t* signs = scratch.signs.data();
    const std::size_t count = X * dim;
    for (std::size_t i = 0; i < count; ++i) inside[i] = values[i] < isoF ? 1 : 0;
    // The sign configuration of each cell, its corners numbered as computeSignFlags does.
    for (int x = 0; x + 1 < dim; ++x)
        for (int y = 0; y + 1 < dim; ++y) {
            const std::size_t base = std::size_t(x) * X + std::size_t(y) * Y;
            const std::uint8_t* a = inside + base;
            std::uint8_t* s = signs + base;
            for (int z = 0; z + 1 < dim; ++z) {
                s[z] = std::uint8_t(a[z] | a[z + X] << 1 | a[z + X + Z] << 2 | a[z + Z] << 3 | a[z + Y] << 4
                                    | a[z + X + Y] << 5 | a[z + X + Y + Z] << 6 | a[z + Y + Z] << 7);
            }
        }

    Meshed out;
    const openvdb::math::Transform& xform = grid.transform();
    const double iso = mIso;
    std::uint8_t* corrected = scratch.corrected.data();
    Index32* firstPoint = scratch.firstPoint.data();
    scratch.touched.clear();
    std::array<openvdb::Vec3d, 4> cellPoints;
    std::array<double, 8> corners;

    // The cell at local index c: its vertices are computed the first time a quad uses it, as
    // ComputePoints does (the same corner values in double, the same corrected signs, the same
    // functions), and numbered in order of first use.
    auto vertexOf = [&](std::size_t c, int edge) -> Index32 {
        if (firstPoint[c] == kUnset) {
            std::uint8_t s = signs[c];
            // correctCellSigns, with the neighbour cell's signs from the array.
            switch (int(vtm::sAmbiguousFace[s])) {
            case 1: if (vtm::sAmbiguousFace[signs[c - Z]] == 3) s = std::uint8_t(~s); break;
            case 2: if (vtm::sAmbiguousFace[signs[c + X]] == 4) s = std::uint8_t(~s); break;
            case 3: if (vtm::sAmbiguousFace[signs[c + Z]] == 1) s = std::uint8_t(~s); break;
            case 4: if (vtm::sAmbiguousFace[signs[c - X]] == 2) s = std::uint8_t(~s); break;
            case 5: if (vtm::sAmbiguousFace[signs[c - Y]] == 6) s = std::uint8_t(~s); break;
            case 6: if (vtm::sAmbiguousFace[signs[c + Y]] == 5) s = std::uint8_t(~s); break;
            default: break;
            }
            corrected[c] = s;
            corners[0] = values[c];
            corners[1] = values[c + X];
            corners[2] = values[c + X + Z];
            corners[3] = values[c + Z];
            corners[4] = values[c + Y];
            corners[5] = values[c + X + Y];
            corners[6] = values[c + X + Y + Z];
            corners[7] = values[c + Y + Z];
            const std::size_t n = vtm::computeCellPoints(cellPoints, corners, s, iso);
            const int cx = int(c / X), cy = int((c / Y) % dim), cz = int(c % dim);
            const openvdb::Vec3d ijk(lo.x() + cx, lo.y() + cy, lo.z() + cz);
            // A cell's vertices are used by the chunks holding its voxels c .. c + 1: by this
            // chunk alone unless the cell lies on the chunk's first or last cell layer.
            const bool border = cx == kMargin - 1 || cy == kMargin - 1 || cz == kMargin - 1 || cx == kMargin + size - 1
                                || cy == kMargin + size - 1 || cz == kMargin + size - 1;
            firstPoint[c] = Index32(out.points.size());
            scratch.touched.push_back(Index32(c));
            for (std::size_t i = 0; i < n; ++i) {
                const openvdb::Vec3d p = xform.indexToWorld(cellPoints[i] + ijk);
                out.points.emplace_back(float(p[0]), float(p[1]), float(p[2]));
                out.shared.push_back(border);
            }
        }
        const std::uint8_t s = corrected[c];
        return firstPoint[c] + (vtm::sEdgeGroupTable[s][0] > 1 ? Index32(vtm::sEdgeGroupTable[s][edge] - 1) : 0u);
    };
    // A quad q0..q3 as ComputePolygons builds it (reversed when `reverse`), split into two
    // triangles as extractIsoSurface splits it.
    auto addQuad = [&](Index32 q0, Index32 q1, Index32 q2, Index32 q3, bool reverse) {
        if (!reverse) {
            out.triangles.emplace_back(q3, q2, q1);
            out.triangles.emplace_back(q3, q1, q0);
        } else {
            out.triangles.emplace_back(q0, q1, q2);
            out.triangles.emplace_back(q0, q2, q3);
        }
    };

    // The chunk's edges: those starting at its voxels. A fog volume's orientation is inverted
    // (the grid class is never a level set here), so "inside" is the void side.
    for (int x = kMargin; x < kMargin + size; ++x)
        for (int y = kMargin; y < kMargin + size; ++y) {
            const std::size_t row = std::size_t(x) * X + std::size_t(y) * Y;
            for (int z = kMargin; z < kMargin + size; ++z) {
                const std::size_t e = row + std::size_t(z);
                const unsigned s = signs[e];
                if (s == 0 || s == 0xFF) continue;
                const bool isInside = !(s & 1u);
                if ((s ^ (s >> 1)) & 1u) // x: cells e, e - y, e - y - z, e - z
                    addQuad(vertexOf(e, 1), vertexOf(e - Y, 5), vertexOf(e - Y - Z, 7), vertexOf(e - Z, 3), isInside);
                if ((s ^ (s >> 4)) & 1u) // y: cells e, e - z, e - x - z, e - x
                    addQuad(vertexOf(e, 9), vertexOf(e - Z, 12), vertexOf(e - X - Z, 11), vertexOf(e - X, 10), isInside);
                if ((s ^ (s >> 3)) & 1u) // z: cells e, e - y, e - x - y, e - x
                    addQuad(vertexOf(e, 4), vertexOf(e - Y, 8), vertexOf(e - X - Y, 6), vertexOf(e - X, 2), !isInside);
            }
        }
    for (const Index32 c : scratch.touched) firstPoint[c] = kUnset;
    return out;
}

IncrementalMesher::Meshed IncrementalMesher::meshChunkWithVolumeToMesh(const Coord& origin) const
{
    const openvdb::FloatGrid& grid = mClay.grid();
    const int size = mChunkSize;
    Meshed out;
    out.byVolumeToMesh = true;

    // The grid's blocks over the chunk and one block around it, as they are: leaves copied
    // whole, a block inside a larger tile as a leaf-sized tile of the same value and state.
    auto copy = openvdb::FloatGrid::create(grid.background());
    copy->setTransform(grid.transform().copy());
    copy->setGridClass(openvdb::GRID_FOG_VOLUME);
    FloatTree& tree = copy->tree();
    auto acc = grid.getConstAccessor();
    bool anyActive = false;
    for (int x = origin.x() - kLeafDim; x < origin.x() + size + kLeafDim; x += kLeafDim)
        for (int y = origin.y() - kLeafDim; y < origin.y() + size + kLeafDim; y += kLeafDim)
            for (int z = origin.z() - kLeafDim; z < origin.z() + size + kLeafDim; z += kLeafDim) {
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
    if (!anyActive) return out; // no matter near: no surface

    auto mask = openvdb::BoolGrid::create(false);
    mask->setTransform(grid.transform().copy());
    mask->tree().fill(CoordBBox(origin, origin.offsetBy(size - 1)), true, true);

    openvdb::tools::VolumeToMesh mesher(mIso, 0.0);
    mesher.setSurfaceMask(mask, false);
    mesher(*copy);

    // Keep the vertices the chunk's polygons use (masked cells may hold vertices that only
    // the neighbour's quads use), numbered in order of first use.
    const Vec3s* points = mesher.pointList().get();
    std::vector<Index32> local(mesher.pointListSize(), kUnset);
    auto use = [&](Index32 p) {
        if (local[p] == kUnset) {
            local[p] = Index32(out.points.size());
            out.points.push_back(points[p]);
        }
        return local[p];
    };
    const auto& pools = mesher.polygonPoolList();
    for (std::size_t n = 0; n < mesher.polygonPoolListSize(); ++n) {
        const openvdb::tools::PolygonPool& pool = pools[n];
        // Reversed and split as extractIsoSurface does, so the triangles are the same too.
        for (std::size_t i = 0; i < pool.numTriangles(); ++i) {
            const Vec3I& t = pool.triangle(i);
            out.triangles.emplace_back(use(t[2]), use(t[1]), use(t[0]));
        }
        for (std::size_t i = 0; i < pool.numQuads(); ++i) {
            const openvdb::Vec4I& q = pool.quad(i);
            const Index32 a = use(q[3]), b = use(q[2]), c = use(q[1]), d = use(q[0]);
            out.triangles.emplace_back(a, b, c);
            out.triangles.emplace_back(a, c, d);
        }
    }

    // Border vertices: those of the cells of the chunk's last layer (cube [K1, K1 + 1]) and of
    // the layer just below it (cube [K0 - 1, K0]) along some axis.
    const openvdb::math::Transform& xform = grid.transform();
    out.shared.resize(out.points.size());
    for (std::size_t v = 0; v < out.points.size(); ++v) {
        const openvdb::Vec3d q = xform.worldToIndex(openvdb::Vec3d(out.points[v]));
        bool border = false;
        for (int a = 0; a < 3 && !border; ++a) {
            const double tol = 0.01 + 1e-6 * std::abs(q[a]);
            border = q[a] <= origin[a] + tol || q[a] >= origin[a] + size - 1 - tol;
        }
        out.shared[v] = border;
    }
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
    mNeedsFull = false;

    stats.chunksRemeshed = chunks.size();
    stats.chunks = mPieces.size();
    stats.vertices = mMesh.vertices.size();
    stats.triangles = mMesh.triangles.size();
    stats.weldMilliseconds = milliseconds(weldStart);
    stats.totalMilliseconds = milliseconds(start);
    mStats = stats;
    return mMesh;
}

} // namespace vdbclay
