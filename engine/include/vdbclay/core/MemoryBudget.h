// The memory budget: how much memory the engine may hold for a clay and what one operation on it
// allocates. Operations estimate what they will allocate from their bounds before allocating
// (an edit's plan of tiles and leaf blocks, a mesh tool's band, a step's snapshot, a picture's
// frames) and throw BudgetExceeded (Python: MemoryError), naming the budget, when the clay's
// present memory plus that estimate would pass it; the clay is then left as it was. The budget is
// one setting for the process. The edit history has its own budget (Clay::setUndoBudgetBytes),
// within which it forgets the oldest edits.
#pragma once

#include <cstddef>
#include <string>

namespace vdbclay {

/// The budget in bytes: half the physical memory until set.
std::size_t memoryBudget();
/// Sets the budget (bytes > 0).
void setMemoryBudget(std::size_t bytes);
/// Throws BudgetExceeded unless `heldBytes + neededBytes` fits the budget; `what` names the
/// operation in the message ("adding this sphere").
void requireMemory(std::size_t heldBytes, double neededBytes, const std::string& what);

} // namespace vdbclay
