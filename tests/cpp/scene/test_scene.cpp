// The deformation model through the scene (paper §3 and §5): the paper's results as figures.
#include "SceneFixtures.h"

#include "vdbclay/scene/LayerRegistry.h"


#include "vdbclay/core/Errors.h"

#include <tbb/global_control.h>

using namespace vdbclay;
using namespace vdbclay::testing;
using openvdb::Coord;
using openvdb::Vec3d;

namespace {

/// A block [-16, 16) x [-16, 16) x [0, 16) resting on a static box support.
struct PressScene {
    Clay clay;
    Scene scene{clay};
    ToolId finger;
    static constexpr double kRadius = 5.0, kTop = 15.5;

    /// `pushesStop`: layer 1's pushes stop at the table (the default); false, the paper's k-rule.
    explicit PressScene(double fluidity = 1.0, double reach = std::numeric_limits<double>::infinity(),
                        bool pushesStop = true)
    {
        // figures calibrated on the centred sculpting edge (the soft edge of the tools)
        clay.setSculptEdge(SculptEdge::Centred);
        setLayerParam(scene, "large_scale_displacement", "fluidity", fluidity);
        setLayerParam(scene, "large_scale_displacement", "reach", reach);
        setLayerParam(scene, "large_scale_displacement", "pushes_stop_at_supports", pushesStop);
        clay.addBox(Vec3d(-15.5, -15.5, -0.5), Vec3d(15.5, 15.5, kTop));
        scene.addTool(Tool::box(Vec3d(-20, -20, -4), Vec3d(20, 20, -0.5), 1.0), Pose{}, true);
        finger = scene.addTool(Tool::sphere(kRadius, 1.0), at(0, 0, kTop + kRadius + 0.5));
    }
    /// Presses the finger down to `depth` below the top surface, 0.25 voxel a step.
    void pressTo(double depth)
    {
        for (double z = kTop + kRadius + 0.5 - 0.25; z >= kTop + kRadius - depth - 1e-9; z -= 0.25)
            scene.moveTool(finger, at(0, 0, z));
    }
    /// The iso surface's height over each column of the block's top.
    std::vector<double> heights() const
    {
        std::vector<double> h;
        for (int x = -15; x <= 15; ++x)
            for (int y = -15; y <= 15; ++y) h.push_back(surfaceHeight(clay, x, y, -2, 30));
        return h;
    }
};

/// How a press changed the top: its fall and rise summed over the columns (the dent's and the
/// rim's volumes), the highest rise within 4 voxels of the finger's edge, and the largest change
/// beyond 3 finger radii.
struct TopChange {
    double dent = 0.0, rim = 0.0, rimRise = -1e9, far = 0.0;
};

TopChange topChange(const std::vector<double>& before, const std::vector<double>& after)
{
    TopChange t;
    std::size_t i = 0;
    for (int x = -15; x <= 15; ++x)
        for (int y = -15; y <= 15; ++y, ++i) {
            const double change = after[i] - before[i], r = std::sqrt(double(x * x + y * y));
            if (r > PressScene::kRadius + 0.5 && r < PressScene::kRadius + 4.0) t.rimRise = std::max(t.rimRise, change);
            if (r > 3.0 * PressScene::kRadius && std::abs(x) < 15 && std::abs(y) < 15) t.far = std::max(t.far, std::abs(change));
            if (change < 0.0) t.dent -= change;
            else t.rim += change;
        }
    return t;
}

} // namespace

TEST(Scene, PressInFluidClayLeavesADentOfThePressedDepthAndARaisedRim)
{
    // Prints are made with fluid clay (§5.3): the matter the finger displaces is pushed out by
    // the mass-conservation layer alone.
    PressScene press(0.0);
    double before[31][31];
    for (int x = -15; x <= 15; ++x)
        for (int y = -15; y <= 15; ++y) before[x + 15][y + 15] = surfaceHeight(press.clay, x, y, -2, 30);
    const double mass = press.clay.mass();
    const double depth = 4.0;
    press.pressTo(depth);
    expectRelativelyNear(press.clay.mass(), mass, 1e-6);
    // The dent: the surface under the finger sits at the finger's lowest point.
    const double bottom = press.kTop - depth;
    EXPECT_NEAR(surfaceHeight(press.clay, 0, 0, -2, 30), bottom, 1.0);
    // The rim: around the finger the surface rose above where it was.
    double rimRise = -1e9, dentVolume = 0.0, rimVolume = 0.0;
    for (int x = -15; x <= 15; ++x)
        for (int y = -15; y <= 15; ++y) {
            const double change = surfaceHeight(press.clay, x, y, -2, 30) - before[x + 15][y + 15];
            const double r = std::sqrt(double(x * x + y * y));
            if (r > PressScene::kRadius + 0.5 && r < PressScene::kRadius + 4.0) rimRise = std::max(rimRise, change);
            if (change < 0.0) dentVolume -= change;
            else rimVolume += change;
        }
    std::cout << "[ figures  ] press: centre " << surfaceHeight(press.clay, 0, 0, -2, 30) << " (top " << press.kTop
              << "), rim rise " << rimRise << ", dent volume " << dentVolume << ", rim volume " << rimVolume
              << ", rim / dent " << rimVolume / dentVolume << "\n";
    EXPECT_GT(rimRise, 2.0);
    // The volumes are the fall and the rise of the iso surface, summed over the columns of the
    // block's top. The relaxation sends the excess to the closest room, the surface by the finger,
    // so the rim holds most of the dent's volume (the paper's equal shares, routeRadius 0, let
    // it random-walk through the whole block: 0.37).
    EXPECT_GT(rimVolume, 0.8 * dentVolume);
    EXPECT_LT(rimVolume, 1.05 * dentVolume);
}

TEST(Scene, PressInDryClayWithAReachDentsLocallyAndLeavesTheFarSurface)
{
    // Dry clay (fluidity 1) under the paper's k-rule moves the whole top of the block with the
    // finger; with a short reach, the press is local: a dent of the pressed depth, the surface
    // far from the finger where it was (up to the block's swelling under the 1.01 threshold,
    // 0.01 x its 16 voxels of height) and a rim by the finger.
    PressScene press(1.0, 0.6 * PressScene::kRadius, false);
    const double mass = press.clay.mass();
    const double depth = 4.0;
    press.pressTo(depth);
    expectRelativelyNear(press.clay.mass(), mass, 1e-6);
    const double centre = surfaceHeight(press.clay, 0, 0, -2, 30);
    EXPECT_NEAR(centre, press.kTop - depth, 1.0);
    double rimRise = -1e9, farChange = 0.0;
    for (int x = -15; x <= 15; ++x)
        for (int y = -15; y <= 15; ++y) {
            const double change = surfaceHeight(press.clay, x, y, -2, 30) - press.kTop;
            const double r = std::sqrt(double(x * x + y * y));
            if (r > PressScene::kRadius + 0.5 && r < PressScene::kRadius + 4.0) rimRise = std::max(rimRise, change);
            if (r > 3.0 * PressScene::kRadius && std::abs(x) < 15 && std::abs(y) < 15)
                farChange = std::max(farChange, std::abs(change));
        }
    std::cout << "[ figures  ] dry press with reach: centre " << centre << " (top " << press.kTop << "), rim rise "
              << rimRise << ", largest change beyond 3 radii " << farChange << "\n";
    EXPECT_GT(rimRise, 1.0);
    EXPECT_LT(farChange, 0.2);
    // Without the reach the same press sinks the far surface too (the paper's rule).
    PressScene global(1.0, std::numeric_limits<double>::infinity(), false);
    global.pressTo(depth);
    const double farGlobal = press.kTop - surfaceHeight(global.clay, 14, 0, -2, 30);
    std::cout << "[ figures  ] dry press, paper's rule: the surface 14 voxels away sank " << farGlobal << "\n";
    EXPECT_GT(farGlobal, 3.0 * farChange);
}

