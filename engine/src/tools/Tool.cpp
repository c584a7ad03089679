#include "vdbclay/tools/Tool.h"

#include "vdbclay/core/Errors.h"
#include "vdbclay/core/MemoryBudget.h"
#include "vdbclay/core/Shapes.h"

#include "core/Validate.h"
#include "tools/ToolFields.h"

#include <openvdb/tools/Dense.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <deque>
#include <limits>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

namespace vdbclay {

using openvdb::Coord;
using openvdb::CoordBBox;
using openvdb::Vec3d;
using FloatLeaf = openvdb::FloatTree::LeafNodeType;
using Int32Leaf = openvdb::Int32Tree::LeafNodeType;

namespace {

/// The cylinder of radius r around the segment a-b with flat caps: the exact signed distance of
/// the rectangle (radial, axial) in the plane through the axis, hence 1-Lipschitz.
class CylinderShape final : public DistanceShape {
public:
    CylinderShape(const Vec3d& a, const Vec3d& b, double radius) : mA(a), mRadius(radius)
    {
        detail::requireFinite(a, "a");
        detail::requireFinite(b, "b");
        detail::requirePositive(radius, "radius");
        mLength = (b - a).length();
        if (!(mLength > 0.0))
            throw InvalidArgument("a and b must differ for a cylinder (its axis), got a = b = " + detail::describe(a));
        mAxis = (b - a) / mLength;
        mBox = openvdb::BBoxd(a, a);
        mBox.expand(b);
        mBox.expand(radius);
    }

    double signedDistance(const Vec3d& p) const override
    {
        const double t = (p - mA).dot(mAxis);
        const double radial = (p - mA - t * mAxis).length() - mRadius;
        const double axial = std::abs(t - 0.5 * mLength) - 0.5 * mLength;
        const double outside = std::hypot(std::max(radial, 0.0), std::max(axial, 0.0));
        return outside + std::min(std::max(radial, axial), 0.0);
    }

