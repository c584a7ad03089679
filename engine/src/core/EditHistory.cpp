#include "vdbclay/core/EditHistory.h"

#include <algorithm>
#include <cstring>
#include <utility>

namespace vdbclay {

using LeafT = openvdb::FloatTree::LeafNodeType;

Delta Delta::capture(const openvdb::FloatTree& tree, const std::vector<Region>& regions)
{
    Delta delta;
    delta.mStates.reserve(regions.size());
    for (const Region& region : regions) {
        RegionState state;
        state.region = region;
        const LeafT* leaf = region.level == 1 ? tree.probeConstLeaf(region.origin) : nullptr;
        if (leaf) {
            state.leaf = std::make_unique<LeafT>(*leaf);
        } else {
            // No leaf: the region lies in one tile (or the background), uniform by construction.
            state.value = tree.getValue(region.origin);
            state.active = tree.isValueOn(region.origin);
        }
        delta.mStates.push_back(std::move(state));
    }
    return delta;
}

namespace {

bool sameContent(const RegionState& saved, const openvdb::FloatTree& tree)
{
    if (saved.region.level != 1) return false; // whole-tile edits are only planned where they change
    const LeafT* leaf = tree.probeConstLeaf(saved.region.origin);
    if (saved.leaf && leaf) {
        return saved.leaf->getValueMask() == leaf->getValueMask()
               && std::memcmp(saved.leaf->buffer().data(), leaf->buffer().data(), sizeof(float) * LeafT::SIZE) == 0;
    }
    if (saved.leaf || leaf) return false;
    const float value = tree.getValue(saved.region.origin);
    return std::memcmp(&value, &saved.value, sizeof(float)) == 0
           && tree.isValueOn(saved.region.origin) == saved.active;
}

} // namespace

void Delta::dropUnchanged(const openvdb::FloatTree& tree)
{
    mStates.erase(std::remove_if(mStates.begin(), mStates.end(),
                                 [&](const RegionState& s) { return sameContent(s, tree); }),
                  mStates.end());
    mStates.shrink_to_fit();
}

void Delta::restore(openvdb::FloatTree& tree) const
{
    for (const RegionState& state : mStates) {
        if (state.leaf) {
            tree.addLeaf(new LeafT(*state.leaf));
        } else {
            tree.addTile(state.region.level, state.region.origin, state.value, state.active);
        }
    }
}

std::size_t Delta::ownBytes() const
{
    std::size_t bytes = sizeof(Delta) + mStates.capacity() * sizeof(RegionState);
    for (const RegionState& state : mStates)
        if (state.leaf) bytes += state.leaf->memUsage();
    return bytes;
}

void Delta::reserveFor(const openvdb::FloatTree& tree)
{
    std::size_t swapped = sizeof(Delta) + mStates.size() * sizeof(RegionState);
    for (const RegionState& state : mStates)
        if (state.region.level == 1)
            if (const LeafT* leaf = tree.probeConstLeaf(state.region.origin)) swapped += leaf->memUsage();
    mReservedBytes = std::max(mReservedBytes, swapped);
}

std::size_t Delta::memoryBytes() const { return std::max(ownBytes(), mReservedBytes); }

EditHistory::EditHistory(std::size_t budgetBytes) : mBudget(budgetBytes) {}

void EditHistory::push(Delta before)
{
    for (const Delta& d : mRedo) mBytes -= d.memoryBytes();
    mRedo.clear();
    mBytes += before.memoryBytes();
    mUndo.push_back(std::move(before));
    enforceBudget();
}

bool EditHistory::swapNewest(std::deque<Delta>& from, std::deque<Delta>& to, openvdb::FloatTree& tree,
                             std::vector<Region>* changed, bool undoing)
{
    if (from.empty()) return false;
    Delta& saved = from.back();
    std::vector<Region> regions;
    regions.reserve(saved.states().size());
    for (const RegionState& state : saved.states()) regions.push_back(state.region);
    // The current content of the same regions is exactly what the opposite direction restores;
    // it is counted for as much as the delta it replaces, so the total does not change.
    Delta current = Delta::capture(tree, regions);
    current.mReservedBytes = saved.memoryBytes();
    current.mOnSwap = saved.mOnSwap;
    saved.restore(tree);
    mBytes = mBytes - saved.memoryBytes() + current.memoryBytes();
    std::function<void(bool)> onSwap = std::move(saved.mOnSwap);
    to.push_back(std::move(current));
    from.pop_back();
    if (changed) *changed = std::move(regions);
    if (onSwap) onSwap(undoing);
    return true;
}

bool EditHistory::undo(openvdb::FloatTree& tree, std::vector<Region>* changed)
{
    return swapNewest(mUndo, mRedo, tree, changed, true);
}

bool EditHistory::redo(openvdb::FloatTree& tree, std::vector<Region>* changed)
{
    return swapNewest(mRedo, mUndo, tree, changed, false);
}

void EditHistory::clear()
{
    mUndo.clear();
    mRedo.clear();
    mBytes = 0;
}

void EditHistory::setBudgetBytes(std::size_t bytes)
{
    mBudget = bytes;
    enforceBudget();
}

void EditHistory::enforceBudget()
{
    while (mBytes > mBudget && !mUndo.empty()) {
        mBytes -= mUndo.front().memoryBytes();
        mUndo.pop_front();
    }
    // A single edit larger than the budget cannot be undone.
    while (mBytes > mBudget && !mRedo.empty()) {
        mBytes -= mRedo.front().memoryBytes();
        mRedo.pop_front();
    }
}

} // namespace vdbclay
