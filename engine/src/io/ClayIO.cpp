// The clay as a .vdb: one fog-volume grid named "density", the voxel size in its transform and
// the iso value in its metadata, which Blender and Houdini open as a volume.
#include "vdbclay/io/AtomicFile.h"
#include "vdbclay/core/Clay.h"
#include "vdbclay/core/Errors.h"

#include "core/Validate.h"

#include <openvdb/io/Stream.h>

#include <cmath>
#include <fstream>
#include <sstream>

namespace vdbclay {

namespace {

constexpr const char* kGridName = "density";
constexpr const char* kIsoKey = "vdbclay_iso";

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

void writeGrids(std::ostream& os, const openvdb::FloatGrid& grid, double iso)
{
    openvdb::io::Stream(os).write(*gridsFor(grid, iso));
}

/// Reads the clay from a .vdb stream; `source` names it in error messages.
Clay readClay(std::istream& is, const std::string& source)
{
    openvdb::initialize();
    openvdb::GridPtrVecPtr grids;
    try {
        openvdb::io::Stream stream(is, /*delayLoad=*/false);
        grids = stream.getGrids();
    } catch (const std::exception& e) {
        throw IoError(source + " is not a readable .vdb file (" + e.what() + ")");
    }
    // A stream cut short is read to its end without an exception: the failed read shows it.
    if (is.fail()) throw IoError(source + " is truncated or corrupt: the grids end before their data does");
    if (!grids) throw IoError(source + " holds no grids");
    openvdb::GridBase::Ptr found;
    for (const auto& g : *grids)
        if (g && g->getName() == kGridName) found = g;
    if (!found) throw IoError(source + " has no grid named \"density\": save the clay with vdbclay or rename the grid");
    auto grid = openvdb::gridPtrCast<openvdb::FloatGrid>(found);
    if (!grid)
        throw IoError(source + ": the grid \"density\" holds " + found->valueType() + " values, not float");
    double iso = 0.6;
    if (auto meta = grid->getMetadata<openvdb::DoubleMetadata>(kIsoKey)) iso = meta->value();
    try {
        return Clay::fromGrid(grid, iso);
    } catch (const InvalidArgument& e) {
        throw IoError(source + ": " + e.what());
    }
}

} // namespace

Clay Clay::fromGrid(openvdb::FloatGrid::Ptr grid, double iso)
{
    if (!grid) throw InvalidArgument("the grid is null");
    detail::requireIso(iso);
    const auto& xform = grid->transform();
    const openvdb::Vec3d voxel = grid->voxelSize();
    if (!xform.isLinear() || !xform.hasUniformScale() || !(voxel[0] > 0.0) || !std::isfinite(voxel[0]))
        throw InvalidArgument("the grid must have a linear transform with cubic voxels of finite size > 0");
    if (grid->background() != 0.0f)
        throw InvalidArgument("the grid's background must be 0 (void), not " + std::to_string(grid->background()));
    // Only a pure scale maps index (i, j, k) to world voxelSize * (i, j, k), as the clay assumes.
    const auto clean = openvdb::math::Transform::createLinearTransform(voxel[0]);
    if (!(xform == *clean))
        throw InvalidArgument("the grid's transform must be a pure uniform scale (no rotation or translation)");
    for (auto it = grid->constTree().cbeginValueAll(); it; ++it) {
        const float v = *it;
        if (!std::isfinite(v) || v < 0.0f) {
            std::ostringstream msg;
            msg << "the density at " << it.getCoord() << " is " << v << ": densities must be finite and >= 0";
            throw InvalidArgument(msg.str());
        }
    }
    auto own = grid->deepCopy();
    own->setName(kGridName);
    own->setGridClass(openvdb::GRID_FOG_VOLUME);
    return Clay(own, iso);
}

void Clay::save(const std::string& path) const
{
    writeFileAtomically(path, [&](std::ostream& os) { writeGrids(os, *mGrid, mIso); });
}

Clay Clay::load(const std::string& path)
{
    std::ifstream file(path, std::ios::binary);
    if (!file) throw IoError("cannot open " + path + " for reading: check the path");
    return readClay(file, path);
}

std::string Clay::toBytes() const
{
    std::ostringstream os(std::ios::binary);
    writeGrids(os, *mGrid, mIso);
    return os.str();
}

Clay Clay::fromBytes(const std::string& bytes)
{
    std::istringstream is(bytes, std::ios::binary);
    return readClay(is, "the .vdb bytes");
}

} // namespace vdbclay
