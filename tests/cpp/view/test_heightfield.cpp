// The heightfield of §4.2 with the znear/zfar cache of §4.3: its rows equal a brute-force scan
// of every row after edits, undo, redo and deformation steps; an update reads only the rows the
// changes cross; objects one behind the other are never joined (Figure 4); the render policy.
#include "SceneFixtures.h"

#include "vdbclay/core/Errors.h"
#include "vdbclay/view/HeightfieldView.h"
#include "vdbclay/view/RenderPolicy.h"

#include <cmath>
#include <random>
#include <set>

using namespace vdbclay;
using namespace vdbclay::testing;
using openvdb::Coord;
using openvdb::CoordBBox;
using openvdb::Vec3d;

namespace {

/// The first node and the depth of every row, found cell by cell through an accessor from the
/// row's first cell: what the view must hold, computed without any of its machinery.
struct Reference {
    std::vector<std::int32_t> first;
    std::vector<float> depth;
};

Coord along(const Coord& start, const Coord& step, int t) { return start.offsetBy(step.x() * t, step.y() * t, step.z() * t); }

Reference bruteForce(const Clay& clay, const HeightfieldView& view)
{
    Reference ref;
    const auto acc = clay.grid().getConstAccessor();
    const float iso = float(clay.iso());
    const Coord step = view.rowStep();
    const int n = view.rowLength();
    for (int py = 0; py < view.height(); ++py) {
        for (int px = 0; px < view.width(); ++px) {
            const Coord start = view.rowStart(px, py);
            int first = n;
            for (int t = 0; t < n; ++t) {
                if (acc.getValue(along(start, step, t)) >= iso) {
                    first = t;
                    break;
                }
            }
            ref.first.push_back(first);
            float depth = std::numeric_limits<float>::quiet_NaN();
            if (first < n) {
                const double v1 = acc.getValue(along(start, step, first));
                double t = first;
                if (first > 0) {
                    const double v0 = acc.getValue(along(start, step, first - 1));
                    t = first - 1 + (iso - v0) / (v1 - v0);
                }
                const int axis = step.x() != 0 ? 0 : step.y() != 0 ? 1 : 2;
                depth = float((start[axis] + step[axis] * t) * clay.voxelSize());
            }
            ref.depth.push_back(depth);
        }
    }
    return ref;
}

/// Expects the view's rows to be the brute-force scan's; returns the number of mismatches.
std::size_t expectMatchesBruteForce(const Clay& clay, const HeightfieldView& view)
{
    const Reference ref = bruteForce(clay, view);
    EXPECT_EQ(ref.first.size(), view.firstNodes().size());
    std::size_t wrong = 0;
    for (std::size_t i = 0; i < ref.first.size() && i < view.firstNodes().size(); ++i) {
        const float a = view.depth()[i], b = ref.depth[i];
        const bool same = (std::isnan(a) && std::isnan(b)) || std::abs(a - b) <= 1e-5f * std::max(1.0f, std::abs(b));
        if (view.firstNodes()[i] != ref.first[i] || !same) ++wrong;
    }
    EXPECT_EQ(wrong, 0u);
    return wrong;
}

/// Every voxel holding matter lies inside the view's domain.
void expectDomainHoldsTheClay(const Clay& clay, const HeightfieldView& view)
{
    CoordBBox bounds;
    clay.grid().tree().evalActiveVoxelBoundingBox(bounds);
    if (!bounds.empty()) EXPECT_TRUE(view.domain().isInside(bounds));
}

const ViewAxis kAllAxes[] = {ViewAxis::PositiveX, ViewAxis::NegativeX, ViewAxis::PositiveY,
                             ViewAxis::NegativeY, ViewAxis::PositiveZ, ViewAxis::NegativeZ};

} // namespace

TEST(Heightfield, ParsesAxesAndRefusesOthers)
{
    EXPECT_EQ(parseViewAxis("z"), ViewAxis::PositiveZ);
    EXPECT_EQ(parseViewAxis("+Y"), ViewAxis::PositiveY);
    EXPECT_EQ(parseViewAxis("-x"), ViewAxis::NegativeX);
    for (const char* bad : {"", "w", "zz", "*z", "+", "x-"}) EXPECT_THROW(parseViewAxis(bad), InvalidArgument) << bad;
    Clay clay = makeSphere(6.0);
    HeightfieldSettings s;
    s.margin = 0;
    EXPECT_THROW(HeightfieldView(clay, ViewAxis::PositiveZ, s), InvalidArgument);
    s = {};
    s.maxJump = std::nan("");
    EXPECT_THROW(HeightfieldView(clay, ViewAxis::PositiveZ, s), InvalidArgument);
    s = {};
    s.refine = 0;
    EXPECT_THROW(HeightfieldView(clay, ViewAxis::PositiveZ, s), InvalidArgument);
}