TEST(Scene, ADryPressRaisesARimHoldingMostOfTheDentWhenPushesStopAtTheTable)
{
    // The default rule: the finger's push does not carry the block's matter down towards the
    // table it rests on, so the finger's own cells are emptied outwards and rise beside it, as
    // in the fluid press. Under the paper's k-rule the whole top sinks with the finger and
    // almost nothing rises.
    PressScene press(1.0), paper(1.0, std::numeric_limits<double>::infinity(), false);
    const std::vector<double> before = press.heights();
    const double mass = press.clay.mass();
    const double depth = 4.0;
    press.pressTo(depth);
    paper.pressTo(depth);
    expectRelativelyNear(press.clay.mass(), mass, 1e-6);
    const TopChange stopped = topChange(before, press.heights()), k = topChange(before, paper.heights());
    const double centre = surfaceHeight(press.clay, 0, 0, -2, 30);
    std::cout << "[ figures  ] dry press: centre " << centre << " (top " << press.kTop << "), rim rise "
              << stopped.rimRise << ", dent " << stopped.dent << ", rim " << stopped.rim << ", rim / dent "
              << stopped.rim / stopped.dent << ", largest change beyond 3 radii " << stopped.far
              << "; the paper's rule: dent " << k.dent << ", rim / dent " << k.rim / k.dent << "\n";
    EXPECT_NEAR(centre, press.kTop - depth, 1.0);
    EXPECT_GT(stopped.rimRise, 2.0);
    EXPECT_GT(stopped.rim, 0.8 * stopped.dent);
    EXPECT_LT(stopped.rim, 1.05 * stopped.dent);
    EXPECT_LT(stopped.far, 0.2);
    EXPECT_LT(k.rim, 0.1 * k.dent);
}

namespace {

/// A slab on a table reaching to x = tableEnd, pressed by a finger straight down 9 voxels, then
/// down and along x, then down again; `freshLayerOne`: layer 1 is replaced by a new one before each step,
/// so that it keeps nothing of its stopped pushes and asks the whole clay each time. Returns,
/// step by step, the densities' hash and whether every push stopped; `askedNear` counts the
/// steps whose stops were asked of blocks near the changes, not of the whole clay.
std::vector<std::pair<std::size_t, bool>> pressWithLayerOne(bool freshLayerOne, double tableEnd, int& askedNear)
{
    Clay clay;
    clay.setSculptEdge(SculptEdge::Centred);
    clay.addBox(Vec3d(-11.5, -11.5, -0.5), Vec3d(11.5, 11.5, 9.5));
    Scene scene(clay);
    scene.addTool(Tool::box(Vec3d(-20, -20, -4), Vec3d(tableEnd, 20, -0.5), 1.0), Pose{}, true);
    const ToolId finger = scene.addTool(Tool::sphere(4.0, 1.0), at(0, 0, 14.0));
    std::vector<std::pair<std::size_t, bool>> steps;
    Vec3d p(0, 0, 14.0);
    for (int i = 0; i < 48; ++i) {
        p += i >= 36 && i < 42 ? Vec3d(0.25, 0.0, -0.25) : Vec3d(0.0, 0.0, -0.25);
        if (freshLayerOne) {
            const std::size_t at = scene.layerIndex("large_scale_displacement");
            scene.removeLayer(at);
            scene.addLayer("large_scale_displacement", at);
        }
        const StepStats stats = scene.moveTool(finger, at(p.x(), p.y(), p.z()));
        std::size_t hash = 0;
        for (auto v = clay.grid().cbeginValueOn(); v; ++v)
            hash = hash * 1000003u ^ std::hash<float>()(*v) ^ std::hash<int>()(v.getCoord().x() * 7919 + v.getCoord().z());
        steps.emplace_back(hash, stats.counter("pushes_stopped_everywhere") > 0.0);
        askedNear += stats.contact && stats.counter("stops_asked_whole") == 0.0 && stats.counter("stop_blocks_asked") > 0.0;
    }
    return steps;
}

} // namespace

TEST(Scene, WhatLayerOneKeepsOfItsStoppedPushesGivesTheStepsOfAskingTheWholeClayEachTime)
{
    // Layer 1 remembers which blocks have a push that does not stop and asks again only where
    // the clay or the tools changed. On a slab on its table (the diagonal strokes' pushes along
    // x go on, and the rim's fringe's) and on one half off its table (some pushes always go on),
    // the steps are the same bit for bit as with a layer that asks the whole clay every step.
    for (const double tableEnd : {20.0, 0.0}) {
        int keptNear = 0, freshNear = 0;
        const auto kept = pressWithLayerOne(false, tableEnd, keptNear);
        const auto fresh = pressWithLayerOne(true, tableEnd, freshNear);
        ASSERT_EQ(kept.size(), fresh.size());
        std::size_t stopped = 0, differing = 0;
        for (std::size_t i = 0; i < kept.size(); ++i) {
            differing += kept[i] != fresh[i];
            stopped += kept[i].second;
        }
        std::cout << "[ figures  ] table to x = " << tableEnd << ": " << stopped << " of " << kept.size()
                  << " steps stopped every push, " << differing << " differ; " << keptNear
                  << " asked near the changes\n";
        EXPECT_EQ(differing, 0u);
        EXPECT_EQ(freshNear, 0);
        if (tableEnd > 0.0) {
            // The first strokes straight down stop every push; deeper, the rim's fringe holds
            // pushes that go on, which the memory keeps and asks again near the changes.
            EXPECT_GE(stopped, 12u);
            EXPECT_LT(stopped, kept.size());
            EXPECT_GT(keptNear, 24);
        } else {
            // A whole clay whose pushes do not all stop is asked whole again at the next step.
            EXPECT_EQ(stopped, 0u);
            EXPECT_EQ(keptNear, 0);
        }
    }
}

