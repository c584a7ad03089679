// Layer 1, large-scale displacement (§3.1): against the dense reference, and its own figures.
#include "layers/large_scale_displacement/DenseLargeScale.h"
#include "SceneFixtures.h"

#include "vdbclay/core/Errors.h"
#include "vdbclay/layers/large_scale_displacement/LargeScaleDisplacement.h"

using namespace vdbclay;
using namespace vdbclay::testing;
using namespace vdbclay::reference;
using openvdb::Coord;
using openvdb::Vec3d;

namespace {

struct Case {
    unsigned seed;
    int movingTools;
    bool support, fixedCells;
    double fluidity, offset;
    Splat splat = Splat::Cell;
    // The first tool beside the block, mostly outside the clay's box on its low side along y: only
    // the cells it touches hold to it, not the block's face under its whole cross-section.
    bool beside = false;
    bool sharpen = true; // the splat's limited anti-diffusion (false: the paper's splat alone)
    bool pushesStop = true; // pushes stop at supports (false: the paper's k-rule)
    // The tools translate straight down by 3/8 voxel (exact in the translation's arithmetic):
    // on the support, every push stops and the layer computes no field.
    bool straightDown = false;
    bool overhang = false; // the support under only part of the block: some pushes go on
};

float ball(const Vec3d& p, const Vec3d& c, double r)
{
    return float(std::clamp(0.5 - ((p - c).length() - r), 0.0, 1.0));
}

} // namespace

class LargeScaleVsDense : public ::testing::TestWithParam<Case> {};

TEST_P(LargeScaleVsDense, AgreesBitForBit)
{
    const Case k = GetParam();
    const DenseBox box{22, 22, 22};
    std::mt19937 rng(k.seed);
    std::uniform_real_distribution<float> density(0.2f, 1.0f);
    std::uniform_real_distribution<double> jitter(-0.4, 0.4);
    // A lumpy block of random densities, away from the box's faces.
    std::vector<float> clay(box.size(), 0.0f);
    for (int x = 5; x < 17; ++x)
        for (int y = 5; y < 17; ++y)
            for (int z = 4; z < 14; ++z) clay[box.at(x, y, z)] = density(rng);
    std::vector<DenseMovingTool> tools;
    for (int i = 0; i < k.movingTools; ++i) {
        const bool beside = k.beside && i == 0;
        DenseMovingTool t{std::vector<float>(box.size(), 0.0f),
                          beside ? Vec3d(jitter(rng), 0.35 + 0.1 * jitter(rng), jitter(rng))
                                 : Vec3d(0.3 * (i ? -1 : 1) + jitter(rng), jitter(rng), -0.35 + 0.1 * jitter(rng))};
        if (k.straightDown) t.displacement = Vec3d(0.0, 0.0, -0.375);
        const Vec3d centre = beside ? Vec3d(11.0 + jitter(rng), 1.0, 9.0) : Vec3d(i ? 14.0 : 8.0, 11.0 + jitter(rng), 14.5);
        const double radius = beside ? 4.5 : 2.5;
        for (int x = 0; x < box.nx; ++x)
            for (int y = 0; y < box.ny; ++y)
                for (int z = 0; z < box.nz; ++z) t.density[box.at(x, y, z)] = ball(Vec3d(x, y, z), centre, radius);
        tools.push_back(std::move(t));
    }
    std::vector<float> support(box.size(), 0.0f);
    if (k.support)
        for (int x = 3; x < (k.overhang ? 12 : 19); ++x)
            for (int y = 3; y < 19; ++y) support[box.at(x, y, 3)] = 1.0f;
    std::vector<char> fixed(box.size(), 0);
    if (k.fixedCells)
        for (int y = 5; y < 17; ++y)
            for (int z = 4; z < 8; ++z) fixed[box.at(5, y, z)] = fixed[box.at(6, y, z)] = 1;

    // The sparse layer on the same input.
    auto grid = toSparse(box, clay);
    std::vector<openvdb::FloatGrid::Ptr> toolGrids;
    std::vector<MovingToolField> fields;
    for (const auto& t : tools) {
        toolGrids.push_back(toSparse(box, t.density));
        const Vec3d delta = t.displacement;
        fields.push_back({toolGrids.back().get(), [delta](const Vec3d&) { return delta; }});
        if (k.straightDown) fields.back().translation = MovingToolField::Translation{Vec3d(0.0), delta};
    }
    auto supportGrid = toSparse(box, support);
    auto fixedGrid = openvdb::BoolGrid::create(false);
    for (int x = 0; x < box.nx; ++x)
        for (int y = 0; y < box.ny; ++y)
            for (int z = 0; z < box.nz; ++z)
                if (fixed[box.at(x, y, z)]) fixedGrid->tree().setValueOn(Coord(x, y, z), true);
    LargeScaleParams params;
    params.fluidity = k.fluidity;
    params.distanceOffset = k.offset;
    params.splat = k.splat;
    params.sharpenSplat = k.sharpen;
    params.pushesStopAtSupports = k.pushesStop;
    const double massBefore = densitySum(*grid);
    const LargeScaleStats stats = displaceLargeScale(*grid, fields, k.support ? supportGrid.get() : nullptr,
                                                     k.fixedCells ? fixedGrid.get() : nullptr, params);

    const std::vector<float> before = clay;
    denseLargeScale(box, clay, tools, support, fixed, k.fluidity, k.offset, float(params.borderDensity), k.splat,
                    k.sharpen, k.pushesStop, k.straightDown ? directionBit(directionAlong(2, false)) : kAllDirections);
    const Clay sparse = Clay::fromGrid(grid);
    const auto result = sparse.toDense(Coord(0), Coord(21));
    std::size_t differing = 0, changed = 0;
    for (std::size_t i = 0; i < box.size(); ++i) {
        differing += !sameBits(result[i], clay[i]);
        changed += !sameBits(before[i], clay[i]);
    }
    EXPECT_EQ(differing, 0u);
    // Where every push stops the sparse layer skips the fields, and the dense reference, which
    // computes them, finds that no cell changes.
    const bool allStop = k.straightDown && k.support && !k.overhang;
    EXPECT_EQ(stats.pushesStoppedEverywhere, allStop);
    if (allStop) {
        EXPECT_EQ(changed, 0u);
        EXPECT_EQ(stats.cellsMoved, 0u);
    } else {
        EXPECT_GT(stats.cellsMoved, 100u);
    }
    expectRelativelyNear(densitySum(*grid), massBefore, 1e-6);
}