TEST(Heightfield, FirstUpdateEqualsBruteForceFromEverySide)
{
    Clay clay = makeSphere(9.0, 1.0, Vec3d(0.3, -0.4, 0.2));
    clay.addBox(Vec3d(-12, -3, -2), Vec3d(-4, 3, 9));
    for (ViewAxis axis : kAllAxes) {
        HeightfieldView view(clay, axis);
        const HeightfieldStats stats = view.update();
        EXPECT_TRUE(stats.fullScan);
        EXPECT_EQ(stats.rows, std::size_t(view.width()) * view.height());
        expectMatchesBruteForce(clay, view);
        expectDomainHoldsTheClay(clay, view);
        const auto hits = std::count_if(view.firstNodes().begin(), view.firstNodes().end(),
                                        [&](int f) { return f < view.rowLength(); });
        EXPECT_GT(hits, 200) << toString(axis);
    }
}

TEST(Heightfield, OrientationIsThatOfACameraOnTheAxisSide)
{
    // A bump at +x, +y on top of a slab: seen from +z it is at the right and at the top.
    Clay clay;
    clay.addBox(Vec3d(-10, -10, -2), Vec3d(10, 10, 0));
    clay.addSphere(Vec3d(6, 6, 0), 3.0);
    HeightfieldView view(clay, ViewAxis::PositiveZ);
    view.update();
    std::size_t highest = 0;
    for (std::size_t i = 0; i < view.depth().size(); ++i)
        if (view.depth()[i] > view.depth()[highest] || std::isnan(view.depth()[highest])) highest = i;
    const int px = int(highest % view.width()), py = int(highest / view.width());
    EXPECT_GT(px, view.width() / 2);
    EXPECT_LT(py, view.height() / 2);
    const Coord start = view.rowStart(px, py);
    EXPECT_NEAR(start.x(), 6, 1);
    EXPECT_NEAR(start.y(), 6, 1);
    EXPECT_EQ(view.rowStep(), Coord(0, 0, -1));
    EXPECT_NEAR(view.depth()[std::size_t(highest)], 3.0, 0.5);
}

TEST(Heightfield, RandomEditsUndoRedoKeepTheCacheExact)
{
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> pos(-14.0, 14.0), size(1.5, 6.0), strength(0.2, 1.0);
    std::uniform_int_distribution<int> kind(0, 7);
    for (ViewAxis axis : {ViewAxis::PositiveZ, ViewAxis::NegativeX, ViewAxis::PositiveY}) {
        Clay clay = makeSphere(8.0);
        HeightfieldView view(clay, axis);
        view.update();
        std::size_t incremental = 0, grown = 0;
        for (int round = 0; round < 40; ++round) {
            const Vec3d c(pos(rng), pos(rng), pos(rng));
            const double r = size(rng), s = strength(rng);
            switch (kind(rng)) {
            case 0: clay.addSphere(c, r, s); break;
            case 1: clay.removeSphere(c, r, s); break;
            case 2: clay.addBox(c - Vec3d(r), c + Vec3d(r * 0.7), s); break;
            case 3: clay.removeBox(c - Vec3d(r), c + Vec3d(r), s); break;
            case 4: clay.addCapsule(c, c + Vec3d(r, -r, r), r * 0.5, s); break;
            case 5: clay.smoothSphere(c, r, s); break;
            case 6: clay.undo(); break;
            case 7: clay.redo(); break;
            }
            // Two edits between some updates: the log holds several boxes then.
            if (round % 3 == 1) clay.addSphere(Vec3d(pos(rng), pos(rng), 0.0), 2.0);
            const HeightfieldStats stats = view.update();
            (stats.fullScan ? grown : incremental)++;
            ASSERT_EQ(expectMatchesBruteForce(clay, view), 0u) << toString(axis) << " round " << round;
            expectDomainHoldsTheClay(clay, view);
        }
        EXPECT_GT(incremental, 20u);   // most updates used the cache
        EXPECT_GT(grown + incremental, 0u);
    }
}

