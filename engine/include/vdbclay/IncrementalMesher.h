// Incremental meshing of the clay surface (paper §4.1): "we only update triangles in regions
// where the density has changed". The mesher watches its clay's changes; update() re-meshes
// only the chunks the changes reach and keeps the others, and gives the same surface as a full
// extractIsoSurface of the whole grid (adaptivity 0): the same vertices, bit for bit, and the
// same triangles, closed, with no crack and no doubled face where chunks meet.
//
// How (the long explanation is in IncrementalMesher.cpp):
// - Index space is cut into aligned cubic chunks (32^3 voxels by default). OpenVDB's
//   volume-to-mesh puts one vertex (rarely up to four) in each surface cell (the cube between
//   voxels c and c + 1) and one quad on each voxel edge the surface crosses. A chunk owns the
//   quads of the edges that start at its voxels.
// - A chunk is meshed from a copy of the grid's blocks over it and a margin of one leaf, with
//   a surface mask that keeps only its own quads. The vertices come from the same voxel values
//   through the same code as in a full remesh, so they are bitwise equal to the full remesh's,
//   and a vertex that two chunks share is recognised by its position.
// - Each chunk's piece is kept (its triangles indexing shared vertex slots); the output mesh
//   is assembled from the pieces in a linear pass, without meshing anything.
#pragma once

#include "vdbclay/Clay.h"
#include "vdbclay/ChangeLog.h"
#include "vdbclay/Mesh.h"

#include <openvdb/openvdb.h>

#include <cstddef>
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <unordered_map>
#include <vector>

namespace vdbclay {

/// What the last update (or full remesh) did. Times in milliseconds.
struct IncrementalMeshStats {
    bool full = false;              ///< every chunk was re-meshed (first update, clay replaced, fullRemesh)
    std::size_t dirtyBoxes = 0;     ///< change boxes read from the clay's log
    std::size_t chunksRemeshed = 0; ///< chunks meshed again (including those found empty)
    std::size_t chunksKept = 0;     ///< chunks holding surface that were kept as they were
    std::size_t chunks = 0;         ///< chunks holding surface after the update
    std::size_t vertices = 0, triangles = 0; ///< of the mesh returned
    double meshMilliseconds = 0.0;     ///< meshing the re-meshed chunks
    double assembleMilliseconds = 0.0; ///< welding their pieces in and assembling the mesh
    double totalMilliseconds = 0.0;
};

class IncrementalMesher {
public:
    /// Meshes `clay`, which must outlive the mesher, at `iso` (the clay's iso by default, in
    /// (0, 1)). chunkSize: voxels along a chunk's edge, a power of two in [8, 256] (32 by
    /// default: small enough that a local press re-meshes a few chunks, large enough that
    /// the per-chunk overhead of volume-to-mesh stays small). Nothing is meshed until the
    /// first update().
    explicit IncrementalMesher(const Clay& clay, std::optional<double> iso = std::nullopt, int chunkSize = 32);
    IncrementalMesher(const IncrementalMesher&) = delete;
    IncrementalMesher& operator=(const IncrementalMesher&) = delete;

    /// The surface now: re-meshes the chunks that changed since the last update (every chunk
    /// the first time) and assembles the mesh. The mesh is the mesher's own, rewritten in
    /// place by the next update (its buffers are reused: fresh memory for a mesh of millions
    /// of triangles costs more in page faults than assembling it); copy it to keep it. If
    /// meshing fails (out of memory), the next update re-meshes everything.
    const TriangleMesh& update();
    /// The surface now, every chunk re-meshed from scratch (what update() does after a
    /// replacement of the clay).
    const TriangleMesh& fullRemesh();
    /// The mesh of the last update (empty before the first).
    const TriangleMesh& mesh() const { return mMesh; }

    const IncrementalMeshStats& stats() const { return mStats; }
    int chunkSize() const { return mChunkSize; }
    double iso() const { return mIso; }

private:
    /// One chunk's share of the mesh. Its interior vertices (used by no other chunk) are its
    /// own; the vertices of its border cells live in the shared pool. A triangle corner is an
    /// index into `interior`, or kBorder | a slot of the shared pool.
    struct Piece {
        std::vector<openvdb::Vec3s> interior;
        std::vector<openvdb::Index32> border;  ///< shared slots this piece holds a reference to
        std::vector<openvdb::Vec3I> triangles;
    };
    struct Meshed; // one chunk's fresh polygons, before they are welded in

    struct PositionKey {
        std::uint32_t x, y, z;
        bool operator==(const PositionKey& o) const { return x == o.x && y == o.y && z == o.z; }
    };
    struct PositionHash {
        std::size_t operator()(const PositionKey& k) const;
    };

    std::vector<openvdb::Coord> dirtyChunks(bool everything) const;
    Meshed meshChunk(const openvdb::Coord& origin) const;
    void dropPiece(const Piece& piece);
    void addPiece(const openvdb::Coord& origin, Meshed&& meshed);
    void assemble();
    const TriangleMesh& run(bool everything);

    const Clay& mClay;
    std::shared_ptr<ChangeLog> mLog;
    double mIso;
    int mChunkSize;
    bool mNeedsFull = true; ///< nothing meshed yet, or the pieces are not trustworthy

    std::map<openvdb::Coord, Piece> mPieces; ///< chunk origin -> piece; ordered, so assembly is deterministic
    // The shared pool: chunk-border vertices, one slot each, found by their exact position.
    std::vector<openvdb::Vec3s> mSharedPositions;   ///< by slot (world units)
    std::vector<std::uint32_t> mSharedReferences;   ///< by slot: pieces holding it (0: free slot)
    std::vector<openvdb::Index32> mFreeSlots;
    std::unordered_map<PositionKey, openvdb::Index32, PositionHash> mSharedSlots;
    TriangleMesh mMesh;
    IncrementalMeshStats mStats;
};

} // namespace vdbclay
