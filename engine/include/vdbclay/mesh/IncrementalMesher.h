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
// - A chunk is meshed by a loop over its own edges, on a dense copy of its voxels and a margin
//   of 2, with OpenVDB's own per-cell functions (sign correction, cell points): the vertices
//   come from the same voxel values through the same code as in a full remesh, so they are
//   bitwise equal to the full remesh's. A vertex whose quads belong to two chunks is shared
//   and recognised by its position.
// - The mesh is edited in place: a re-meshed chunk's new piece takes the places its old one
//   leaves, so an update costs what it re-meshes, not the size of the whole mesh.
#pragma once

#include "vdbclay/core/Clay.h"
#include "vdbclay/core/ChangeLog.h"
#include "vdbclay/core/Mesh.h"

#include <openvdb/openvdb.h>

#include <cstddef>
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <unordered_map>
#include <utility>
#include <vector>

namespace vdbclay {

/// What the last update (or full remesh) did. Times in milliseconds.
struct IncrementalMeshStats {
    bool full = false;              ///< every chunk was re-meshed (first update, clay replaced, fullRemesh)
    std::size_t dirtyBoxes = 0;     ///< change boxes read from the clay's log
    std::size_t chunksRemeshed = 0; ///< chunks meshed again (including those found empty)
    std::size_t chunksKept = 0;     ///< chunks holding surface that were kept as they were
    std::size_t chunks = 0;         ///< chunks holding surface after the update
    /// Chunks meshed by OpenVDB's VolumeToMesh instead of the mesher's own cell loop: those whose
    /// grid holds inactive values at or above the iso (never the case for the clay's own edits).
    std::size_t chunksByVolumeToMesh = 0;
    std::size_t vertices = 0, triangles = 0; ///< of the mesh returned
    std::size_t sharedVertices = 0; ///< vertices used by the quads of more than one chunk
    double meshMilliseconds = 0.0;     ///< meshing the re-meshed chunks
    double weldMilliseconds = 0.0; ///< dropping the old pieces from the mesh and welding the new ones in
    double totalMilliseconds = 0.0;
};

class IncrementalMesher {
public:
    /// Meshes `clay`, which must outlive the mesher, at `iso` (the clay's iso by default, in
    /// (0, 1)). chunkSize: voxels along a chunk's edge, a power of two in [8, 256] (32 by
    /// default: the benchmark's press re-meshes 8 chunks of 32^3 in about 1 ms; at 16 its
    /// change boxes, whole 8^3 blocks grown by 2 voxels, reach 44-48 chunks and it takes about
    /// twice as long, at 64 ten to fifteen times). Nothing is meshed until the first update().
    explicit IncrementalMesher(const Clay& clay, std::optional<double> iso = std::nullopt, int chunkSize = 32);
    ~IncrementalMesher();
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
    struct Piece;  // one chunk's share of the mesh
    struct Meshed; // one chunk's fresh polygons, before they are welded in

    struct PositionKey {
        std::uint32_t x, y, z;
        bool operator==(const PositionKey& o) const { return x == o.x && y == o.y && z == o.z; }
    };
    struct PositionHash {
        std::size_t operator()(const PositionKey& k) const;
    };
    /// Who holds an element of the mesh: a piece and the element's index in it, or (piece
    /// null, for a vertex) the shared border vertex `local`.
    struct Holder {
        Piece* piece;
        openvdb::Index32 local;
    };
    /// A vertex of a chunk border, used by the pieces of up to eight chunks.
    struct SharedVertex {
        openvdb::Index32 index = 0; ///< in the mesh's vertices
        std::vector<std::pair<Piece*, openvdb::Index32>> users; ///< pieces and their local index of it
    };

    std::vector<openvdb::Coord> dirtyChunks(bool everything) const;
    Meshed meshChunk(const openvdb::Coord& origin) const;
    Meshed meshChunkWithVolumeToMesh(const openvdb::Coord& origin) const;
    void detachPiece(Piece& piece);
    void addPiece(const openvdb::Coord& origin, Meshed&& meshed);
    void removeLeftovers();
    openvdb::Index32 placeVertex(const openvdb::Vec3s& position, Holder holder);
    void removeVertex(openvdb::Index32 index);
    void removeTriangle(openvdb::Index32 index);
    void rewriteTrianglesOf(Piece& piece, openvdb::Index32 localVertex);
    void clearAll();
    const TriangleMesh& run(bool everything);

    const Clay& mClay;
    std::shared_ptr<ChangeLog> mLog;
    double mIso;
    int mChunkSize;
    bool mNeedsFull = true; ///< nothing meshed yet, or the pieces are not trustworthy

    // The mesh is kept as it is returned and edited in place: a piece's triangles and
    // interior vertices are appended when it is added and swap-removed when it is dropped,
    // and the holders say whose index to fix when an element moves.
    std::map<openvdb::Coord, std::unique_ptr<Piece>> mPieces; ///< chunk origin -> piece (stable addresses)
    std::vector<SharedVertex> mShared;
    std::vector<openvdb::Index32> mFreeShared;
    std::unordered_map<PositionKey, openvdb::Index32, PositionHash> mSharedByPosition;
    std::vector<Holder> mVertexHolders, mTriangleHolders; ///< parallel to the mesh's arrays
    // During an update: places the dropped pieces left, and shared vertices they alone used.
    std::vector<openvdb::Index32> mFreeVertices, mFreeTriangles, mOrphans;
    TriangleMesh mMesh;
    IncrementalMeshStats mStats;
};

} // namespace vdbclay