INSTANTIATE_TEST_SUITE_P(RandomBlocks, LargeScaleVsDense,
                         ::testing::Values(Case{1, 1, true, false, 1.0, 0.0}, Case{2, 1, false, true, 1.0, 0.0},
                                           Case{3, 1, true, true, 0.5, 0.0}, Case{4, 1, true, false, 1.0, 2.0},
                                           Case{5, 2, false, false, 1.0, 0.0}, Case{6, 2, true, true, 0.8, 1.0},
                                           Case{7, 1, false, false, 1.0, 0.0},
                                           Case{8, 1, true, false, 1.0, 0.0, Splat::Point},
                                           Case{9, 2, true, true, 0.8, 1.0, Splat::Point},
                                           Case{10, 1, false, false, 1.0, 0.0, Splat::Point},
                                           Case{11, 1, true, false, 1.0, 0.0, Splat::Cell, true},
                                           Case{12, 2, false, true, 0.8, 0.0, Splat::Point, true},
                                           Case{13, 1, true, false, 1.0, 0.0, Splat::Cell, false, false},
                                           Case{14, 2, true, true, 0.8, 1.0, Splat::Cell, true, false},
                                           Case{15, 1, false, true, 1.0, 0.0, Splat::Point, false, false},
                                           Case{16, 1, true, false, 1.0, 0.0, Splat::Cell, false, true, false},
                                           Case{17, 2, true, true, 0.8, 1.0, Splat::Point, false, true, false},
                                           Case{18, 1, true, true, 1.0, 0.0, Splat::Cell, true, false, false},
                                           Case{19, 1, true, false, 1.0, 0.0, Splat::Cell, false, true, true, true},
                                           Case{20, 1, true, true, 0.5, 0.0, Splat::Point, false, true, true, true},
                                           Case{21, 1, true, false, 1.0, 0.0, Splat::Cell, false, true, true, true,
                                                true},
                                           Case{22, 1, true, false, 1.0, 1.0, Splat::Cell, false, true, true, true},
                                           Case{23, 2, true, false, 1.0, 0.0, Splat::Cell, false, true, true, true}));

