// A tool that moved into the clay during a step, as the layers see it: its density at the new
// pose and the displacement of the matter it carries, both in the clay's index space.
#pragma once

#include <openvdb/openvdb.h>

#include <functional>

namespace vdbclay {

/// A moving tool, in the clay's index space.
struct MovingToolField {
    /// The tool's density at its new pose (active where > 0).
    const openvdb::FloatGrid* density = nullptr;
    /// The displacement, in voxels, of the matter the tool carries at an index-space point:
    /// the tool's motion since it touched the clay.
    std::function<openvdb::Vec3d(const openvdb::Vec3d&)> displacement;
};

} // namespace vdbclay
