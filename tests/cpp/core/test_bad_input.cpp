// Every public entry point refuses bad input with a typed error and leaves the clay as it was.
#include "Fixtures.h"

#include "vdbclay/core/Errors.h"

#include <functional>
#include <limits>

using namespace vdbclay;
using namespace vdbclay::testing;
using openvdb::Coord;
using openvdb::Vec3d;

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

enum class Expect { Invalid, Io, Budget };

struct BadCall {
    const char* name;
    Expect expect;
    std::function<void(Clay&)> call;
};

TriangleMesh openMesh()
{
    TriangleMesh m = makeBoxMesh(openvdb::Vec3s(-2.0f), openvdb::Vec3s(2.0f));
    m.triangles.pop_back();
    return m;
}

TriangleMesh badIndexMesh()
{
    TriangleMesh m = makeBoxMesh(openvdb::Vec3s(-2.0f), openvdb::Vec3s(2.0f));
    m.triangles[3] = openvdb::Vec3I(0, 1, 8);
    return m;
}

const std::vector<BadCall>& badCalls()
{
    static const std::vector<BadCall> calls = {
        {"NaN centre", Expect::Invalid, [](Clay& c) { c.addSphere(Vec3d(kNaN, 0, 0), 3.0); }},
        {"infinite centre", Expect::Invalid, [](Clay& c) { c.removeSphere(Vec3d(0, kInf, 0), 3.0); }},
        {"zero radius", Expect::Invalid, [](Clay& c) { c.addSphere(Vec3d(0.0), 0.0); }},
        {"negative radius", Expect::Invalid, [](Clay& c) { c.addCapsule(Vec3d(0.0), Vec3d(1.0), -1.0); }},
        {"infinite radius", Expect::Invalid, [](Clay& c) { c.addSphere(Vec3d(0.0), kInf); }},
        {"NaN radius", Expect::Invalid, [](Clay& c) { c.smoothSphere(Vec3d(0.0), kNaN); }},
        {"strength 0", Expect::Invalid, [](Clay& c) { c.addSphere(Vec3d(0.0), 2.0, 0.0); }},
        {"strength above 1", Expect::Invalid, [](Clay& c) { c.removeSphere(Vec3d(0.0), 2.0, 1.5); }},
        {"NaN strength", Expect::Invalid, [](Clay& c) { c.smoothSphere(Vec3d(0.0), 2.0, kNaN); }},
        {"box corners swapped", Expect::Invalid, [](Clay& c) { c.addBox(Vec3d(1, 0, 0), Vec3d(0, 1, 1)); }},
        {"box NaN corner", Expect::Invalid, [](Clay& c) { c.removeBox(Vec3d(0.0), Vec3d(1, kNaN, 1)); }},
        {"capsule NaN end", Expect::Invalid, [](Clay& c) { c.removeCapsule(Vec3d(0.0), Vec3d(kNaN), 1.0); }},
        {"open mesh", Expect::Invalid, [](Clay& c) { c.addMesh(openMesh()); }},
        {"face index out of range", Expect::Invalid, [](Clay& c) { c.removeMesh(badIndexMesh()); }},
        {"empty mesh", Expect::Invalid, [](Clay& c) { c.addMesh(TriangleMesh{}); }},
        {"mesh strength 0", Expect::Invalid,
         [](Clay& c) { c.addMesh(makeBoxMesh(openvdb::Vec3s(0.0f), openvdb::Vec3s(1.0f)), 0.0); }},
        {"NaN mesh vertex", Expect::Invalid,
         [](Clay& c) {
             TriangleMesh m = makeBoxMesh(openvdb::Vec3s(0.0f), openvdb::Vec3s(1.0f));
             m.vertices[2][1] = std::numeric_limits<float>::quiet_NaN();
             c.addMesh(m);
         }},
        {"NaN sample point", Expect::Invalid, [](Clay& c) { c.sample({Vec3d(0.0), Vec3d(0, 0, kNaN)}); }},
        {"dense box inverted", Expect::Invalid, [](Clay& c) { c.toDense(Coord(0, 5, 0), Coord(4, 4, 4)); }},
        {"dense box beyond budget", Expect::Budget, [](Clay& c) { c.toDense(Coord(-5000), Coord(5000)); }},
        {"smoothing beyond budget", Expect::Budget, [](Clay& c) { c.smoothSphere(Vec3d(0.0), 4000.0); }},
        {"mesh iso out of range", Expect::Invalid, [](Clay& c) { c.mesh(1.5); }},
        {"mesh adaptivity NaN", Expect::Invalid, [](Clay& c) { c.mesh(std::nullopt, kNaN); }},
        {"sphere beyond the index range", Expect::Invalid, [](Clay& c) { c.addSphere(Vec3d(3e9, 0, 0), 2.0); }},
        {"box beyond the index range", Expect::Invalid,
         [](Clay& c) { c.addBox(Vec3d(-1e12, 0, 0), Vec3d(1e12, 1, 1)); }},
        {"sample beyond the index range", Expect::Invalid, [](Clay& c) { c.sample({Vec3d(0, 0, -5e9)}); }},
        {"dense box wider than 2^31", Expect::Invalid,
         [](Clay& c) { c.toDense(Coord(std::numeric_limits<int>::min(), 0, 0), Coord(std::numeric_limits<int>::max(), 0, 0)); }},
        {"save into a missing directory", Expect::Io, [](Clay& c) { c.save("/nonexistent-dir/x/clay.vdb"); }},
        {"save to an empty path", Expect::Io, [](Clay& c) { c.save(""); }},
    };
    return calls;
}

} // namespace

