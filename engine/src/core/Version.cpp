#include "vdbclay/core/Version.h"

namespace vdbclay {

// VDBCLAY_VERSION is defined for this file alone by core/CMakeLists.txt.
const char* version() { return VDBCLAY_VERSION; }

} // namespace vdbclay
