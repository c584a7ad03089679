// Mesh measures through CGAL. The only translation unit that includes CGAL: it is expensive
// to compile.
#include "vdbclay/core/Errors.h"
#include "vdbclay/core/Mesh.h"

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Polygon_mesh_processing/measure.h>
#include <CGAL/Polygon_mesh_processing/polygon_soup_to_polygon_mesh.h>
#include <CGAL/Surface_mesh.h>
#include <CGAL/boost/graph/helpers.h>

#include <array>
#include <optional>
#include <vector>

namespace vdbclay {

namespace {

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point = Kernel::Point_3;
using SurfaceMesh = CGAL::Surface_mesh<Point>;
namespace PMP = CGAL::Polygon_mesh_processing;

std::vector<std::array<std::size_t, 3>> polygonsOf(const TriangleMesh& mesh)
{
    std::vector<std::array<std::size_t, 3>> polygons;
    polygons.reserve(mesh.triangles.size());
    for (const openvdb::Vec3I& t : mesh.triangles) polygons.push_back({t[0], t[1], t[2]});
    return polygons;
}

/// The soup as a CGAL mesh, or nothing when it is not a manifold, consistently oriented
/// surface.
std::optional<SurfaceMesh> toSurfaceMesh(const TriangleMesh& mesh)
{
    const auto polygons = polygonsOf(mesh);
    if (!PMP::is_polygon_soup_a_polygon_mesh(polygons)) return std::nullopt;

    std::vector<Point> points;
    points.reserve(mesh.vertices.size());
    for (const openvdb::Vec3s& v : mesh.vertices) points.emplace_back(v[0], v[1], v[2]);

    SurfaceMesh surface;
    PMP::polygon_soup_to_polygon_mesh(points, polygons, surface);
    return surface;
}

std::size_t borderEdgeCount(const SurfaceMesh& surface)
{
    std::size_t count = 0;
    for (auto h : surface.halfedges()) count += surface.is_border(h) ? 1 : 0;
    return count;
}

} // namespace

bool isClosed(const TriangleMesh& mesh)
{
    validateMesh(mesh);
    if (mesh.triangles.empty()) return true;
    const std::optional<SurfaceMesh> surface = toSurfaceMesh(mesh);
    return surface && CGAL::is_closed(*surface);
}

double enclosedVolume(const TriangleMesh& mesh)
{
    validateMesh(mesh);
    if (mesh.triangles.empty()) return 0.0;
    const std::optional<SurfaceMesh> surface = toSurfaceMesh(mesh);
    if (!surface) {
        throw InvalidArgument("mesh is not closed: it is not a manifold, consistently oriented surface (an edge "
                              "has more than two triangles, is used twice in the same direction, or a vertex is "
                              "singular), so its volume is undefined");
    }
    if (!CGAL::is_closed(*surface)) {
        throw InvalidArgument("mesh is not closed: " + std::to_string(borderEdgeCount(*surface))
                              + " edges border a hole, so its volume is undefined");
    }
    return PMP::volume(*surface);
}

double surfaceArea(const TriangleMesh& mesh)
{
    validateMesh(mesh);
    // Per triangle, so that any soup has an area, manifold or not.
    double area = 0.0;
    for (const openvdb::Vec3I& t : mesh.triangles) {
        const openvdb::Vec3s &a = mesh.vertices[t[0]], &b = mesh.vertices[t[1]], &c = mesh.vertices[t[2]];
        area += CGAL::approximate_sqrt(
            CGAL::squared_area(Point(a[0], a[1], a[2]), Point(b[0], b[1], b[2]), Point(c[0], c[1], c[2])));
    }
    return area;
}

} // namespace vdbclay