TEST(Heightfield, MatterBeyondTheDomainGrowsIt)
{
    Clay clay = makeSphere(5.0);
    HeightfieldView view(clay, ViewAxis::PositiveZ);
    view.update();
    const CoordBBox before = view.domain();
    clay.addSphere(Vec3d(40, 0, 30), 3.0);
    const HeightfieldStats stats = view.update();
    EXPECT_TRUE(stats.fullScan);
    EXPECT_TRUE(view.domain().isInside(before));
    expectDomainHoldsTheClay(clay, view);
    expectMatchesBruteForce(clay, view);
    // An edit that removes nothing far away does not grow it.
    const CoordBBox grown = view.domain();
    clay.removeSphere(Vec3d(-200, 0, 0), 3.0);
    EXPECT_FALSE(view.update().fullScan);
    EXPECT_EQ(view.domain(), grown);
}

TEST(Heightfield, AnUpdateReadsOnlyTheRowsTheChangesCross)
{
    Clay clay = makeSphere(20.0);
    HeightfieldView view(clay, ViewAxis::PositiveZ);
    const HeightfieldStats full = view.update();
    const std::vector<float> before = view.depth();
    // A second watcher sees the same boxes the view will read.
    auto log = clay.watchChanges();
    clay.addSphere(Vec3d(3.0, -2.0, 20.0), 2.5);
    std::set<std::pair<int, int>> footprint; // (x, y) of the columns the boxes cross
    for (const CoordBBox& b : log->boxes())
        for (int x = b.min().x(); x <= b.max().x(); ++x)
            for (int y = b.min().y(); y <= b.max().y(); ++y) footprint.emplace(x, y);
    const HeightfieldStats stats = view.update();
    EXPECT_FALSE(stats.fullScan);
    EXPECT_EQ(stats.rowsTouched, footprint.size());
    EXPECT_LT(stats.rowsTouched * 20, stats.rows);
    EXPECT_GT(stats.rowsChanged, 0u);
    EXPECT_LT(stats.cellsRead * 20, full.cellsRead);
    // Pixels whose depth changed lie in the footprint.
    std::size_t changedOutside = 0, changed = 0;
    for (int py = 0; py < view.height(); ++py)
        for (int px = 0; px < view.width(); ++px) {
            const std::size_t i = std::size_t(py) * view.width() + px;
            if (before[i] == view.depth()[i] || (std::isnan(before[i]) && std::isnan(view.depth()[i]))) continue;
            ++changed;
            const Coord s = view.rowStart(px, py);
            if (!footprint.count({s.x(), s.y()})) ++changedOutside;
        }
    EXPECT_GT(changed, 10u);
    EXPECT_EQ(changedOutside, 0u);
    expectMatchesBruteForce(clay, view);
    // Nothing changed: nothing read.
    const HeightfieldStats idle = view.update();
    EXPECT_EQ(idle.rowsTouched, 0u);
    EXPECT_EQ(idle.cellsRead, 0u);
}

TEST(Heightfield, DeformationStepsKeepTheCacheExact)
{
    // The press of the scene tests: a sphere pushed into a block of fluid clay, seen from above
    // (matter moves away from the camera under the finger and rises around it) and from a side.
    Clay clay;
    Scene scene(clay);
    setLayerParam(scene, "large_scale_displacement", "fluidity", 0.1);
    clay.addBox(Vec3d(-11.5, -11.5, -0.5), Vec3d(11.5, 11.5, 11.5));
    scene.addTool(Tool::box(Vec3d(-16, -16, -4), Vec3d(16, 16, -0.5), 1.0), Pose{}, true);
    const ToolId finger = scene.addTool(Tool::sphere(4.0, 1.0), at(1.3, -0.7, 16.25));
    HeightfieldView top(clay, ViewAxis::PositiveZ), side(clay, ViewAxis::NegativeX);
    top.update();
    side.update();
    std::size_t deeper = 0, higher = 0, moved = 0;
    for (int i = 1; i <= 14; ++i) {
        scene.moveTool(finger, at(1.3, -0.7, 16.25 - 0.25 * i));
        const std::vector<std::int32_t> before = top.firstNodes();
        const HeightfieldStats st = top.update();
        for (std::size_t r = 0; r < before.size(); ++r) {
            deeper += top.firstNodes()[r] > before[r];
            higher += top.firstNodes()[r] < before[r];
        }
        side.update();
        EXPECT_FALSE(st.fullScan);
        EXPECT_LT(st.rowsTouched, st.rows);
        moved += st.rowsChanged;
        ASSERT_EQ(expectMatchesBruteForce(clay, top), 0u) << "step " << i;
        ASSERT_EQ(expectMatchesBruteForce(clay, side), 0u) << "step " << i;
    }
    EXPECT_EQ(moved, deeper + higher);
    EXPECT_GT(deeper, 0u); // the dent: zfar fell below iso, the node moved away from the camera
    // (The rim rises by fractions of a cell in these steps: its rows keep their nodes; rows whose
    // node comes closer are the edits' test above.)
}