TEST(Scene, NoMatterStaysInsideAToolsCore)
{
    PressScene press;
    press.pressTo(3.0);
    const auto& pose = press.scene.pose(press.finger);
    // Cells at least a voxel inside the sphere's surface are full of tool: no clay there.
    double inside = 0.0;
    const auto d = press.clay.toDense(Coord(-6, -6, 6), Coord(6, 6, 24));
    for (int x = -6; x <= 6; ++x)
        for (int y = -6; y <= 6; ++y)
            for (int z = 6; z <= 24; ++z) {
                const Vec3d p(x, y, z);
                if ((p - pose.translation).length() < PressScene::kRadius - 1.0)
                    inside += d[((std::size_t(x + 6) * 13) + (y + 6)) * 19 + (z - 6)];
            }
    EXPECT_LT(inside, 0.05);
}

TEST(Scene, BendMovesTheFreeEndAndKeepsTheHeldEndAndTheLength)
{
    // A bar along x, its first 8 voxels held; a finger pushes the free end sideways (+y).
    Clay clay;
    clay.addBox(Vec3d(-0.5, -3.5, -3.5), Vec3d(47.5, 2.5, 2.5));
    Scene scene(clay);
    scene.fixBox(Vec3d(-1.0, -4.0, -4.0), Vec3d(7.5, 3.0, 3.0));
    const ToolId finger = scene.addTool(Tool::sphere(3.0, 1.0), at(44.0, -7.0, -0.5));
    const Vec3d heldBefore = centroid(clay, Coord(-2, -20, -8), Coord(7, 20, 8));
    const Vec3d freeBefore = centroid(clay, Coord(40, -20, -8), Coord(50, 20, 8));
    expectMassKeptOver(clay, 48, 1e-6, [&](int i) { scene.moveTool(finger, at(44.0, -7.0 + 0.25 * (i + 1), -0.5)); });
    const Vec3d heldAfter = centroid(clay, Coord(-2, -20, -8), Coord(7, 20, 8));
    const Vec3d freeAfter = centroid(clay, Coord(36, -20, -8), Coord(56, 30, 8));
    std::cout << "[ figures  ] bend: free end y " << freeBefore.y() << " -> " << freeAfter.y() << ", held end y "
              << heldBefore.y() << " -> " << heldAfter.y() << "\n";
    EXPECT_GT(freeAfter.y() - freeBefore.y(), 4.0);   // the free end followed the finger
    EXPECT_LT(std::abs(heldAfter.y() - heldBefore.y()), 0.25); // the held end stayed
    EXPECT_EQ(countComponents(clay.grid(), clay.iso()), 1u); // one piece
    // Centreline: the mean y and z of each x slab, joined; its length against the bar's 48.
    double length = 0.0;
    Vec3d previous = centroid(clay, Coord(0, -20, -8), Coord(0, 30, 8));
    for (int x = 4; x <= 44; x += 4) {
        const Vec3d c = centroid(clay, Coord(x, -20, -8), Coord(x, 30, 8));
        length += (c - previous).length();
        previous = c;
    }
    EXPECT_NEAR(length, 44.0, 4.4);
}

TEST(Scene, HoleThroughAThinPlateChangesItsTopology)
{
    // A plate with its four corners fixed; a rod with a round tip pushed through it, in clay
    // of fluidity 0.1 (drier clay stretches the plate into a cone that tears in many places).
    Clay clay;
    clay.addBox(Vec3d(-16.5, -16.5, -1.5), Vec3d(16.5, 16.5, 1.5));
    Scene scene(clay);
    {
        setLayerParam(scene, "large_scale_displacement", "fluidity", 0.1);
    }
    for (double sx : {-1.0, 1.0})
        for (double sy : {-1.0, 1.0})
            scene.fixBox(Vec3d(sx > 0 ? 12.0 : -17.0, sy > 0 ? 12.0 : -17.0, -2.0),
                         Vec3d(sx > 0 ? 17.0 : -12.0, sy > 0 ? 17.0 : -12.0, 2.0));
    EXPECT_EQ(eulerCharacteristic(largestPiece(clay.mesh())), 2);
    const ToolId rod = scene.addTool(Tool::capsule(Vec3d(0, 0, 3.5), Vec3d(0, 0, 20), 3.5, 1.0), at(0, 0, 2.0));
    expectMassKeptOver(clay, 60, 1e-6, [&](int i) { scene.moveTool(rod, at(0, 0, 2.0 - 0.25 * (i + 1))); });
    const TriangleMesh mesh = clay.mesh();
    const TriangleMesh plate = largestPiece(mesh);
    std::cout << "[ figures  ] hole: plate Euler characteristic " << eulerCharacteristic(plate) << ", pieces "
              << countComponents(clay.grid(), clay.iso()) << "\n";
    EXPECT_TRUE(isClosed(mesh));
    EXPECT_EQ(eulerCharacteristic(plate), 0); // a torus: the plate has a hole
    // Nothing inside the rod's core (the rod's tip is now at z = -11.5).
    const auto core = clay.sample({Vec3d(0, 0, 0), Vec3d(1.5, 0, 0), Vec3d(0, -1.5, 1), Vec3d(0, 0, -6)});
    for (float v : core) EXPECT_LT(v, 0.05f);
}

