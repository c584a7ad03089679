// Shared by the hard cases of the deformation model (paper §3): the invariants every case asserts
// after a step -- the mass kept (crumbs returned, the default), every value finite and >= 0 with
// inactive cells at 0, no matter in a tool's core once the relaxation has converged,
// termination -- and the scenes several cases share.
#pragma once

#include "SceneFixtures.h"


#include <algorithm>
#include <cmath>
#include <iostream>
#include <limits>
#include <vector>

namespace vdbclay::testing {

using openvdb::Coord;
using openvdb::Vec3d;

constexpr double kMassTolerance = 1e-6; // relative, with crumbs returned
// The core bound. Once the relaxation has converged no cell holds more than excessThreshold
// times its capacity, 1 - tool density, so a cell full of tool holds nothing; float tool
// densities a rounding below 1 leave a capacity of about 1e-7.
constexpr float kCoreBound = 1e-6f;

inline void setFluidity(Scene& scene, double fluidity)
{
    setLayerParam(scene, "large_scale_displacement", "fluidity", fluidity);
}

/// Active values finite and >= 0, inactive values 0; returns the number of offending values.
inline std::size_t badValues(const openvdb::FloatGrid& grid)
{
    std::size_t bad = 0;
    for (auto it = grid.cbeginValueOn(); it; ++it)
        if (!std::isfinite(*it) || *it < 0.0f) bad += std::size_t(it.getVoxelCount());
    for (auto it = grid.cbeginValueOff(); it; ++it)
        if (*it != 0.0f) bad += std::size_t(it.getVoxelCount());
    return bad;
}

/// The step returned with its relaxation within the cap (per sub-step) and a finite leftover.
inline void expectTerminated(const StepStats& s, std::size_t cap = std::size_t(defaultParam<std::int64_t>("mass_conservation", "max_relax_iterations")))
{
    EXPECT_LE(s.counter("relax_iterations"), cap * std::max<std::size_t>(1, s.substeps));
    EXPECT_TRUE(std::isfinite(s.counter("excess_left"))) << s.counter("excess_left");
    EXPECT_GE(s.counter("excess_left"), 0.0);
}

struct Core {
    std::size_t cells = 0; ///< cells of the core (the check is void without any)
    float maxDensity = 0.0f;
    double density = 0.0; ///< summed clay density in the core
};

/// The core of the tools at their poses, their densities summed as the scene sums them: cells
/// full of tool whose six neighbours are full too, so that they lie at least about 1.5 voxels
/// inside the surface (the soft edge is one voxel wide, full from half a voxel inside).
inline Core coreOf(const Clay& clay, const std::vector<std::pair<const Tool*, Pose>>& tools)
{
    auto sum = openvdb::FloatGrid::create(0.0f);
    {
        auto acc = sum->getAccessor();
        for (const auto& [tool, pose] : tools) {
            const PlacedTool placed = tool->place(pose);
            for (auto it = placed.density->cbeginValueOn(); it; ++it)
                acc.setValueOn(it.getCoord(), std::min(1.0f, acc.getValue(it.getCoord()) + *it));
        }
    }
    auto toolAcc = sum->getConstAccessor();
    auto clayAcc = clay.grid().getConstAccessor();
    const auto full = [&](const Coord& c) { return toolAcc.getValue(c) >= 1.0f - 1e-6f; };
    Core core;
    for (auto it = sum->cbeginValueOn(); it; ++it) {
        const Coord c = it.getCoord();
        bool inner = full(c);
        for (const auto& o : kFaceOffsets) inner = inner && full(c.offsetBy(o[0], o[1], o[2]));
        if (!inner) continue;
        ++core.cells;
        const float d = clayAcc.getValue(c);
        core.maxDensity = std::max(core.maxDensity, d);
        core.density += d;
    }
    return core;
}

inline Core coreOf(const Clay& clay, const Tool& tool, const Pose& pose) { return coreOf(clay, {{&tool, pose}}); }

inline void expectEmptyCore(const Core& core, const char* what)
{
    std::cout << "[ figures  ] " << what << ": core of " << core.cells << " cells, max density " << core.maxDensity
              << "\n";
    EXPECT_GT(core.cells, 0u) << what;
    EXPECT_LE(core.maxDensity, kCoreBound) << what;
}

inline void expectEmptyCore(const Clay& clay, const Tool& tool, const Pose& pose, const char* what)
{
    expectEmptyCore(coreOf(clay, tool, pose), what);
}

inline openvdb::Mat3d rotationAboutZ(double angle)
{
    return openvdb::math::rotation<openvdb::Mat3d>(Vec3d(0, 0, 1), angle);
}

/// A block of 11 x 11 x 8 cells on a static support, pressed by a finger that then slides: the
/// scene in voxel units, built at voxel size h with every position shifted by `shift` voxels.
struct PressRun {
    Clay clay;
    Scene scene{clay};
    Tool finger;
    ToolId fingerId;
    std::vector<StepStats> steps;

    PressRun(double h, const Coord& shift) : clay(h), finger(Tool::sphere(3.0 * h, h))
    {
        const Vec3d s(shift.x(), shift.y(), shift.z());
        clay.addBox((Vec3d(-5.5, -5.5, -0.5) + s) * h, (Vec3d(5.5, 5.5, 7.5) + s) * h);
        scene.addTool(Tool::box(Vec3d(-8, -8, -3) * h, Vec3d(8, 8, -0.5) * h, h), at(s.x() * h, s.y() * h, s.z() * h),
                      true);
        fingerId = scene.addTool(finger, pose(0.0, 11.0, s, h));
        for (int i = 1; i <= 8; ++i) steps.push_back(scene.moveTool(fingerId, pose(0.0, 11.0 - 0.25 * i, s, h)));
        for (int i = 1; i <= 4; ++i) steps.push_back(scene.moveTool(fingerId, pose(0.25 * i, 9.0, s, h)));
    }
    static Pose pose(double x, double z, const Vec3d& s, double h) { return at((x + s.x()) * h, s.y() * h, (z + s.z()) * h); }
};

} // namespace vdbclay::testing