TEST(Heightfield, ThreadedAndSerialViewsAgree)
{
    Clay clay = makeSphere(12.0);
    clay.removeSphere(Vec3d(0, 0, 12), 5.0);
    HeightfieldSettings serial;
    serial.threaded = false;
    HeightfieldView a(clay, ViewAxis::PositiveZ), b(clay, ViewAxis::PositiveZ, serial);
    a.update();
    b.update();
    clay.addSphere(Vec3d(5, 5, 8), 4.0);
    a.update();
    b.update();
    ASSERT_EQ(a.depth().size(), b.depth().size());
    for (std::size_t i = 0; i < a.depth().size(); ++i) ASSERT_TRUE(sameBits(a.depth()[i], b.depth()[i]));
    EXPECT_EQ(a.image(), b.image());
}

TEST(Heightfield, ObjectsOneBehindTheOtherAreNeverJoined)
{
    // Figure 4: a small sphere in front of a larger one along the axis. Seen from +z the front
    // sphere's surface is above z = 7 and the back one's below.
    Clay clay = makeSphere(6.0, 1.0, Vec3d(0, 0, 16));
    clay.addSphere(Vec3d(3, 0, -8), 10.0);
    for (int refine : {1, 4}) {
        HeightfieldSettings s;
        s.refine = refine;
        HeightfieldView view(clay, ViewAxis::PositiveZ, s);
        view.update();
        const TriangleMesh mesh = view.mesh();
        std::size_t front = 0, back = 0, joined = 0;
        for (const auto& t : mesh.triangles) {
            int above = 0;
            for (int k = 0; k < 3; ++k) above += mesh.vertices[t[k]].z() > 7.0f;
            if (above == 3) ++front;
            else if (above == 0) ++back;
            else ++joined;
        }
        EXPECT_EQ(joined, 0u) << "refine " << refine;
        EXPECT_GT(front, 100u);
        EXPECT_GT(back, 100u);
    }
    // A plain heightfield (one triangle pair per quad, whatever the depths) would join them.
    HeightfieldView view(clay, ViewAxis::PositiveZ);
    view.update();
    std::size_t bridges = 0;
    for (int py = 0; py + 1 < view.height(); ++py)
        for (int px = 0; px + 1 < view.width(); ++px) {
            const float a = view.depth()[std::size_t(py) * view.width() + px];
            const float b = view.depth()[std::size_t(py) * view.width() + px + 1];
            if (!std::isnan(a) && !std::isnan(b) && (a > 7.0f) != (b > 7.0f)) ++bridges;
        }
    EXPECT_GT(bridges, 10u);
}

TEST(Heightfield, ExtraRaysRefineTheContours)
{
    // At the front sphere's silhouette the refined mesh reaches closer to the true outline:
    // more of its area lies over the front sphere's disc than without extra rays.
    Clay clay = makeSphere(6.0, 1.0, Vec3d(0, 0, 16));
    clay.addSphere(Vec3d(3, 0, -8), 10.0);
    auto frontArea = [&](int refine) {
        HeightfieldSettings s;
        s.refine = refine;
        HeightfieldView view(clay, ViewAxis::PositiveZ, s);
        view.update();
        const TriangleMesh mesh = view.mesh();
        double area = 0.0;
        for (const auto& t : mesh.triangles) {
            const Vec3d a(mesh.vertices[t[0]]), b(mesh.vertices[t[1]]), c(mesh.vertices[t[2]]);
            if (a.z() > 7.0) area += 0.5 * std::abs((b - a).cross(c - a).z()); // projected on the picture
        }
        return area;
    };
    const double coarse = frontArea(1), fine = frontArea(4);
    const double disc = kPi * 5.85 * 5.85; // the iso surface sits about 0.15 voxel inside
    EXPECT_GT(fine, coarse);
    EXPECT_LT(std::abs(fine - disc), std::abs(coarse - disc));
    EXPECT_LT(std::abs(fine - disc) / disc, 0.08);
}

