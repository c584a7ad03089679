#include "core/BlockBufferCache.h"

#include <tbb/scalable_allocator.h>

namespace vdbclay::detail {

void* BlockBufferCache::take(std::size_t bytes)
{
    std::lock_guard<std::mutex> lock(mMutex);
    const auto found = mKept.find(bytes);
    if (found == mKept.end() || found->second.empty()) return nullptr;
    void* buffer = found->second.back();
    found->second.pop_back();
    mBytes -= bytes;
    return buffer;
}

bool BlockBufferCache::keep(void* buffer, std::size_t bytes)
{
    std::lock_guard<std::mutex> lock(mMutex);
    if (mBytes + bytes > mMostBytes) return false;
    mKept[bytes].push_back(buffer);
    mBytes += bytes;
    return true;
}

std::size_t BlockBufferCache::release()
{
    std::lock_guard<std::mutex> lock(mMutex);
    for (auto& [bytes, buffers] : mKept)
        for (void* b : buffers) scalable_free(b);
    mKept.clear();
    const std::size_t released = mBytes;
    mBytes = 0;
    return released;
}

std::size_t BlockBufferCache::bytes() const
{
    std::lock_guard<std::mutex> lock(mMutex);
    return mBytes;
}

BlockBufferCache& BlockBufferCache::shared()
{
    // Never destroyed: buffers freed while the process exits may still come back to it.
    static BlockBufferCache* cache = new BlockBufferCache(kSharedMostBytes);
    return *cache;
}

} // namespace vdbclay::detail
