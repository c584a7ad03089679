// A dense box of cells for the layers' dense references (written to be obviously right): its
// indexing, x slowest and z fastest, and the conversion of its values to a sparse grid.
#pragma once

#include <openvdb/openvdb.h>

#include <cstddef>
#include <vector>

namespace vdbclay::reference {

struct DenseBox {
    int nx, ny, nz;
    std::size_t size() const { return std::size_t(nx) * ny * nz; }
    std::size_t at(int x, int y, int z) const { return (std::size_t(x) * ny + y) * nz + z; }
    bool inside(int x, int y, int z) const { return x >= 0 && y >= 0 && z >= 0 && x < nx && y < ny && z < nz; }
    /// The (x, y, z) of a flat index.
    openvdb::Coord coords(std::size_t c) const
    {
        return openvdb::Coord(int(c / (std::size_t(ny) * nz)), int(c / nz % ny), int(c % nz));
    }
};

/// The dense values as a sparse grid over index (0, 0, 0) onwards, matter <=> active.
inline openvdb::FloatGrid::Ptr toSparse(const DenseBox& box, const std::vector<float>& values)
{
    auto grid = openvdb::FloatGrid::create(0.0f);
    auto acc = grid->getAccessor();
    for (std::size_t c = 0; c < box.size(); ++c)
        if (values[c] > 0.0f) acc.setValueOn(box.coords(c), values[c]);
    return grid;
}

} // namespace vdbclay::reference
