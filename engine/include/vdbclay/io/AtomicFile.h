// Atomic file writes: the content goes to a temporary file beside the target, is flushed to
// disk, then renamed over it, so an interrupted save never destroys the previous file.
#pragma once

#include <functional>
#include <ostream>
#include <string>

namespace vdbclay {

/// Calls `write` with a binary stream for a temporary file next to `path`, then renames it to
/// `path`. Throws IoError (and leaves `path` untouched) if anything fails.
void writeFileAtomically(const std::string& path, const std::function<void(std::ostream&)>& write);

} // namespace vdbclay