TEST(LargeScale, WithoutSupportThePieceMovesRigidly)
{
    // One tool and nothing holding the clay: every reached cell moves by the tool's motion.
    Clay clay;
    clay.addBox(Vec3d(0.5, 0.5, 0.5), Vec3d(8.5, 8.5, 8.5));
    auto grid = clay.grid().deepCopy();
    auto tool = openvdb::FloatGrid::create(0.0f);
    tool->tree().setValueOn(Coord(4, 4, 9), 1.0f);
    const std::vector<MovingToolField> fields{{tool.get(), [](const Vec3d&) { return Vec3d(1.0, 0.0, 0.0); }}};
    displaceLargeScale(*grid, fields, nullptr, nullptr, LargeScaleParams{});
    const Clay moved = Clay::fromGrid(grid);
    for (int x = 1; x <= 8; ++x)
        EXPECT_EQ(moved.sample({Vec3d(x + 1, 4, 4)})[0], clay.sample({Vec3d(x, 4, 4)})[0]) << x;
}

/// A box with nothing holding it, carried 16 quarter-voxel steps along x by the splat (no whole
/// voxel moves; cells below the border density stay behind). Its blur: the sum of d (1 - d) over
/// the cells, 0 for cells empty or full, the matter the splat spread over partly filled cells.
struct CarriedBox {
    double blur = 0, mass = 0, meanX = 0, densest = 0;
};

static CarriedBox carryBoxBySubVoxelSteps(bool sharpen)
{
    Clay clay;
    clay.addBox(Vec3d(0.5, 0.5, 0.5), Vec3d(12.5, 8.5, 8.5));
    auto grid = clay.grid().deepCopy();
    auto tool = openvdb::FloatGrid::create(0.0f);
    tool->tree().setValueOn(Coord(8, 4, 9), 1.0f);
    const std::vector<MovingToolField> fields{{tool.get(), [](const Vec3d&) { return Vec3d(0.25, 0.0, 0.0); }}};
    LargeScaleParams params;
    params.sharpenSplat = sharpen;
    for (int step = 0; step < 16; ++step) displaceLargeScale(*grid, fields, nullptr, nullptr, params);
    CarriedBox out;
    double moment = 0;
    for (auto v = grid->cbeginValueOn(); v; ++v) {
        const double d = *v;
        out.mass += d;
        out.blur += d * (1.0 - d);
        moment += d * v.getCoord().x();
        out.densest = std::max(out.densest, d);
    }
    out.meanX = moment / out.mass;
    return out;
}

TEST(LargeScale, ASharpenedSplatBlursAPieceCarriedBySubVoxelStepsLessThanThePapersSplat)
{
    const CarriedBox sharpened = carryBoxBySubVoxelSteps(true), paper = carryBoxBySubVoxelSteps(false);
    // Carried 4 voxels, the faces end on cell borders again, as the box started (blur 0).
    EXPECT_LT(sharpened.blur, 0.7 * paper.blur) << "sharpened " << sharpened.blur << ", the paper's splat " << paper.blur;
    for (const CarriedBox& run : {sharpened, paper}) {
        expectRelativelyNear(run.mass, 12.0 * 8 * 8, 1e-6);
        // Cells 1 to 12 at the start: mean x 6.5, then 4 voxels on, but for the matter left behind.
        EXPECT_NEAR(run.meanX, 10.5, 0.05);
        EXPECT_LE(run.densest, 1.0 + 1e-6);
    }
}

/// A tool plate (z = 21) and a support plate (z = 0), |x|, |y| <= half: a column between them.
static std::pair<openvdb::FloatGrid::Ptr, openvdb::FloatGrid::Ptr> platesAbove21AndBelow1(int half)
{
    auto tool = openvdb::FloatGrid::create(0.0f), support = openvdb::FloatGrid::create(0.0f);
    for (int x = -half; x <= half; ++x)
        for (int y = -half; y <= half; ++y) {
            tool->tree().setValueOn(Coord(x, y, 21), 1.0f);
            support->tree().setValueOn(Coord(x, y, 0), 1.0f);
        }
    return {tool, support};
}