    openvdb::BBoxd worldBounds() const override { return mBox; }

private:
    Vec3d mA, mAxis;
    double mRadius, mLength;
    openvdb::BBoxd mBox;
};

openvdb::FloatGrid::Ptr makeDensityGrid(double voxelSize)
{
    auto grid = openvdb::FloatGrid::create(0.0f);
    grid->setTransform(openvdb::math::Transform::createLinearTransform(voxelSize));
    grid->setGridClass(openvdb::GRID_FOG_VOLUME);
    grid->setName("tool_density");
    return grid;
}

/// Origins of the 8^3 blocks covering `box`.
std::vector<Coord> blockOrigins(const CoordBBox& box)
{
    std::vector<Coord> origins;
    if (box.empty()) return origins;
    const Coord lo = blockOrigin(box.min());
    for (int x = lo.x(); x <= box.max().x(); x += kBlockDim)
        for (int y = lo.y(); y <= box.max().y(); y += kBlockDim)
            for (int z = lo.z(); z <= box.max().z(); z += kBlockDim) origins.emplace_back(x, y, z);
    return origins;
}

/// A leaf of `values` (leaf buffer order), active where > 0; null when none is.
std::unique_ptr<FloatLeaf> makeDensityLeaf(const Coord& origin, const float* values)
{
    if (std::none_of(values, values + kBlockCells, [](float v) { return v > 0.0f; })) return nullptr;
    auto leaf = std::make_unique<FloatLeaf>(origin, 0.0f);
    for (int i = 0; i < kBlockCells; ++i)
        if (values[i] > 0.0f) leaf->setValueOn(i, values[i]);
    return leaf;
}

/// Checks the memory budget for a tool whose cells lie in `bounds`, before any is made: the tool
/// keeps its density and inward distance as dense arrays over the bounds padded by a cell (8
/// bytes a cell) and as leaf grids over its blocks (about 4.3 bytes a cell each).
void requireToolMemory(const CoordBBox& bounds, const char* what)
{
    double cells = 1.0;
    for (int a = 0; a < 3; ++a) cells *= std::max(0.0, double(bounds.max()[a]) - double(bounds.min()[a]) + 3.0);
    requireMemory(0, cells * (8.0 + 2.0 * 4.3), what);
}

/// The shape's density at the voxel centres of its index bounds, one block at a time
/// (serially: leaves are created in one thread only). A tool's density is its occupancy of
/// each cell: the centred edge, which integrates to the solid's volume.
openvdb::FloatGrid::Ptr rasterise(const Shape& shape, double voxelSize)
{
    const SoftEdge edge = SoftEdge::centred();
    requireToolMemory(shape.indexBounds(voxelSize, edge), "rasterising this tool");
    auto grid = makeDensityGrid(voxelSize);
    float values[kBlockCells];
    for (const Coord& origin : blockOrigins(shape.indexBounds(voxelSize, edge))) {
        if (shape.classify(voxelSize, origin, kBlockDim, edge) == Coverage::Empty) continue;
        shape.fillBlock(voxelSize, origin, edge, values);
        if (auto leaf = makeDensityLeaf(origin, values)) grid->tree().addLeaf(leaf.release());
    }
    return grid;
}

} // namespace


namespace {

/// §3.2.2's unclamped field (see Tool::inwardDistance()) into fields.distance. A FIFO
/// label-correcting propagation, as §3.1 propagates its pseudo-distance, over the dense arrays.
void propagateInwardDistance(detail::ToolFields& fields)
{
    const std::vector<float>& tool = fields.density;
    const std::size_t count = tool.size(), ny = fields.ny, nz = fields.nz;
    // Outside the tool the field is 0 and in the soft edge the density: for the ramp
    // clamp(0.5 - d / h, 0, 1) that is the distance inwards from where the tool begins, so the
    // field is continuous from the outside in and its gradient is meaningful in the soft edge
    // too. Full cells are reached from their non-full neighbours, one unit per step.
    const float unreached = std::numeric_limits<float>::infinity();
    std::vector<float>& dist = fields.distance;
    dist.resize(count);
    for (std::size_t i = 0; i < count; ++i) dist[i] = tool[i] >= 1.0f ? unreached : tool[i];
    const std::ptrdiff_t step[6] = {std::ptrdiff_t(ny * nz), -std::ptrdiff_t(ny * nz), std::ptrdiff_t(nz),
                                    -std::ptrdiff_t(nz), 1, -1};

    // Full cells lie inside the tool's bounds, so their six neighbours are within the padding.
    std::deque<std::size_t> queue;
    std::vector<std::uint8_t> queued(count, 0);
    for (std::size_t i = 0; i < count; ++i) {
        if (tool[i] < 1.0f) continue;
        float best = unreached;
        for (std::ptrdiff_t s : step) {
            const std::size_t n = std::size_t(std::ptrdiff_t(i) + s);
            if (tool[n] < 1.0f) best = std::min(best, dist[n] + 1.0f);
        }
        if (best < unreached) {
            dist[i] = best;
            queue.push_back(i);
            queued[i] = 1;
        }
    }
    while (!queue.empty()) {
        const std::size_t i = queue.front();
        queue.pop_front();
        queued[i] = 0;
        const float through = dist[i] + 1.0f;
        for (std::ptrdiff_t s : step) {
            const std::size_t n = std::size_t(std::ptrdiff_t(i) + s);
            if (tool[n] >= 1.0f && through < dist[n]) {
                dist[n] = through;
                if (!queued[n]) {
                    queue.push_back(n);
                    queued[n] = 1;
                }
            }
        }
    }
}

/// The inward distance as a grid with the topology of `density` (leaves only).
openvdb::FloatGrid::Ptr distanceGrid(const openvdb::FloatGrid& density, const detail::ToolFields& fields)
{
    auto grid = openvdb::FloatGrid::create(0.0f);
    grid->setTransform(density.transform().copy());
    grid->setName("tool_inward_distance");
    for (auto leafIt = density.tree().cbeginLeaf(); leafIt; ++leafIt) {
        auto leaf = std::make_unique<FloatLeaf>(leafIt->origin(), 0.0f);
        for (auto v = leafIt->cbeginValueOn(); v; ++v)
            leaf->setValueOn(v.pos(), fields.distance[fields.index(v.getCoord())]);
        grid->tree().addLeaf(leaf.release());
    }
    return grid;
}

std::string describe(const openvdb::Mat3d& m)
{
    std::string out = "[";
    for (int i = 0; i < 3; ++i)
        out += (i ? ", " : "") + detail::describe(Vec3d(m(i, 0), m(i, 1), m(i, 2)));
    return out + "]";
}


} // namespace

void requireValidPose(const Pose& pose)
{
    const openvdb::Mat3d& r = pose.rotation;
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j)
            if (!std::isfinite(r(i, j))) throw InvalidArgument("pose.rotation must be finite, got " + describe(r));
    const openvdb::Mat3d gram = r.transpose() * r;
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j)
            if (std::abs(gram(i, j) - (i == j ? 1.0 : 0.0)) > 1e-6)
                throw InvalidArgument("pose.rotation must be orthonormal (R^T R = I within 1e-6), got " + describe(r));
    if (r.det() < 0.0)
        throw InvalidArgument("pose.rotation must be a rotation (determinant +1), got a reflection " + describe(r));
    detail::requireFinite(pose.translation, "pose.translation");
}

