// Freed block buffers kept for the next step (ClayBlocks.h's BlockBuffer).
//
// Layer 1 gives each block it moves a displacement a cell (a Vec3d: 12 KB a block, about 200 MB
// at P(256)) and a box a cell (6 KB), every step. TBB's allocator hands buffers this large back
// to the system when they are freed, so each step faulted in as many fresh zeroed pages (some
// 75,000 a step at P(256)). Kept here, a step reuses the pages the step before faulted in.
#pragma once

#include <cstddef>
#include <mutex>
#include <unordered_map>
#include <vector>

namespace vdbclay::detail {

/// Buffers of `kCachedFrom` bytes and more, by size, up to a total: beyond it a freed buffer is
/// handed back to the allocator. Thread-safe.
class BlockBufferCache {
public:
    /// TBB's allocator keeps smaller buffers itself.
    static constexpr std::size_t kCachedFrom = 4096;
    /// What the process-wide cache holds at most, freed buffers only (a large step's working
    /// fields, not the clay).
    static constexpr std::size_t kSharedMostBytes = std::size_t(1) << 30;

    explicit BlockBufferCache(std::size_t mostBytes) : mMostBytes(mostBytes) {}
    BlockBufferCache(const BlockBufferCache&) = delete;
    BlockBufferCache& operator=(const BlockBufferCache&) = delete;
    ~BlockBufferCache() { release(); }

    /// A kept buffer of `bytes` (its contents whatever they were), or nullptr.
    void* take(std::size_t bytes);
    /// Keeps `buffer` (of `bytes`, from TBB's scalable_malloc) for a later take(); false when
    /// that would pass the total (the caller frees it).
    bool keep(void* buffer, std::size_t bytes);
    /// Frees every kept buffer; returns the bytes they held.
    std::size_t release();
    std::size_t bytes() const;

    /// The cache the block buffers of every clay share.
    static BlockBufferCache& shared();

private:
    const std::size_t mMostBytes;
    mutable std::mutex mMutex;
    std::unordered_map<std::size_t, std::vector<void*>> mKept; // by size
    std::size_t mBytes = 0;
};

} // namespace vdbclay::detail