namespace {

struct StretchFigures {
    std::size_t pieces = 0, splits = 0;
    double leftBefore = 0, rightBefore = 0, leftCentre = 0, rightCentre = 0;
    int cut = 0; ///< slabs of constant x between the blocks that hold no matter at all
};

/// Two blocks joined by a thin neck. Each is pulled by a hand of two fingers hooked behind it,
/// on either side of the neck, pushing its inner face outwards; the left hand moves by
/// leftSpeed voxels a step, the right by rightSpeed. handIsOneTool: each hand is one tool (its
/// two fingers made into one field); otherwise each finger is a tool of its own (four tools).
StretchFigures stretchDumbbell(bool handIsOneTool, int steps, double leftSpeed = 0.125, double rightSpeed = 0.375,
                               bool sharpenSplat = true)
{
    Clay clay;
    // figures calibrated on the centred sculpting edge (the soft edge of the tools)
    clay.setSculptEdge(SculptEdge::Centred);
    clay.addBox(Vec3d(-20.5, -3.5, -3.5), Vec3d(-6.5, 3.5, 3.5));
    clay.addBox(Vec3d(6.5, -3.5, -3.5), Vec3d(20.5, 3.5, 3.5));
    clay.addBox(Vec3d(-7.0, -1.5, -1.5), Vec3d(7.0, 1.5, 1.5));
    Scene scene(clay);
    setLayerParam(scene, "large_scale_displacement", "sharpen_splat", sharpenSplat);
    const Tool finger = Tool::box(Vec3d(-1, -1.5, -4), Vec3d(1, 1.5, 4), 1.0);
    Clay fingers;
    fingers.addBox(Vec3d(-1, -5, -4), Vec3d(1, -2, 4));
    fingers.addBox(Vec3d(-1, 2, -4), Vec3d(1, 5, 4));
    const Tool hand = Tool::fromDensity(fingers.grid());
    const double start = 5.2; // a finger spans x in [4.2, 6.2], beside the neck, at the block's face
    // The tools and the y at which each is placed.
    std::vector<std::pair<ToolId, double>> tools;
    for (double side : {-1.0, 1.0}) {
        if (handIsOneTool) tools.push_back({scene.addTool(hand, at(side * start, 0, 0)), 0.0});
        else
            for (double y : {-3.5, 3.5}) tools.push_back({scene.addTool(finger, at(side * start, y, 0)), y});
    }
    EXPECT_EQ(countComponents(clay.grid(), clay.iso()), 1u);
    StretchFigures f;
    f.leftBefore = centroid(clay, Coord(-60, -10, -10), Coord(-4, 10, 10)).x();
    f.rightBefore = centroid(clay, Coord(4, -10, -10), Coord(70, 10, 10)).x();
    expectMassKeptOver(clay, steps, 1e-6, [&](int i) {
        std::vector<std::pair<ToolId, Pose>> moves;
        for (std::size_t t = 0; t < tools.size(); ++t) {
            const bool isLeft = t < tools.size() / 2;
            const double x = isLeft ? -start - leftSpeed * (i + 1) : start + rightSpeed * (i + 1);
            moves.push_back({tools[t].first, at(x, tools[t].second, 0)});
        }
        f.splits += scene.moveTools(moves).splits;
    });
    f.pieces = countComponents(clay.grid(), clay.iso());
    f.leftCentre = centroid(clay, Coord(-60, -10, -10), Coord(-4, 10, 10)).x();
    f.rightCentre = centroid(clay, Coord(4, -10, -10), Coord(70, 10, 10)).x();
    for (int x = int(f.leftCentre); x <= int(f.rightCentre); ++x)
        f.cut += vdbclay::testing::densitySumWhere(clay.grid(), [&](const Coord& c) { return c.x() == x; }) == 0.0;
    std::cout << "[ figures  ] stretch (" << tools.size() << " tools, " << steps << " steps): pieces " << f.pieces
              << ", splits " << f.splits << ", centroids " << f.leftCentre << " / " << f.rightCentre << " (from "
              << f.leftBefore << " / " << f.rightBefore << "), empty slabs between them " << f.cut << "\n";
    return f;
}

/// Two pieces, each block moved by at least `leftMoved` and `rightMoved` with its hand, and the
/// neck cut clean.
void expectTornIntoTwoPieces(const StretchFigures& f, double leftMoved = 2.0, double rightMoved = 12.0)
{
    EXPECT_EQ(f.pieces, 2u);
    EXPECT_GE(f.splits, 1u);
    EXPECT_LT(f.leftCentre, f.leftBefore - leftMoved);
    EXPECT_GT(f.rightCentre, f.rightBefore + rightMoved);
    EXPECT_GE(f.cut, 3);
}

} // namespace

TEST(Scene, StretchingABarApartWithTwoToolsTearsItAtItsWeakNeckIntoTwoPieces)
{
    // Between the hands the k-rule strains only the neck (a block lies behind its own hand: it
    // moves with it), so the neck thins and tears, and the blocks end as two compact pieces.
    expectTornIntoTwoPieces(stretchDumbbell(true, 60));
}

TEST(Scene, AMirrorSymmetricPullTearsTheNeckOnceWithNoBeadBetweenThePieces)
{
    // The flow stands still at the neck's centre. The point splat kept that cell full while its
    // neighbours thinned, and it stayed as a bead between two tears; the cell splat stretches it.
    const StretchFigures f = stretchDumbbell(true, 60, 0.25, 0.25);
    expectTornIntoTwoPieces(f, 8.0, 8.0);
    EXPECT_NEAR(f.leftCentre, -f.rightCentre, 0.01); // mirror images
}

TEST(Scene, HandsOfTwoFingerToolsEachTearTheNeckToo)
{
    // Four tools: the many-tool weights share each cell's motion among the fingers (a cell at
    // one hand moves by 5/6 of it), the neck stretches a little more evenly and thins to below
    // the surface-tension threshold a few steps later than with two tools. Under the paper's
    // splat it tears once; the sharpened splat keeps the long thread denser, and it breaks in two
    // places (a third piece between the blocks, docs/design.md), the blocks apart all the same.
    expectTornIntoTwoPieces(stretchDumbbell(false, 72, 0.125, 0.375, false));
    const StretchFigures sharpened = stretchDumbbell(false, 72);
    EXPECT_GE(sharpened.pieces, 2u);
    EXPECT_LE(sharpened.pieces, 3u);
    EXPECT_GE(sharpened.cut, 1);
    EXPECT_LT(sharpened.leftCentre, sharpened.leftBefore - 2.0);
    EXPECT_GT(sharpened.rightCentre, sharpened.rightBefore + 12.0);
}

TEST(Scene, SqueezeBetweenClosingToolsTerminatesAndKeepsTheMass)
{
    Clay clay;
    clay.addBox(Vec3d(-6.5), Vec3d(6.5));
    Scene scene(clay);
    const ToolId below = scene.addTool(Tool::box(Vec3d(-12, -12, -3), Vec3d(12, 12, 0), 1.0), at(0, 0, -7.0));
    const ToolId above = scene.addTool(Tool::box(Vec3d(-12, -12, 0), Vec3d(12, 12, 3), 1.0), at(0, 0, 7.0));
    expectMassKeptOver(clay, 28, 1e-6, [&](int i) {
        const double s = 0.25 * (i + 1);
        scene.moveTools({{below, at(0, 0, -7.0 + s)}, {above, at(0, 0, 7.0 - s)}});
    });
    // The clay was squeezed out sideways: it spread beyond its initial half-width of 6.5.
    const auto b = clay.worldBounds();
    ASSERT_TRUE(b.has_value());
    EXPECT_GT(b->max().x(), 8.0);
}

TEST(Scene, AFastToolIsSubSteppedAndDoesNotPassThroughTheClay)
{
    Clay clay;
    // figures calibrated on the centred sculpting edge (the soft edge of the tools)
    clay.setSculptEdge(SculptEdge::Centred);
    clay.addBox(Vec3d(-10.5, -10.5, -1.5), Vec3d(10.5, 10.5, 1.5));
    Scene scene(clay);
    scene.addTool(Tool::box(Vec3d(-12, -12, -2), Vec3d(12, 12, 0), 1.0), at(0, 0, -12.0), true);
    const ToolId finger = scene.addTool(Tool::sphere(3.0, 1.0), at(0, 0, 5.0));
    const StepStats stats = scene.moveTool(finger, at(0, 0, -5.0)); // 10 voxels in one call
    EXPECT_GE(stats.substeps, 20u);
    EXPECT_TRUE(stats.contact);
    // The clay under the finger was pushed down with it, not left above it (the plate, which
    // nothing holds, goes down whole).
    const double above = centroid(clay, Coord(-2, -2, -14), Coord(2, 2, 4)).z();
    EXPECT_LT(clay.sample({Vec3d(0, 0, 0)})[0], 0.05f);
    EXPECT_LT(above, 0.0);
    expectRelativelyNear(clay.mass(), 21.0 * 21.0 * 3.0, 1e-6);
}

