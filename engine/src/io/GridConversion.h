// Grids in and out of the clay's form: a level set made density (and back), and the clay's
// frame read from a grid's transform.
#pragma once

#include <openvdb/openvdb.h>

namespace vdbclay::io_detail {

/// The world position of index (0, 0, 0) under `transform`, which becomes the clay's origin: the
/// cells keep their indices and their world positions. Throws InvalidArgument for a transform
/// that is not linear, rotated, sheared or scaled unevenly, or translated beyond +-2^30 voxels,
/// with a message that says which.
openvdb::Vec3d gridOrigin(const openvdb::math::Transform& transform);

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
