// Hard cases of the deformation model (paper §3): densities exactly at the tension threshold and at the iso value. Each asserts the invariants of a step
// (HardCaseFixtures.h) and its own figure.
#include "HardCaseFixtures.h"

using namespace vdbclay;
using namespace vdbclay::testing;

TEST(HardCase, DensityExactlyAtTheTensionThresholdDoesNotGiveItsMatter)
{
    // Faint cells are those with 0 < density < lowDensity: strict. A full 6^3 block beside a
    // flat plateau of 6^3 cells at density v (flat: its gradient is 0 inside).
    const float justBelow = std::nextafter(0.3f, 0.0f);
    struct Case {
        double lowDensity;
        float value;
        bool gives;
    };
    // 0.3f lies above 0.3 (0.30000001...); double(0.3f) makes the threshold exactly the value.
    for (const Case& k : {Case{0.3, 0.3f, false}, Case{double(0.3f), 0.3f, false}, Case{0.3, justBelow, true},
                          Case{double(0.3f), justBelow, true}}) {
        SCOPED_TRACE(::testing::Message() << "lowDensity " << k.lowDensity << ", value " << k.value);
        std::vector<float> values(12 * 6 * 6);
        for (int x = 0; x < 12; ++x)
            for (int i = 0; i < 36; ++i) values[x * 36 + i] = x < 6 ? 1.0f : k.value;
        Clay clay = Clay::fromDense(values.data(), Coord(12, 6, 6));
        const auto before = clay.grid().deepCopy();
        Scene scene(clay);
        setLayerParam(scene, "surface_tension", "tension_threshold", double(k.lowDensity));
        const StepStats st = scene.step();
        expectTerminated(st);
        expectRelativelyNear(st.massAfter, st.massBefore, kMassTolerance);
        EXPECT_EQ(badValues(clay.grid()), 0u);
        const float centre = clay.sample({Vec3d(9, 2, 2)})[0]; // inside the plateau
        if (k.gives) {
            EXPECT_GT(st.counter("cells_touched"), 0u);
            EXPECT_NE(centre, k.value);
        } else {
            EXPECT_EQ(centre, k.value);
            expectSameDensity(clay.grid(), *before);
        }
    }
}

TEST(HardCase, DensityExactlyAtTheIsoIsClayAndMakesACrumb)
{
    // Crumbs are components of cells >= iso: a lone cell at exactly the iso is a crumb of one
    // cell, returned to the block; just below the iso it is neither a crumb nor faint (> 0.3) and
    // stays. 0.6f lies above 0.6 (0.60000002...); a clay of iso double(0.6f) makes it exact.
    const float justBelow = std::nextafter(0.6f, 0.0f);
    struct Case {
        double iso;
        float value;
        bool crumb;
    };
    for (const Case& k : {Case{0.6, 0.6f, true}, Case{double(0.6f), 0.6f, true}, Case{0.6, justBelow, false},
                          Case{double(0.6f), justBelow, false}}) {
        SCOPED_TRACE(::testing::Message() << "iso " << k.iso << ", value " << k.value);
        std::vector<float> values(10 * 6 * 6, 0.0f);
        for (int x = 0; x < 6; ++x)
            for (int i = 0; i < 36; ++i) values[x * 36 + i] = 1.0f;
        values[(9 * 6 + 2) * 6 + 2] = k.value; // (9, 2, 2), two void cells from the block
        Clay clay = Clay::fromDense(values.data(), Coord(10, 6, 6), 1.0, Coord(0), k.iso);
        const double mass = clay.mass();
        const auto before = clay.grid().deepCopy();
        Scene scene(clay);
        const StepStats st = scene.step();
        expectTerminated(st);
        EXPECT_EQ(badValues(clay.grid()), 0u);
        expectRelativelyNear(clay.mass(), mass, kMassTolerance);
        const float lone = clay.grid().tree().getValue(Coord(9, 2, 2));
        if (k.crumb) {
            EXPECT_EQ(st.counter("crumbs"), 1u);
            EXPECT_EQ(lone, 0.0f);
            EXPECT_FALSE(clay.grid().tree().isValueOn(Coord(9, 2, 2)));
            EXPECT_EQ(st.components, 1u);
        } else {
            EXPECT_EQ(st.counter("crumbs"), 0u);
            EXPECT_EQ(lone, k.value);
            expectSameDensity(clay.grid(), *before);
        }
    }
}