TEST(Scene, TheSameSceneGivesBitIdenticalGridsWithOneOrTwoThreads)
{
    auto run = [] {
        PressScene press;
        press.pressTo(2.0);
        return press.clay.copy();
    };
    const Clay twice = run();
    const Clay again = run();
    expectSameDensity(twice.grid(), again.grid());
    tbb::global_control serial(tbb::global_control::max_allowed_parallelism, 1);
    const Clay single = run();
    expectSameDensity(twice.grid(), single.grid());
}

TEST(Scene, WithoutSupportThePieceMovesRigidlyWithTheTool)
{
    Clay clay;
    clay.addSphere(Vec3d(0.0), 5.0);
    Scene scene(clay);
    const ToolId hook = scene.addTool(Tool::sphere(2.0, 1.0), at(0, 0, 0)); // inside the piece
    const Vec3d before = centroid(clay, Coord(-10), Coord(10));
    for (int i = 1; i <= 8; ++i) scene.moveTool(hook, at(0.25 * i, 0, 0));
    const Vec3d after = centroid(clay, Coord(-10), Coord(12));
    EXPECT_NEAR(after.x() - before.x(), 2.0, 0.2);
    EXPECT_NEAR(after.y() - before.y(), 0.0, 0.05);
}

TEST(Scene, FluidClayTransmitsLessOfTheToolsMotion)
{
    auto push = [](double fluidity) {
        Clay clay;
        clay.addBox(Vec3d(-8.5, -8.5, -0.5), Vec3d(8.5, 8.5, 8.5));
        Scene scene(clay);
        setLayerParam(scene, "large_scale_displacement", "fluidity", fluidity);
        // The paper's k-rule: by default a push towards the fixed bottom stops at any fluidity.
        setLayerParam(scene, "large_scale_displacement", "pushes_stop_at_supports", false);
        scene.fixBox(Vec3d(-9, -9, -1), Vec3d(9, 9, 0.5));
        const ToolId finger = scene.addTool(Tool::sphere(3.0, 1.0), at(0, 0, 12.0));
        const double top = surfaceHeight(clay, 7, 0, -2, 20);
        for (int i = 1; i <= 16; ++i) scene.moveTool(finger, at(0, 0, 12.0 - 0.25 * i));
        // Dry clay carries the finger's motion into the block (the k-rule sinks its whole top
        // towards the fixed bottom); fluid clay only makes way, so the top 7 voxels from the
        // finger does not sink.
        return surfaceHeight(clay, 7, 0, -2, 20) - top;
    };
    const double dry = push(1.0), fluid = push(0.0);
    std::cout << "[ figures  ] the top 7 voxels from the finger moved: dry " << dry << ", fluid " << fluid << "\n";
    EXPECT_LT(dry, -0.5);
    EXPECT_GT(fluid, -0.1);
}

TEST(Scene, BadInputIsRefusedAndLeavesTheSceneUnchanged)
{
    PressScene press;
    press.pressTo(1.0);
    const auto before = press.clay.grid().deepCopy();
    const Pose pose = press.scene.pose(press.finger);
    Pose nan = at(std::numeric_limits<double>::quiet_NaN(), 0, 0);
    Pose skew = pose;
    skew.rotation(0, 1) = 0.5;
    EXPECT_THROW(press.scene.moveTool(press.finger, nan), InvalidArgument);
    EXPECT_THROW(press.scene.moveTool(press.finger, skew), InvalidArgument);
    EXPECT_THROW(press.scene.moveTool(42, at(0, 0, 0)), InvalidArgument);
    EXPECT_THROW(press.scene.moveTool(0, at(0, 0, 0)), InvalidArgument); // the support is static
    EXPECT_THROW(press.scene.moveTools({{press.finger, pose}, {press.finger, at(0, 0, 5)}}), InvalidArgument);
    EXPECT_THROW(press.scene.fixBox(Vec3d(1.0), Vec3d(0.0)), InvalidArgument);
    EXPECT_THROW(press.scene.addTool(Tool::sphere(2.0, 0.5)), InvalidArgument); // another voxel size
    EXPECT_THROW(press.scene.layerIndex("no such layer"), InvalidArgument);
    Layer& mass = press.scene.layer(press.scene.layerIndex("mass_conservation"));
    EXPECT_THROW(mass.setParam("excess_threshold", -1.0), InvalidArgument);
    EXPECT_EQ(std::get<double>(mass.param("excess_threshold")), defaultParam<double>("mass_conservation", "excess_threshold"));
    Layer& large = press.scene.layer(press.scene.layerIndex("large_scale_displacement"));
    EXPECT_THROW(large.setParam("fluidity", 1.5), InvalidArgument);
    EXPECT_EQ(std::get<double>(large.param("fluidity")), 1.0);
    expectSameDensity(press.clay.grid(), *before);
    EXPECT_EQ(press.scene.pose(press.finger).translation, pose.translation);
}

namespace {

/// A layer that counts its calls and fails on demand: the plug-in interface at work.
class CountingLayer final : public Layer {
public:
    int calls = 0;
    bool fail = false;
    std::string name() const override { return "counting"; }
    void apply(LayerContext& context) override
    {
        ++calls;
        // Damage the clay first, so that a rollback is needed.
        context.density.tree().setValueOn(Coord(100, 100, 100), 1.0f);
        if (fail) throw Error("this layer was asked to fail");
        context.density.tree().setValueOff(Coord(100, 100, 100), 0.0f);
    }
};

/// A layer that changes a cell it does not report, as a user's layer may.
class SilentLayer final : public Layer {
public:
    std::string name() const override { return "silent"; }
    void apply(LayerContext& context) override { context.density.tree().setValueOn(Coord(40, 40, 40), 0.5f); }
};

/// A layer that compares, at every step, the tools' room the scene gives the layers with
/// overlayTools() made afresh from the tools' placements.
class RoomCheckLayer final : public Layer {
public:
    std::function<std::vector<PlacedTool>()> placements;
    std::size_t steps = 0, differing = 0, cells = 0, overlapping = 0;
    std::string name() const override { return "room_check"; }
    void apply(LayerContext& context) override
    {
        const std::vector<PlacedTool> placed = placements();
        std::vector<const PlacedTool*> tools;
        for (const PlacedTool& p : placed) tools.push_back(&p);
        const PlacedTool expected = overlayTools(tools, 1); // the table, then the finger
        ++steps;
        auto density = context.toolDensity->getConstAccessor();
        auto directions = context.toolDirections->getConstAccessor();
        auto expectedDirections = expected.directions->getConstAccessor();
        auto first = placed.front().density->getConstAccessor();
        for (auto it = expected.density->cbeginValueOn(); it; ++it) {
            ++cells;
            const Coord c = it.getCoord();
            if (!density.isValueOn(c) || !sameBits(density.getValue(c), *it)
                || directions.getValue(c) != expectedDirections.getValue(c))
                ++differing;
        }
        for (auto it = placed.back().density->cbeginValueOn(); it; ++it) overlapping += first.getValue(it.getCoord()) > 0.0f;
        differing += context.toolDensity->activeVoxelCount() != expected.density->activeVoxelCount();
    }
};

} // namespace