Tool::Tool(openvdb::FloatGrid::Ptr density)
    : mVoxelSize(density->voxelSize()[0]), mDensity(std::move(density))
{
    mBounds = mDensity->evalActiveVoxelBoundingBox();
    if (mBounds.empty()) throw InvalidArgument("the tool has no cell of density > 0");
    requireToolMemory(mBounds, "making this tool's fields");
    auto fields = std::make_shared<detail::ToolFields>();
    fields->box = mBounds;
    fields->box.expand(1);
    const Coord dims = fields->box.dim();
    fields->nx = dims.x();
    fields->ny = dims.y();
    fields->nz = dims.z();
    fields->density.resize(fields->nx * fields->ny * fields->nz);
    openvdb::tools::Dense<float, openvdb::tools::LayoutZYX> dense(fields->box, fields->density.data());
    openvdb::tools::copyToDense(*mDensity, dense);
    propagateInwardDistance(*fields);
    mInwardDistance = distanceGrid(*mDensity, *fields);
    mFields = std::move(fields);
}

Tool Tool::sphere(double radius, double voxelSize)
{
    detail::requirePositive(voxelSize, "voxel_size");
    return Tool(rasterise(SphereShape(Vec3d(0.0), radius), voxelSize));
}

Tool Tool::box(const Vec3d& minCorner, const Vec3d& maxCorner, double voxelSize)
{
    detail::requirePositive(voxelSize, "voxel_size");
    return Tool(rasterise(BoxShape(minCorner, maxCorner), voxelSize));
}

Tool Tool::capsule(const Vec3d& a, const Vec3d& b, double radius, double voxelSize)
{
    detail::requirePositive(voxelSize, "voxel_size");
    return Tool(rasterise(CapsuleShape(a, b, radius), voxelSize));
}

Tool Tool::cylinder(const Vec3d& a, const Vec3d& b, double radius, double voxelSize)
{
    detail::requirePositive(voxelSize, "voxel_size");
    return Tool(rasterise(CylinderShape(a, b, radius), voxelSize));
}

Tool Tool::fromMesh(const TriangleMesh& mesh, double voxelSize)
{
    detail::requirePositive(voxelSize, "voxel_size");
    return Tool(rasterise(MeshShape(mesh.vertices, mesh.triangles, voxelSize), voxelSize));
}

Tool Tool::fromDensity(const openvdb::FloatGrid& density)
{
    if (!density.hasUniformVoxels())
        throw InvalidArgument("the density grid of a tool must have uniform (cubic) voxels");
    const double voxelSize = density.voxelSize()[0];
    detail::requirePositive(voxelSize, "voxel_size");

    // Block by block, reading leaves directly and tiles once per block (a tile covers at least
    // a whole block), since a sculpted interior is mostly tiles.
    auto grid = makeDensityGrid(voxelSize);
    auto acc = density.getConstAccessor();
    float values[kBlockCells];
    for (const Coord& origin : blockOrigins(density.evalActiveVoxelBoundingBox())) {
        const FloatLeaf* source = acc.probeConstLeaf(origin);
        if (!source && !acc.isValueOn(origin)) continue;
        for (int i = 0; i < kBlockCells; ++i) {
            const bool on = source ? source->isValueOn(i) : true;
            const float v = source ? source->getValue(i) : acc.getValue(origin);
            if (on && !(std::isfinite(v) && v >= 0.0f))
                throw InvalidArgument("tool densities must be finite and >= 0, got " + std::to_string(v) + " at "
                                      + detail::describe((source ? source->offsetToGlobalCoord(i) : origin).asVec3d()));
            values[i] = on ? std::min(v, 1.0f) : 0.0f;
        }
        if (auto leaf = makeDensityLeaf(origin, values)) grid->tree().addLeaf(leaf.release());
    }
    return Tool(grid);
}

