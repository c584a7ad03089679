// The engine's version, as the build's project version says (CMakeLists.txt), for the files it
// writes (the generator of a GLB, the header of an OBJ) and for the Python module.
#pragma once

namespace vdbclay {

/// "major.minor.patch".
const char* version();

} // namespace vdbclay
