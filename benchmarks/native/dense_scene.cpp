// benchmarks._native, the measures: a dense-array scene stepping the three reference layers (the
// dense baseline), a tile-aware density summary, a streaming pass (the memory-bandwidth limit)
// and bare volumeToMesh timing (the meshing baseline). No stability promise.
#include "NativeBindings.h"

#include "Conversions.h"

#include "vdbclay/layers/mass_conservation/MassConservation.h"
#include "vdbclay/tools/Tool.h"
#include "layers/large_scale_displacement/DenseLargeScale.h"
#include "layers/mass_conservation/DenseMassConservation.h"
#include "layers/surface_tension/DenseSurfaceTension.h"

#include <openvdb/tools/VolumeToMesh.h>
#include <pybind11/stl.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>

namespace vdbclay_python {

namespace {

using openvdb::Coord;
using openvdb::Vec3d;
namespace ref = vdbclay::reference;

double msSince(std::chrono::steady_clock::time_point start)
{
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
}

/// One moving tool and an optional support over a dense box of the clay, stepped through the
/// dense reference layers in the scene's order. The box is the caller's: it must leave room
/// around the clay for the matter that moves (mass conservation throws at its border).
class DenseScene {
public:
    /// Layer 1's pushes stop at the supports (the engine's default); false: the paper's k-rule.
    bool pushesStopAtSupports = true;

    DenseScene(const vdbclay::Clay& clay, Coord lo, Coord hi, double fluidity, double excessThreshold,
               std::size_t maxRelax, double tensionThreshold, double targetGradient, int searchRadius)
        : mLo(lo), mBox{hi.x() - lo.x() + 1, hi.y() - lo.y() + 1, hi.z() - lo.z() + 1}, mH(clay.voxelSize()),
          mIso(clay.iso()), mFluidity(fluidity), mTension(tensionThreshold), mGradient(targetGradient),
          mSearch(searchRadius)
    {
        if (mBox.nx <= 2 || mBox.ny <= 2 || mBox.nz <= 2) throw py::value_error("the dense box must be at least 3^3");
        mMass.excessThreshold = excessThreshold;
        mMass.maxIterations = maxRelax;
        mClay = clay.toDense(lo, hi);
        const std::size_t n = mBox.size();
        mStatic.assign(n, 0.0f);
        mStaticDirections.assign(n, vdbclay::kAllDirections);
        mFixed.assign(n, 0);
        mTool.assign(n, 0.0f);
        mRoom.assign(n, 0.0f);
        mDirections.assign(n, vdbclay::kAllDirections);
    }

    /// A support (static tool) at the identity pose.
    void addSupport(const vdbclay::Tool& tool)
    {
        const auto placed = tool.place(vdbclay::Pose{});
        scatter(placed, mStatic, &mStaticDirections, true);
    }

    /// Fixes the cells of the box holding matter whose centres lie in the world box.
    void fixBox(const Vec3d& lo, const Vec3d& hi)
    {
        for (std::size_t c = 0; c < mBox.size(); ++c) {
            const Vec3d w = Vec3d(mBox.coords(c).asVec3d() + mLo.asVec3d()) * mH;
            if (mClay[c] > 0.0f && w.x() >= lo.x() && w.y() >= lo.y() && w.z() >= lo.z() && w.x() <= hi.x()
                && w.y() <= hi.y() && w.z() <= hi.z())
                mFixed[c] = 1;
        }
    }

    void setTool(const vdbclay::Tool& tool, const Vec3d& position)
    {
        mMoving = tool;
        mPose.translation = position;
        mPlaced = mMoving->place(mPose);
    }

    /// Moves the tool by a translation to `position` and runs the three layers if it touches the
    /// clay (before or after the move, as the scene does); returns timings and counts.
    py::dict moveTool(const Vec3d& position)
    {
        if (!mMoving) throw py::value_error("set_tool first");
        const auto start = std::chrono::steady_clock::now();
        vdbclay::Pose to = mPose;
        to.translation = position;
        auto now = mMoving->place(to);
        const bool contact = touches(*mPlaced) || touches(now);
        const Vec3d delta = (to.translation - mPose.translation) / mH;
        mPose = to;
        mPlaced = std::move(now);
        py::dict layerMs;
        std::size_t relax = 0;
        bool converged = true;
        std::size_t givers = 0;
        if (contact) {
            // The tool's own density for layer 1, the tools' room and directions for layers 2 and 3.
            std::fill(mTool.begin(), mTool.end(), 0.0f);
            std::copy(mStatic.begin(), mStatic.end(), mRoom.begin());
            std::copy(mStaticDirections.begin(), mStaticDirections.end(), mDirections.begin());
            scatter(*mPlaced, mTool, nullptr, false);
            scatter(*mPlaced, mRoom, &mDirections, true);
            const double placeMs = msSince(start);

            auto t = std::chrono::steady_clock::now();
            std::vector<ref::DenseMovingTool> tools(1);
            tools[0].density.swap(mTool);
            tools[0].displacement = delta;
            ref::denseLargeScale(mBox, mClay, tools, mStatic, mFixed, mFluidity, 0.0, 0.05f, vdbclay::Splat::Cell, true,
                                 pushesStopAtSupports);
            tools[0].density.swap(mTool);
            layerMs["large_scale_displacement"] = msSince(t);

            t = std::chrono::steady_clock::now();
            const ref::DenseRegion region{Coord(0), Coord(mBox.nx, mBox.ny, mBox.nz)};
            const auto result = ref::denseConserveMass(region, mClay, mRoom, mDirections, mMass);
            relax = result.iterations;
            converged = result.converged;
            layerMs["mass_conservation"] = msSince(t);

            t = std::chrono::steady_clock::now();
            givers = ref::denseFaintCellPass(mBox, mClay, mRoom, mTension, mGradient, mSearch, mIso);
            layerMs["surface_tension"] = msSince(t);
            layerMs["place_tools"] = placeMs;
        }
        return py::dict("contact"_a = contact, "layer_ms"_a = layerMs, "relax_iterations"_a = relax,
                        "converged"_a = converged, "faint_givers"_a = givers, "step_ms"_a = msSince(start));
    }