Pose toIndexPose(const Pose& world, const VoxelFrame& frame)
{
    requireValidPose(world);
    const double voxelSize = frame.voxelSize;
    detail::requirePositive(voxelSize, "voxel_size");
    Pose index = world;
    for (int a = 0; a < 3; ++a) {
        const double voxels = frame.index(world.translation[a], a);
        // Scaling by a power of two is exact, so the only rounding is to the quantum.
        index.translation[a] = std::round(voxels / kIndexTranslationQuantum) * kIndexTranslationQuantum;
    }
    detail::requireFinite(index.translation, "pose.translation / voxel_size");
    // Room for the tool's own extent: a placed tool stays inside the grid's +-2^30 index range.
    constexpr double kTranslationLimit = double(1 << 29);
    for (int a = 0; a < 3; ++a)
        if (!(std::abs(index.translation[a]) <= kTranslationLimit)) {
            std::ostringstream s;
            s << "pose.translation " << world.translation << " is " << index.translation[a] << " voxels from the clay's origin on "
              << "xyz"[a] << ": a tool's position must lie within +-2^29 voxels (+-" << kTranslationLimit * voxelSize
              << " world units at voxel size " << voxelSize << ")";
            throw InvalidArgument(s.str());
        }
    return index;
}

PlacedTool Tool::place(const Pose& pose) const { return placeInIndexSpace(toIndexPose(pose, mVoxelSize)); }

namespace {

/// A pose in index space as the maps between the clay's index space and the tool fields' local
/// index (relative to the fields' box). A clay index c maps to local index R^T (c - shift);
/// steps along the clay's axes are the rows of R, so a translation adds whole numbers only.
struct IndexPoseMap {
    IndexPoseMap(const Pose& indexPose, const detail::ToolFields& fields)
        : r(indexPose.rotation), shift(indexPose.translation), boxMin(fields.box.min().asVec3d()),
          step{Vec3d(r(0, 0), r(0, 1), r(0, 2)), Vec3d(r(1, 0), r(1, 1), r(1, 2)), Vec3d(r(2, 0), r(2, 1), r(2, 2))},
          extent(double(fields.nx - 1), double(fields.ny - 1), double(fields.nz - 1))
    {
        for (int i = 0; i < 3; ++i)
            for (int j = 0; j < 3; ++j) axisAligned = axisAligned && r(i, j) == (i == j ? 1.0 : 0.0);
    }

    Vec3d toLocal(const Vec3d& c) const
    {
        const Vec3d d = c - shift;
        return d[0] * step[0] + d[1] * step[1] + d[2] * step[2] - boxMin;
    }
    Vec3d toClay(const Vec3d& local) const { return r * local + shift; }
    /// The local point of the clay cell base + (x, y, z), base a local point.
    Vec3d offsetFrom(const Vec3d& base, int x, int y, int z) const
    {
        return base + double(x) * step[0] + double(y) * step[1] + double(z) * step[2];
    }

