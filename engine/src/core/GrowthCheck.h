// The memory budget of working sets that grow a cell at a time (a relaxation's queue and flags, a
// search's visited set, the leaves a walk makes): no bound on them is known before the work, so
// they are charged while they grow. Every so many growth steps the owner's present bytes are
// checked against the budget; between checks a step costs a counter compare, and the overshoot
// is what those steps can add. The owner counts its trees by their nodes (nodeBytes): a walk
// over the internal nodes alone, cheap enough to repeat, though not at every step (where the
// clay spans the origin, 8 upper nodes of 32768 entries each: some 200,000 instructions for a
// relaxation's two trees, the cost of about 130 pops).
#pragma once

#include "vdbclay/core/MemoryBudget.h"

#include <openvdb/openvdb.h>

#include <cstddef>
#include <string>
#include <type_traits>
#include <utility>

namespace vdbclay::detail {

/// The bytes of a 5-4-3 tree's nodes, from its node counts: a leaf (whose values lie beside it,
/// except a bool leaf's, which are its bit mask) and the internal nodes with their tables.
template<typename TreeT>
double nodeBytes(const TreeT& tree)
{
    using Upper = typename TreeT::RootNodeType::ChildNodeType;
    using Lower = typename Upper::ChildNodeType;
    using Leaf = typename Lower::ChildNodeType;
    using Value = typename TreeT::ValueType;
    constexpr double leafBytes = sizeof(Leaf) + (std::is_same_v<Value, bool> ? 0.0 : Leaf::SIZE * sizeof(Value));
    const std::vector<openvdb::Index32> count = tree.nodeCount(); // leaves first, the root last
    return double(count[0]) * leafBytes + double(count[1]) * sizeof(Lower) + double(count[2]) * sizeof(Upper);
}

/// Bytes of an unordered set or map with `entries` entries of `entryBytes`: a node (the entry, a
/// link and the hash) per entry and a bucket pointer per bucket.
inline double hashedBytes(std::size_t entries, std::size_t buckets, std::size_t entryBytes)
{
    return double(entries) * double(entryBytes + 2 * sizeof(void*)) + double(buckets) * sizeof(void*);
}

class GrowthCheck {
public:
    /// heldBytes: what is held meanwhile (the clay, the step's snapshot); what: the operation, as
    /// the message names it; every: the growth steps between two checks.
    GrowthCheck(std::size_t heldBytes, std::string what, unsigned every)
        : mHeld(heldBytes), mWhat(std::move(what)), mEvery(every)
    {
    }

    /// One growth step; every `every` steps, throws BudgetExceeded unless the held bytes and
    /// bytesNow() fit the budget.
    template<typename BytesNow>
    void grew(BytesNow&& bytesNow)
    {
        if (++mSteps < mEvery) return;
        mSteps = 0;
        require(bytesNow());
    }

    /// Throws BudgetExceeded unless the held bytes and `bytes` fit the budget.
    void require(double bytes) const { requireMemory(mHeld, bytes, mWhat); }
    /// Whether the held bytes and `bytes` fit the budget.
    bool fits(double bytes) const { return double(mHeld) + bytes <= double(memoryBudget()); }

private:
    std::size_t mHeld;
    std::string mWhat;
    unsigned mEvery;
    unsigned mSteps = 0;
};

} // namespace vdbclay::detail