    double mass() const
    {
        return std::accumulate(mClay.begin(), mClay.end(), 0.0, [](double s, float v) { return s + v; }) * mH * mH * mH;
    }

    /// Bytes of the arrays the scene keeps between steps.
    std::size_t memoryBytes() const
    {
        return (mClay.capacity() + mStatic.capacity() + mTool.capacity() + mRoom.capacity()) * sizeof(float)
               + (mStaticDirections.capacity() + mDirections.capacity()) * sizeof(int) + mFixed.capacity();
    }

    std::size_t cells() const { return mBox.size(); }

    vdbclay::Clay toClay() const
    {
        return vdbclay::Clay::fromDense(mClay.data(), Coord(mBox.nx, mBox.ny, mBox.nz), mH, mLo, mIso);
    }

private:
    bool touches(const vdbclay::PlacedTool& placed) const
    {
        for (auto it = placed.density->cbeginValueOn(); it; ++it) {
            const Coord c = it.getCoord() - mLo;
            if (*it > 0.0f && mBox.inside(c.x(), c.y(), c.z()) && mClay[mBox.at(c.x(), c.y(), c.z())] > 0.0f)
                return true;
        }
        return false;
    }

    /// Adds a placed tool's density into `into` (clamped to 1 when `clamp`), taking its
    /// directions where it fills a cell more than what is there already.
    void scatter(const vdbclay::PlacedTool& placed, std::vector<float>& into, std::vector<int>* directions,
                 bool clamp)
    {
        auto dirAcc = placed.directions->getConstAccessor();
        for (auto it = placed.density->cbeginValueOn(); it; ++it) {
            const Coord c = it.getCoord() - mLo;
            if (!(*it > 0.0f) || !mBox.inside(c.x(), c.y(), c.z())) continue;
            const std::size_t i = mBox.at(c.x(), c.y(), c.z());
            if (directions && *it > into[i]) (*directions)[i] = dirAcc.getValue(it.getCoord());
            into[i] = clamp ? std::min(1.0f, into[i] + *it) : into[i] + *it;
        }
    }

