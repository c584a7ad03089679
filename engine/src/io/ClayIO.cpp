// The clay as a .vdb: one fog-volume grid named "density", the voxel size in its transform and
// the iso value in its metadata, which Blender and Houdini open as a volume.
#include "vdbclay/io/AtomicFile.h"
#include "vdbclay/core/Clay.h"
#include "vdbclay/core/Errors.h"

#include "core/Validate.h"

#include <openvdb/io/Stream.h>

#include <cmath>
#include <cstdint>
#include <fstream>
#include <sstream>

namespace vdbclay {

namespace {

constexpr const char* kGridName = "density";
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

void writeGrids(std::ostream& os, const openvdb::FloatGrid& grid, double iso)
{
    openvdb::io::Stream(os).write(*gridsFor(grid, iso));
}

/// Reads the header of a .vdb stream, as OpenVDB's Archive writes it, up to the first grid's
/// descriptor, so that what OpenVDB would read on trust is checked first: the format version
/// (OpenVDB loads newer ones with a warning on stdout) and the grid's value type and tree
/// configuration (a patched type makes OpenVDB read the data as another layout, which can run
/// for ever). Leaves the stream at its start.
class HeaderCheck {
public:
    HeaderCheck(std::istream& is, std::string source) : mIs(is), mSource(std::move(source)) {}

    void run()
    {
        if (read<std::int64_t>() != openvdb::OPENVDB_MAGIC) fail("is not a .vdb file (its first bytes are not VDB's)");
        const auto version = read<std::uint32_t>();
        if (version < openvdb::OPENVDB_FILE_VERSION_NODE_MASK_COMPRESSION || version > openvdb::OPENVDB_FILE_VERSION)
            fail("has file format version " + std::to_string(version) + "; this OpenVDB reads versions "
                 + std::to_string(openvdb::OPENVDB_FILE_VERSION_NODE_MASK_COMPRESSION) + " to "
                 + std::to_string(openvdb::OPENVDB_FILE_VERSION));
        read<std::uint32_t>(); // the library's major and minor version
        read<std::uint32_t>();
        read<char>();  // whether grid offsets are stored
        skip(36);      // the UUID, as text
        const auto entries = read<std::int32_t>(); // the file's metadata: name, type, value
        for (std::int32_t m = 0; m < entries; ++m) {
            text();
            text();
            skip(read<std::uint32_t>());
        }
        if (read<std::int32_t>() < 1) fail("holds no grids");
        text(); // the first grid's name
        const std::string type = text();
        const std::string expected = openvdb::FloatGrid::gridType();
        if (type != expected && type != expected + "_HalfFloat")
            fail("holds a grid of type " + type + "; vdbclay reads float grids of OpenVDB's default tree (" + expected
                 + ")");
        mIs.clear();
        mIs.seekg(0);
    }

private:
    [[noreturn]] void fail(const std::string& what) const { throw IoError(mSource + " " + what); }

    template <typename T>
    T read()
    {
        T value{};
        mIs.read(reinterpret_cast<char*>(&value), sizeof(T));
        if (!mIs) fail("is truncated: it ends inside its header");
        return value;
    }
    void skip(std::uint64_t bytes)
    {
        if (bytes > (std::uint64_t(1) << 30)) fail("is corrupt: its header announces a field of " + std::to_string(bytes) + " bytes");
        mIs.ignore(std::streamsize(bytes));
        if (!mIs) fail("is truncated: it ends inside its header");
    }
    std::string text()
    {
        const auto size = read<std::uint32_t>();
        if (size > 4096) fail("is corrupt: its header holds a name of " + std::to_string(size) + " bytes");
        std::string s(size, '\0');
        mIs.read(s.data(), std::streamsize(size));
        if (!mIs) fail("is truncated: it ends inside its header");
        return s;
    }

    std::istream& mIs;
    std::string mSource;
};

/// Reads the clay from a .vdb stream; `source` names it in error messages.
Clay readClay(std::istream& is, const std::string& source)
{
    openvdb::initialize();
    HeaderCheck(is, source).run();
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
        else if (!it.isValueOn() && v == 0.0f)
            continue;
        else {
            const openvdb::CoordBBox box = it.getBoundingBox();
            for (int a = 0; a < 3; ++a)
                if (std::abs(double(box.min()[a])) >= detail::kIndexLimit || std::abs(double(box.max()[a])) >= detail::kIndexLimit)
                    msg << "the cells at " << box << " lie beyond the engine's index range of +-2^30 voxels";
            if (msg.str().empty()) continue;
        }
        throw InvalidArgument(msg.str());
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
    detail::requireVoxelSize(voxel[0], "the grid's voxel size");
    if (grid->background() != 0.0f)
        throw InvalidArgument("the grid's background must be 0 (void), not " + std::to_string(grid->background()));
    // Only a pure scale maps index (i, j, k) to world voxelSize * (i, j, k), as the clay assumes.
    const auto clean = openvdb::math::Transform::createLinearTransform(voxel[0]);
    if (!(xform == *clean))
        throw InvalidArgument("the grid's transform must be a pure uniform scale (no rotation or translation)");
    requireValidValues(grid->constTree());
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
