// Argument checks shared by the public entry points. Each throws InvalidArgument with a
// message that names the argument, the value given and what is expected.
#pragma once

#include "vdbclay/Errors.h"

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

} // namespace vdbclay::detail