TEST(Heightfield, MeshLiesOnTheSurfaceAndFacesTheCamera)
{
    const double r = 10.0;
    Clay clay = makeSphere(r);
    HeightfieldView view(clay, ViewAxis::NegativeY);
    view.update();
    const TriangleMesh mesh = view.mesh();
    ASSERT_GT(mesh.triangles.size(), 500u);
    double worst = 0.0;
    for (const auto& v : mesh.vertices) worst = std::max(worst, std::abs(Vec3d(v).length() - (r - 0.15)));
    EXPECT_LT(worst, 0.35);
    // Counter-clockwise seen from the camera at -y: normals point to -y.
    std::size_t facing = 0;
    for (const auto& t : mesh.triangles) {
        const Vec3d a(mesh.vertices[t[0]]), b(mesh.vertices[t[1]]), c(mesh.vertices[t[2]]);
        facing += (b - a).cross(c - a).y() < 0.0;
    }
    EXPECT_EQ(facing, mesh.triangles.size());
}

TEST(Heightfield, ImageShadesTheRowsThatHoldClay)
{
    Clay clay = makeSphere(10.0);
    HeightfieldView view(clay, ViewAxis::PositiveZ);
    view.update();
    const auto rgb = view.image();
    ASSERT_EQ(rgb.size(), std::size_t(view.width()) * view.height() * 3);
    std::size_t clayPixels = 0, hits = 0;
    std::set<int> greys;
    for (std::size_t i = 0; i < view.depth().size(); ++i) {
        const bool background = rgb[3 * i] == rgb[3 * i + 1] && rgb[3 * i + 1] == rgb[3 * i + 2];
        clayPixels += !background;
        hits += !std::isnan(view.depth()[i]);
        if (!background) greys.insert(rgb[3 * i]);
    }
    EXPECT_EQ(clayPixels, hits);
    EXPECT_GT(greys.size(), 20u); // shaded, not flat
}

TEST(Heightfield, EmptyClayHasNoRowsUntilMatterArrives)
{
    Clay clay;
    HeightfieldView view(clay, ViewAxis::PositiveZ);
    view.update();
    EXPECT_EQ(view.width() * view.height(), 0);
    EXPECT_TRUE(view.mesh().triangles.empty());
    clay.addSphere(Vec3d(0), 4.0);
    EXPECT_TRUE(view.update().fullScan);
    EXPECT_GT(view.width(), 8);
    expectMatchesBruteForce(clay, view);
    // A clay replaced by moving another into it: everything changed.
    clay = makeSphere(6.0, 1.0, Vec3d(20, 0, 0));
    EXPECT_TRUE(view.update().fullScan);
    expectMatchesBruteForce(clay, view);
}

// --- The policy between marching cubes and the heightfield (§4.2) -------------------------------

TEST(RenderPolicy, SwitchesOnMeasuredTimesAndTheDirtyCount)
{
    RenderPolicySettings s;
    s.frameBudgetMs = 40.0;
    RenderPolicy policy(s);
    // Nothing measured yet: marching cubes, to measure it.
    EXPECT_EQ(policy.choose(100000, true), RenderMode::MarchingCubes);
    policy.recordMarchingCubes(20.0, 10000); // 2 microseconds a cell
    policy.recordSimulation(25.0);           // 15 ms left in the frame
    policy.recordHeightfield(3.0);
    EXPECT_DOUBLE_EQ(*policy.predictedMarchingCubesMs(5000), 10.0);
    EXPECT_EQ(policy.choose(5000, true), RenderMode::MarchingCubes);  // 10 ms fits in 15
    EXPECT_EQ(policy.choose(7500, true), RenderMode::MarchingCubes);  // 15 ms, just fits
    EXPECT_EQ(policy.choose(8000, true), RenderMode::Heightfield);    // 16 ms does not
    EXPECT_EQ(policy.choose(800000, false), RenderMode::MarchingCubes); // the tool let go: catch up
    EXPECT_EQ(policy.choose(0, true), RenderMode::MarchingCubes);
    // A heightfield slower than the predicted marching cubes gains nothing.
    policy.recordHeightfield(30.0);
    EXPECT_EQ(policy.choose(10000, true), RenderMode::MarchingCubes); // 20 ms predicted < 30
    EXPECT_EQ(policy.choose(20000, true), RenderMode::Heightfield);   // 40 ms predicted > 30
    // A simulation using the whole budget leaves no time for marching cubes.
    policy.recordSimulation(50.0);
    policy.recordHeightfield(1.0);
    EXPECT_EQ(policy.choose(1000, true), RenderMode::Heightfield); // 2 ms predicted, 0 left
    EXPECT_THROW(policy.recordSimulation(std::nan("")), InvalidArgument);
    EXPECT_THROW(policy.recordMarchingCubes(-1.0, 10), InvalidArgument);
    s.frameBudgetMs = 0.0;
    EXPECT_THROW(RenderPolicy{s}, InvalidArgument);
}
