// Reads the grids of a .vdb stream one by one, checking what OpenVDB would read on trust before
// it reads it: the header (format version, field sizes) and each grid's descriptor (its name and
// value type). A patched type makes OpenVDB read a grid's data as another layout, which ran for
// minutes; so only float grids of OpenVDB's default tree are read, and any other grid is skipped
// through the file's grid offsets (io::File writes them) or, in a stream without offsets (what
// io::Stream and vdbclay write), refused, since it could only be skipped by reading it.
#pragma once

#include <openvdb/openvdb.h>

#include <istream>
#include <string>
#include <vector>

namespace vdbclay::io_detail {

/// A grid of the file: its name and value type as its descriptor gives them, the grid itself
/// when it was read (float grids), null when it was skipped.
struct GridEntry {
    std::string name;
    std::string type;
    openvdb::FloatGrid::Ptr grid;
};

/// Reads every grid of `is` (a seekable stream at its start); `source` names it in the IoError
/// messages. Throws IoError for anything it cannot read safely.
std::vector<GridEntry> readCheckedGrids(std::istream& is, const std::string& source);

/// How a grid is listed in messages: `"name" (float, fog volume)`.
std::string describeGrid(const GridEntry& entry);

} // namespace vdbclay::io_detail