TEST(LargeScale, TheSupportHoldsAndTheMiddleMovesPartway)
{
    // A column pressed from the top on a support: the top moves with the tool, the bottom stays,
    // and in between the displacement falls with the pseudo-distance (the paper's k-rule, with
    // the pushes towards the support not stopped).
    Clay clay;
    // figures calibrated on the centred sculpting edge (the soft edge of the tools)
    clay.setSculptEdge(SculptEdge::Centred);
    clay.addBox(Vec3d(-1.5, -1.5, 0.5), Vec3d(1.5, 1.5, 20.5));
    auto grid = clay.grid().deepCopy();
    const auto [tool, support] = platesAbove21AndBelow1(2);
    const std::vector<MovingToolField> fields{{tool.get(), [](const Vec3d&) { return Vec3d(0.0, 0.0, -0.5); }}};
    std::vector<Coord> touched;
    LargeScaleParams paper;
    paper.pushesStopAtSupports = false;
    displaceLargeScale(*grid, fields, support.get(), nullptr, paper, &touched);
    EXPECT_FALSE(touched.empty());
    const Clay moved = Clay::fromGrid(grid);
    // Cell 20 (attached to the tool) moved 0.5 down: half of it left for cell 19.
    EXPECT_NEAR(moved.sample({Vec3d(0, 0, 20.0)})[0], 0.5f, 1e-5f);
    // Cell 1 (attached to the support) kept its matter, and received some from above.
    EXPECT_GE(moved.sample({Vec3d(0, 0, 1.0)})[0], 1.0f);
    // On average the column moved by about half the tool's motion: the k-rule interpolates
    // from 0.5 at the tool to 0 at the support.
    const double drop = centroid(clay, Coord(-3, -3, -2), Coord(3, 3, 24)).z()
                        - centroid(moved, Coord(-3, -3, -2), Coord(3, 3, 24)).z();
    EXPECT_GT(drop, 0.15);
    EXPECT_LT(drop, 0.35);
    expectRelativelyNear(moved.mass(), clay.mass(), 1e-6);
}

namespace {

/// A ball of full cells within `radius` of `centre`, translated 3/8 voxel straight down.
struct BallPressedDown {
    BallPressedDown(const Vec3d& centre, double radius)
    {
        const int r = int(std::ceil(radius)) + 1;
        for (int x = int(centre.x()) - r; x <= int(centre.x()) + r; ++x)
            for (int y = int(centre.y()) - r; y <= int(centre.y()) + r; ++y)
                for (int z = int(centre.z()) - r; z <= int(centre.z()) + r; ++z)
                    if ((Vec3d(x, y, z) - centre).length() <= radius) density->tree().setValueOn(Coord(x, y, z), 1.0f);
        const Vec3d delta(0.0, 0.0, -0.375);
        fields.push_back({density.get(), [delta](const Vec3d&) { return delta; }});
        fields.back().translation = MovingToolField::Translation{Vec3d(0.0), delta};
    }
    openvdb::FloatGrid::Ptr density = openvdb::FloatGrid::create(0.0f);
    std::vector<MovingToolField> fields;
};

/// A block 64 x 64 x 32 voxels, mostly tiles, on a plate that covers x < plateEnd, and a sphere
/// pressed 3/8 voxel straight down into its top: layer 1's stats, and how many cells changed.
std::pair<LargeScaleStats, std::size_t> pressBlockOnPlate(double plateEnd)
{
    Clay clay;
    clay.setSculptEdge(SculptEdge::Centred);
    clay.addBox(Vec3d(-32.5, -32.5, -0.5), Vec3d(31.5, 31.5, 31.5));
    EXPECT_GT(clay.grid().tree().activeTileCount(), 0u); // the tiles' faces are asked too
    auto grid = clay.grid().deepCopy();
    auto support = openvdb::FloatGrid::create(0.0f);
    support->tree().fill(openvdb::CoordBBox(Coord(-40, -40, -3), Coord(int(plateEnd) - 1, 40, -1)), 1.0f);
    const BallPressedDown tool(Vec3d(0, 0, 33), 5.0);
    const LargeScaleStats stats = displaceLargeScale(*grid, tool.fields, support.get(), nullptr, LargeScaleParams{});
    std::size_t changed = 0;
    for (auto v = grid->cbeginValueOn(); v; ++v) changed += *v != clay.grid().tree().getValue(v.getCoord());
    return {stats, changed};
}

} // namespace

TEST(LargeScale, APressStraightDownIntoABlockOnItsTableComputesNoFieldAndMovesNothing)
{
    // Every cell's line of clay downwards reaches the table, inside the block's tiles too.
    const auto [onTable, unchanged] = pressBlockOnPlate(64.0);
    EXPECT_TRUE(onTable.pushesStoppedEverywhere);
    EXPECT_EQ(onTable.cellsReached, 0u);
    EXPECT_EQ(unchanged, 0u);
    // Half the block beyond the table's edge: the pushes there go on, and the fields are made.
    const auto [overhang, changed] = pressBlockOnPlate(0.0);
    EXPECT_FALSE(overhang.pushesStoppedEverywhere);
    EXPECT_GT(overhang.cellsReached, 100000u);
    EXPECT_GT(changed, 1000u);
}

