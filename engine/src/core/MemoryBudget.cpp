#include "vdbclay/core/MemoryBudget.h"

#include "vdbclay/core/Errors.h"

#include <atomic>
#include <cmath>
#include <sstream>

#include <unistd.h>

namespace vdbclay {

namespace {

std::size_t halfThePhysicalMemory()
{
    const long pages = ::sysconf(_SC_PHYS_PAGES), pageSize = ::sysconf(_SC_PAGESIZE);
    if (pages <= 0 || pageSize <= 0) return std::size_t(4) << 30; // unknown: 4 GiB
    return std::size_t(pages) / 2 * std::size_t(pageSize);
}

std::atomic<std::size_t>& budget()
{
    static std::atomic<std::size_t> bytes{halfThePhysicalMemory()};
    return bytes;
}

std::string gib(double bytes)
{
    std::ostringstream s;
    s.precision(3);
    s << bytes / double(std::size_t(1) << 30) << " GiB";
    return s.str();
}

} // namespace

std::size_t memoryBudget() { return budget().load(); }

void setMemoryBudget(std::size_t bytes)
{
    if (bytes == 0) throw InvalidArgument("the memory budget must be > 0 bytes, got 0");
    budget().store(bytes);
}

void requireMemory(std::size_t heldBytes, double neededBytes, const std::string& what)
{
    const double total = double(heldBytes) + neededBytes;
    const std::size_t limit = memoryBudget();
    if (!(total <= double(limit))) {
        std::ostringstream s;
        s << what << " would need about " << gib(std::isfinite(neededBytes) ? neededBytes : 1e300) << " on top of the "
          << gib(double(heldBytes)) << " held, above the memory budget of " << limit << " bytes (" << gib(double(limit))
          << "): make the operation smaller, or raise the budget (vdbclay.set_memory_budget)";
        throw BudgetExceeded(s.str());
    }
}

} // namespace vdbclay