    const openvdb::Mat3d& r;
    Vec3d shift; // in voxels
    Vec3d boxMin;
    Vec3d step[3];
    /// The fields are 0 on and beyond the faces of their padded box [0, extent].
    Vec3d extent;
    bool axisAligned = true;
};

/// The box holding the images of the corners of [lo, hi] under `map`.
template<typename Map>
openvdb::BBoxd mappedBox(const Vec3d& lo, const Vec3d& hi, const Map& map)
{
    openvdb::BBoxd out;
    for (int i = 0; i < 8; ++i)
        out.expand(map(Vec3d(i & 1 ? hi[0] : lo[0], i & 2 ? hi[1] : lo[1], i & 4 ? hi[2] : lo[2])));
    return out;
}

/// The origins of the clay's blocks the posed fields may reach.
std::vector<Coord> blocksUnderPose(const IndexPoseMap& map)
{
    const openvdb::BBoxd posed =
        mappedBox(map.boxMin, map.boxMin + map.extent, [&](const Vec3d& p) { return map.toClay(p); });
    return blockOrigins(CoordBBox(Coord::floor(posed.min()), Coord::ceil(posed.max())));
}

/// The field at the clay cells base + (x, y, z) for x, y, z from first to first + n - 1, x
/// slowest and z fastest: through the lattice when the pose is unrotated (a point's coordinates
/// are then base + (x, y, z) exactly, as the general sum gives them), else sampled at each
/// mapped point.
void sampleBlock(const detail::ToolFields& fields, const std::vector<float>& field, const IndexPoseMap& map,
                 const std::optional<detail::AxisAlignedLattice>& lattice, const Vec3d& base, int first, int n,
                 float* out)
{
    if (lattice) return lattice->fill(field, first, n, out);
    for (int x = 0; x < n; ++x)
        for (int y = 0; y < n; ++y)
            for (int z = 0; z < n; ++z)
                out[(x * n + y) * n + z] = fields.sample(field, map.offsetFrom(base, first + x, first + y, first + z));
}

constexpr int kPadded = kBlockDim + 2; // a block and one more cell each side, for central differences
using PaddedBlock = float[kPadded][kPadded][kPadded];

/// The allowed outward directions of a tool cell from the inward distance around it (index
/// (x, y, z) of `distance`, padded): the 60 degree rule of §3.2.2.
int outwardDirections(const PaddedBlock& distance, int x, int y, int z)
{
    // Outward: down the inward distance.
    const Vec3d outward(0.5 * (distance[x - 1][y][z] - distance[x + 1][y][z]),
                        0.5 * (distance[x][y - 1][z] - distance[x][y + 1][z]),
                        0.5 * (distance[x][y][z - 1] - distance[x][y][z + 1]));
    const double length = outward.length();
    // The field rises by about one per voxel; a slope below 1e-3 is float rounding of the
    // samples on a flat ridge or centre, not a direction.
    if (!(length > 1e-3)) return kAllDirections;
    const Vec3d n = outward / length;
    int bits = 0;
    for (int a = 0; a < 3; ++a) {
        if (n[a] > 0.5) bits |= directionBit(directionAlong(a, true));
        if (n[a] < -0.5) bits |= directionBit(directionAlong(a, false));
    }
    return bits;
}

/// One block of a placed tool: its density leaf (null when the tool leaves it empty) and the
/// allowed directions of its tool cells.
struct PlacedBlock {
    std::unique_ptr<FloatLeaf> density;
    std::unique_ptr<Int32Leaf> directions;
};

/// The placed tool's block at `origin`, computed from the read-only fields alone.
PlacedBlock placeBlock(const detail::ToolFields& fields, const IndexPoseMap& map, const Coord& origin)
{
    PlacedBlock out;
    const Vec3d corner = origin.asVec3d();
    const openvdb::BBoxd local =
        mappedBox(corner, corner + Vec3d(kBlockDim - 1), [&](const Vec3d& p) { return map.toLocal(p); });
    const Vec3d& extent = map.extent;
    if (local.max()[0] <= 0.0 || local.max()[1] <= 0.0 || local.max()[2] <= 0.0 || local.min()[0] >= extent[0]
        || local.min()[1] >= extent[1] || local.min()[2] >= extent[2])
        return out;
    const Vec3d base = map.toLocal(corner);
    std::optional<detail::AxisAlignedLattice> lattice;
    if (map.axisAligned) lattice.emplace(fields, base);
    float values[kBlockCells]; // in leaf order: x slowest, z fastest
    sampleBlock(fields, fields.density, map, lattice, base, 0, kBlockDim, values);
    out.density = makeDensityLeaf(origin, values);
    if (!out.density) return out;

    PaddedBlock distance;
    sampleBlock(fields, fields.distance, map, lattice, base, -1, kPadded, &distance[0][0][0]);
    out.directions = std::make_unique<Int32Leaf>(origin, kAllDirections);
    for (auto v = out.density->cbeginValueOn(); v; ++v) {
        const int i = int(v.pos());
        const Coord c = blockOffsetCoord(i).offsetBy(1); // in the padded block
        out.directions->setValueOn(i, outwardDirections(distance, c.x(), c.y(), c.z()));
    }
    return out;
}

/// The placed tool from its blocks, which enter the trees in the order of `blocks`.
PlacedTool assemblePlacedTool(double voxelSize, std::vector<PlacedBlock>& blocks)
{
    PlacedTool placed;
    placed.density = makeDensityGrid(voxelSize);
    placed.directions = openvdb::Int32Grid::create(kAllDirections);
    placed.directions->setTransform(placed.density->transform().copy());
    placed.directions->setName("tool_directions");
    for (PlacedBlock& block : blocks) {
        if (!block.density) continue;
        block.density->evalActiveBoundingBox(placed.bounds, true);
        placed.density->tree().addLeaf(block.density.release());
        placed.directions->tree().addLeaf(block.directions.release());
    }
    return placed;
}

} // namespace

PlacedTool Tool::placeInIndexSpace(const Pose& indexPose) const
{
    requireValidPose(indexPose);
    const detail::ToolFields& fields = *mFields;
    const IndexPoseMap map(indexPose, fields);
    const std::vector<Coord> origins = blocksUnderPose(map);
    std::vector<PlacedBlock> blocks(origins.size());
    // Each block is computed on its own from the read-only fields, so the result does not
    // depend on how blocks are spread over threads; leaves enter the trees serially after.
    using Range = tbb::blocked_range<std::size_t>;
    tbb::parallel_for(Range(0, origins.size()), [&](const Range& range) {
        for (std::size_t b = range.begin(); b != range.end(); ++b) blocks[b] = placeBlock(fields, map, origins[b]);
    });
    return assemblePlacedTool(mVoxelSize, blocks);
}

} // namespace vdbclay