TEST(LargeScale, APushTowardsASupportStopsWhereTheClayRestsOnItAndNotAcrossIt)
{
    // The column of TheSupportHoldsAndTheMiddleMovesPartway, pushed down and along x at once:
    // every cell's line of clay downwards reaches the support, so no matter moves down; along x
    // the lines leave the clay, so the top moves along x as under the k-rule.
    Clay clay;
    clay.setSculptEdge(SculptEdge::Centred);
    clay.addBox(Vec3d(-1.5, -1.5, 0.5), Vec3d(1.5, 1.5, 20.5));
    const auto [tool, support] = platesAbove21AndBelow1(2);
    const std::vector<MovingToolField> fields{{tool.get(), [](const Vec3d&) { return Vec3d(0.5, 0.0, -0.5); }}};
    auto stopped = clay.grid().deepCopy(), paper = clay.grid().deepCopy();
    displaceLargeScale(*stopped, fields, support.get(), nullptr, LargeScaleParams{});
    LargeScaleParams paperRule;
    paperRule.pushesStopAtSupports = false;
    displaceLargeScale(*paper, fields, support.get(), nullptr, paperRule);
    const Coord lo(-3, -3, -2), hi(3, 3, 24);
    const Vec3d start = centroid(clay, lo, hi), kept = centroid(Clay::fromGrid(stopped), lo, hi),
                moved = centroid(Clay::fromGrid(paper), lo, hi);
    std::cout << "[ figures  ] centroid shift, pushes stopped: x " << kept.x() - start.x() << ", z "
              << kept.z() - start.z() << "; the k-rule: x " << moved.x() - start.x() << ", z " << moved.z() - start.z()
              << "\n";
    EXPECT_NEAR(kept.z(), start.z(), 1e-5);
    EXPECT_LT(moved.z() - start.z(), -0.15);
    EXPECT_GT(kept.x() - start.x(), 0.15);
    EXPECT_NEAR(kept.x() - start.x(), moved.x() - start.x(), 0.05);
    expectRelativelyNear(densitySum(*stopped), clay.mass(), 1e-6);
}

namespace {

/// The densities along the middle row (y = z = 0) of a bar x in [0, 39], 3 x 3 thick, after one
/// step of layer 1 alone: tools holding its two ends pull it apart, the left end by 0.1 voxel
/// and the right by 0.3, so the k-rule stretches it evenly and the flow stands still a quarter
/// of the way along.
std::vector<float> pulledBarRow(Splat splat)
{
    Clay clay;
    clay.addBox(Vec3d(-0.5, -1.5, -1.5), Vec3d(39.5, 1.5, 1.5));
    auto grid = clay.grid().deepCopy();
    auto left = openvdb::FloatGrid::create(0.0f), right = openvdb::FloatGrid::create(0.0f);
    for (int y = -2; y <= 2; ++y)
        for (int z = -2; z <= 2; ++z) {
            left->tree().setValueOn(Coord(-1, y, z), 1.0f);
            right->tree().setValueOn(Coord(40, y, z), 1.0f);
        }
    const std::vector<MovingToolField> fields{{left.get(), [](const Vec3d&) { return Vec3d(-0.1, 0.0, 0.0); }},
                                              {right.get(), [](const Vec3d&) { return Vec3d(0.3, 0.0, 0.0); }}};
    LargeScaleParams params;
    params.splat = splat;
    const double massBefore = densitySum(*grid);
    displaceLargeScale(*grid, fields, nullptr, nullptr, params);
    expectRelativelyNear(densitySum(*grid), massBefore, 1e-6);
    std::vector<float> row;
    auto acc = grid->getConstAccessor();
    for (int x = 0; x < 40; ++x) row.push_back(acc.getValue(Coord(x, 0, 0)));
    return row;
}

} // namespace

TEST(LargeScale, TooManyCellsToListGoAsTheirBlocksInTheirOrderAndTheClayIsTheSame)
{
    // The column of TheSupportHoldsAndTheMiddleMovesPartway, pressed twice over: once listing
    // the cells, once told they are too many (the blocks holding them, in the cells' order).
    Clay clay;
    clay.addBox(Vec3d(-9.5, -9.5, 0.5), Vec3d(9.5, 9.5, 20.5));
    const auto [tool, support] = platesAbove21AndBelow1(10);
    const std::vector<MovingToolField> fields{{tool.get(), [](const Vec3d&) { return Vec3d(0.1, 0.0, -0.5); }}};
    auto listed = clay.grid().deepCopy(), blocked = clay.grid().deepCopy();
    std::vector<Coord> cells, none, blocks;
    std::size_t asked = 0;
    const BlocksInstead neverTooMany{[](std::size_t) { return false; }, &blocks};
    displaceLargeScale(*listed, fields, support.get(), nullptr, LargeScaleParams{}, &cells, nullptr, &neverTooMany);
    ASSERT_GT(cells.size(), 1000u);
    EXPECT_TRUE(blocks.empty());
    const BlocksInstead tooMany{[&](std::size_t n) {
                                    asked = n;
                                    return true;
                                },
                                &blocks};
    displaceLargeScale(*blocked, fields, support.get(), nullptr, LargeScaleParams{}, &none, nullptr, &tooMany);
    EXPECT_EQ(asked, cells.size());
    EXPECT_TRUE(none.empty());
    std::vector<Coord> origins;
    for (const Coord& c : cells)
        if (origins.empty() || origins.back() != (c & ~7)) origins.push_back(c & ~7);
    EXPECT_EQ(blocks, origins);
    expectSameDensity(*blocked, *listed);
}

