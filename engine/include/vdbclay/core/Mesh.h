// Triangle meshes of the clay surface: extraction with OpenVDB's volume-to-mesh, measures
// through CGAL, and export to the formats DCC tools read.
#pragma once

#include <openvdb/openvdb.h>

#include <optional>
#include <string>
#include <utility>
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

/// Distances from points of `from` to the surface `to`, in world units: (mean, max) over
/// `samples` points spread over `from` by area (a seeded generator: the same figures for the
/// same meshes) plus all its vertices, where a marching-cubes surface deviates most (CGAL's
/// AABB tree). Throws InvalidArgument when either mesh has no non-degenerate triangle.
std::pair<double, double> oneSidedDistance(const TriangleMesh& from, const TriangleMesh& to, std::size_t samples,
                                           unsigned seed);

/// Area-weighted vertex normals, unit length: #V normals pointing outward for an outward mesh
/// (a vertex of degenerate triangles only gets +z).
std::vector<openvdb::Vec3s> vertexNormals(const TriangleMesh& mesh);

/// The axis a mesh file calls up. The engine is Z-up; a Y-up file holds (x, z, -y) for the
/// engine's (x, y, z), the rotation that Y-up readers undo on import.
enum class UpAxis { Z, Y };

/// How saveMesh writes a file. The defaults make every format come in upright, at the clay's
/// size, in Blender and in the tools that follow the same conventions.
struct MeshExportOptions {
    /// Unset: each format's convention. .glb is Y-up (the glTF specification); .obj is Y-up
    /// (what Blender's OBJ importer assumes by default: forward -Z, up Y, as do most tools);
    /// .stl and .ply are written Z-up, which their importers take as written.
    std::optional<UpAxis> upAxis;
    /// File units per world unit, finite and > 0. A world unit is whatever the clay was built
    /// in (the voxel size is given in it); glTF and USD mean metres, so a clay built in
    /// centimetres is written to scale with 0.01.
    double scale = 1.0;
    /// The object's name: the GLB node and mesh, the OBJ object. Non-empty, no control characters.
    std::string name = "clay";
};

/// The up axis a file of this path gets when MeshExportOptions::upAxis is unset.
UpAxis defaultUpAxis(const std::string& path);

/// Writes the mesh atomically; the format follows the extension: .obj, .ply (binary),
/// .stl (binary) or .glb (binary glTF 2.0), each with vertex normals where the format has
/// them (STL has facet normals). Throws InvalidArgument for another extension or bad options
/// and IoError when the file cannot be written.
void saveMesh(const TriangleMesh& mesh, const std::string& path, const MeshExportOptions& options = {});

} // namespace vdbclay
