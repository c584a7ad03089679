// The cache of freed block buffers (core/BlockBufferCache.h): what it keeps comes back by size,
// never twice, and never more than its total.
#include "core/BlockBufferCache.h"
#include "core/ClayBlocks.h"

#include <gtest/gtest.h>
#include <tbb/parallel_for.h>
#include <tbb/scalable_allocator.h>

#include <algorithm>
#include <mutex>
#include <set>
#include <vector>

using vdbclay::detail::BlockBufferCache;

TEST(BlockBufferCache, AKeptBufferComesBackForItsOwnSizeOnlyAndOnce)
{
    BlockBufferCache cache(1 << 20);
    void* large = scalable_malloc(12288);
    ASSERT_TRUE(cache.keep(large, 12288));
    EXPECT_EQ(cache.bytes(), 12288u);
    EXPECT_EQ(cache.take(6144), nullptr);
    EXPECT_EQ(cache.take(12288), large);
    EXPECT_EQ(cache.take(12288), nullptr);
    EXPECT_EQ(cache.bytes(), 0u);
    scalable_free(large);
}

TEST(BlockBufferCache, KeepsNoMoreThanItsTotal)
{
    BlockBufferCache cache(10000);
    void* a = scalable_malloc(4096);
    void* b = scalable_malloc(4096);
    void* c = scalable_malloc(4096);
    EXPECT_TRUE(cache.keep(a, 4096));
    EXPECT_TRUE(cache.keep(b, 4096));
    EXPECT_FALSE(cache.keep(c, 4096)) << "12288 bytes would pass the total of 10000";
    EXPECT_EQ(cache.bytes(), 8192u);
    scalable_free(c);
    EXPECT_EQ(cache.release(), 8192u);
    EXPECT_EQ(cache.bytes(), 0u);
    EXPECT_EQ(cache.take(4096), nullptr);
}

TEST(BlockBufferCache, KeepsAndTakesFromManyThreadsLoseAndRepeatNoBuffer)
{
    BlockBufferCache cache(std::size_t(1) << 30);
    constexpr int kBuffers = 4000;
    std::vector<void*> made(kBuffers);
    for (void*& m : made) m = scalable_malloc(8192);
    tbb::parallel_for(0, kBuffers, [&](int i) { ASSERT_TRUE(cache.keep(made[std::size_t(i)], 8192)); });
    EXPECT_EQ(cache.bytes(), std::size_t(kBuffers) * 8192u);
    std::vector<void*> taken(kBuffers, nullptr);
    tbb::parallel_for(0, kBuffers, [&](int i) { taken[std::size_t(i)] = cache.take(8192); });
    EXPECT_EQ(cache.take(8192), nullptr);
    EXPECT_EQ(std::set<void*>(taken.begin(), taken.end()), std::set<void*>(made.begin(), made.end()));
    for (void* m : made) scalable_free(m);
}

TEST(BlockBufferCache, ALargeBlockBufferIsReusedAndASmallOneLeftToTheAllocator)
{
    BlockBufferCache& shared = BlockBufferCache::shared();
    const std::size_t before = shared.bytes();
    void* first = nullptr;
    {
        auto displacements = vdbclay::detail::makeBlockBuffer<openvdb::Vec3d>(); // 12 KB
        first = displacements.get();
    }
    EXPECT_EQ(shared.bytes(), before + 12288u);
    auto again = vdbclay::detail::makeBlockBuffer<openvdb::Vec3d>();
    EXPECT_EQ(again.get(), first);
    EXPECT_EQ(shared.bytes(), before);
    { auto densities = vdbclay::detail::makeBlockBuffer<float>(); } // 2 KB: not cached
    EXPECT_EQ(shared.bytes(), before);
}
