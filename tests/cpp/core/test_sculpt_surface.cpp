// Sculpting under the surface edge: the iso-surface of a sculpted solid is the solid's surface,
// so its mesh has the solid's size for any sub-voxel placement.
#include "Fixtures.h"

#include <functional>
#include <memory>
#include <random>

using namespace vdbclay;
using namespace vdbclay::testing;
using openvdb::Coord;
using openvdb::Vec3d;

namespace {

struct Solid {
    const char* name;
    std::function<std::unique_ptr<DistanceShape>(const Vec3d&, double)> make; ///< at offset o, size r
    std::function<double(double)> volume;                                     ///< of the exact solid
};

std::vector<Solid> solids()
{
    // A box of 2r x 1.5r x r, and a capsule whose axis is 2.09r long.
    return {
        {"sphere", [](const Vec3d& o, double r) { return std::make_unique<SphereShape>(o, r); },
         [](double r) { return 4.0 / 3.0 * kPi * r * r * r; }},
        {"box",
         [](const Vec3d& o, double r) {
             return std::make_unique<BoxShape>(o - Vec3d(r, 0.75 * r, 0.5 * r), o + Vec3d(r, 0.75 * r, 0.5 * r));
         },
         [](double r) { return 2.0 * r * 1.5 * r * r; }},
        {"capsule",
         [](const Vec3d& o, double r) {
             return std::make_unique<CapsuleShape>(o - Vec3d(r, 0.3 * r, 0), o + Vec3d(r, 0.3 * r, 0), r);
         },
         [](double r) { return 4.0 / 3.0 * kPi * r * r * r + kPi * r * r * 2.0 * r * std::sqrt(1.09); }},
    };
}

/// The solid meshed from its exact distance: densities linear in the distance over a band far
/// wider than a voxel, so marching cubes' interpolation is exact along every edge of the grid, and
/// what error is left (the chords of a curved surface, the chamfer of a sharp edge) is marching
/// cubes' own: the floor of any soft edge.
double exactDistanceVolume(const DistanceShape& shape)
{
    const openvdb::BBoxd bounds = shape.worldBounds();
    const Coord lo = Coord::floor(bounds.min()) - Coord(5), hi = Coord::ceil(bounds.max()) + Coord(5);
    const Coord dims = hi - lo + Coord(1);
    std::vector<float> values(std::size_t(dims.x()) * dims.y() * dims.z());
    std::size_t i = 0;
    for (int x = lo.x(); x <= hi.x(); ++x)
        for (int y = lo.y(); y <= hi.y(); ++y)
            for (int z = lo.z(); z <= hi.z(); ++z)
                values[i++] = float(std::clamp(0.6 - 0.1 * shape.signedDistance(Vec3d(x, y, z)), 0.0, 8.0));
    return enclosedVolume(Clay::fromDense(values.data(), dims, 1.0, lo).mesh());
}

Clay surfaceClay()
{
    Clay clay;
    clay.setSculptEdge(SculptEdge::Surface);
    return clay;
}

} // namespace

TEST(SculptSurface, CurvedSolidsMeshWithin1PercentOfTheirVolumeAndBoxesAsCloseAsTheirExactDistance)
{
    // Marching cubes alone misses a sphere of radius 5 voxels by 4.5% and of radius 10 by 1.1% (its
    // chords, the floor of the exact distance), and cuts a box's edges: only from 20 voxels on is
    // that floor within 1%. The edge's offset on curved surfaces puts spheres and capsules within
    // 1% at every radius; a box, whose faces are flat, keeps its exact distance's error.
    std::mt19937 rng(11);
    std::uniform_real_distribution<double> offset(0.0, 1.0);
    for (const Solid& solid : solids())
        for (double r : {5.0, 10.0, 20.0, 40.0}) {
            const bool curved = std::string(solid.name) != "box";
            double worst = 0.0, worstFloor = 0.0, excessPerArea = 0.0;
            for (int trial = 0; trial < 3; ++trial) {
                const Vec3d o(offset(rng), offset(rng), offset(rng));
                const auto shape = solid.make(o, r);
                Clay clay = surfaceClay();
                clay.add(*shape);
                const TriangleMesh mesh = clay.mesh();
                const double exact = solid.volume(r), error = enclosedVolume(mesh) / exact - 1.0;
                const double floor = r <= 20.0 ? exactDistanceVolume(*shape) / exact - 1.0 : 0.0;
                if (!curved && r <= 20.0) EXPECT_LE(std::abs(error), std::abs(floor) + 2e-3) << solid.name << " r " << r;
                if (curved && r <= 10.0) EXPECT_LT(std::abs(error), std::abs(floor) / 4) << solid.name << " r " << r;
                if (std::abs(error) > std::abs(worst)) worst = error;
                if (std::abs(floor) > std::abs(worstFloor)) worstFloor = floor;
                excessPerArea = std::max(excessPerArea, (clay.mass() - exact) / surfaceArea(mesh));
                expectDensitiesWithin(clay.grid(), 0.0f, 1.0f);
            }
            std::cout << "[ figures  ] " << solid.name << " r " << r << ": worst mesh volume error " << 100 * worst
                      << "% (exact distance " << 100 * worstFloor << "%), mass above the volume " << excessPerArea
                      << " voxel x area\n";
            if (curved || r >= 20.0) EXPECT_LT(std::abs(worst), 0.01) << solid.name << " r " << r;
            // The mass is the volume plus the soft edge's (0.6^2 - 0.4^2) / (2 x 0.4) = 0.25 voxel
            // times the area, plus the offset, curvature and (for the box) edge terms that fade with
            // the size.
            EXPECT_GT(excessPerArea, 0.2) << solid.name << " r " << r;
            if (r >= 20.0) EXPECT_LT(excessPerArea, 0.33) << solid.name << " r " << r;
        }
}