TEST(Scene, TheToolsRoomIsTheOverlayOfTheSupportsAndTheMovingToolsAtEveryStep)
{
    // A finger pressed through a thin slab down into its table and drawn back a little: the room
    // is written over the table each step and taken off after; at every step it must equal the
    // overlay made afresh (what the finger left must be the table's again).
    Clay clay;
    clay.addBox(Vec3d(-11.5, -11.5, 0.5), Vec3d(11.5, 11.5, 4.5));
    Scene scene(clay);
    scene.setCountComponents(false);
    const Tool table = Tool::box(Vec3d(-16, -16, -4), Vec3d(16, 16, 0.5), 1.0);
    const Tool finger = Tool::sphere(4.0, 1.0);
    scene.addTool(table, Pose{}, true);
    Pose pose;
    pose.translation = Vec3d(0.3, -0.2, 9.0);
    const ToolId id = scene.addTool(finger, pose);
    auto layer = std::make_unique<RoomCheckLayer>();
    RoomCheckLayer* check = layer.get();
    check->placements = [&] { return std::vector<PlacedTool>{table.place(Pose{}), finger.place(pose)}; };
    scene.addLayer(std::move(layer), 0);
    for (int i = 0; i < 26; ++i) { // down into the table, then back up a little
        pose.translation[2] += i < 18 ? -0.45 : 0.3;
        scene.moveTool(id, pose);
    }
    EXPECT_EQ(check->steps, 26u);
    EXPECT_GT(check->cells, 26u * 1000u);
    EXPECT_GT(check->overlapping, 100u); // the finger reached into the table: their directions meet
    EXPECT_EQ(check->differing, 0u);
}

TEST(Scene, AStepWithALayerThatDoesNotReportItsChangesStillUndoesExactly)
{
    PressScene press(0.5);
    press.pressTo(0.5);
    const Clay before = press.clay.copy();
    press.scene.addLayer(std::make_unique<SilentLayer>());
    press.scene.moveTool(press.finger, at(0, 0, press.scene.pose(press.finger).translation.z() - 0.25));
    ASSERT_EQ(press.clay.grid().tree().getValue(Coord(40, 40, 40)), 0.5f);
    ASSERT_TRUE(press.scene.undo());
    expectSameDensity(press.clay.grid(), before.grid());
}

TEST(Scene, LayersCanBeAddedReorderedDisabledAndAFailedStepRollsBack)
{
    PressScene press;
    auto layer = std::make_unique<CountingLayer>();
    CountingLayer* counting = layer.get();
    press.scene.addLayer(std::move(layer), 0);
    std::vector<std::string> names = builtinLayerNames();
    names.insert(names.begin(), "counting");
    EXPECT_EQ(press.scene.layerNames(), names);
    press.scene.step();
    EXPECT_EQ(counting->calls, 1);
    const std::size_t last = press.scene.layerCount() - 1;
    press.scene.moveLayer(0, last);
    EXPECT_EQ(press.scene.layerNames().back(), "counting");
    press.scene.setLayerEnabled(last, false);
    press.scene.step();
    EXPECT_EQ(counting->calls, 1);
    press.scene.setLayerEnabled(last, true);
    const auto before = press.clay.grid().deepCopy();
    const Pose pose = press.scene.pose(press.finger);
    counting->fail = true;
    EXPECT_THROW(press.scene.moveTool(press.finger, at(0, 0, pose.translation.z() - 0.25)), Error);
    expectSameDensity(press.clay.grid(), *before);
    EXPECT_EQ(press.scene.pose(press.finger).translation, pose.translation);
}

TEST(Scene, ACrumbSculptedBetweenStepsFarFromTheToolIsStillRemoved)
{
    // Steps look for crumbs only near the cells they changed, unless the clay was edited since
    // the last step: then the whole clay is searched once.
    PressScene press(0.0);
    press.pressTo(1.0);
    const double mass = press.clay.mass();
    press.clay.addSphere(Vec3d(12, 12, 25), 0.7); // a lone speck far above a corner
    const double withSpeck = press.clay.mass();
    ASSERT_GT(withSpeck, mass);
    const StepStats stats = press.scene.step();
    EXPECT_GE(stats.counter("crumbs"), 1u);
    EXPECT_EQ(press.clay.grid().tree().getValue(Coord(12, 12, 25)), 0.0f);
    expectRelativelyNear(press.clay.mass(), withSpeck, 1e-6); // its matter went back to the clay
    // The next step, with no edit in between, searches only near what it changed: the speck is gone.
    EXPECT_EQ(press.scene.step().counter("crumbs"), 0u);
}

TEST(Scene, UndoingStepsPutsBackTheClayAndTheToolBitForBitAndRedoingReplaysThem)
{
    PressScene press(0.5);
    press.pressTo(1.0);
    const Clay halfway = press.clay.copy();
    const Pose halfwayPose = press.scene.pose(press.finger);
    const double mass = press.clay.mass();
    // Three more steps, then the same three again after undoing them.
    std::vector<Pose> poses;
    for (int i = 1; i <= 3; ++i) poses.push_back(at(0, 0, halfwayPose.translation.z() - 0.25 * i));
    for (const Pose& p : poses) press.scene.moveTool(press.finger, p);
    const Clay pressed = press.clay.copy();
    ASSERT_GE(press.clay.history().undoDepth(), 3u);

    for (int i = 0; i < 3; ++i) ASSERT_TRUE(press.scene.undo());
    expectSameDensity(press.clay.grid(), halfway.grid());
    EXPECT_EQ(press.scene.pose(press.finger).translation, halfwayPose.translation);
    expectRelativelyNear(press.clay.mass(), mass, 1e-6);

    for (int i = 0; i < 3; ++i) ASSERT_TRUE(press.scene.redo());
    expectSameDensity(press.clay.grid(), pressed.grid());
    EXPECT_EQ(press.scene.pose(press.finger).translation, poses.back().translation);

    // Undone, then stepped again along the same poses: the same press. (Not bit for bit: after
    // an undo, as after any edit, the next step's layers look at the whole clay, whose excess
    // they queue in another order than the cells the previous step changed.)
    for (int i = 0; i < 3; ++i) ASSERT_TRUE(press.scene.undo());
    for (const Pose& p : poses) press.scene.moveTool(press.finger, p);
    EXPECT_EQ(press.clay.history().redoDepth(), 0u); // a new step clears the redo stack
    expectRelativelyNear(press.clay.mass(), mass, 1e-6);
    const auto replayed = press.clay.toDense(Coord(-16, -16, -1), Coord(16, 16, 20));
    const auto original = pressed.toDense(Coord(-16, -16, -1), Coord(16, 16, 20));
    double largest = 0.0;
    for (std::size_t i = 0; i < replayed.size(); ++i)
        largest = std::max(largest, double(std::abs(replayed[i] - original[i])));
    const double height = surfaceHeight(press.clay, 0, 0, -2, 30), first = surfaceHeight(pressed, 0, 0, -2, 30);
    std::cout << "[ figures  ] replayed after undo: largest density difference " << largest << ", centre height "
              << height << " against " << first << "\n";
    EXPECT_NEAR(height, first, 0.05);
}

