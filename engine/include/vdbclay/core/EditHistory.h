// Undo and redo as sparse deltas (paper §2.1): an edit stores the state it replaced in each
// region it touched (a copy of the leaf, or the value of the tile), so memory follows what
// changed. Undo swaps the stored states with the current ones, which makes redo the same swap.
#pragma once

#include <openvdb/openvdb.h>

#include <cstddef>
#include <deque>
#include <functional>
#include <memory>
#include <vector>

namespace vdbclay {

/// A tree level at which a region is saved: 1 is a leaf block (8^3 voxels), 2 and 3 are the
/// regions of OpenVDB's internal nodes (128^3 and 4096^3 voxels), which a uniform edit fills
/// with one tile.
struct Region {
    openvdb::Coord origin;
    openvdb::Index level = 1;
};

/// The saved content of one region: a leaf, or a uniform value and active state.
struct RegionState {
    Region region;
    std::unique_ptr<openvdb::FloatTree::LeafNodeType> leaf;
    float value = 0.0f;
    bool active = false;
};

/// The states of the regions one edit touched.
class Delta {
public:
    /// Saves the current content of `regions` of `tree`.
    static Delta capture(const openvdb::FloatTree& tree, const std::vector<Region>& regions);
    /// Forgets the leaf-block regions whose saved content equals their content in `tree`: an
    /// edit that changed nothing there has nothing to undo there.
    void dropUnchanged(const openvdb::FloatTree& tree);
    bool empty() const { return mStates.empty(); }
    /// Puts the saved content back into `tree`.
    void restore(openvdb::FloatTree& tree) const;
    /// Accounts the larger of this delta and the content it would swap out of `tree`, so that
    /// undoing and redoing never grow the history beyond what was counted when it was pushed.
    void reserveFor(const openvdb::FloatTree& tree);
    /// Memory this delta is counted for: its own, or more as reserved.
    std::size_t memoryBytes() const;
    const std::vector<RegionState>& states() const { return mStates; }
    /// Called after the delta is swapped back into a tree: with true when that undid the edit,
    /// false when it redid it. Lets an edit restore state the tree does not hold (a deformation
    /// step puts its tools back where they were).
    void setOnSwap(std::function<void(bool undone)> onSwap) { mOnSwap = std::move(onSwap); }

private:
    friend class EditHistory;
    std::size_t ownBytes() const;
    std::vector<RegionState> mStates;
    std::size_t mReservedBytes = 0;
    std::function<void(bool)> mOnSwap;
};

/// The undo and redo stacks, bounded by a memory budget: the oldest edits are forgotten first.
/// Each delta is counted for both directions when pushed, so undo and redo keep every step
/// that undoDepth() and redoDepth() promise.
class EditHistory {
public:
    explicit EditHistory(std::size_t budgetBytes = std::size_t(1) << 30);

    /// Records an edit by the state it replaced; clears the redo stack.
    void push(Delta before);
    /// Reverts the newest edit in `tree`; false when there is nothing to undo. `changed`, when
    /// given, receives the regions written.
    bool undo(openvdb::FloatTree& tree, std::vector<Region>* changed = nullptr);
    /// Reapplies the newest undone edit; false when there is nothing to redo.
    bool redo(openvdb::FloatTree& tree, std::vector<Region>* changed = nullptr);
    void clear();

    std::size_t undoDepth() const { return mUndo.size(); }
    std::size_t redoDepth() const { return mRedo.size(); }
    std::size_t memoryBytes() const { return mBytes; }
    std::size_t budgetBytes() const { return mBudget; }
    /// Sets the budget; forgets the oldest edits until the history fits.
    void setBudgetBytes(std::size_t bytes);

private:
    bool swapNewest(std::deque<Delta>& from, std::deque<Delta>& to, openvdb::FloatTree& tree,
                    std::vector<Region>* changed, bool undoing);
    void enforceBudget();

    std::deque<Delta> mUndo, mRedo;
    std::size_t mBytes = 0;
    std::size_t mBudget;
};

} // namespace vdbclay
