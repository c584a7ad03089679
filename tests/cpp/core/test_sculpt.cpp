// Sculpting: adding and removing material with tool shapes, and mass-keeping smoothing.
#include "Fixtures.h"

#include <functional>

using namespace vdbclay;
using namespace vdbclay::testing;
using openvdb::Coord;
using openvdb::Vec3d;

namespace {

/// A clay sculpted with the centred edge, whose densities integrate to each solid's volume (the
/// exact integrals below); the surface edge has tests of its own (test_sculpt_surface.cpp).
Clay centredClay()
{
    Clay clay;
    clay.setSculptEdge(SculptEdge::Centred);
    return clay;
}

struct ShapeCase {
    const char* name;
    std::function<void(Clay&, double)> add, remove;
    double mass;      ///< what the soft density integrates to
    double tolerance; ///< relative
};

std::vector<ShapeCase> shapeCases()
{
    const Vec3d c(1.3, -2.1, 0.4);
    const TriangleMesh cube = makeBoxMesh(openvdb::Vec3s(-6.2f, -4.1f, -5.0f), openvdb::Vec3s(5.8f, 3.9f, 7.0f));
    return {
        {"sphere", [=](Clay& k, double s) { k.addSphere(c, 9.5, s); },
         [=](Clay& k, double s) { k.removeSphere(c, 9.5, s); }, sphereRampMass(9.5), 5e-4},
        {"box", [](Clay& k, double s) { k.addBox(Vec3d(-7.3, -3.2, 0.1), Vec3d(6.4, 8.7, 5.9), s); },
         [](Clay& k, double s) { k.removeBox(Vec3d(-7.3, -3.2, 0.1), Vec3d(6.4, 8.7, 5.9), s); },
         13.7 * 11.9 * 5.8, 1e-6},
        {"capsule", [](Clay& k, double s) { k.addCapsule(Vec3d(-8.0, 0.2, 0.0), Vec3d(7.0, 3.0, 1.0), 3.3, s); },
         [](Clay& k, double s) { k.removeCapsule(Vec3d(-8.0, 0.2, 0.0), Vec3d(7.0, 3.0, 1.0), 3.3, s); },
         capsuleRampMass(3.3, std::sqrt(15.0 * 15.0 + 2.8 * 2.8 + 1.0)), 2e-3},
        // The mesh's distance is Euclidean, so its edges are rounded outward by the soft edge.
        {"mesh", [=](Clay& k, double s) { k.addMesh(cube, s); }, [=](Clay& k, double s) { k.removeMesh(cube, s); },
         12.0 * 8.0 * 12.0, 0.02},
    };
}

} // namespace

TEST(Sculpt, EachShapeAddsItsVolume)
{
    for (const ShapeCase& shape : shapeCases()) {
        SCOPED_TRACE(shape.name);
        Clay clay = centredClay();
        shape.add(clay, 1.0);
        expectRelativelyNear(clay.mass(), shape.mass, shape.tolerance);
        expectDensitiesWithin(clay.grid(), 0.0f, 1.0f);
    }
}

TEST(Sculpt, AddThenRemoveRestoresMassAndSparsity)
{
    for (const ShapeCase& shape : shapeCases()) {
        for (double strength : {1.0, 0.37}) {
            SCOPED_TRACE(std::string(shape.name) + " strength " + std::to_string(strength));
            Clay clay = centredClay();
            shape.add(clay, strength);
            EXPECT_GT(clay.mass(), 0.9 * strength * shape.mass);
            shape.remove(clay, strength);
            EXPECT_EQ(clay.mass(), 0.0);
            EXPECT_EQ(clay.activeVoxelCount(), 0u);
            EXPECT_EQ(clay.statistics().leafCount, 0u);
        }
    }
}

TEST(Sculpt, PartialStrengthScalesTheAddedMass)
{
    Clay clay = centredClay();
    clay.addSphere(Vec3d(0.0), 8.0, 0.25);
    expectRelativelyNear(clay.mass(), 0.25 * sphereRampMass(8.0), 2e-4);
    // Four quarter strokes make one full stroke, to rounding.
    for (int i = 0; i < 3; ++i) clay.addSphere(Vec3d(0.0), 8.0, 0.25);
    expectRelativelyNear(clay.mass(), makeSphere(8.0).mass(), 1e-6);
    // More strokes saturate the density at 1: only the soft edge can still gain.
    const double beforeMore = clay.mass();
    for (int i = 0; i < 4; ++i) clay.addSphere(Vec3d(0.0), 8.0, 0.25);
    expectDensitiesWithin(clay.grid(), 0.0f, 1.0f);
    EXPECT_GE(clay.mass(), beforeMore);
    EXPECT_LT(clay.mass(), sphereVolume(8.5));
}

TEST(Sculpt, RemovingCarvesACavityOfTheToolVolume)
{
    Clay clay = centredClay();
    clay.addBox(Vec3d(-20.0), Vec3d(20.0));
    const double full = clay.mass();
    clay.removeSphere(Vec3d(3.0, 2.0, -1.0), 7.0);
    expectRelativelyNear(full - clay.mass(), sphereVolume(7.0), 0.01);
    EXPECT_FLOAT_EQ(clay.sample({Vec3d(3.0, 2.0, -1.0)})[0], 0.0f);
    expectDensitiesWithin(clay.grid(), 0.0f, 1.0f);
}

