// A tool that moved into the clay during a step, as the layers see it: its density at the new
// pose and the displacement of the matter it carries, both in the clay's index space.
#pragma once

#include <openvdb/openvdb.h>

#include <functional>
#include <optional>

namespace vdbclay {

/// A moving tool, in the clay's index space.
struct MovingToolField {
    /// The tool's density at its new pose (active where > 0).
    const openvdb::FloatGrid* density = nullptr;
    /// The displacement, in voxels, of the matter the tool carries at an index-space point:
    /// the tool's motion since it touched the clay.
    std::function<openvdb::Vec3d(const openvdb::Vec3d&)> displacement;

    /// A tool that only translates, from its pose `from` at contact to `to`: its displacement,
    /// the same as `displacement` bit for bit, without a call through a std::function (layer 1
    /// asks it for every cell of the clay).
    struct Translation {
        openvdb::Vec3d from, to;
        openvdb::Vec3d at(const openvdb::Vec3d& index) const { return ((index - from) + to) - index; }
    };
    /// Set when the tool only translates.
    std::optional<Translation> translation;
    /// The scene's id of the tool (for what a layer keeps about a tool from step to step).
    std::optional<std::size_t> id;

    /// The displacement at an index-space point.
    openvdb::Vec3d displacementAt(const openvdb::Vec3d& index) const
    {
        return translation ? translation->at(index) : displacement(index);
    }
};

} // namespace vdbclay
