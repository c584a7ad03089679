// Pieces of clay: the connected components of the cells at or above the iso value.
#pragma once

#include <openvdb/openvdb.h>

#include <cstddef>

namespace vdbclay {

/// Number of 6-connected components of the cells whose density is >= iso (tiles included).
std::size_t countComponents(const openvdb::FloatGrid& density, double iso);

} // namespace vdbclay
