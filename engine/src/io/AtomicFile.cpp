// Atomic file replacement: temporary file in the target's directory (rename is atomic only
// within one file system), fsync, then rename over the target. A symbolic link is written
// through (its target is replaced, the link stays); the new file gets the permissions of the
// one it replaces. Temporary names fit the file system's 255-byte limit whatever the target's
// name, and name their target and writer: ".<name, cut to 100 bytes>.<hash of the name>.<pid>-
// <n>.tmp". A writer killed before the rename leaves such a file; the next save of the same
// target removes those whose process is gone.
#include "vdbclay/io/AtomicFile.h"
#include "vdbclay/core/Errors.h"

#include <atomic>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <new>

#include <cstdint>
#include <cstdlib>

#include <fcntl.h>
#include <signal.h>
#include <unistd.h>

namespace vdbclay {

namespace {

namespace fs = std::filesystem;

std::atomic<unsigned long> sTemporaryCounter{0};

constexpr std::size_t kNameBytesKept = 100;
constexpr int kMaxLinkHops = 40;

/// FNV-1a: the same on every build, so that any version's temporary names are recognised.
std::string nameHash(const std::string& name)
{
    std::uint64_t h = 1469598103934665603ull;
    for (unsigned char c : name) h = (h ^ c) * 1099511628211ull;
    char text[17];
    std::snprintf(text, sizeof(text), "%016llx", static_cast<unsigned long long>(h));
    return text;
}

/// The start every temporary name of `target` shares (the writer's pid and count follow).
std::string temporaryPrefix(const fs::path& target)
{
    const std::string name = target.filename().string();
    return "." + name.substr(0, kNameBytesKept) + "." + nameHash(name) + ".";
}

/// Follows symbolic links to the file they name (which may not exist yet).
fs::path resolveLinks(const std::string& path)
{
    fs::path p(path);
    std::error_code ec;
    for (int hop = 0; fs::is_symlink(fs::symlink_status(p, ec)); ++hop) {
        if (hop == kMaxLinkHops) throw IoError("cannot write '" + path + "': too many levels of symbolic links");
        const fs::path link = fs::read_symlink(p, ec);
        if (ec) throw IoError("cannot write '" + path + "': cannot read the symbolic link: " + ec.message());
        p = link.is_absolute() ? link : p.parent_path() / link;
    }
    return p;
}

/// Removes the temporary files of `target` left by writers that no longer run.
void removeStaleTemporaries(const fs::path& target)
{
    const fs::path directory = target.parent_path().empty() ? fs::path(".") : target.parent_path();
    const std::string prefix = temporaryPrefix(target);
    std::error_code ec;
    for (fs::directory_iterator it(directory, ec), end; !ec && it != end; it.increment(ec)) {
        const std::string name = it->path().filename().string();
        if (name.size() <= prefix.size() + 4 || name.compare(0, prefix.size(), prefix) != 0
            || name.compare(name.size() - 4, 4, ".tmp") != 0)
            continue;
        const long pid = std::strtol(name.c_str() + prefix.size(), nullptr, 10);
        if (pid > 0 && pid != long(::getpid()) && ::kill(pid_t(pid), 0) != 0 && errno == ESRCH) {
            std::error_code ignored;
            fs::remove(it->path(), ignored);
        }
    }
}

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
    const fs::path target = resolveLinks(path);
    std::error_code ec;
    if (!target.has_filename() || fs::is_directory(target, ec)) {
        throw IoError("cannot write '" + path + "': it names a directory; give a file name");
    }

    removeStaleTemporaries(target);
    TemporaryFile temporary;
    temporary.path = target.parent_path()
                     / (temporaryPrefix(target) + std::to_string(::getpid()) + "-"
                        + std::to_string(sTemporaryCounter.fetch_add(1)) + ".tmp");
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
    // The replaced file's permissions (a private file stays private).
    const fs::file_status existing = fs::status(target, ec);
    if (!ec && fs::is_regular_file(existing)) {
        fs::permissions(temporary.path, existing.permissions(), fs::perm_options::replace, ec);
        if (ec) fail(path, "cannot give the new file the permissions of the old one", ec.value());
    }
    // Without the fsync, a crash soon after the rename can leave an empty file at `path`.
    if (const int error = syncToDisk(temporary.path, O_WRONLY)) fail(path, "cannot flush it to disk", error);
    if (std::rename(temporary.path.c_str(), target.c_str()) != 0) fail(path, "cannot replace it", errno);
    temporary.keep = true;

    // Makes the rename itself durable. Best effort: the new content is already in place, so a
    // failure here must not report the write as failed.
    const fs::path directory = target.parent_path().empty() ? fs::path(".") : target.parent_path();
    syncToDisk(directory, O_RDONLY | O_DIRECTORY);
}

} // namespace vdbclay
