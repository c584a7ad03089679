// The tools' room for the clay, as the layers read it: every tool's density summed (clamped to
// 1), each tool cell's allowed outward directions (the rule of overlayTools() in Tool.h: where
// tools overlap, the directions leading out of all of them; where none does, or where a moving
// tool's lead only into the supports' full cells, along the contact to its rim), and the
// supports' density on its own.
//
// Supports never move, and they can be large (a table under a wide block): their part is built
// once and kept. At each step the moving tools are written over it and taken off again after
// the layers ran, so a step costs what the moving tools cover, not what the supports do. The
// result is that of overlayTools() on the supports followed by the moving tools (its `supports`
// their count).
#pragma once

#include "vdbclay/tools/Tool.h"

#include <openvdb/openvdb.h>

#include <bitset>
#include <limits>
#include <memory>
#include <unordered_map>
#include <utility>
#include <vector>

namespace vdbclay::detail {

class ToolRoom {
public:
    ToolRoom();

    /// Rebuilds the supports' part when the set of supports (their placements) changed; true
    /// when it did.
    bool setSupports(const std::vector<const PlacedTool*>& supports);

    /// The moving tools written over the supports' part while it lives.
    class Overlay {
    public:
        Overlay(ToolRoom& room, const std::vector<const PlacedTool*>& moving);
        ~Overlay();
        Overlay(const Overlay&) = delete;
        Overlay& operator=(const Overlay&) = delete;
        /// The origins of the leaf blocks the moving tools wrote: outside them the room is the
        /// supports' part alone.
        std::vector<openvdb::Coord> blocks() const;

    private:
        /// One 8^3 block of a grid as it was before the overlay wrote to it: a copy of its leaf,
        /// or the value and state of the tile (or background) it lay in.
        template<typename GridT>
        struct SavedBlock {
            std::unique_ptr<typename GridT::TreeType::LeafNodeType> leaf;
            typename GridT::ValueType value{};
            bool on = false;
        };
        struct Saved {
            openvdb::Coord origin;
            SavedBlock<openvdb::FloatGrid> density;
            SavedBlock<openvdb::Int32Grid> state, directions;
        };
        /// Saves the block holding `cell` in the three grids, the first time it is written.
        void save(const openvdb::Coord& cell);
        static std::vector<openvdb::Coord> writeDirections(
            const ToolRoom& room,
            const std::vector<std::pair<openvdb::Coord, std::bitset<openvdb::FloatTree::LeafNodeType::SIZE>>>& touched,
            openvdb::Int32Grid::Accessor& st, openvdb::Int32Grid::Accessor& m);

        ToolRoom& mRoom;
        std::vector<Saved> mSaved;
        std::unordered_map<openvdb::Coord, std::size_t> mSavedAt;
        openvdb::Coord mLastSaved{std::numeric_limits<openvdb::Int32>::max()};
    };

    const openvdb::FloatGrid* density() const { return mDensity.get(); }
    const openvdb::Int32Grid* directions() const { return mDirections.get(); }
    /// The supports' density; nullptr when there is none.
    const openvdb::FloatGrid* supportDensity() const { return mAnySupport ? mSupport.get() : nullptr; }
    /// The summed density and the directions as a PlacedTool (sharing the room's grids).
    PlacedTool combined() const;

private:
    openvdb::FloatGrid::Ptr mDensity, mSupport;
    // Per tool cell, the directions every covering tool allows (low 6 bits) and those any of
    // them forbids (the next 6): what the directions are made from.
    openvdb::Int32Grid::Ptr mState;
    openvdb::Int32Grid::Ptr mDirections;
    std::vector<const PlacedTool*> mSupports;
    std::vector<openvdb::Coord> mSupportBlocked; // the supports' cells no direction leads out of
    openvdb::CoordBBox mSupportNear; // the supports' cells and those next to them (empty: none)
    bool mBuilt = false, mAnySupport = false;
    openvdb::Index64 mSupportLeaves = 0;
};

} // namespace vdbclay::detail
