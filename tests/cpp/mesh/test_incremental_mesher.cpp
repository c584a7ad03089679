// Incremental meshing (paper §4.1): after any sequence of edits, undos and deformation steps,
// the incremental mesh is the full remesh's surface -- the same vertices, the same triangles,
// closed -- and a local change re-meshes only the chunks it reaches.
#include "SceneFixtures.h"

#include "vdbclay/core/Errors.h"
#include "vdbclay/mesh/IncrementalMesher.h"

#include <tbb/global_control.h>

#include <array>
#include <iostream>
#include <tuple>

namespace vdbclay::testing {
namespace {

using openvdb::Coord;
using openvdb::Vec3d;
using openvdb::Vec3s;

using Corner = std::array<float, 3>;
using Face = std::array<Corner, 3>;

Corner corner(const Vec3s& v) { return {v[0], v[1], v[2]}; }

/// The triangles as position triples, each rotated to start at its smallest corner (which
/// keeps its orientation), sorted: two meshes with equal lists have the same faces, however
/// their vertices are numbered.
std::vector<Face> faces(const TriangleMesh& mesh)
{
    std::vector<Face> out;
    out.reserve(mesh.triangles.size());
    for (const auto& t : mesh.triangles) {
        Face f{corner(mesh.vertices[t[0]]), corner(mesh.vertices[t[1]]), corner(mesh.vertices[t[2]])};
        const int first = int(std::min_element(f.begin(), f.end()) - f.begin());
        std::rotate(f.begin(), f.begin() + first, f.end());
        out.push_back(f);
    }
    std::sort(out.begin(), out.end());
    return out;
}

std::vector<Corner> sortedVertices(const TriangleMesh& mesh)
{
    std::vector<Corner> out;
    for (const auto& v : mesh.vertices) out.push_back(corner(v));
    std::sort(out.begin(), out.end());
    return out;
}

/// The largest coordinate difference between the sorted vertex lists (infinite when their
/// sizes differ).
double vertexDistance(const TriangleMesh& a, const TriangleMesh& b)
{
    const auto va = sortedVertices(a), vb = sortedVertices(b);
    if (va.size() != vb.size()) return std::numeric_limits<double>::infinity();
    double worst = 0.0;
    for (std::size_t i = 0; i < va.size(); ++i)
        for (int c = 0; c < 3; ++c) worst = std::max(worst, double(std::abs(va[i][c] - vb[i][c])));
    return worst;
}

/// The incremental mesh is the full remesh's surface.
void expectSameSurface(const TriangleMesh& incremental, const TriangleMesh& full, const std::string& where)
{
    SCOPED_TRACE(where);
    ASSERT_EQ(incremental.vertices.size(), full.vertices.size());
    ASSERT_EQ(incremental.triangles.size(), full.triangles.size());
    EXPECT_LE(vertexDistance(incremental, full), 1e-5);
    // Positions are computed from the same values by the same code: the faces match exactly,
    // which also rules out a face doubled in one and missing elsewhere.
    EXPECT_TRUE(faces(incremental) == faces(full));
    if (full.triangles.empty()) return;
    EXPECT_TRUE(isClosed(incremental));
    expectRelativelyNear(surfaceArea(incremental), surfaceArea(full), 1e-9);
    expectRelativelyNear(enclosedVolume(incremental), enclosedVolume(full), 1e-9);
}

TriangleMesh fullOf(const Clay& clay) { return extractIsoSurface(clay.grid(), clay.iso(), 0.0); }

/// One random change: an edit (add, remove, smooth of spheres, boxes, capsules), an undo or a redo.
void randomChange(Clay& clay, std::mt19937& rng, double size)
{
    const int kind = std::uniform_int_distribution<int>(0, 9)(rng);
    if (kind == 0) clay.undo();
    else if (kind == 1) clay.redo();
    else randomEdit(clay, rng, size);
}

struct RandomCase {
    unsigned seed;
    int chunkSize;
    bool pruned; ///< start from a block with a tile interior
};

class RandomSequences : public ::testing::TestWithParam<RandomCase> {};

TEST_P(RandomSequences, EveryUpdateEqualsAFullRemesh)
{
    const RandomCase c = GetParam();
    std::mt19937 rng(c.seed);
    Clay clay;
    if (c.pruned) clay.addBox(Vec3d(-20.5), Vec3d(20.5)); // 41^3 of full cells: tiles inside
    else clay.addSphere(Vec3d(0.0), 10.0);
    IncrementalMesher mesher(clay, std::nullopt, c.chunkSize);
    expectSameSurface(mesher.update(), fullOf(clay), "first update");
    if (c.pruned) EXPECT_GT(clay.statistics().tileCount, 0u);

    std::size_t remeshed = 0, kept = 0;
    for (int step = 0; step < 14; ++step) {
        const int changes = std::uniform_int_distribution<int>(1, 3)(rng);
        for (int i = 0; i < changes; ++i) randomChange(clay, rng, 24.0);
        const TriangleMesh mesh = mesher.update();
        expectSameSurface(mesh, fullOf(clay), "step " + std::to_string(step));
        EXPECT_FALSE(mesher.stats().full);
        EXPECT_EQ(mesher.stats().chunksByVolumeToMesh, 0u); // the clay keeps its void inactive at 0
        remeshed += mesher.stats().chunksRemeshed;
        kept += mesher.stats().chunksKept;
    }
    // The sequence really is incremental: pieces were kept along the way.
    EXPECT_GT(kept, 0u);
    std::cout << "[ figures  ] seed " << c.seed << " chunk " << c.chunkSize << (c.pruned ? " pruned" : "")
              << ": chunks re-meshed " << remeshed << ", kept " << kept << "\n";
}

INSTANTIATE_TEST_SUITE_P(IncrementalMesher, RandomSequences,
                         ::testing::Values(RandomCase{1, 8, false}, RandomCase{2, 8, true}, RandomCase{3, 16, false},
                                           RandomCase{4, 32, true}, RandomCase{5, 32, false},
                                           RandomCase{6, 64, true}, RandomCase{7, 128, false}));

/// Densities drawn uniformly in [0, 1]: most surface cells are ambiguous or hold several
/// vertices, and the ambiguous-face correction reads the cell beyond, across chunk borders.
class NoisyDensities : public ::testing::TestWithParam<int> {};

TEST_P(NoisyDensities, EveryUpdateEqualsAFullRemesh)
{
    const int chunkSize = GetParam();
    std::mt19937 rng(17 + chunkSize);
    std::uniform_real_distribution<float> density(0.0f, 1.0f);
    const Coord dims(40, 36, 44);
    std::vector<float> values(std::size_t(dims.x()) * dims.y() * dims.z());
    for (float& v : values) v = density(rng);
    Clay clay = Clay::fromDense(values.data(), dims, 1.0, Coord(-20, -17, -23));
    IncrementalMesher mesher(clay, std::nullopt, chunkSize);
    const TriangleMesh first = mesher.update();
    expectSameSurface(first, fullOf(clay), "noise");
    EXPECT_EQ(mesher.stats().chunksByVolumeToMesh, 0u);
    // Far more vertices than a smooth surface of that extent: the cells are full of surface.
    EXPECT_GT(first.vertices.size(), std::size_t(dims.x()) * dims.y() * dims.z() / 4);
    for (int step = 0; step < 6; ++step) {
        randomEdit(clay, rng, 20.0);
        expectSameSurface(mesher.update(), fullOf(clay), "noise, step " + std::to_string(step));
        EXPECT_FALSE(mesher.stats().full);
    }
    std::cout << "[ figures  ] noise, chunk " << chunkSize << ": " << first.vertices.size() << " vertices, "
              << first.triangles.size() << " triangles at the first update\n";
}

INSTANTIATE_TEST_SUITE_P(IncrementalMesher, NoisyDensities, ::testing::Values(8, 16, 32));

TEST(IncrementalMesher, AGridWithInactiveMatterIsRefusedBeforeAnyMeshing)
{
    // A grid given from outside may hold inactive voxels or tiles at or above the iso, which the
    // clay's own edits never write; the measures would miss them while the mesher and the
    // samplers see them, so such a grid is refused when adopted (it never reaches a mesher).
    Clay sphere = makeSphere(10.0);
    auto grid = sphere.grid().deepCopy();
    grid->getAccessor().setValueOff(Coord(9, 0, 0), 0.9f); // on the surface, switched off
    EXPECT_THROW(Clay::fromGrid(grid), InvalidArgument);
    auto tiled = sphere.grid().deepCopy();
    tiled->tree().addTile(1, Coord(32, 0, 0), 1.0f, false); // an inactive full block apart
    EXPECT_THROW(Clay::fromGrid(tiled), InvalidArgument);
}

TEST(IncrementalMesher, DeformationStepsEqualAFullRemesh)
{
    // A finger pressed into a block on a support, then pulled sideways: every step rewrites
    // the densities around the tool (and the change log gets the boxes that differ).
    Clay clay;
    clay.addBox(Vec3d(-15.5, -15.5, -0.5), Vec3d(15.5, 15.5, 15.5));
    Scene scene(clay);
    setLayerParam(scene, "large_scale_displacement", "fluidity", 0.0);
    scene.addTool(Tool::box(Vec3d(-20, -20, -4), Vec3d(20, 20, -0.5), 1.0), Pose{}, true);
    const ToolId finger = scene.addTool(Tool::sphere(4.0, 1.0), at(3, -2, 20.0));
    IncrementalMesher mesher(clay, std::nullopt, 16);
    mesher.update();
    std::mt19937 rng(11);
    for (int step = 0; step < 16; ++step) {
        const double z = 20.0 - 0.5 * (step + 1);
        scene.moveTool(finger, at(3 + 0.25 * std::max(0, step - 10), -2, std::max(z, 13.0)));
        if (step % 5 == 4) clay.smoothSphere(Vec3d(3, -2, 14), 4.0, 0.5); // an edit between steps
        expectSameSurface(mesher.update(), fullOf(clay), "step " + std::to_string(step));
    }
}

TEST(IncrementalMesher, ALocalEditReMeshesOnlyTheChunksItReaches)
{
    // A block 128 x 128 x 64 (pruned: tiles inside) in 32^3 chunks; a small dent in its top.
    Clay clay;
    clay.addBox(Vec3d(-0.5), Vec3d(127.5, 127.5, 63.5));
    IncrementalMesher mesher(clay);
    mesher.update();
    const std::size_t chunks = mesher.stats().chunks;
    EXPECT_TRUE(mesher.stats().full);
    EXPECT_GE(chunks, 32u); // the 4 x 4 x 2 chunks of the block, and those below its lower faces

    // Edits log whole 8^3 blocks: this one's blocks (72..87 in x and y) stay 2 voxels clear of the
    // chunk borders at 64 and 96, so the dent reaches the chunk of the top face and the one above.
    clay.removeSphere(Vec3d(80, 80, 66), 4.0); // a dent of about 2 voxels
    const TriangleMesh mesh = mesher.update();
    EXPECT_FALSE(mesher.stats().full);
    EXPECT_LE(mesher.stats().chunksRemeshed, 2u);
    EXPECT_GE(mesher.stats().chunksKept, chunks - 2);
    expectSameSurface(mesh, fullOf(clay), "dent");
    const std::size_t dentChunks = mesher.stats().chunksRemeshed;

    // Across a chunk corner (x = y = 64, z = 64 is the top chunk layer's border): up to 8.
    clay.removeSphere(Vec3d(64, 64, 65), 3.0);
    expectSameSurface(mesher.update(), fullOf(clay), "dent at a chunk corner");
    EXPECT_GE(mesher.stats().chunksRemeshed, 2u);
    EXPECT_LE(mesher.stats().chunksRemeshed, 8u);

    // Nothing changed: nothing re-meshed, the same mesh.
    const TriangleMesh again = mesher.update();
    EXPECT_EQ(mesher.stats().chunksRemeshed, 0u);
    expectSameSurface(again, fullOf(clay), "no change");
    std::cout << "[ figures  ] 128 x 128 x 64 block: " << chunks << " chunks with surface; a dent re-meshed "
              << dentChunks << "\n";
}

TEST(IncrementalMesher, OnlyVerticesOfEdgesInTwoChunksAreShared)
{
    // A block whose faces lie in the last cell layer of their chunks (top at z = 63.5, chunk
    // border at 64): a cell there is on the border, but its vertex is shared only when the
    // quads using it belong to two chunks, along the lines where chunks meet.
    Clay clay;
    clay.addBox(Vec3d(-0.5), Vec3d(127.5, 127.5, 63.5));
    IncrementalMesher mesher(clay);
    const TriangleMesh& mesh = mesher.update();
    const std::size_t shared = mesher.stats().sharedVertices, vertices = mesh.vertices.size();
    EXPECT_GT(shared, 0u);
    EXPECT_LT(shared * 10, vertices); // every vertex of the top face lies in a border cell layer
    clay.removeSphere(Vec3d(64, 64, 65), 3.0); // a dent across the chunk corner
    expectSameSurface(mesher.update(), fullOf(clay), "dent at the corner");
    std::cout << "[ figures  ] 128 x 128 x 64 block: " << shared << " of " << vertices << " vertices shared\n";
}

TEST(IncrementalMesher, UpdatesKeepTheMeshBuffers)
{
    // The mesh is edited in place; after the first (full) update its buffers have room for a
    // press to add triangles without moving millions of them.
    Clay clay;
    clay.addBox(Vec3d(-0.5), Vec3d(63.5, 63.5, 31.5));
    IncrementalMesher mesher(clay);
    const TriangleMesh& mesh = mesher.update();
    const void* vertices = mesh.vertices.data();
    const void* triangles = mesh.triangles.data();
    const std::size_t before = mesh.triangles.size();
    clay.addSphere(Vec3d(30, 30, 33), 4.0); // a bump on the top face
    expectSameSurface(mesher.update(), fullOf(clay), "bump");
    EXPECT_GT(mesh.triangles.size(), before);
    EXPECT_EQ(mesh.vertices.data(), vertices);
    EXPECT_EQ(mesh.triangles.data(), triangles);
    std::cout << "[ figures  ] a bump added " << mesh.triangles.size() - before << " triangles to " << before
              << " in place\n";
}

TEST(IncrementalMesher, EmptyAndEmptiedClay)
{
    Clay clay;
    IncrementalMesher mesher(clay);
    const TriangleMesh empty = mesher.update();
    EXPECT_TRUE(empty.vertices.empty());
    EXPECT_TRUE(empty.triangles.empty());
    EXPECT_EQ(mesher.stats().chunks, 0u);

    clay.addSphere(Vec3d(5, 5, 5), 9.0);
    expectSameSurface(mesher.update(), fullOf(clay), "sphere");
    EXPECT_GT(mesher.stats().chunks, 0u);

    clay.removeBox(Vec3d(-20), Vec3d(30)); // everything gone
    EXPECT_EQ(clay.activeVoxelCount(), 0u);
    const TriangleMesh emptied = mesher.update();
    EXPECT_TRUE(emptied.vertices.empty());
    EXPECT_TRUE(emptied.triangles.empty());
    EXPECT_EQ(mesher.stats().chunks, 0u);

    clay.undo(); // back again
    expectSameSurface(mesher.update(), fullOf(clay), "undo of the removal");
}

TEST(IncrementalMesher, AReplacedClayIsReMeshedWhole)
{
    Clay clay = makeSphere(8.0);
    IncrementalMesher mesher(clay);
    mesher.update();
    clay = makeSphere(6.0, 1.0, Vec3d(40, 0, 0)); // move-assigned: every cell changed
    expectSameSurface(mesher.update(), fullOf(clay), "replaced");
    EXPECT_TRUE(mesher.stats().full);
}

TEST(IncrementalMesher, FullRemeshAndAnotherIso)
{
    std::mt19937 rng(7);
    Clay clay = makeSphere(12.0);
    for (int i = 0; i < 6; ++i) randomEdit(clay, rng, 16.0);
    IncrementalMesher mesher(clay, 0.3, 16);
    mesher.update();
    for (int i = 0; i < 4; ++i) randomEdit(clay, rng, 16.0);
    const TriangleMesh incremental = mesher.update();
    const TriangleMesh full = mesher.fullRemesh();
    EXPECT_TRUE(mesher.stats().full);
    const TriangleMesh reference = extractIsoSurface(clay.grid(), 0.3, 0.0);
    expectSameSurface(incremental, reference, "iso 0.3, incremental");
    expectSameSurface(full, reference, "iso 0.3, full");
}

TEST(IncrementalMesher, ThreadedAndSerialRunsGiveTheSameMesh)
{
    auto run = [](int threads) {
        tbb::global_control limit(tbb::global_control::max_allowed_parallelism, threads);
        std::mt19937 rng(5);
        Clay clay = makeSphere(14.0);
        IncrementalMesher mesher(clay, std::nullopt, 16);
        mesher.update();
        TriangleMesh mesh;
        for (int i = 0; i < 6; ++i) {
            randomEdit(clay, rng, 20.0);
            mesh = mesher.update();
        }
        return mesh;
    };
    const TriangleMesh serial = run(1), threaded = run(2);
    ASSERT_EQ(serial.vertices.size(), threaded.vertices.size());
    ASSERT_EQ(serial.triangles.size(), threaded.triangles.size());
    EXPECT_EQ(std::memcmp(serial.vertices.data(), threaded.vertices.data(), serial.vertices.size() * sizeof(Vec3s)), 0);
    EXPECT_EQ(
        std::memcmp(serial.triangles.data(), threaded.triangles.data(), serial.triangles.size() * sizeof(openvdb::Vec3I)),
        0);
}

TEST(IncrementalMesher, BadSettingsAreRefused)
{
    Clay clay = makeSphere(5.0);
    for (int size : {0, 4, 12, 48, 512, -32}) EXPECT_THROW(IncrementalMesher(clay, std::nullopt, size), InvalidArgument);
    for (double iso : {0.0, 1.0, -0.5, std::nan("")}) EXPECT_THROW(IncrementalMesher(clay, iso), InvalidArgument);
    // A refused mesher leaves the clay as it was, and a valid one still meshes it.
    IncrementalMesher mesher(clay, std::nullopt, 8);
    expectSameSurface(mesher.update(), fullOf(clay), "after refusals");
}

} // namespace
} // namespace vdbclay::testing
