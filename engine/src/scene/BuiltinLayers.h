// The built-in layers, in the order of the default pipeline: defined by the file the build
// generates from engine/src/layers/CMakeLists.txt.
#pragma once

#include "vdbclay/scene/Layer.h"

#include <string>
#include <utility>
#include <vector>

namespace vdbclay::detail {
const std::vector<std::pair<std::string, LayerFactory>>& builtinLayers();
} // namespace vdbclay::detail