TEST(LargeScale, AStretchedBarDilutesEvenlyUnderTheCellSplatWhereThePointSplatKeepsAFullCell)
{
    // The bar is 40 long and grows by 0.4: a cell inside should hold about 1 / 1.01. The point
    // splat leaves the cell whose displacement is nearly 0 almost full and its neighbours, which
    // move away, diluted; the cell splat stretches each cell's box by the same 1% and dilutes
    // all alike. (Cells 0 to 4 and 35 to 39 are near the ends, where the k-rule bends.)
    const auto spread = [](const std::vector<float>& row) {
        const auto [lo, hi] = std::minmax_element(row.begin() + 5, row.end() - 5);
        return std::make_pair(*lo, *hi);
    };
    const auto [pointLow, pointHigh] = spread(pulledBarRow(Splat::Point));
    const auto [cellLow, cellHigh] = spread(pulledBarRow(Splat::Cell));
    std::cout << "[ figures  ] pulled bar's inner row: point splat " << pointLow << " to " << pointHigh
              << ", cell splat " << cellLow << " to " << cellHigh << "\n";
    EXPECT_GT(pointHigh, 0.995f);
    EXPECT_GT(pointHigh - pointLow, 0.005f);
    EXPECT_NEAR(cellHigh, 1.0f / 1.01f, 2e-3f);
    EXPECT_NEAR(cellLow, 1.0f / 1.01f, 2e-3f);
}

TEST(LargeScale, UnderARigidMotionTheCellSplatIsThePointSplat)
{
    // With no support the piece moves rigidly: every box keeps its length of 1, and a unit box
    // shares its matter as the trilinear weights do (to rounding).
    Clay clay;
    clay.addSphere(Vec3d(0.2, -0.3, 0.1), 5.0);
    auto tool = openvdb::FloatGrid::create(0.0f);
    tool->tree().setValueOn(Coord(0, 0, 6), 1.0f);
    const std::vector<MovingToolField> fields{{tool.get(), [](const Vec3d&) { return Vec3d(0.3, -0.45, 0.2); }}};
    std::vector<openvdb::FloatGrid::Ptr> results;
    for (Splat splat : {Splat::Point, Splat::Cell}) {
        LargeScaleParams params;
        params.splat = splat;
        results.push_back(clay.grid().deepCopy());
        displaceLargeScale(*results.back(), fields, nullptr, nullptr, params);
    }
    const auto point = Clay::fromGrid(results[0]).toDense(Coord(-8), Coord(8));
    const auto cell = Clay::fromGrid(results[1]).toDense(Coord(-8), Coord(8));
    float largest = 0.0f;
    for (std::size_t i = 0; i < point.size(); ++i) largest = std::max(largest, std::abs(point[i] - cell[i]));
    EXPECT_LT(largest, 1e-6f);
    EXPECT_GT(densitySum(*results[1]), 400.0);
}

TEST(LargeScale, BadParametersAreRefusedBeforeTheGridChanges)
{
    Clay clay = makeSphere(4.0);
    auto grid = clay.grid().deepCopy();
    auto tool = openvdb::FloatGrid::create(0.0f);
    tool->tree().setValueOn(Coord(0, 0, 4), 1.0f);
    const std::vector<MovingToolField> fields{{tool.get(), [](const Vec3d&) { return Vec3d(0.0, 0.0, -0.5); }}};
    for (auto change : std::vector<std::function<void(LargeScaleParams&)>>{
             [](LargeScaleParams& p) { p.fluidity = 1.5; }, [](LargeScaleParams& p) { p.fluidity = -0.1; },
             [](LargeScaleParams& p) { p.distanceOffset = -1.0; },
             [](LargeScaleParams& p) { p.borderDensity = std::numeric_limits<double>::quiet_NaN(); },
             [](LargeScaleParams& p) { p.reach = 0.0; }, [](LargeScaleParams& p) { p.reach = -3.0; },
             [](LargeScaleParams& p) { p.reach = std::numeric_limits<double>::quiet_NaN(); }}) {
        LargeScaleParams p;
        change(p);
        EXPECT_THROW(displaceLargeScale(*grid, fields, nullptr, nullptr, p), InvalidArgument);
        expectSameDensity(*grid, clay.grid());
    }
    const std::vector<MovingToolField> broken{{nullptr, {}}};
    EXPECT_THROW(displaceLargeScale(*grid, broken, nullptr, nullptr, LargeScaleParams{}), InvalidArgument);
}