TEST(Sculpt, SoftEdgeIsAboutOneVoxelWide)
{
    // Along an axis, the cells at distances -0.75 and +0.25 of the surface are the only partial ones.
    const Clay clay = makeSphere(10.25);
    const auto v = clay.sample({Vec3d(9.0, 0, 0), Vec3d(10.0, 0, 0), Vec3d(11.0, 0, 0)});
    EXPECT_FLOAT_EQ(v[0], 1.0f);
    EXPECT_NEAR(v[1], 0.75f, 1e-6f);
    EXPECT_FLOAT_EQ(v[2], 0.0f);
}

TEST(Sculpt, LargeBoxIsBuiltFromTiles)
{
    // A box of 1024^3 voxels would take 4 GiB dense; most of it becomes internal-node tiles.
    Clay clay = centredClay();
    clay.addBox(Vec3d(0.0), Vec3d(1023.0));
    EXPECT_LT(clay.memoryBytes(), 400u << 20);
    expectRelativelyNear(clay.mass(), 1023.0 * 1023.0 * 1023.0, 1e-9);
}

namespace {

/// Sum over neighbouring pairs inside the box of the squared density difference: the
/// roughness a low-pass filter lowers.
double dirichletEnergy(const Clay& clay, const Coord& lo, const Coord& hi)
{
    const auto d = clay.toDense(lo, hi);
    const Coord n = hi - lo + Coord(1);
    auto at = [&](int x, int y, int z) { return d[(std::size_t(x) * n.y() + y) * n.z() + z]; };
    double e = 0.0;
    for (int x = 0; x + 1 < n.x(); ++x)
        for (int y = 0; y + 1 < n.y(); ++y)
            for (int z = 0; z + 1 < n.z(); ++z) {
                const double v = at(x, y, z);
                e += std::pow(at(x + 1, y, z) - v, 2) + std::pow(at(x, y + 1, z) - v, 2)
                     + std::pow(at(x, y, z + 1) - v, 2);
            }
    return e;
}

} // namespace

TEST(Sculpt, SmoothingKeepsMassAndLowersRoughness)
{
    Clay clay = centredClay();
    clay.addBox(Vec3d(-12.0, -12.0, -12.0), Vec3d(12.0, 12.0, 0.0));
    std::mt19937 rng(3);
    std::uniform_real_distribution<double> u(-10.0, 10.0);
    for (int i = 0; i < 30; ++i) clay.addSphere(Vec3d(u(rng), u(rng), 0.5), 1.5);
    for (int i = 0; i < 30; ++i) clay.removeSphere(Vec3d(u(rng), u(rng), -0.5), 1.5);
    const double mass = clay.mass();
    const Coord lo(-14), hi(14);
    const double rough = dirichletEnergy(clay, lo, hi);
    const auto outsideBefore = clay.toDense(Coord(-14, -14, -14), Coord(14, 14, -10));
    clay.smoothSphere(Vec3d(0.0, 0.0, 1.0), 9.0, 1.0);
    expectRelativelyNear(clay.mass(), mass, 1e-6);
    EXPECT_LT(dirichletEnergy(clay, lo, hi), 0.8 * rough);
    expectDensitiesWithin(clay.grid(), 0.0f, 1.0f);
    // Beyond the sphere's reach nothing moved.
    EXPECT_EQ(clay.toDense(Coord(-14, -14, -14), Coord(14, 14, -10)), outsideBefore);
}

TEST(Sculpt, SmoothingStrengthSetsHowFarMatterSpreads)
{
    auto spread = [](double strength) {
        Clay clay = centredClay();
        clay.addBox(Vec3d(-1.0), Vec3d(1.0));
        clay.smoothSphere(Vec3d(0.0), 8.0, strength);
        return clay.activeVoxelCount();
    };
    EXPECT_LT(spread(0.1), spread(1.0));
}

TEST(Sculpt, MeshOfEachShapeIsClosedOutwardAndEnclosesTheMass)
{
    for (const ShapeCase& shape : shapeCases()) {
        SCOPED_TRACE(shape.name);
        Clay clay = centredClay();
        shape.add(clay, 1.0);
        const TriangleMesh mesh = clay.mesh();
        ASSERT_TRUE(isClosed(mesh));
        const double volume = enclosedVolume(mesh), area = surfaceArea(mesh);
        EXPECT_GT(volume, 0.0);
        // The soft edge's middle (density 0.5) is where the mass is centred; the iso-0.6 surface
        // lies inside it by 0.1 voxel plus what marching cubes' linear interpolation of the
        // clamped ramp adds: the mesh encloses the mass less a shell of a fraction of a voxel.
        const double shell = (clay.mass() - volume) / area;
        std::cout << "[ figures  ] " << shape.name << ": mass " << clay.mass() << ", mesh volume " << volume
                  << ", shell " << shell << " voxel\n";
        EXPECT_GT(shell, 0.05);
        EXPECT_LT(shell, 0.35);
    }
}