TEST(Scene, StepsAndSculptingEditsUndoInTheOrderTheyHappened)
{
    PressScene press(0.0);
    press.pressTo(0.5);
    const Clay beforeEdit = press.clay.copy();
    press.clay.addSphere(Vec3d(0, 0, 20), 2.0); // a ball above the finger's path
    const Clay afterEdit = press.clay.copy();
    const Pose edited = press.scene.pose(press.finger);
    press.scene.moveTool(press.finger, at(0, 0, edited.translation.z() - 0.25));
    ASSERT_TRUE(press.clay.undo()); // the step
    expectSameDensity(press.clay.grid(), afterEdit.grid());
    EXPECT_EQ(press.scene.pose(press.finger).translation, edited.translation);
    ASSERT_TRUE(press.clay.undo()); // the edit
    expectSameDensity(press.clay.grid(), beforeEdit.grid());
    EXPECT_EQ(press.scene.pose(press.finger).translation, edited.translation); // edits move no tool
}

TEST(Scene, StepsOutsideTheHistoryClearItAndAStepBeyondTheBudgetIsNotKept)
{
    PressScene press(0.0);
    press.clay.addSphere(Vec3d(0, 0, 25), 1.5);
    ASSERT_EQ(press.clay.history().undoDepth(), 2u); // the block and the ball
    press.scene.setUndoable(false);
    press.scene.step();
    EXPECT_EQ(press.clay.history().undoDepth(), 0u);
    EXPECT_FALSE(press.scene.undo());

    press.scene.setUndoable(true);
    press.clay.setUndoBudgetBytes(4096); // less than one changed leaf block and its copy
    press.pressTo(0.5);
    EXPECT_EQ(press.clay.history().undoDepth(), 0u);
    const Clay pressed = press.clay.copy();
    EXPECT_FALSE(press.scene.undo());
    expectSameDensity(press.clay.grid(), pressed.grid());
}

TEST(Scene, TheClayUndoesAStepAfterItsSceneIsGone)
{
    Clay clay;
    clay.addBox(Vec3d(-6.5, -6.5, -0.5), Vec3d(6.5, 6.5, 6.5));
    const Clay before = clay.copy();
    {
        Scene scene(clay);
        const ToolId finger = scene.addTool(Tool::sphere(2.0, 1.0), at(0, 0, 9.0));
        for (int i = 1; i <= 8; ++i) scene.moveTool(finger, at(0, 0, 9.0 - 0.25 * i));
    }
    ASSERT_EQ(clay.history().undoDepth(), 9u); // the block and the 8 steps
    for (int i = 0; i < 8; ++i) ASSERT_TRUE(clay.undo());
    expectSameDensity(clay.grid(), before.grid());
    ASSERT_TRUE(clay.redo());
}

TEST(Scene, TheStepsMassFollowsTheChangedBlocksAndAgreesWithAFullSum)
{
    // The mass a step reports is the mass before plus the change of the blocks the layers
    // changed, and the next step starts from it while nothing else changed the clay. Against a
    // sum over the whole clay each time it must agree to float rounding, and a change outside
    // the scene (an edit, an undo, another scene's step) must be seen.
    PressScene press(0.5);
    double worst = 0.0, previousAfter = press.clay.mass();
    for (int i = 0; i < 12; ++i) {
        const StepStats st =
            press.scene.moveTool(press.finger, at(0, 0, press.scene.pose(press.finger).translation.z() - 0.25));
        const double full = press.clay.mass();
        worst = std::max(worst, std::abs(st.massAfter - full) / full);
        EXPECT_EQ(st.massBefore, previousAfter) << "step " << i << " starts from the last step's mass";
        previousAfter = st.massAfter;
    }
    std::cout << "[ figures  ] worst |reported - full sum| / mass over 12 steps: " << worst << "\n";
    EXPECT_LT(worst, 1e-12);

    const auto nextStep = [&] {
        return press.scene.moveTool(press.finger, at(0, 0, press.scene.pose(press.finger).translation.z() - 0.25));
    };
    press.clay.addSphere(Vec3d(10, 10, PressScene::kTop), 2.0); // an edit between steps
    double full = press.clay.mass();
    EXPECT_EQ(nextStep().massBefore, full) << "an edit changes the mass the next step starts from";
    ASSERT_TRUE(press.clay.undo()); // undoes that step
    full = press.clay.mass();
    EXPECT_EQ(nextStep().massBefore, full) << "an undo changes it too";

    Scene other(press.clay); // a second scene on the same clay, whose step this one must see
    const ToolId poke = other.addTool(Tool::sphere(2.0, 1.0), at(-10, -10, PressScene::kTop + 2.5));
    other.moveTool(poke, at(-10, -10, PressScene::kTop + 1.0));
    full = press.clay.mass();
    const StepStats st = nextStep();
    EXPECT_EQ(st.massBefore, full) << "another scene's step changes it too";
    expectRelativelyNear(st.massAfter, press.clay.mass(), 1e-12);

    // With a layer that does not report its changes the whole clay is summed, bit for bit.
    press.scene.addLayer(std::make_unique<SilentLayer>());
    const double reported = nextStep().massAfter;
    EXPECT_EQ(reported, press.clay.mass());
}

