// A tool as the Python bindings hold it (a shape rasterised when it joins a scene) and the poses
// Python gives: what the tool and scene binding units share.
#pragma once

#include "Conversions.h"

#include "vdbclay/tools/Tool.h"

#include <cmath>
#include <functional>
#include <optional>
#include <string>

namespace vdbclay_python {

/// A tool as Python describes it: a shape, rasterised at the voxel size of the clay of the
/// scene it joins (a tool made from a clay has that clay's voxel size already).
struct PyTool {
    std::function<vdbclay::Tool(double)> make;
    std::string description;
    std::optional<double> voxelSize;

    vdbclay::Tool at(double h) const
    {
        if (voxelSize && std::abs(*voxelSize - h) > 1e-12 * h)
            throw vdbclay::InvalidArgument("this tool was made from a clay of voxel size " + std::to_string(*voxelSize)
                                           + ", the scene's clay has " + std::to_string(h));
        return make(h);
    }
};

/// position: (3,) world; rotation: None, a (3,3) matrix or a unit quaternion (w, x, y, z).
vdbclay::Pose toPose(py::handle position, py::handle rotation);

} // namespace vdbclay_python

VDBCLAY_REQUIRE_CONSTRUCTED(vdbclay_python::PyTool)
