// The two conventions every local algorithm of the engine shares, defined once here:
// - the leaf blocks of the clay's grid (8^3 cells, OpenVDB's leaf layout), the unit in which
//   edits, layers and meshers read and write the grid;
// - the six face directions of a cell, in one order, which is also the order of the bits of a
//   direction mask (a tool's allowed outward directions, a cell's allowed moves of matter).
#pragma once

#include <openvdb/openvdb.h>

#include <array>

namespace vdbclay {

// --- Leaf blocks ----------------------------------------------------------------------------

/// Cells along an edge of a leaf block of the clay's grid (8).
constexpr int kBlockDim = int(openvdb::FloatTree::LeafNodeType::DIM);
/// Cells of a leaf block (512).
constexpr int kBlockCells = int(openvdb::FloatTree::LeafNodeType::SIZE);
/// A cell's coordinate within its block along one axis is `coordinate & kBlockMask`.
constexpr int kBlockMask = kBlockDim - 1;
static_assert((kBlockDim & kBlockMask) == 0, "leaf blocks have a power-of-two edge");

/// The origin (lowest cell) of the block holding cell c.
inline openvdb::Coord blockOrigin(const openvdb::Coord& c) { return c & ~kBlockMask; }

/// The offset of cell c in its block's buffer: OpenVDB's leaf layout, x slowest, then y, then z.
constexpr int blockOffset(int x, int y, int z)
{
    return ((x & kBlockMask) << 6) | ((y & kBlockMask) << 3) | (z & kBlockMask);
}
inline int blockOffset(const openvdb::Coord& c) { return blockOffset(c.x(), c.y(), c.z()); }
/// The cell at `offset` relative to its block's origin (blockOffset's inverse).
inline openvdb::Coord blockOffsetCoord(int offset)
{
    return openvdb::Coord(offset >> 6, (offset >> 3) & kBlockMask, offset & kBlockMask);
}
static_assert(kBlockDim == 8, "blockOffset's shifts are those of an 8^3 leaf");

// --- Face directions ------------------------------------------------------------------------

/// The six face directions of a cell. Direction d is bit d of a direction mask.
enum FaceDirection : int { kPlusX = 0, kMinusX, kPlusY, kMinusY, kPlusZ, kMinusZ };
constexpr int kFaceDirections = 6;

/// The unit step of each direction, by FaceDirection.
inline constexpr std::array<std::array<int, 3>, kFaceDirections> kFaceOffsets{
    {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}}};

/// The bit of direction d in a direction mask.
constexpr int directionBit(int direction) { return 1 << direction; }
/// Every direction's bit.
constexpr int kAllDirections = (1 << kFaceDirections) - 1;

/// The direction along `axis` (0 = x, 1 = y, 2 = z), towards + or -.
constexpr int directionAlong(int axis, bool positive) { return 2 * axis + (positive ? 0 : 1); }
/// The axis a direction runs along (0 = x, 1 = y, 2 = z).
constexpr int directionAxis(int direction) { return direction >> 1; }
/// Whether a direction points towards + along its axis.
constexpr bool isPositiveDirection(int direction) { return (direction & 1) == 0; }
/// The direction back (+x <-> -x, ...).
constexpr int oppositeDirection(int direction) { return direction ^ 1; }

static_assert(kFaceOffsets[kMinusY][1] == -1 && directionAlong(2, false) == kMinusZ, "one order for all");
static_assert(oppositeDirection(kPlusX) == kMinusX && oppositeDirection(kMinusZ) == kPlusZ, "pairs are adjacent");

/// The offset, in its leaf block, of the face neighbour along `direction` of the cell at `offset`
/// (blockOffset's layout). Returns true when the neighbour lies in the same block; false when it
/// lies in the block next to it that way, at the returned offset there.
constexpr bool faceNeighbourOffset(int offset, int direction, int& neighbour)
{
    const int shift = 6 - 3 * directionAxis(direction), along = (offset >> shift) & kBlockMask;
    const bool up = isPositiveDirection(direction);
    if (up ? along < kBlockMask : along > 0) {
        neighbour = offset + (up ? 1 : -1) * (1 << shift);
        return true;
    }
    neighbour = offset + (up ? -1 : 1) * (kBlockMask << shift);
    return false;
}

/// The unit step of direction d as a Coord.
inline openvdb::Coord faceStep(int direction)
{
    const auto& o = kFaceOffsets[direction];
    return openvdb::Coord(o[0], o[1], o[2]);
}
/// The six unit steps as Coords, by FaceDirection (for range loops over the neighbours).
inline const std::array<openvdb::Coord, kFaceDirections>& faceSteps()
{
    static const std::array<openvdb::Coord, kFaceDirections> steps = {
        faceStep(kPlusX), faceStep(kMinusX), faceStep(kPlusY), faceStep(kMinusY), faceStep(kPlusZ), faceStep(kMinusZ)};
    return steps;
}

} // namespace vdbclay
