// The clay as a .vdb: one fog-volume grid named "density", the voxel size in its transform and
// the iso value in its metadata, which Blender and Houdini open as a volume; optionally a
// level-set grid "surface" beside it for tools that expect a signed distance. Loading picks a
// fog grid or converts a level set, and keeps a translation as the clay's origin (the cells keep
// their indices).
#include "vdbclay/io/AtomicFile.h"
#include "vdbclay/core/Clay.h"
#include "vdbclay/core/Errors.h"
#include "vdbclay/core/MemoryBudget.h"

#include "core/Validate.h"
#include "io/GridConversion.h"
#include "io/GridReader.h"

#include <openvdb/io/Stream.h>

#include <cmath>
#include <cstdint>
#include <fstream>
#include <sstream>

namespace vdbclay {

namespace {

constexpr const char* kGridName = "density";
constexpr const char* kSurfaceName = "surface";
constexpr const char* kIsoKey = "vdbclay_iso";
/// The largest density a loaded or adopted grid may hold: a deformation step may leave cells
/// slightly above 1 while the clay settles; far more is no clay the layers can settle.
constexpr float kMaxDensity = 16.0f;

openvdb::GridPtrVecPtr gridsFor(const openvdb::FloatGrid& grid, double iso)
{
    // A copy sharing the tree carries its own metadata without touching the clay's grid.
    auto out = openvdb::ConstPtrCast<openvdb::FloatGrid>(grid.copy());
    out->setName(kGridName);
    out->setGridClass(openvdb::GRID_FOG_VOLUME);
    out->insertMeta(kIsoKey, openvdb::DoubleMetadata(iso));
    auto grids = std::make_shared<openvdb::GridPtrVec>();
    grids->push_back(out);
    return grids;
}

/// Writes the density grid and, when `surface` is given, the level set after it.
void writeGrids(std::ostream& os, const openvdb::FloatGrid& grid, double iso, const openvdb::FloatGrid::Ptr& surface)
{
    auto grids = gridsFor(grid, iso);
    if (surface) {
        surface->setName(kSurfaceName);
        surface->setGridClass(openvdb::GRID_LEVEL_SET);
        grids->push_back(surface);
    }
    openvdb::io::Stream(os).write(*grids);
}

/// The grid a load takes: the one named `wanted`; else "density"; else the only float grid.
/// A message that cannot choose lists the file's grids.
openvdb::FloatGrid::Ptr chooseGrid(const std::vector<io_detail::GridEntry>& entries, const std::string& wanted,
                                   const std::string& source)
{
    std::string listed;
    std::vector<openvdb::FloatGrid::Ptr> floats;
    for (const auto& entry : entries) {
        listed += (listed.empty() ? "" : ", ") + io_detail::describeGrid(entry);
        if (entry.grid) floats.push_back(entry.grid);
    }
    const std::string name = wanted.empty() ? kGridName : wanted;
    for (const auto& entry : entries) {
        if (entry.name != name) continue;
        if (!entry.grid)
            throw IoError(source + ": the grid \"" + name + "\" is of type " + entry.type
                          + ", not a float grid; vdbclay reads a float fog volume or level set: its grids are " + listed);
        return entry.grid;
    }
    if (!wanted.empty()) throw IoError(source + " has no grid named \"" + wanted + "\": its grids are " + listed);
    if (floats.size() == 1) return floats.front();
    if (floats.empty())
        throw IoError(source + " holds no float grid (a fog volume or level set), which vdbclay reads: its grids are " + listed);
    throw IoError(source + " holds several float grids and none named \"density\": " + listed
                  + "; choose one by name (Clay.load(path, grid=...))");
}

/// Reads the clay from a .vdb stream; `source` names it in error messages, `wanted` the grid
/// (empty: the default choice).
Clay readClay(std::istream& is, const std::string& source, const std::string& wanted)
{
    const auto entries = io_detail::readCheckedGrids(is, source);
    auto grid = chooseGrid(entries, wanted, source);
    double iso = 0.6;
    if (auto meta = grid->getMetadata<openvdb::DoubleMetadata>(kIsoKey)) iso = meta->value();
    try {
        return Clay::fromGrid(grid, iso);
    } catch (const InvalidArgument& e) {
        throw IoError(source + ": " + e.what());
    }
}

/// The cells at `box` lie within the engine's index range.
bool withinIndexRange(const openvdb::CoordBBox& box)
{
    for (int a = 0; a < 3; ++a)
        if (std::abs(double(box.min()[a])) >= detail::kIndexLimit || std::abs(double(box.max()[a])) >= detail::kIndexLimit)
            return false;
    return true;
}

/// What the engine relies on in a grid's values: densities finite, in [0, kMaxDensity]; matter
/// only in active cells (the measures count active cells, the samplers read every cell, so an
/// inactive cell holding matter would be seen by some and not others: refused, not zeroed); and
/// every node within the engine's index range.
void requireValidValues(const openvdb::FloatTree& tree)
{
    for (auto it = tree.cbeginValueAll(); it; ++it) {
        const float v = *it;
        std::ostringstream msg;
        if (!std::isfinite(v) || v < 0.0f || v > kMaxDensity)
            msg << "the density at " << it.getCoord() << " is " << v << ": densities must be finite and in [0, "
                << kMaxDensity << "]";
        else if (v != 0.0f && !it.isValueOn())
            msg << "the inactive cell at " << it.getCoord() << " holds " << v
                << ": matter must be in active cells (inactive ones are void, 0)";
        else if (!it.isValueOn() || withinIndexRange(it.getBoundingBox()))
            continue;
        else
            msg << "the cells at " << it.getBoundingBox() << " lie beyond the engine's index range of +-2^30 voxels";
        throw InvalidArgument(msg.str());
    }
}

} // namespace

Clay Clay::fromGrid(openvdb::FloatGrid::Ptr grid, double iso)
{
    if (!grid) throw InvalidArgument("the grid is null");
    detail::requireIso(iso);
    // The translation is the clay's origin: every cell keeps its index and its world position.
    const openvdb::Vec3d origin = io_detail::gridOrigin(grid->transform());
    const double voxelSize = grid->voxelSize()[0];
    detail::requireVoxelSize(voxelSize, "the grid's voxel size");
    openvdb::FloatGrid::Ptr density = grid;
    if (grid->getGridClass() == openvdb::GRID_LEVEL_SET)
        density = io_detail::densityFromLevelSet(*grid, iso);
    else if (grid->background() != 0.0f)
        throw InvalidArgument("the grid's background must be 0 (void), not " + std::to_string(grid->background())
                              + " (a fog volume; a level set must have the level-set class)");
    requireValidValues(density->constTree());
    // The clay owns its tree: a grid handed in is not changed later by the clay's edits.
    auto own = density == grid ? openvdb::FloatGrid::create(openvdb::StaticPtrCast<openvdb::FloatTree>(grid->constTree().copy()))
                               : openvdb::FloatGrid::create(density->treePtr());
    own->setTransform(VoxelFrame(voxelSize, origin).transform());
    own->setName(kGridName);
    own->setGridClass(openvdb::GRID_FOG_VOLUME);
    return Clay(own, iso);
}

void Clay::save(const std::string& path, bool withLevelSet) const
{
    openvdb::FloatGrid::Ptr surface;
    if (withLevelSet) {
        requireMemory(memoryBytes(), io_detail::levelSetBytes(*mGrid, mIso), "writing the clay's level set");
        surface = io_detail::levelSetFromDensity(*mGrid, mIso);
    }
    writeFileAtomically(path, [&](std::ostream& os) { writeGrids(os, *mGrid, mIso, surface); });
}

Clay Clay::load(const std::string& path, const std::string& gridName)
{
    std::ifstream file(path, std::ios::binary);
    if (!file) throw IoError("cannot open " + path + " for reading: check the path");
    return readClay(file, path, gridName);
}

std::string Clay::toBytes() const
{
    std::ostringstream os(std::ios::binary);
    writeGrids(os, *mGrid, mIso, nullptr);
    return os.str();
}

Clay Clay::fromBytes(const std::string& bytes, const std::string& gridName)
{
    std::istringstream is(bytes, std::ios::binary);
    return readClay(is, "the .vdb bytes", gridName);
}

} // namespace vdbclay
