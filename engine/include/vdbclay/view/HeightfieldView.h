// Fast rendering during interaction (paper §4.2 and §4.3): a heightfield of the clay seen along
// one grid axis. Each row of cells parallel to the axis is searched, from the camera's side, for
// its first node at or above iso; the surface crossing is the linear interpolation between that
// node and the one before it. The result is a depth image, a shaded image and a mesh in which
// extra rays refine the quads where the depth varies quickly and triangles join only points of
// nearby depth, so an object is never joined to one behind it (Figure 4).
//
// §4.3: each row keeps znear and zfar, indices along the row between which its first node lies.
// update() reads the boxes the clay logged since the last update (every voxel whose value
// changed lies in one) and applies the paper's events to the rows they cross, in the order of
// the row: a changed cell closer than znear that now reaches iso becomes znear and zfar; one
// between them that reaches iso becomes zfar; zfar itself falling below iso sends zfar to the
// end of the row. Only then is the row searched, between znear and zfar, and both reset to the
// node found. The paper applies the events while it simulates; here they are applied from the
// log at update time with the densities the cells hold then, which gives the same rows and
// leaves the simulation untouched. Rows no box crosses cost nothing.
#pragma once

#include "vdbclay/core/ChangeLog.h"
#include "vdbclay/core/Clay.h"
#include "vdbclay/core/Mesh.h"

#include <openvdb/openvdb.h>

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace vdbclay {

/// The side the camera looks from: PositiveZ is a camera above the clay looking down -z.
enum class ViewAxis { PositiveX, NegativeX, PositiveY, NegativeY, PositiveZ, NegativeZ };

/// "x", "+x", "-x", ... (case-insensitive); a bare axis means the positive side. Throws
/// InvalidArgument for anything else.
ViewAxis parseViewAxis(const std::string& text);
std::string toString(ViewAxis axis);

struct HeightfieldSettings {
    /// Cells kept around the clay's bounds on every side (>= 1: the first node of every row must
    /// be empty for the interpolation). The scanned box grows, with this margin again, when
    /// matter reaches beyond it.
    int margin = 8;
    /// Voxels: neighbouring points whose depths differ by more are never joined by a triangle.
    double maxJump = 2.0;
    /// Rays per cell side cast in the quads where the depth varies by more than maxJump
    /// (1: no extra rays), in [1, 16].
    int refine = 4;
    /// Run the row searches on several threads (the result is the same either way).
    bool threaded = true;
};

/// What one update() or rebuild() did.
struct HeightfieldStats {
    bool fullScan = false;         ///< every row was searched from the camera (first update, growth, replaced clay)
    std::size_t rows = 0;          ///< rows of the heightfield
    std::size_t rowsTouched = 0;   ///< rows a changed box crosses (all rows in a full scan)
    std::size_t rowsSearched = 0;  ///< rows whose search went past their cached node
    std::size_t rowsChanged = 0;   ///< rows whose first node moved
    std::uint64_t cellsRead = 0;   ///< densities read, the events' and the searches'
    std::size_t boxes = 0;         ///< change boxes read from the log
    double milliseconds = 0.0;
};

class HeightfieldView {
public:
    /// A view of `clay`, which must outlive it, from the `axis` side. The first update() scans
    /// every row. Throws InvalidArgument for settings out of range.
    HeightfieldView(const Clay& clay, ViewAxis axis, const HeightfieldSettings& settings = {});

    /// Brings the rows up to date with the changes logged since the last update (§4.3).
    HeightfieldStats update();
    /// Forgets the cache and searches every row from the camera (the full scan update() avoids).
    /// The domain is kept while it holds the clay, grown otherwise.
    HeightfieldStats rebuild();

    ViewAxis axis() const { return mAxis; }
    const HeightfieldSettings& settings() const { return mSettings; }
    /// The index box the rows cover (empty while the clay is).
    const openvdb::CoordBBox& domain() const { return mDomain; }

    // --- The picture: one pixel per row ---------------------------------------------------
    // Pixel (px, py), py = 0 at the top, is what a camera on the axis side sees there: the up
    // axis is y for the z views and z for the others, the right axis makes the camera
    // right-handed (PositiveZ: x right, y up; NegativeZ: -x right; PositiveY: -x right).
    int width() const { return mWidth; }
    int height() const { return mHeight; }
    /// Index of the row's cell nearest the camera.
    openvdb::Coord rowStart(int px, int py) const;
    /// Index step along a row, away from the camera (e.g. (0, 0, -1) for PositiveZ).
    openvdb::Coord rowStep() const;
    /// Cells per row.
    int rowLength() const { return mLength; }
    /// width * height values, row-major: the world coordinate along the axis of each row's
    /// surface crossing, NaN where the row holds no clay.
    const std::vector<float>& depth() const { return mDepth; }
    /// Index along the row (0 = nearest the camera) of each row's first node at or above iso,
    /// rowLength() where there is none.
    const std::vector<std::int32_t>& firstNodes() const { return mFirst; }

    /// The heightfield surface in world units, triangles counter-clockwise seen from the camera.
    TriangleMesh mesh() const;
    /// A shaded picture (width * height * 3 RGB bytes, row-major): Lambert and ambient light
    /// from the depth's slopes; rows without clay are the background.
    std::vector<std::uint8_t> image() const;

private:
    struct RowChanges;  // the changed stretch of each row an update must look at
    class MeshBuilder;  // mesh()'s state while it walks the picture's quads

    HeightfieldStats fullScan(openvdb::CoordBBox domain);
    void setDomain(const openvdb::CoordBBox& domain);
    openvdb::CoordBBox domainHolding(const openvdb::CoordBBox& bounds) const;
    /// update()'s growth check: the domain the changed boxes need, the current one if they
    /// reach no further than its rim.
    openvdb::CoordBBox domainAfter(const std::vector<openvdb::CoordBBox>& boxes) const;
    RowChanges rowChanges(const std::vector<openvdb::CoordBBox>& boxes) const;
    /// Applies §4.3's events to the touched rows and searches them; fills the stats' counts.
    void updateRows(const RowChanges& changes, HeightfieldStats& stats);

    const Clay& mClay;
    std::shared_ptr<ChangeLog> mLog;
    ViewAxis mAxis;
    HeightfieldSettings mSettings;
    int mAxisIndex, mRightIndex, mUpIndex; // x = 0, y = 1, z = 2
    int mRightSign;                        // +1 when px grows with the right axis' index
    bool mFromPositive;                    // the camera on the + side: rows run down the axis
    openvdb::CoordBBox mDomain;
    int mWidth = 0, mHeight = 0, mLength = 0;
    bool mScanned = false;
    std::vector<std::int32_t> mFirst; // znear = zfar = the first node, between updates
    std::vector<float> mDepth;
};

} // namespace vdbclay
