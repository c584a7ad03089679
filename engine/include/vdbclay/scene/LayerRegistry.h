// Where layers come from: the built-in ones the build lists (engine/src/layers/CMakeLists.txt,
// one line each, in the order of the default pipeline), and shared libraries loaded at run time.
#pragma once

#include "vdbclay/scene/Layer.h"

#include <memory>
#include <string>
#include <vector>

namespace vdbclay {

/// The built-in layers' names, in the order of the default pipeline.
std::vector<std::string> builtinLayerNames();

/// A new built-in layer with its default parameters; throws InvalidArgument naming the known ones.
std::unique_ptr<Layer> createBuiltinLayer(const std::string& name);

/// A layer from a shared library built with VDBCLAY_LAYER_PLUGIN. The library stays loaded as
/// long as the layer lives. Throws IoError when the file is missing or cannot be loaded, and
/// InvalidArgument when it has no entry point or was built against another interface version.
std::unique_ptr<Layer> loadLayerPlugin(const std::string& path);

} // namespace vdbclay
