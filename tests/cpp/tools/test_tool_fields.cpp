// The unrotated placement's block sampling (ToolFields.h): lerps shared between neighbouring
// points give the same floats as sampling each point on its own.
#include "tools/ToolFields.h"

#include <gtest/gtest.h>

#include <cstdint>
#include <cstring>
#include <random>

using namespace vdbclay;
using openvdb::Vec3d;

namespace {

bool sameBits(float a, float b)
{
    std::uint32_t x, y;
    std::memcpy(&x, &a, 4);
    std::memcpy(&y, &b, 4);
    return x == y;
}

/// Random fields on a 13 x 11 x 17 lattice, zero on its faces as a tool's padding is.
detail::ToolFields randomFields(std::mt19937& rng)
{
    detail::ToolFields f;
    f.nx = 13, f.ny = 11, f.nz = 17;
    f.box = openvdb::CoordBBox(openvdb::Coord(0), openvdb::Coord(12, 10, 16));
    std::uniform_real_distribution<float> value(0.0f, 3.0f);
    f.density.assign(f.nx * f.ny * f.nz, 0.0f);
    for (std::size_t x = 1; x + 1 < f.nx; ++x)
        for (std::size_t y = 1; y + 1 < f.ny; ++y)
            for (std::size_t z = 1; z + 1 < f.nz; ++z) f.density[(x * f.ny + y) * f.nz + z] = value(rng);
    return f;
}

} // namespace

TEST(ToolFields, ABlockSampledWithSharedLerpsEqualsEachPointSampledAloneBitForBit)
{
    std::mt19937 rng(7);
    const detail::ToolFields fields = randomFields(rng);
    // Bases inside the lattice, straddling each of its faces and wholly outside; fractions of
    // a quarter (a press's steps), of the index quantum, and arbitrary.
    std::uniform_real_distribution<double> where(-12.0, 20.0), fraction(0.0, 1.0);
    std::size_t points = 0, nonZero = 0;
    for (int trial = 0; trial < 400; ++trial) {
        Vec3d base;
        for (int a = 0; a < 3; ++a) {
            const double whole = std::floor(where(rng));
            base[a] = whole + (trial % 3 == 0 ? 0.25 * double(trial % 4) : trial % 3 == 1 ? 0.0 : fraction(rng));
        }
        const detail::AxisAlignedLattice lattice(fields, base);
        for (const auto& [first, n] : {std::pair{0, kBlockDim}, std::pair{-1, kBlockDim + 2}}) {
            float block[(kBlockDim + 2) * (kBlockDim + 2) * (kBlockDim + 2)];
            lattice.fill(fields.density, first, n, block);
            std::size_t differing = 0;
            for (int x = 0; x < n; ++x)
                for (int y = 0; y < n; ++y)
                    for (int z = 0; z < n; ++z) {
                        const float alone = lattice.at(fields.density, first + x, first + y, first + z);
                        differing += !sameBits(block[(x * n + y) * n + z], alone);
                        nonZero += alone != 0.0f;
                        ++points;
                    }
            EXPECT_EQ(differing, 0u) << "base " << base << ", first " << first;
        }
    }
    // The trials must sample the field, not only the zeros around it.
    EXPECT_GT(nonZero, points / 20) << nonZero << " of " << points;
}
