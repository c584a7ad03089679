// Triangle meshes of the clay surface: extraction with OpenVDB's volume-to-mesh, measures
// through CGAL, and export to the formats DCC tools read.
#pragma once

#include <openvdb/openvdb.h>

#include <string>
#include <vector>

namespace vdbclay {

/// A triangle mesh in world units. vertices: #V points; triangles: #F index triples,
/// counter-clockwise seen from outside (outward normals).
struct TriangleMesh {
    std::vector<openvdb::Vec3s> vertices;
    std::vector<openvdb::Vec3I> triangles;
};

/// The iso-surface of a density grid, closed and oriented outward. adaptivity in [0, 1]
/// merges flat regions into fewer triangles (0 keeps every voxel's polygon).
TriangleMesh extractIsoSurface(const openvdb::FloatGrid& density, double iso, double adaptivity);

/// Throws InvalidArgument if a triangle indexes past the vertices or a vertex is not finite.
void validateMesh(const TriangleMesh& mesh);

/// True when every edge is shared by exactly two triangles, once in each direction (CGAL).
bool isClosed(const TriangleMesh& mesh);
/// Enclosed volume (CGAL), positive for an outward-oriented closed mesh. Throws
/// InvalidArgument when the mesh is not closed.
double enclosedVolume(const TriangleMesh& mesh);
/// Total surface area (CGAL).
double surfaceArea(const TriangleMesh& mesh);

/// Writes the mesh atomically; the format follows the extension: .obj, .ply (binary),
/// .stl (binary) or .glb (binary glTF 2.0). Throws InvalidArgument for another extension
/// and IoError when the file cannot be written.
void saveMesh(const TriangleMesh& mesh, const std::string& path);

} // namespace vdbclay