    Coord mLo;
    ref::DenseBox mBox;
    double mH, mIso, mFluidity, mTension, mGradient;
    int mSearch;
    vdbclay::MassConservationParams mMass;
    std::vector<float> mClay, mStatic, mTool, mRoom;
    std::vector<int> mStaticDirections, mDirections;
    std::vector<char> mFixed;
    std::optional<vdbclay::Tool> mMoving;
    vdbclay::Pose mPose;
    std::optional<vdbclay::PlacedTool> mPlaced;
};

vdbclay::Tool makeTool(const std::string& kind, const std::vector<double>& p, double h)
{
    auto v = [&](int i) { return Vec3d(p.at(i), p.at(i + 1), p.at(i + 2)); };
    if (kind == "sphere" && p.size() == 1) return vdbclay::Tool::sphere(p[0], h);
    if (kind == "box" && p.size() == 6) return vdbclay::Tool::box(v(0), v(3), h);
    if (kind == "cylinder" && p.size() == 7) return vdbclay::Tool::cylinder(v(0), v(3), p[6], h);
    throw py::value_error("tool: ('sphere', [r]), ('box', [lo3, hi3]) or ('cylinder', [a3, b3, r]), got " + kind
                          + " with " + std::to_string(p.size()) + " numbers");
}

} // namespace

void bindDenseScene(py::module_& m)
{
    py::class_<DenseScene>(m, "DenseScene",
                           "The three dense reference layers on a dense copy of a clay's index box [lo, hi].")
        .def(py::init([](PyClay& clay, py::handle lo, py::handle hi, double fluidity, double excessThreshold,
                         std::size_t maxRelax, double tensionThreshold, double targetGradient, int searchRadius) {
                 const Coord l = toCoord(lo, "lo"), u = toCoord(hi, "hi");
                 return withClay(clay, [&](vdbclay::Clay& c) {
                     return std::make_unique<DenseScene>(c, l, u, fluidity, excessThreshold, maxRelax,
                                                         tensionThreshold, targetGradient, searchRadius);
                 });
             }),
             "clay"_a, "lo"_a, "hi"_a, "fluidity"_a = 1.0, "excess_threshold"_a = 1.01,
             "max_relax_iterations"_a = 10000000, "tension_threshold"_a = 0.3, "target_gradient"_a = 0.25,
             "search_radius"_a = 8)
        .def(
            "add_support",
            [](DenseScene& s, const std::string& kind, const std::vector<double>& p, double h) {
                s.addSupport(makeTool(kind, p, h));
            },
            "kind"_a, "params"_a, "voxel_size"_a)
        .def("fix_box", [](DenseScene& s, py::handle lo, py::handle hi) { s.fixBox(toVec3(lo, "lo"), toVec3(hi, "hi")); })
        .def_readwrite("pushes_stop_at_supports", &DenseScene::pushesStopAtSupports,
                       "layer 1's pushes stop at the supports (false: the paper's k-rule)")
        .def(
            "set_tool",
            [](DenseScene& s, const std::string& kind, const std::vector<double>& p, double h, py::handle position) {
                s.setTool(makeTool(kind, p, h), toVec3(position, "position"));
            },
            "kind"_a, "params"_a, "voxel_size"_a, "position"_a)
        .def("move_tool", [](DenseScene& s, py::handle position) { return s.moveTool(toVec3(position, "position")); })
        .def("mass", &DenseScene::mass)
        .def("memory_bytes", &DenseScene::memoryBytes)
        .def("cells", &DenseScene::cells)
        .def("to_clay", [](const DenseScene& s) { return wrap(s.toClay()); });
}

void bindMeasures(py::module_& m)
{
    m.def(
        "density_summary",
        [](PyClay& clay, double threshold) {
            // Tile-aware (value iterators count a tile's voxels): max density, and the voxels
            // above `threshold`, among the active ones.
            // withClay runs without the GIL: Python objects are made after it.
            const auto [maxValue, above, active] = withClay(clay, [&](vdbclay::Clay& c) {
                double maxValue = 0.0;
                std::uint64_t above = 0, active = 0;
                for (auto it = c.grid().cbeginValueOn(); it; ++it) {
                    const std::uint64_t count = it.getVoxelCount();
                    active += count;
                    maxValue = std::max(maxValue, double(*it));
                    if (*it > threshold) above += count;
                }
                return std::make_tuple(maxValue, above, active);
            });
            return py::dict("max"_a = maxValue, "above"_a = above, "active"_a = active);
        },
        "clay"_a, "threshold"_a);

    m.def(
        "stream_pass_seconds",
        [](std::size_t floats, int repeat) {
            // A read-modify-write pass over `floats` values, one thread (it already saturates the
            // memory bus here): the floor of any layer that visits that many cells once.
            std::vector<float> values(floats, 0.5f);
            std::vector<double> times;
            py::gil_scoped_release release;
            for (int r = 0; r < std::max(1, repeat); ++r) {
                const auto start = std::chrono::steady_clock::now();
                for (float& v : values) v = v * 0.999f + 0.0005f;
                times.push_back(msSince(start) / 1e3);
            }
            volatile float sink = values[floats / 2];
            (void)sink;
            std::sort(times.begin(), times.end());
            return times[times.size() / 2];
        },
        "floats"_a, "repeat"_a = 5);

    m.def(
        "volume_to_mesh_seconds",
        [](PyClay& clay, int repeat) {
            // OpenVDB's volumeToMesh alone, at the clay's iso with adaptivity 0 (median seconds,
            // polygons): the floor of a full remesh.
            return withClay(clay, [&](vdbclay::Clay& c) { // a pair: made a tuple after, with the GIL
                std::vector<double> times;
                std::size_t polygons = 0;
                for (int r = 0; r < std::max(1, repeat); ++r) {
                    std::vector<openvdb::Vec3s> points;
                    std::vector<openvdb::Vec3I> tris;
                    std::vector<openvdb::Vec4I> quads;
                    const auto start = std::chrono::steady_clock::now();
                    openvdb::tools::volumeToMesh(c.grid(), points, tris, quads, c.iso(), 0.0);
                    times.push_back(msSince(start) / 1e3);
                    polygons = tris.size() + quads.size();
                }
                std::sort(times.begin(), times.end());
                return std::make_pair(times[times.size() / 2], polygons);
            });
        },
        "clay"_a, "repeat"_a = 3);
}


} // namespace vdbclay_python
