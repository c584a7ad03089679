// Coverage-guided fuzz target (libFuzzer, built with ASan and UBSan by scripts/fuzz.sh) for the
// .vdb loader: the bytes of a file as Clay::load reads them, which are also the bytes a Clay
// pickle's state carries (Clay.__setstate__ hands them to Clay::fromBytes). An input either loads
// or is refused with one of the engine's typed errors; anything else (a crash, a sanitizer report,
// another exception, a hang past libFuzzer's timeout, memory past its limit) is a finding. A clay
// that loads must measure, save and load again to the same density.
#include "vdbclay/core/Clay.h"
#include "vdbclay/core/Errors.h"
#include "vdbclay/core/MemoryBudget.h"

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <new>
#include <string>

// OpenVDB allocates a compressed block by the size a file gives before reading it. Outside the
// fuzzer a size of terabytes makes the allocation fail and the engine refuses the file (IoError);
// ASan's operator new[] aborts instead of throwing. So blocks above 64 MiB (none of the target's
// inputs, at most 32 KB, holds one: OpenVDB's largest node buffer is 128 KB) throw std::bad_alloc
// here, as the system's allocator does for terabytes, and the rest go through ASan's malloc,
// checked as before.
void* operator new[](std::size_t size)
{
    constexpr std::size_t kLargestBlock = std::size_t(64) << 20;
    if (size > kLargestBlock) throw std::bad_alloc();
    if (void* block = std::malloc(size)) return block;
    throw std::bad_alloc();
}
void operator delete[](void* block) noexcept { std::free(block); }
void operator delete[](void* block, std::size_t) noexcept { std::free(block); }

namespace {

[[noreturn]] void finding(const char* what)
{
    std::fprintf(stderr, "vdbclay fuzz finding: %s\n", what);
    std::abort();
}

void exercise(const vdbclay::Clay& clay)
{
    const double mass = clay.mass();
    const auto stats = clay.statistics();
    if (!(mass >= 0.0)) finding("a loaded clay has a negative or NaN mass");
    if (stats.activeVoxels != clay.activeVoxelCount()) finding("the statistics disagree with the active voxel count");
    const vdbclay::Clay again = vdbclay::Clay::fromBytes(clay.toBytes());
    if (again.activeVoxelCount() != clay.activeVoxelCount() || again.mass() != mass)
        finding("a loaded clay saved and loaded again differs");
    // Meshing reads every tile and leaf the loader let in; a small budget refuses large ones.
    try {
        (void)clay.mesh();
    } catch (const vdbclay::BudgetExceeded&) {
    }
}

void tryLoad(const std::string& bytes, const std::string& grid)
{
    try {
        exercise(vdbclay::Clay::fromBytes(bytes, grid));
    } catch (const vdbclay::IoError&) {
    } catch (const vdbclay::BudgetExceeded&) {
    }
}

} // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***)
{
    openvdb::initialize();
    // Well below libFuzzer's default memory limit (2 GB), so an input that asks for much is refused by the budget.
    vdbclay::setMemoryBudget(std::size_t(256) << 20);
    return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size)
{
    const std::string bytes(reinterpret_cast<const char*>(data), size);
    tryLoad(bytes, "");        // the default choice: "density" or the only float grid
    tryLoad(bytes, "surface"); // the level set vdbclay saves beside it, converted to density
    return 0;
}
