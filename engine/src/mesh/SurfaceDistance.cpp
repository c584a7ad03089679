// Distance between two surfaces (oneSidedDistance): points sampled on one mesh, their distances
// to the nearest point of the other through CGAL's AABB tree. CGAL is heavy to compile, so it
// has this translation unit to itself. The sweeps (distance to a reference run) and the benchmark
// suite measure errors with it.
#include "vdbclay/core/Errors.h"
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

namespace vdbclay {

namespace {

using Kernel = CGAL::Simple_cartesian<double>;
using Point = Kernel::Point_3;
using Triangle = Kernel::Triangle_3;
using Primitive = CGAL::AABB_triangle_primitive<Kernel, std::vector<Triangle>::const_iterator>;
using Tree = CGAL::AABB_tree<CGAL::AABB_traits<Kernel, Primitive>>;

std::vector<Triangle> triangles(const TriangleMesh& mesh)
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

} // namespace

std::pair<double, double> oneSidedDistance(const TriangleMesh& from, const TriangleMesh& to, std::size_t samples,
                                           unsigned seed)
{
    validateMesh(from);
    validateMesh(to);
    const auto target = triangles(to);
    const auto source = triangles(from);
    if (target.empty() || source.empty())
        throw InvalidArgument("oneSidedDistance: both meshes need a non-degenerate triangle (from has "
                              + std::to_string(source.size()) + ", to has " + std::to_string(target.size()) + ")");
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

} // namespace vdbclay
