// Surface distance between two meshes for the benchmark suite (benchmarks._native): points
// sampled on one mesh, their distances to the nearest point of the other through CGAL's AABB
// tree. CGAL is heavy to compile, so it has this translation unit to itself.
#include "NativeBindings.h"

#include "Conversions.h"

#include "vdbclay/core/Mesh.h"

#include <CGAL/AABB_traits.h>
#include <CGAL/AABB_tree.h>
#include <CGAL/AABB_triangle_primitive.h>
#include <CGAL/Simple_cartesian.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <utility>
#include <vector>

namespace vdbclay_python {

namespace {

using Kernel = CGAL::Simple_cartesian<double>;
using Point = Kernel::Point_3;
using Triangle = Kernel::Triangle_3;
using Primitive = CGAL::AABB_triangle_primitive<Kernel, std::vector<Triangle>::const_iterator>;
using Tree = CGAL::AABB_tree<CGAL::AABB_traits<Kernel, Primitive>>;

std::vector<Triangle> triangles(const vdbclay::TriangleMesh& mesh)
{
    std::vector<Triangle> out;
    out.reserve(mesh.triangles.size());
    auto p = [&](unsigned i) {
        const auto& v = mesh.vertices.at(i);
        return Point(v[0], v[1], v[2]);
    };
    for (const auto& t : mesh.triangles) {
        Triangle tri(p(t[0]), p(t[1]), p(t[2]));
        if (!tri.is_degenerate()) out.push_back(tri); // CGAL's distance needs a proper triangle
    }
    return out;
}

/// Distances from `samples` points spread over `from` by area (plus all its vertices, where the
/// largest deviations of a marching-cubes surface sit) to the surface `to`: (mean, max).
std::pair<double, double> oneSided(const vdbclay::TriangleMesh& from, const vdbclay::TriangleMesh& to, std::size_t samples,
                   unsigned seed)
{
    const auto target = triangles(to);
    const auto source = triangles(from);
    if (target.empty() || source.empty()) throw py::value_error("both meshes need a non-degenerate triangle");
    Tree tree(target.begin(), target.end());
    tree.accelerate_distance_queries();
    std::vector<double> area(source.size());
    for (std::size_t i = 0; i < source.size(); ++i) area[i] = std::sqrt(source[i].squared_area());
    std::discrete_distribution<std::size_t> pick(area.begin(), area.end());
    std::uniform_real_distribution<double> u(0.0, 1.0);
    std::mt19937 rng(seed);
    double sum = 0.0, worst = 0.0;
    std::size_t count = 0;
    auto add = [&](const Point& q) {
        const double d = std::sqrt(tree.squared_distance(q));
        sum += d;
        worst = std::max(worst, d);
        ++count;
    };
    for (std::size_t s = 0; s < samples; ++s) {
        const Triangle& t = source[pick(rng)];
        double a = u(rng), b = u(rng);
        if (a + b > 1.0) {
            a = 1.0 - a;
            b = 1.0 - b;
        }
        add(t[0] + a * (t[1] - t[0]) + b * (t[2] - t[0]));
    }
    for (const auto& v : from.vertices) add(Point(v[0], v[1], v[2]));
    return {sum / double(count), worst};
}

} // namespace

void bindSurfaceDistance(py::module_& m)
{
    m.def(
        "one_sided_distance",
        [](const vdbclay::TriangleMesh& from, const vdbclay::TriangleMesh& to, std::size_t samples, unsigned seed) {
            py::gil_scoped_release release; // the pair becomes a tuple after, with the GIL
            return oneSided(from, to, samples, seed);
        },
        "from_mesh"_a, "to_mesh"_a, "samples"_a = 200000, "seed"_a = 1,
        "(mean, max) distance from points of from_mesh (area-weighted samples and every vertex) to to_mesh, in "
        "world units.");
}

} // namespace vdbclay_python