TEST(BadInput, EveryBadCallThrowsItsTypeAndLeavesTheClayUnchanged)
{
    for (const BadCall& bad : badCalls()) {
        SCOPED_TRACE(bad.name);
        Clay clay = makeSphere(6.0);
        clay.removeBox(Vec3d(0.0), Vec3d(8.0), 0.5);
        clay.undo();
        const auto before = clay.grid().deepCopy();
        const double mass = clay.mass();
        const std::size_t undo = clay.history().undoDepth(), redo = clay.history().redoDepth();
        switch (bad.expect) {
        case Expect::Invalid: EXPECT_THROW(bad.call(clay), InvalidArgument); break;
        case Expect::Io: EXPECT_THROW(bad.call(clay), IoError); break;
        case Expect::Budget: EXPECT_THROW(bad.call(clay), BudgetExceeded); break;
        }
        expectSameDensity(clay.grid(), *before);
        EXPECT_EQ(clay.mass(), mass);
        EXPECT_EQ(clay.history().undoDepth(), undo);
        EXPECT_EQ(clay.history().redoDepth(), redo);
    }
}

TEST(BadInput, ConstructorsRefuseBadSettings)
{
    for (double h : {0.0, -1.0, kNaN, kInf}) EXPECT_THROW(Clay{h}, InvalidArgument);
    for (double iso : {0.0, 1.0, -0.2, kNaN}) EXPECT_THROW(Clay(1.0, iso), InvalidArgument);
    const float bad[2] = {0.5f, -1.0f};
    EXPECT_THROW(Clay::fromDense(bad, Coord(1, 1, 2)), InvalidArgument);
    const float nan[1] = {std::numeric_limits<float>::quiet_NaN()};
    EXPECT_THROW(Clay::fromDense(nan, Coord(1)), InvalidArgument);
    EXPECT_THROW(Clay::fromDense(bad, Coord(0, 1, 2)), InvalidArgument);
    EXPECT_THROW(Clay::fromDense(bad, Coord(1, 1, 2), 0.0), InvalidArgument);
    EXPECT_THROW(Clay::fromGrid(nullptr), InvalidArgument);
    EXPECT_THROW(Clay::fromDense(bad, Coord(1, 1, 2), 1.0, Coord(std::numeric_limits<int>::max() - 1, 0, 0)),
                 InvalidArgument);
}

TEST(BadInput, EveryExceptionIsAVdbclayError)
{
    // One catch clause is enough for an embedding program.
    Clay clay;
    EXPECT_THROW(clay.addSphere(Vec3d(0.0), -1.0), vdbclay::Error);
    EXPECT_THROW(Clay::load("/nonexistent.vdb"), vdbclay::Error);
}
