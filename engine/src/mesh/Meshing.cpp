// Iso-surface extraction with OpenVDB's volumeToMesh, and mesh validation.
#include "vdbclay/core/Errors.h"
#include "vdbclay/core/Mesh.h"

#include <openvdb/tools/VolumeToMesh.h>

#include <cmath>
#include <locale>
#include <sstream>

namespace vdbclay {

namespace {

std::string formatNumber(double value)
{
    std::ostringstream s;
    s.imbue(std::locale::classic());
    s.precision(17);
    s << value;
    return s.str();
}

} // namespace

TriangleMesh extractIsoSurface(const openvdb::FloatGrid& density, double iso, double adaptivity)
{
    if (!std::isfinite(iso) || iso <= 0.0) {
        throw InvalidArgument("extractIsoSurface: iso must be a finite number > 0 (the density of the surface, "
                              "0.6 by default), got " + formatNumber(iso));
    }
    if (!std::isfinite(adaptivity) || adaptivity < 0.0 || adaptivity > 1.0) {
        throw InvalidArgument("extractIsoSurface: adaptivity must be in [0, 1] (0 keeps every voxel's polygon), got "
                              + formatNumber(adaptivity));
    }
    // volumeToMesh takes values above the iso-value as inside for every grid class but level
    // sets, so a density grid tagged as a level set would come out inside-out.
    if (density.getGridClass() == openvdb::GRID_LEVEL_SET) {
        throw InvalidArgument("extractIsoSurface: the grid '" + density.getName()
                              + "' is a level set; a density (fog volume) grid is expected");
    }

    TriangleMesh mesh;
    if (density.tree().activeVoxelCount() == 0) return mesh;

    std::vector<openvdb::Vec3I> triangles;
    std::vector<openvdb::Vec4I> quads;
    openvdb::tools::volumeToMesh(density, mesh.vertices, triangles, quads, iso, adaptivity);

    // volumeToMesh winds a fog volume's polygons clockwise seen from outside: every polygon is
    // reversed to give outward normals.
    mesh.triangles.reserve(triangles.size() + 2 * quads.size());
    for (const openvdb::Vec3I& t : triangles) mesh.triangles.emplace_back(t[2], t[1], t[0]);
    for (const openvdb::Vec4I& q : quads) {
        mesh.triangles.emplace_back(q[3], q[2], q[1]);
        mesh.triangles.emplace_back(q[3], q[1], q[0]);
    }
    return mesh;
}

void validateMesh(const TriangleMesh& mesh)
{
    const std::size_t vertexCount = mesh.vertices.size();
    for (std::size_t v = 0; v < vertexCount; ++v) {
        const openvdb::Vec3s& p = mesh.vertices[v];
        if (!std::isfinite(p[0]) || !std::isfinite(p[1]) || !std::isfinite(p[2])) {
            throw InvalidArgument("mesh vertex " + std::to_string(v) + " is not finite: (" + formatNumber(p[0])
                                  + ", " + formatNumber(p[1]) + ", " + formatNumber(p[2])
                                  + "); every coordinate must be a finite number");
        }
    }
    for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
        const openvdb::Vec3I& tri = mesh.triangles[t];
        for (int c = 0; c < 3; ++c) {
            if (tri[c] >= vertexCount) {
                throw InvalidArgument("mesh triangle " + std::to_string(t) + " (" + std::to_string(tri[0]) + ", "
                                      + std::to_string(tri[1]) + ", " + std::to_string(tri[2])
                                      + ") indexes vertex " + std::to_string(tri[c]) + " but the mesh has "
                                      + std::to_string(vertexCount) + " vertices; indices must be below "
                                      + std::to_string(vertexCount));
            }
        }
    }
}

} // namespace vdbclay