TEST(Scene, APiecesCountKeptFromTheLastStepSeesAnEditAndAnUndo)
{
    // The count before a step is the last step's count while nothing else changed the clay
    // (the revisions the kept mass is checked by); otherwise it is counted again. Each case
    // would report a split or fusion that did not happen in this step if the kept count were used.
    PressScene press(0.5);
    const auto nextStep = [&] {
        return press.scene.moveTool(press.finger, at(0, 0, press.scene.pose(press.finger).translation.z() - 0.25));
    };
    for (int i = 0; i < 4; ++i) {
        const StepStats st = nextStep();
        EXPECT_EQ(st.components, countComponents(press.clay.grid(), press.clay.iso()));
        EXPECT_EQ(st.splits + st.fusions, 0u);
    }
    // Steps that leave every cell >= iso as it was (the finger lifted clear of the clay, then
    // moved through the air) keep the count without counting again.
    const Pose pressed = press.scene.pose(press.finger);
    for (double dz : {3.0, 4.0, 5.0}) {
        const StepStats st = press.scene.moveTool(press.finger, at(dz - 3.0, 0, PressScene::kTop + PressScene::kRadius + dz));
        EXPECT_EQ(st.components, 1u);
        EXPECT_EQ(st.components, countComponents(press.clay.grid(), press.clay.iso()));
    }
    press.scene.moveTool(press.finger, pressed);
    press.clay.addSphere(Vec3d(12, 12, PressScene::kTop + 6.0), 2.0); // a second piece, far from the finger
    StepStats st = nextStep();
    EXPECT_EQ(st.components, 2u);
    EXPECT_EQ(st.splits, 0u) << "the edit's piece is not a split of this step";
    ASSERT_TRUE(press.clay.undo()); // undoes that step
    ASSERT_TRUE(press.clay.undo()); // and the sphere
    st = nextStep();
    EXPECT_EQ(st.components, 1u);
    EXPECT_EQ(st.fusions, 0u) << "the undone piece is not a fusion of this step";
}

namespace {

/// A ball of radius 20 with no support pushed along +x by a sphere, 32 steps of a quarter voxel
/// (from radius 20 on, the sculpted ball's soft edge holds under 3% of its matter below iso).
struct RigidPush {
    Clay clay;
    Scene scene{clay};
    ToolId pusher;
    static constexpr double kBall = 20.0, kPusher = 5.0;

    /// wholeVoxels false: the paper's splat (and no sharpening of it).
    explicit RigidPush(bool wholeVoxels)
    {
        clay.addSphere(Vec3d(0.0), kBall);
        setLayerParam(scene, "large_scale_displacement", "rigid_whole_voxels", wholeVoxels);
        setLayerParam(scene, "large_scale_displacement", "sharpen_splat", wholeVoxels);
        pusher = scene.addTool(Tool::sphere(kPusher, 1.0), at(-(kBall + kPusher) + 0.5, 0, 0));
    }
    void push(int steps)
    {
        for (int i = 1; i <= steps; ++i) scene.moveTool(pusher, at(-(kBall + kPusher) + 0.5 + 0.25 * i, 0, 0));
    }
};

/// The share of the matter in cells at or above iso, the densest cell, the box of the cells at
/// or above iso and the centre of mass (voxels).
struct BallFigures {
    double inside = 0.0, densest = 0.0;
    openvdb::CoordBBox extent;
    Vec3d centre{0.0};

    explicit BallFigures(const Clay& clay)
    {
        double total = 0.0;
        for (auto v = clay.grid().cbeginValueOn(); v; ++v) {
            openvdb::CoordBBox box;
            v.getBoundingBox(box);
            const double m = double(*v) * double(box.volume());
            total += m;
            centre += m * box.getCenter();
            densest = std::max(densest, double(*v));
            if (*v >= clay.iso()) {
                inside += m;
                extent.expand(box);
            }
        }
        inside /= total;
        centre /= total;
    }
};

} // namespace

TEST(Scene, APushedBallWithNoSupportMovesByWholeVoxelsAndKeepsItsShape)
{
    // §3.1: a piece no support holds moves rigidly with the tool. Splatted by a quarter voxel a
    // step, the ball blurs; moved by whole voxels (the rest kept), its densities move with it.
    RigidPush wholeVoxels(true), paper(false);
    const BallFigures start(wholeVoxels.clay);
    wholeVoxels.push(32);
    paper.push(32);
    const BallFigures moved(wholeVoxels.clay), splatted(paper.clay);
    const Vec3d grew = moved.extent.dim().asVec3d() - start.extent.dim().asVec3d();
    std::cout << "[ figures  ] rigid push, 32 x 0.25 voxel: matter inside the iso surface " << start.inside
              << " at the start, " << moved.inside << " by whole voxels, " << splatted.inside
              << " splatted; densest " << moved.densest << " / " << splatted.densest << "; extent change "
              << grew << " / " << (splatted.extent.dim() - start.extent.dim()) << "; centre moved "
              << moved.centre.x() - start.centre.x() << " / " << splatted.centre.x() - start.centre.x() << "\n";
    EXPECT_GE(start.inside, 0.97);
    EXPECT_GE(moved.inside, 0.97);
    EXPECT_NEAR(moved.inside, start.inside, 1e-3);
    for (int a = 0; a < 3; ++a) EXPECT_LE(std::abs(grew[a]), 1.0) << "axis " << a;
    EXPECT_GE(moved.densest, 0.99);
    // It went where the pusher sent it, 8 voxels, leading where the splat would put it by less
    // than one.
    EXPECT_GE(moved.centre.x() - start.centre.x(), 8.0 - 1e-3);
    EXPECT_LT(moved.centre.x() - start.centre.x(), 9.0);
    EXPECT_NEAR(moved.centre.y() - start.centre.y(), 0.0, 1e-6);
    // The paper's splat is the option; it blurs the same push.
    EXPECT_LT(splatted.inside, moved.inside - 0.01);
    EXPECT_GE(splatted.extent.dim().x() - start.extent.dim().x(), 1);
}

TEST(Scene, AFailedStepInARigidPushLeavesTheSameBallAsNoFailure)
{
    // A failed step puts the tools back placed as they were (touching the clay from where they
    // start), and the lead of a rigid carry is continued from where the tool starts: the next
    // step carries on as if the failed one had not been tried, under either splat. (Before, the
    // tool was placed again from scratch and its contact searched anew, and the paper's splat
    // then differed in 18648 cells.)
    for (const bool wholeVoxels : {true, false}) {
        RigidPush steady(wholeVoxels), interrupted(wholeVoxels);
        const auto to = [](int i) { return at(-(RigidPush::kBall + RigidPush::kPusher) + 0.5 + 0.25 * i, 0, 0); };
        for (int i = 1; i <= 6; ++i) {
            steady.scene.moveTool(steady.pusher, to(i));
            interrupted.scene.moveTool(interrupted.pusher, to(i));
        }
        auto failing = std::make_unique<CountingLayer>();
        failing->fail = true;
        interrupted.scene.addLayer(std::move(failing));
        EXPECT_THROW(interrupted.scene.moveTool(interrupted.pusher, to(7)), Error);
        interrupted.scene.removeLayer(interrupted.scene.layerIndex("counting"));
        for (int i = 7; i <= 12; ++i) {
            steady.scene.moveTool(steady.pusher, to(i));
            interrupted.scene.moveTool(interrupted.pusher, to(i));
        }
        SCOPED_TRACE(wholeVoxels ? "whole voxels" : "the paper's splat");
        expectSameDensity(interrupted.clay.grid(), steady.clay.grid());
    }
}
