// How many quads the clay's iso surface can have, counted from its tree before anything is
// meshed: what the memory budget's estimates of meshing and of writing a level set start from.
#pragma once

#include "core/TileWalk.h"

#include <openvdb/openvdb.h>

namespace vdbclay::detail {

/// About 128 quads per leaf block (a leaf the surface crosses about flat has 64 to 128), and one
/// per boundary cell of each tile face whose neighbour (at the face's centre) lies below iso.
inline double surfaceQuadBound(const openvdb::FloatTree& tree, double iso)
{
    constexpr double kQuadsPerLeaf = 128.0;
    double quads = double(tree.leafCount()) * kQuadsPerLeaf;
    forEachActiveTile(tree, [&](float, const openvdb::Coord& origin, int dim) {
        const openvdb::Coord centre = origin.offsetBy(dim / 2);
        for (int a = 0; a < 3; ++a)
            for (const int side : {-1, dim}) {
                openvdb::Coord outside = centre;
                outside[a] = origin[a] + side;
                if (!(double(tree.getValue(outside)) >= iso)) quads += double(dim) * double(dim);
            }
    });
    return quads;
}

} // namespace vdbclay::detail