namespace {

/// A flat block [-half, half]^2 x [0, height] on a support plane at z = 0, pressed at the centre
/// of its top by a 5x5 tool moving down by 0.5: one layer-1 step with `params`.
struct LocalPress {
    Clay clay;
    openvdb::FloatGrid::Ptr grid;
    LargeScaleStats stats;

    LocalPress(int half, int height, const LargeScaleParams& params)
    {
        clay.setSculptEdge(SculptEdge::Centred); // figures calibrated on the centred sculpting edge (the soft edge of the tools)
        clay.addBox(Vec3d(-half + 0.5, -half + 0.5, 0.5), Vec3d(half - 0.5, half - 0.5, height + 0.5));
        grid = clay.grid().deepCopy();
        auto tool = openvdb::FloatGrid::create(0.0f), support = openvdb::FloatGrid::create(0.0f);
        for (int x = -2; x <= 2; ++x)
            for (int y = -2; y <= 2; ++y) tool->tree().setValueOn(Coord(x, y, height + 1), 1.0f);
        support->tree().fill(openvdb::CoordBBox(Coord(-half - 1, -half - 1, 0), Coord(half + 1, half + 1, 0)), 1.0f);
        const std::vector<MovingToolField> fields{{tool.get(), [](const Vec3d&) { return Vec3d(0.0, 0.0, -0.5); }}};
        stats = displaceLargeScale(*grid, fields, support.get(), nullptr, params);
    }
    float at(int x, int y, int z) const { return grid->tree().getValue(Coord(x, y, z)); }
    float before(int x, int y, int z) const { return clay.grid().tree().getValue(Coord(x, y, z)); }
};

LargeScaleParams withReach(double reach)
{
    LargeScaleParams p;
    p.reach = reach;
    return p;
}

} // namespace

TEST(LargeScaleReach, MatterBeyondTheReachDoesNotMoveAndNearMatterMovesWithTheTool)
{
    const double reach = 8.0;
    const LocalPress press(20, 16, withReach(reach));
    const double mass = press.clay.mass();
    expectRelativelyNear(Clay::fromGrid(press.grid).mass(), mass, 1e-6);
    // Right under the tool the top moved down with it: half the cell left for the one below.
    EXPECT_NEAR(press.at(0, 0, 16), 0.5f, 1e-3f);
    // Every cell farther than the reach (plus the splat's one voxel) kept its density exactly.
    std::size_t checked = 0, moved = 0;
    for (int x = -19; x <= 19; ++x)
        for (int y = -19; y <= 19; ++y)
            for (int z = 1; z <= 16; ++z) {
                // Pseudo-distance through full clay is at least the Manhattan distance to the tool's cells.
                const int manhattan = std::max(0, std::abs(x) - 2) + std::max(0, std::abs(y) - 2) + (16 - z);
                if (manhattan <= reach + 1) continue;
                ++checked;
                if (press.at(x, y, z) != press.before(x, y, z)) ++moved;
            }
    EXPECT_GT(checked, 10000u);
    EXPECT_EQ(moved, 0u);
}

TEST(LargeScaleReach, TheCellsVisitedDoNotGrowWithTheBlock)
{
    // The same press on a block four times as wide: the propagation stops at the reach, so it
    // reaches and moves exactly the same cells.
    const LocalPress small(12, 12, withReach(6.0)), large(48, 12, withReach(6.0));
    EXPECT_GT(small.stats.cellsReached, 100u);
    EXPECT_EQ(small.stats.cellsReached, large.stats.cellsReached);
    EXPECT_EQ(small.stats.cellsMoved, large.stats.cellsMoved);
    // With the paper's rule (no fading) the propagation covers the whole block instead.
    const LocalPress global(48, 12, LargeScaleParams{});
    EXPECT_GT(global.stats.cellsReached, 20 * large.stats.cellsReached);
}

