// The fuzz target's corpus as regression tests: every input (seeds, and inputs that once made the
// target fail) loads, or is refused with one of the engine's typed errors, in the ordinary build
// and under the sanitizers; those that made it fail are refused with the message of their fix.
#include "vdbclay/core/Clay.h"
#include "vdbclay/core/Errors.h"
#include "vdbclay/core/MemoryBudget.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <string>

using namespace vdbclay;
namespace fs = std::filesystem;

namespace {

std::string contentOf(const fs::path& path)
{
    std::ifstream in(path, std::ios::binary);
    return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

/// "loaded", or the refusal's message.
std::string outcome(const std::string& bytes)
{
    try {
        const Clay clay = Clay::fromBytes(bytes);
        const Clay again = Clay::fromBytes(clay.toBytes());
        return again.activeVoxelCount() == clay.activeVoxelCount() ? "loaded" : "loaded, but saved differently";
    } catch (const IoError& e) {
        return e.what();
    } catch (const BudgetExceeded& e) {
        return e.what();
    } catch (const std::exception& e) {
        return std::string("untyped error: ") + e.what();
    }
}

} // namespace

TEST(FuzzCorpus, EveryInputLoadsOrIsRefusedWithATypedError)
{
    std::map<std::string, std::string> outcomes;
    for (const auto& entry : fs::directory_iterator(VDBCLAY_FUZZ_CORPUS))
        if (entry.path().extension() == ".vdb") outcomes[entry.path().filename().string()] = outcome(contentOf(entry.path()));
    ASSERT_GE(outcomes.size(), 21u);
    for (const auto& [name, result] : outcomes) EXPECT_EQ(result.find("untyped error"), std::string::npos) << name << ": " << result;
    for (const char* valid : {"clay.vdb", "clay_with_surface.vdb", "level_set.vdb", "translated_with_tile.vdb",
                              "vector_then_density.vdb", "root_tile.vdb"})
        EXPECT_EQ(outcomes[valid], "loaded") << valid;
    for (const char* refused : {"truncated_half.vdb", "truncated_header.vdb", "version_patched.vdb", "type_patched.vdb",
                                "second_type_patched.vdb"})
        EXPECT_NE(outcomes[refused].find("the .vdb bytes"), std::string::npos) << refused << ": " << outcomes[refused];
    // A fog volume whose class says level set has no outside at one voxel: its background is 0.
    EXPECT_NE(outcomes["class_patched.vdb"].find("the level set's background"), std::string::npos);
}

TEST(FuzzCorpus, ChunkSizesBeyondTheirNodesBufferAreRefusedBeforeOpenVDBReadsThem)
{
    // A 25 KB file whose blosc chunk announces 64 TiB, which OpenVDB allocated before reading.
    const std::string huge = outcome(contentOf(fs::path(VDBCLAY_FUZZ_CORPUS) / "crash_blosc_block_size.vdb"));
    EXPECT_NE(huge.find("is corrupt: in the grid \"density\", a blosc chunk announces 70368744177664 bytes for a node "
                        "buffer of 224 bytes"), std::string::npos) << huge;
    // A chunk stored uncompressed whose size passes its buffer's: OpenVDB 10.0 read it into the
    // buffer before comparing (a heap overflow ASan showed in the fuzz target).
    const std::string negative = outcome(contentOf(fs::path(VDBCLAY_FUZZ_CORPUS) / "crash_blosc_negative_size.vdb"));
    EXPECT_NE(negative.find("a blosc chunk announces -"), std::string::npos) << negative;
}

TEST(FuzzCorpus, ABloscChunkShorterThanItsHeaderSaysIsRefusedBeforeBloscDecodesIt)
{
    // clay.vdb with one compressed chunk's size one byte short of its 139 bytes: blosc took the
    // size from its own header and read past the chunk's heap buffer (ASan, in the fuzz target).
    const std::string message = outcome(contentOf(fs::path(VDBCLAY_FUZZ_CORPUS) / "crash_blosc_header_size.vdb"));
    EXPECT_NE(message.find("in the grid \"density\", a blosc chunk of 138 bytes has a header announcing 139 compressed "
                           "bytes"),
              std::string::npos)
        << message;
}

TEST(FuzzCorpus, ATransformOfScaleZeroIsRefusedAsDegenerate)
{
    // OpenVDB threw its ArithmeticError out of the loader (found by the fuzz target).
    const std::string message = outcome(contentOf(fs::path(VDBCLAY_FUZZ_CORPUS) / "crash_singular_transform.vdb"));
    EXPECT_NE(message.find("the grid's transform is degenerate"), std::string::npos) << message;
}

TEST(FuzzCorpus, AMetadataCountOpenVDBReadsAsUnsignedIsRefusedBeforeAnyEntry)
{
    // A 21 KB file whose file-level metadata count, 0xFA000000, the reader's walk took as negative
    // (no entries) while OpenVDB read the bytes after it as 4 billion entries: 5.9 GB resident
    // before it was refused (found by the fuzz target).
    const std::string message = outcome(contentOf(fs::path(VDBCLAY_FUZZ_CORPUS) / "crash_metadata_count.vdb"));
    EXPECT_NE(message.find("the .vdb bytes is truncated or corrupt: it announces 4194304000 metadata entries (12 bytes each "
                           "at least) where "),
              std::string::npos)
        << message;
}
