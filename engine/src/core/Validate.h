// Argument checks shared by the public entry points. Each throws InvalidArgument with a
// message that names the argument, the value given and what is expected.
#pragma once

#include "vdbclay/core/Errors.h"
#include "vdbclay/core/VoxelFrame.h"

#include <openvdb/openvdb.h>

#include <cmath>
#include <sstream>
#include <string>

namespace vdbclay::detail {

inline std::string describe(const openvdb::Vec3d& v)
{
    std::ostringstream s;
    s << "(" << v[0] << ", " << v[1] << ", " << v[2] << ")";
    return s.str();
}

inline void requireFinite(const openvdb::Vec3d& v, const char* name)
{
    if (!std::isfinite(v[0]) || !std::isfinite(v[1]) || !std::isfinite(v[2]))
        throw InvalidArgument(std::string(name) + " must have finite coordinates, got " + describe(v));
}

inline void requirePositive(double value, const char* name)
{
    if (!std::isfinite(value) || value <= 0.0)
        throw InvalidArgument(std::string(name) + " must be a finite number > 0, got " + std::to_string(value));
}

inline void requireStrength(double strength)
{
    if (!std::isfinite(strength) || strength <= 0.0 || strength > 1.0)
        throw InvalidArgument("strength must be in (0, 1], got " + std::to_string(strength));
}

inline void requireIso(double iso)
{
    if (!std::isfinite(iso) || iso <= 0.0 || iso >= 1.0)
        throw InvalidArgument("iso must be in (0, 1), got " + std::to_string(iso));
}

inline void requireOrdered(const openvdb::Vec3d& lo, const openvdb::Vec3d& hi, const char* loName,
                           const char* hiName)
{
    for (int a = 0; a < 3; ++a) {
        if (lo[a] > hi[a])
            throw InvalidArgument(std::string(loName) + " " + describe(lo) + " is above " + hiName + " "
                                  + describe(hi) + " on axis " + "xyz"[a] + ": swap them");
    }
}

/// The voxel sizes the engine supports: OpenVDB refuses scales much below 1e-4, and above 1e6
/// a clay's mass (density * voxelSize^3 summed) leaves the range where it is exact enough.
constexpr double kMinVoxelSize = 1e-4, kMaxVoxelSize = 1e6;

inline void requireVoxelSize(double voxelSize, const char* name = "voxel_size")
{
    if (!(voxelSize >= kMinVoxelSize && voxelSize <= kMaxVoxelSize)) {
        std::ostringstream s;
        s << name << " must be in [1e-4, 1e6] (world units), got " << voxelSize;
        throw InvalidArgument(s.str());
    }
}

/// OpenVDB addresses voxels with 32-bit coordinates; the engine keeps every index within
/// +-2^30 so that block, node and neighbour arithmetic can never overflow.
constexpr double kIndexLimit = double(1 << 30);

/// The world point (or box corner) must map to an index inside +-2^30 in this frame.
inline void requireIndexRange(const openvdb::Vec3d& world, const VoxelFrame& frame, const char* name)
{
    for (int a = 0; a < 3; ++a) {
        if (!(std::abs(frame.index(world[a], a)) < kIndexLimit))
            throw InvalidArgument(std::string(name) + " " + describe(world) + " lies beyond the grid's index range ("
                                  + "+-2^30 voxels of size " + std::to_string(frame.voxelSize)
                                  + " from the clay's origin): move it nearer the origin or use a larger voxel size");
    }
}

/// A clay's origin (the world position of cell (0, 0, 0)'s centre): finite, within the index range.
inline void requireOrigin(const openvdb::Vec3d& origin, double voxelSize)
{
    requireFinite(origin, "origin");
    for (int a = 0; a < 3; ++a)
        if (!(std::abs(origin[a] / voxelSize) < kIndexLimit))
            throw InvalidArgument("origin " + describe(origin) + " lies beyond +-2^30 voxels of size "
                                  + std::to_string(voxelSize) + " from the world origin: bring it nearer");
}

/// An inclusive index box inside +-2^30, min <= max on every axis.
inline void requireIndexBox(const openvdb::Coord& lo, const openvdb::Coord& hi, const char* name)
{
    for (int a = 0; a < 3; ++a) {
        if (!(std::abs(double(lo[a])) < kIndexLimit) || !(std::abs(double(hi[a])) < kIndexLimit))
            throw InvalidArgument(std::string(name) + " must lie within +-2^30 voxels of the origin");
        if (lo[a] > hi[a])
            throw InvalidArgument(std::string(name) + ": the minimum is above the maximum on axis "
                                  + std::string(1, "xyz"[a]) + " (" + std::to_string(lo[a]) + " > "
                                  + std::to_string(hi[a]) + "): swap them");
    }
}

} // namespace vdbclay::detail