TEST(LargeScaleReach, AVeryLongReachGivesThePapersRule)
{
    // A reach far beyond the block fades by less than 1e-9: the local computation of the
    // support's field then sees the whole block, and the result is the paper's.
    const LocalPress paper(6, 10, LargeScaleParams{}), local(6, 10, withReach(1e6));
    EXPECT_EQ(paper.stats.cellsReached, local.stats.cellsReached);
    float worst = 0.0f;
    for (auto it = paper.grid->cbeginValueOn(); it; ++it)
        worst = std::max(worst, std::abs(*it - local.grid->tree().getValue(it.getCoord())));
    EXPECT_LT(worst, 1e-5f);
    EXPECT_EQ(paper.grid->activeVoxelCount(), local.grid->activeVoxelCount());
}

namespace {

/// A slab 64 x 64 x 12 voxels on a table, a sphere of radius 4 pressed 3/8 voxel straight down
/// into its top, and the clay where pushes go on: a rim cell over a nearly empty one beside the
/// tool, a slot under the tool (the cells over it rest on nothing), and a small piece of its own
/// in the air. Layer 1's stats with the fields asked only where the pushes go on or not, and
/// the clay after.
std::pair<LargeScaleStats, openvdb::FloatGrid::Ptr> pressSlabWithOverhangs(bool onlyWhereGoingOn, Splat splat,
                                                                           double offset)
{
    auto grid = openvdb::FloatGrid::create(0.0f);
    grid->tree().fill(openvdb::CoordBBox(Coord(-32, -32, 0), Coord(31, 31, 11)), 1.0f);
    grid->tree().voxelizeActiveTiles();
    auto acc = grid->getAccessor();
    for (int x = -3; x <= 3; ++x)
        for (int y = -1; y <= 1; ++y) acc.setValueOn(Coord(x, y, 5), 0.0f); // the slot
    acc.setValueOn(Coord(6, 0, 12), 0.02f);                                  // nearly empty ...
    acc.setValueOn(Coord(6, 0, 13), 0.45f);                                  // ... under a rim cell
    acc.setValueOn(Coord(5, 0, 12), 0.9f);
    acc.setValueOn(Coord(5, 0, 13), 0.8f);
    for (int z = 16; z <= 17; ++z) acc.setValueOn(Coord(15, 15, z), 0.7f); // a piece in the air
    auto support = openvdb::FloatGrid::create(0.0f);
    support->tree().fill(openvdb::CoordBBox(Coord(-40, -40, -3), Coord(39, 39, -1)), 1.0f);
    const BallPressedDown tool(Vec3d(0, 0, 14.5), 4.0);
    LargeScaleParams params;
    params.fieldsOnlyWherePushesGoOn = onlyWhereGoingOn;
    params.splat = splat;
    params.distanceOffset = offset;
    const LargeScaleStats stats = displaceLargeScale(*grid, tool.fields, support.get(), nullptr, params);
    return {stats, grid};
}

} // namespace

TEST(LargeScale, WherePushesGoOnTheFieldsAskedThereAloneMoveTheClayAsTheWholeFieldsDo)
{
    for (const Splat splat : {Splat::Cell, Splat::Point})
        for (const double offset : {0.0, 1.0}) {
            SCOPED_TRACE(std::string(splat == Splat::Cell ? "cell" : "point") + " splat, offset " + std::to_string(offset));
            const auto [alone, clayAlone] = pressSlabWithOverhangs(true, splat, offset);
            const auto [whole, clayWhole] = pressSlabWithOverhangs(false, splat, offset);
            EXPECT_FALSE(alone.pushesStoppedEverywhere);
            EXPECT_TRUE(alone.fieldsOnlyWherePushesGoOn);
            EXPECT_FALSE(whole.fieldsOnlyWherePushesGoOn);
            // The cells over the slot (6 layers, 7 x 3) and the rim's two: the fields are asked
            // of those alone, where the whole fields reach the slab's 49,000 cells.
            EXPECT_GE(alone.cellsWherePushesGoOn, 6u * 7u * 3u);
            EXPECT_LT(alone.cellsWherePushesGoOn, 200u);
            EXPECT_GT(whole.cellsReached, 45000u);
            // The cells over the slot under and near the tool move (the slot closes), and the
            // same as under the whole fields, bit for bit.
            EXPECT_GT(alone.cellsMoved, 100u);
            EXPECT_EQ(alone.cellsMoved, whole.cellsMoved);
            expectIdentical(*clayAlone, *clayWhole);
        }
}
