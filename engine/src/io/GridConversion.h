// Grids in and out of the clay's form: a level set made density (and back), and a grid
// translated by whole voxels brought to the clay's pure-scale index space.
#pragma once

#include <openvdb/openvdb.h>

namespace vdbclay::io_detail {

/// The index offset that brings `transform` to the clay's pure scale (cell (i, j, k) centred at
/// voxelSize * (i, j, k)): a translation by a whole number of voxels. Throws InvalidArgument for
/// a transform that is not linear, rotated, sheared, scaled unevenly, or translated by a
/// fraction of a voxel, with a message that says which.
openvdb::Coord wholeVoxelOffset(const openvdb::math::Transform& transform);

/// The tree with every value moved by `offset` cells; checks the memory budget first (tiles
/// that the offset does not keep aligned become leaves).
openvdb::FloatTree::Ptr shiftedTree(const openvdb::FloatTree& tree, const openvdb::Coord& offset);

/// A level set (signed distance in world units, negative inside) as density, with the sculpting
/// tools' soft edge, a ramp one voxel wide, placed so that the clay's iso surface is the level
/// set's zero crossing: density = clamp(iso - distance / voxelSize, 0, 1). Throws
/// InvalidArgument for a background under one voxel (no outside the ramp can reach 0 in).
openvdb::FloatGrid::Ptr densityFromLevelSet(const openvdb::FloatGrid& levelSet, double iso);

/// What levelSetFromDensity allocates, estimated from the density's tree before it runs: the
/// negated copy of the tree, and per quad the surface can have (core/SurfaceQuads.h) its mesh,
/// levelSetRebuild's copy of it and the narrow band around it.
double levelSetBytes(const openvdb::FloatGrid& density, double iso);

/// The clay's iso surface as a level set (narrow band of 3 voxels each side), the grid that
/// tools expecting a signed distance read; its zero crossing is the density's iso surface.
openvdb::FloatGrid::Ptr levelSetFromDensity(const openvdb::FloatGrid& density, double iso);

} // namespace vdbclay::io_detail
