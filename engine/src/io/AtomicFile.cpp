// Atomic file replacement: temporary file in the target's directory (rename is atomic only
// within one file system), fsync, then rename over the target.
#include "vdbclay/io/AtomicFile.h"
#include "vdbclay/core/Errors.h"

#include <atomic>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <new>

#include <fcntl.h>
#include <unistd.h>

namespace vdbclay {

namespace {

namespace fs = std::filesystem;

std::atomic<unsigned long> sTemporaryCounter{0};

[[noreturn]] void fail(const std::string& path, const std::string& what, int error)
{
    std::string message = "cannot write '" + path + "': " + what;
    if (error != 0) message += ": " + std::string(std::strerror(error));
    throw IoError(message);
}

/// Removes the temporary file unless the write went through.
struct TemporaryFile {
    fs::path path;
    bool keep = false;
    ~TemporaryFile()
    {
        if (keep) return;
        std::error_code ignored;
        fs::remove(path, ignored);
    }
};

/// fsync of a file or directory; returns 0 or the errno.
int syncToDisk(const fs::path& path, int flags)
{
    const int fd = ::open(path.c_str(), flags | O_CLOEXEC);
    if (fd < 0) return errno;
    int error = ::fsync(fd) == 0 ? 0 : errno;
    if (::close(fd) != 0 && error == 0) error = errno;
    return error;
}

} // namespace

void writeFileAtomically(const std::string& path, const std::function<void(std::ostream&)>& write)
{
    if (path.empty()) throw IoError("cannot write a file: the path is empty; give a file name");
    const fs::path target(path);
    std::error_code ec;
    if (!target.has_filename() || fs::is_directory(target, ec)) {
        throw IoError("cannot write '" + path + "': it names a directory; give a file name");
    }

    TemporaryFile temporary;
    temporary.path = target.parent_path()
                     / ("." + target.filename().string() + ".tmp-" + std::to_string(::getpid()) + "-"
                        + std::to_string(sTemporaryCounter.fetch_add(1)));
    {
        // errno is cleared so that a failure reports its own cause, not a stale one.
        errno = 0;
        std::ofstream out(temporary.path, std::ios::binary | std::ios::trunc);
        if (!out) fail(path, "cannot create the temporary file '" + temporary.path.string() + "'", errno);

        errno = 0;
        try {
            write(out);
        } catch (const Error&) {
            throw; // already typed, e.g. InvalidArgument from a check inside the writer
        } catch (const std::bad_alloc&) {
            throw; // out of memory is not an I/O error (Python: MemoryError)
        } catch (const std::exception& e) {
            fail(path, std::string("the writer failed: ") + e.what(), 0);
        }
        out.flush();
        if (!out) fail(path, "writing the temporary file failed", errno);
        out.close();
        if (out.fail()) fail(path, "closing the temporary file failed", errno);
    }
    // Without the fsync, a crash soon after the rename can leave an empty file at `path`.
    if (const int error = syncToDisk(temporary.path, O_WRONLY)) fail(path, "cannot flush it to disk", error);
    if (std::rename(temporary.path.c_str(), path.c_str()) != 0) fail(path, "cannot replace it", errno);
    temporary.keep = true;

    // Makes the rename itself durable. Best effort: the new content is already in place, so a
    // failure here must not report the write as failed.
    const fs::path directory = target.parent_path().empty() ? fs::path(".") : target.parent_path();
    syncToDisk(directory, O_RDONLY | O_DIRECTORY);
}

} // namespace vdbclay