TEST(SculptSurface, AFlatFaceHoldsTheIsoValueOnTheSurfaceAndTheMeshLiesOnIt)
{
    Clay clay = surfaceClay();
    clay.addBox(Vec3d(-6.0, -6.0, -6.0), Vec3d(3.3, 6.0, 6.0));
    EXPECT_NEAR(clay.sample({Vec3d(3.3, 0.25, -0.5)})[0], 0.6f, 1e-6f);
    const TriangleMesh mesh = clay.mesh();
    std::size_t onFace = 0;
    for (const auto& v : mesh.vertices)
        if (std::abs(v.y()) < 4.0 && std::abs(v.z()) < 4.0 && v.x() > 0.0) {
            EXPECT_NEAR(v.x(), 3.3f, 1e-5f);
            ++onFace;
        }
    EXPECT_GT(onFace, 40u);
}

TEST(SculptSurface, RemovingCarvesAHoleOfTheSolidsOwnMeshVolume)
{
    // The hole's surface is the sphere's from the other side: its volume is the sculpted sphere's
    // mesh volume, and both are 4/3 pi r^3 (marching cubes' chords alone would leave them 2.3%
    // under it at radius 7).
    const Vec3d centre(3.3, 2.6, -1.2);
    Clay sphere = surfaceClay();
    sphere.addSphere(centre, 7.0);
    Clay clay = surfaceClay();
    clay.addBox(Vec3d(-20.0), Vec3d(20.0));
    const double before = enclosedVolume(clay.mesh());
    clay.removeSphere(centre, 7.0);
    const double hole = before - enclosedVolume(clay.mesh()), solid = enclosedVolume(sphere.mesh());
    std::cout << "[ figures  ] hole of radius 7: " << hole << " against the sphere's mesh " << solid << "\n";
    expectRelativelyNear(hole, solid, 2e-3);
    expectRelativelyNear(hole, 4.0 / 3.0 * kPi * 343.0, 3e-3);
    EXPECT_FLOAT_EQ(clay.sample({Vec3d(3.3, 2.6, -1.2)})[0], 0.0f);
    expectDensitiesWithin(clay.grid(), 0.0f, 1.0f);
}

TEST(SculptSurface, RemovingTheSolidJustAddedLeavesNothingVisible)
{
    // The addition's edge and the removal's are not the same ramp (each puts the iso-surface on
    // the solid's surface from its own side), so a faint shell stays: at most 0.2, below the
    // iso value, for surface tension to gather.
    Clay clay = surfaceClay();
    clay.addSphere(Vec3d(0.4, 0.1, -0.3), 9.0);
    clay.removeSphere(Vec3d(0.4, 0.1, -0.3), 9.0);
    EXPECT_TRUE(clay.mesh().vertices.empty());
    expectDensitiesWithin(clay.grid(), 0.0f, 0.2f + 1e-6f);
}

TEST(SculptSurface, TheCentredEdgeIsTheDefaultAndTheToolsEdge)
{
    Clay centred;
    EXPECT_EQ(centred.sculptEdge(), SculptEdge::Centred);
    centred.addSphere(Vec3d(0.0), 8.0);
    expectRelativelyNear(centred.mass(), sphereRampMass(8.0), 2e-4);
    Clay surface = surfaceClay();
    surface.addSphere(Vec3d(0.0), 8.0);
    EXPECT_GT(surface.mass(), centred.mass() + 0.2 * 4.0 * kPi * 64.0);
    EXPECT_EQ(surface.copy().sculptEdge(), SculptEdge::Surface);
    EXPECT_EQ(centred.copy().sculptEdge(), SculptEdge::Centred);
}
