#include "io/GridReader.h"

#include "vdbclay/core/Errors.h"

#include <openvdb/io/Archive.h>
#include <openvdb/io/Compression.h>
#include <openvdb/io/DelayedLoadMetadata.h>
#include <openvdb/io/GridDescriptor.h>
#include <openvdb/io/io.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <map>
#include <mutex>
#include <sstream>
#include <type_traits>

namespace vdbclay::io_detail {

namespace {

/// Reads the fields of a .vdb stream that OpenVDB would take on trust, with bounds: sizes that
/// would make it allocate gigabytes, a version it would read with a warning on stdout.
class BoundedReader {
public:
    BoundedReader(std::istream& is, const std::string& source) : mIs(is), mSource(source)
    {
        const std::streamoff at = is.tellg();
        is.seekg(0, std::ios::end);
        mEnd = is.tellg();
        is.seekg(at);
    }

    [[noreturn]] void fail(const std::string& what) const { throw IoError(mSource + " " + what); }

    template <typename T>
    T read()
    {
        T value{};
        mIs.read(reinterpret_cast<char*>(&value), sizeof(T));
        if (!mIs) fail("is truncated: it ends inside its header or a grid's descriptor");
        return value;
    }
    /// A field of `bytes` must fit in what is left of the stream: OpenVDB makes (and zero-fills)
    /// a buffer of the size it reads before reading into it.
    void requireLeft(std::uint64_t bytes)
    {
        const std::streamoff at = mIs.tellg();
        if (at < 0 || double(bytes) > double(mEnd - at))
            fail("is truncated or corrupt: it announces a field of " + std::to_string(bytes) + " bytes where "
                 + std::to_string(at < 0 ? 0 : mEnd - at) + " are left");
    }
    void skip(std::uint64_t bytes)
    {
        requireLeft(bytes);
        mIs.ignore(std::streamsize(bytes));
        if (!mIs) fail("is truncated: it ends inside its header");
    }
    std::string text()
    {
        const auto size = read<std::uint32_t>();
        if (size > 4096) fail("is corrupt: it holds a name of " + std::to_string(size) + " bytes");
        requireLeft(size);
        std::string s(size, '\0');
        mIs.read(s.data(), std::streamsize(size));
        if (!mIs) fail("is truncated: it ends inside its header or a grid's descriptor");
        return s;
    }

    /// The header as OpenVDB's Archive writes it, up to the grid count: magic, format version
    /// (222..224: OpenVDB would load a newer one with a warning), sizes of the file's metadata.
    void checkHeader()
    {
        if (read<std::int64_t>() != openvdb::OPENVDB_MAGIC) fail("is not a .vdb file (its first bytes are not VDB's)");
        const auto version = read<std::uint32_t>();
        if (version < openvdb::OPENVDB_FILE_VERSION_NODE_MASK_COMPRESSION || version > openvdb::OPENVDB_FILE_VERSION)
            fail("has file format version " + std::to_string(version) + "; this OpenVDB reads versions "
                 + std::to_string(openvdb::OPENVDB_FILE_VERSION_NODE_MASK_COMPRESSION) + " to "
                 + std::to_string(openvdb::OPENVDB_FILE_VERSION));
        read<std::uint32_t>(); // the library's major and minor version
        read<std::uint32_t>();
        read<char>();  // whether grid offsets are stored
        skip(36);      // the UUID, as text
        metadata(); // the file's
        if (read<std::int32_t>() < 1) fail("holds no grids");
        mIs.clear();
        mIs.seekg(0);
    }

    /// A grid's fields before its topology, as Archive::readGrid reads them: its compression
    /// flags, its metadata and its transform's map type (OpenVDB makes a string of the length the
    /// file gives: 4 GiB for a patched one). Leaves the stream where it was.
    void checkGridHeader()
    {
        const std::streamoff start = mIs.tellg();
        read<std::uint32_t>();
        metadata();
        text();
        mIs.clear();
        mIs.seekg(start);
    }

    /// Metadata entries: name, type, and a value of the size given, walked as OpenVDB's
    /// MetaMap::readMeta reads them. It takes the count as unsigned (a count the walk once read as
    /// negative, and so as none, made OpenVDB read the next bytes as 4 billion entries, of names
    /// up to 2 GB: 5.9 GB resident for a 21 KB file), and a registered type's value with that
    /// type's reader, whatever size the entry gives (an int32 reads 4 bytes): a value of another
    /// size would put OpenVDB out of step with this walk.
    void metadata()
    {
        const auto entries = read<std::uint32_t>();
        const std::streamoff at = mIs.tellg();
        constexpr std::uint64_t kEntryBytes = 12; // the name's and type's lengths, the value's size
        if (at < 0 || double(entries) * kEntryBytes > double(mEnd - at))
            fail("is truncated or corrupt: it announces " + std::to_string(entries) + " metadata entries ("
                 + std::to_string(kEntryBytes) + " bytes each at least) where " + std::to_string(at < 0 ? 0 : mEnd - at)
                 + " bytes are left");
        for (std::uint32_t m = 0; m < entries; ++m) {
            const std::string name = text(), type = text();
            const auto size = read<std::uint32_t>();
            if (openvdb::Metadata::isRegisteredType(type)) requireValueReadsAs(name, type, size);
            else skip(size);
        }
    }

    /// Reads a value of a registered metadata type as OpenVDB does (its own reader, from a copy of
    /// the `size` bytes the entry gives), which must take exactly those bytes.
    void requireValueReadsAs(const std::string& name, const std::string& type, std::uint32_t size)
    {
        requireLeft(size);
        std::string value(sizeof(size) + size, '\0');
        std::memcpy(value.data(), &size, sizeof(size));
        mIs.read(value.data() + sizeof(size), std::streamsize(size));
        if (!mIs) fail("is truncated: it ends inside its header or a grid's descriptor");
        std::istringstream copy(value, std::ios::binary);
        openvdb::Metadata::createMetadata(type)->read(copy);
        const std::streamoff taken = copy ? std::streamoff(copy.tellg()) - std::streamoff(sizeof(size)) : -1;
        if (taken != std::streamoff(size))
            fail("is corrupt: its metadata \"" + name + "\" of type " + type + " gives a value of "
                 + std::to_string(size) + " bytes, which OpenVDB reads as "
                 + (taken < 0 ? std::string("more") : std::to_string(taken)) + " bytes");
    }

private:
    std::istream& mIs;
    const std::string& mSource;
    std::streamoff mEnd = 0;
};

/// A grid descriptor read with bounds, before OpenVDB reads it: name, type, offsets.
struct Descriptor {
    std::string name, type;
    std::int64_t gridPos = 0, endPos = 0;
};

bool isFloatTree(const std::string& type)
{
    const std::string expected = openvdb::FloatGrid::gridType();
    return type == expected || type == expected + "_HalfFloat";
}

std::string displayName(const std::string& uniqueName) { return openvdb::io::GridDescriptor::nameAsString(uniqueName); }

/// The metadata OpenVDB's readers find through the stream (format version, compression). The
/// stream holds a pointer to the shared pointer itself, so both live here, and the stream lets go
/// of them before they die, also when reading throws.
class StreamMetadataScope {
public:
    explicit StreamMetadataScope(std::istream& is) : mIs(is) {}
    ~StreamMetadataScope() { openvdb::io::clearStreamMetadataPtr(mIs); }
    StreamMetadataScope(const StreamMetadataScope&) = delete;
    StreamMetadataScope& operator=(const StreamMetadataScope&) = delete;

    void attach() { openvdb::io::setStreamMetadataPtr(mIs, mMetadata, /*transfer=*/false); }

private:
    std::istream& mIs;
    openvdb::io::StreamMetadata::Ptr mMetadata = std::make_shared<openvdb::io::StreamMetadata>();
};

/// Makes every failed read throw while OpenVDB reads. Its readers take counts from the file and
/// loop on them without looking at the stream (a root node's tile and child counts, up to 2^32,
/// each child a node of 262 KB made before its read); most loops end at a decompression error,
/// but a read past the end now ends any of them at its first turn.
class ThrowOnFailedReads {
public:
    explicit ThrowOnFailedReads(std::istream& is) : mIs(is), mBefore(is.exceptions())
    {
        mIs.exceptions(std::ios::failbit | std::ios::badbit);
    }
    ~ThrowOnFailedReads()
    {
        mIs.clear(mIs.rdstate() & std::ios::eofbit); // restoring the mask must not throw
        mIs.exceptions(mBefore);
    }
    ThrowOnFailedReads(const ThrowOnFailedReads&) = delete;
    ThrowOnFailedReads& operator=(const ThrowOnFailedReads&) = delete;

private:
    std::istream& mIs;
    std::ios::iostate mBefore;
};

/// A float grid's topology walked before OpenVDB reads it. OpenVDB 10.0's RootNode::readTopology
/// makes each of the root's children (the upper internal node, 264 KB) with new and files it in
/// the root only when the child's read returns: a read that throws inside it (a file cut there, a
/// chunk refused, a stream that does not decompress) leaks the node and every node under it. The
/// walk reads the same bytes first with OpenVDB's own readers of a node's parts (NodeMask::load,
/// io::readCompressedValues, so the same chunk checks and codecs), into buffers it owns, and
/// throws where nothing is held; OpenVDB then reads bytes that are known to read. Leaves'
/// topology is their value mask; their buffers come after the topology, read into a tree the grid
/// already owns. The stream's settings (format version, compression) are those OpenVDB has set
/// for this grid by the time it reads the topology, and it throws on a failed read
/// (ThrowOnFailedReads), so every read of the walk either reads or throws. The background pointer
/// the nodes' values are read against points at the walk's copy meanwhile, then back.
class TopologyWalk {
public:
    TopologyWalk(std::istream& is, bool fromHalf) : mIs(is), mFromHalf(fromHalf) {}

    void run()
    {
        const std::streamoff start = mIs.tellg();
        const void* const background = openvdb::io::getGridBackgroundValuePtr(mIs);
        try {
            root();
        } catch (...) {
            openvdb::io::setGridBackgroundValuePtr(mIs, background);
            throw;
        }
        openvdb::io::setGridBackgroundValuePtr(mIs, background);
        mIs.seekg(start);
    }

private:
    using Root = openvdb::FloatTree::RootNodeType;
    using Upper = Root::ChildNodeType;
    using Lower = Upper::ChildNodeType;
    using Leaf = Lower::ChildNodeType;

    template <typename T>
    T read()
    {
        T value{};
        mIs.read(reinterpret_cast<char*>(&value), sizeof(T));
        return value;
    }

    /// As Tree::readTopology and RootNode::readTopology read it (format 222 and later): the buffer
    /// count, the background (which the nodes' compressed values use), the tiles and the children.
    void root()
    {
        read<std::int32_t>();
        mBackground = read<float>();
        openvdb::io::setGridBackgroundValuePtr(mIs, &mBackground);
        const auto tiles = read<openvdb::Index32>(), children = read<openvdb::Index32>();
        constexpr std::streamoff kTileBytes = 3 * sizeof(std::int32_t) + sizeof(float) + 1;
        requireLeft(double(tiles) * kTileBytes, "its root's " + std::to_string(tiles) + " tiles");
        for (openvdb::Index32 n = 0; n < tiles; ++n) {
            requireAligned(read<openvdb::Coord>(), "tile");
            mIs.seekg(kTileBytes - std::streamoff(sizeof(openvdb::Coord)), std::ios::cur);
        }
        for (openvdb::Index32 n = 0; n < children; ++n) {
            requireAligned(read<openvdb::Coord>(), "child node");
            node<Upper>();
        }
    }

    /// OpenVDB keeps a root tile or child at the coordinate the file gives. One off the grid of
    /// its size (4096) covers a box across four to eight of the root's cells: the loader's
    /// conversions then fill it as leaves (a 21 KB file so asked 2 GB, found by the fuzz target),
    /// and the tree's lookups, which assume the grid, would not find it.
    void requireAligned(const openvdb::Coord& origin, const char* what)
    {
        constexpr int kMask = int(Upper::DIM) - 1;
        if ((origin.x() & kMask) || (origin.y() & kMask) || (origin.z() & kMask)) {
            std::ostringstream s;
            s << "its root holds a " << what << " at " << origin << ", which is not a multiple of " << Upper::DIM;
            throw IoError(s.str());
        }
    }

    /// As InternalNode::readTopology reads it: child and value masks, the values (compressed),
    /// then each child's topology.
    template <typename NodeT>
    void node()
    {
        typename NodeT::NodeMaskType childMask, valueMask;
        childMask.load(mIs);
        valueMask.load(mIs);
        std::vector<float>& values = scratch<NodeT>();
        openvdb::io::readCompressedValues(mIs, values.data(), NodeT::NUM_VALUES, valueMask, mFromHalf);
        for (auto child = childMask.beginOn(); child; ++child) {
            if constexpr (std::is_same_v<typename NodeT::ChildNodeType, Leaf>) {
                typename Leaf::NodeMaskType leafMask;
                leafMask.load(mIs);
            } else {
                node<typename NodeT::ChildNodeType>();
            }
        }
    }

    template <typename NodeT>
    std::vector<float>& scratch()
    {
        std::vector<float>& values = std::is_same_v<NodeT, Upper> ? mUpperValues : mLowerValues;
        values.resize(NodeT::NUM_VALUES);
        return values;
    }

    void requireLeft(double bytes, const std::string& what)
    {
        const std::streamoff at = mIs.tellg();
        mIs.seekg(0, std::ios::end);
        const std::streamoff end = mIs.tellg();
        mIs.seekg(at);
        if (bytes > double(end - at))
            throw IoError(what + " take " + std::to_string(std::uint64_t(bytes)) + " bytes where "
                          + std::to_string(end - at) + " are left");
    }

    std::istream& mIs;
    bool mFromHalf;
    float mBackground = 0.0f;
    std::vector<float> mUpperValues, mLowerValues;
};

/// A float grid whose topology is walked (TopologyWalk) before OpenVDB reads it. It lives only
/// while the grid is read: the reader hands on a plain FloatGrid sharing its tree.
class TopologyCheckedGrid final : public openvdb::FloatGrid {
public:
    void readTopology(std::istream& is) override
    {
        TopologyWalk(is, saveFloatAsHalf()).run();
        openvdb::FloatGrid::readTopology(is);
    }
};

/// OpenVDB's reading of a stream (io::Stream's loop), one grid at a time with each descriptor
/// checked first; an Archive to reach its protected readers.
class CheckedArchive : public openvdb::io::Archive {
public:
    CheckedArchive(std::istream& is, const std::string& source)
        : mIs(is), mBounded(is, source), mMetadata(is)
    {}

    std::vector<GridEntry> readAll()
    {
        mBounded.checkHeader();
        readHeader(mIs);
        mMetadata.attach();
        openvdb::io::setVersion(mIs, libraryVersion(), fileVersion());
        openvdb::io::setDataCompression(mIs, compression());
        openvdb::MetaMap().readMeta(mIs);
        const std::int32_t count = readGridCount(mIs);
        std::vector<GridEntry> entries;
        std::vector<openvdb::io::GridDescriptor> descriptors;
        NamedGridMap named;
        for (std::int32_t i = 0; i < count; ++i) {
            if (!mIs) mBounded.fail("is truncated: it announces " + std::to_string(count) + " grids and ends after " + std::to_string(i));
            const std::streamoff start = mIs.tellg();
            const Descriptor peeked = peek();
            if (!isFloatTree(peeked.type)) {
                skipGrid(peeked, start);
                entries.push_back({displayName(peeked.name), peeked.type, nullptr});
                continue;
            }
            mIs.seekg(start);
            openvdb::io::GridDescriptor gd;
            readFloatGrid(gd, peeked, entries);
            descriptors.push_back(gd);
            named[gd.uniqueName()] = entries.back().grid;
        }
        for (const auto& gd : descriptors) connectInstance(gd, named);
        return entries;
    }

private:
    /// Reads a float grid as OpenVDB's Archive does, every read checked.
    void readFloatGrid(openvdb::io::GridDescriptor& gd, const Descriptor& peeked, std::vector<GridEntry>& entries)
    {
        const std::string name = displayName(peeked.name);
        try {
            const ThrowOnFailedReads checked(mIs);
            const openvdb::GridBase::Ptr described = gd.read(mIs);
            if (!openvdb::gridPtrCast<openvdb::FloatGrid>(described))
                mBounded.fail("holds a grid whose float type OpenVDB cannot make");
            auto reading = std::make_shared<TopologyCheckedGrid>();
            reading->setSaveFloatAsHalf(described->saveFloatAsHalf());
            mIs.exceptions(std::ios::goodbit); // the bounded reader reports its own failures
            mBounded.checkGridHeader();
            mIs.exceptions(std::ios::failbit | std::ios::badbit);
            readGrid(reading, gd, mIs);
            entries.push_back({gd.gridName(), peeked.type, reading->copy()});
        } catch (const IoError& e) { // a chunk size refused by requireChunkFits, thrown from inside OpenVDB
            mBounded.fail("is corrupt: in the grid \"" + name + "\", " + e.what());
        } catch (const std::ios_base::failure&) {
            mBounded.fail("is truncated or corrupt: the grid \"" + name + "\" announces more data than the file holds");
        } catch (const std::bad_alloc&) {
            // OpenVDB allocates a compressed block by the size the file gives before reading it
            // (found by the fuzz target: 64 TiB asked by a 25 KB file).
            mBounded.fail("cannot be read: its grid \"" + name + "\" asks for more memory than the system gives (a size "
                          "field of a corrupt file, or a grid too large for this machine)");
        }
    }

    Descriptor peek()
    {
        const std::streamoff start = mIs.tellg();
        Descriptor d;
        d.name = mBounded.text();
        d.type = mBounded.text();
        if (fileVersion() >= openvdb::OPENVDB_FILE_VERSION_GRID_INSTANCING) mBounded.text();
        d.gridPos = mBounded.read<std::int64_t>();
        mBounded.read<std::int64_t>(); // where its blocks start
        d.endPos = mBounded.read<std::int64_t>();
        mIs.seekg(start);
        return d;
    }

    /// Skips a grid vdbclay does not read, through its end offset, which must lie ahead (so a
    /// file cannot loop its reader back).
    void skipGrid(const Descriptor& d, std::streamoff start)
    {
        const std::string what = "holds the grid \"" + displayName(d.name) + "\" of type " + d.type;
        if (!inputHasGridOffsets())
            mBounded.fail(what + " and no grid offsets to skip it by: vdbclay reads float grids (" + openvdb::FloatGrid::gridType()
                          + "); write the other grids to another file, or with OpenVDB's io::File, which stores offsets");
        if (d.endPos <= start || d.gridPos <= start || d.endPos < d.gridPos) mBounded.fail(what + " and offsets that do not lead past it: it is corrupt");
        mIs.seekg(d.endPos);
        if (!mIs) mBounded.fail(what + " whose end offset lies beyond the file's end: it is truncated or corrupt");
    }

    std::istream& mIs;
    BoundedReader mBounded;
    StreamMetadataScope mMetadata;
};

} // namespace

/// OpenVDB writes a "__delayedload" metadata into every grid (the blosc-compressed sizes of its
/// leaves, for reading them later from a mapped file) and decodes it on reading with blosc, which
/// trusts the sizes in its own header: a patched one read past the metadata's buffer (a heap
/// overflow ASan showed in the fuzz target). vdbclay reads grids whole and never uses it, so the
/// type is unregistered once: OpenVDB then keeps such metadata as unread bytes.
void ignoreDelayedLoadMetadata()
{
    static std::once_flag once;
    std::call_once(once, [] {
        const std::string type = openvdb::io::DelayedLoadMetadata::staticTypeName();
        if (openvdb::Metadata::isRegisteredType(type)) openvdb::Metadata::unregisterType(type);
    });
}

std::vector<GridEntry> readCheckedGrids(std::istream& is, const std::string& source)
{
    openvdb::initialize();
    ignoreDelayedLoadMetadata();
    try {
        return CheckedArchive(is, source).readAll();
    } catch (const IoError&) {
        throw;
    } catch (const std::bad_alloc&) {
        throw;
    } catch (const std::exception& e) {
        throw IoError(source + " is not a readable .vdb file (" + e.what() + ")");
    }
}

std::string describeGrid(const GridEntry& entry)
{
    std::string kind = "of type " + entry.type;
    if (entry.grid)
        kind = std::string("float, ") + (entry.grid->getGridClass() == openvdb::GRID_LEVEL_SET ? "level set" : "fog volume");
    return "\"" + entry.name + "\" (" + kind + ")";
}

// --- OpenVDB's compressed chunks, checked before OpenVDB reads them ----------------------------
// io::bloscFromStream and io::unzipFromStream (OpenVDB 10.0) read a chunk's size from the file,
// then, for a negative size (a chunk stored uncompressed), read that many bytes into the node's
// buffer before comparing the size with the buffer's: a heap overflow from any .vdb file (found by
// the fuzz target); for a positive size they allocate it before reading (64 TiB asked by a 25 KB
// file). OpenVDB's readers reach them from its header templates (io::readData), compiled into the
// engine, so the linker routes those calls here (--wrap, engine/CMakeLists.txt), where the size
// is checked against the buffer first: an uncompressed chunk must fill it exactly, a compressed
// one can exceed it only by the codecs' overhead.
// Blosc (1.x) then takes the compressed size from its own 16-byte header, not from OpenVDB's count
// of the bytes it read: a header announcing more than the chunk holds made it read past the
// chunk's heap buffer (found by the fuzz target). Its own decoding is bounded by that header's
// size, so the header must agree with the chunk.
namespace {

constexpr std::size_t kBloscHeaderBytes = 16;

/// The compressed size a blosc chunk's header announces (its little-endian bytes 12-15).
std::uint32_t bloscHeaderCompressedBytes(const unsigned char* header)
{
    std::uint32_t bytes = 0;
    for (int i = 3; i >= 0; --i) bytes = (bytes << 8) | header[12 + i];
    return bytes;
}

void requireBloscHeaderAgrees(std::istream& is, std::int64_t chunkBytes)
{
    if (chunkBytes <= 0) return;  // stored uncompressed: no header
    if (std::uint64_t(chunkBytes) < kBloscHeaderBytes)
        throw IoError("a blosc chunk of " + std::to_string(chunkBytes) + " bytes is shorter than blosc's "
                      + std::to_string(kBloscHeaderBytes) + "-byte header");
    const std::streampos start = is.tellg();
    char header[sizeof(std::int64_t) + kBloscHeaderBytes];
    is.read(header, sizeof(header));
    if (!is) throw IoError("a blosc chunk's header is cut off: the grid ends before its data does");
    is.seekg(start);
    const std::uint32_t announced = bloscHeaderCompressedBytes(reinterpret_cast<const unsigned char*>(header) + 8);
    if (announced != std::uint64_t(chunkBytes))
        throw IoError("a blosc chunk of " + std::to_string(chunkBytes) + " bytes has a header announcing "
                      + std::to_string(announced) + " compressed bytes");
}

/// The chunk's size, once it is known to fit the node's buffer.
std::int64_t requireChunkFits(std::istream& is, std::size_t bufferBytes, const char* codec)
{
    std::int64_t size = 0;
    is.read(reinterpret_cast<char*>(&size), sizeof(size));
    if (!is) throw IoError(std::string("a ") + codec + " chunk's size is cut off: the grid ends before its data does");
    is.seekg(-std::streamoff(sizeof(size)), std::ios::cur);
    const double announced = std::abs(double(size)), buffer = double(bufferBytes);
    const bool fits = size <= 0 ? announced == buffer : announced <= buffer + buffer / 8.0 + 64.0;
    if (!fits)
        throw IoError(std::string("a ") + codec + " chunk announces " + std::to_string(size) + " bytes for a node buffer of "
                      + std::to_string(bufferBytes) + " bytes");
    return size;
}

} // namespace

} // namespace vdbclay::io_detail

extern "C" {
void __real__ZN7openvdb5v10_02io15bloscFromStreamERSiPcm(std::istream&, char*, std::size_t);
void __real__ZN7openvdb5v10_02io15unzipFromStreamERSiPcm(std::istream&, char*, std::size_t);

void __wrap__ZN7openvdb5v10_02io15bloscFromStreamERSiPcm(std::istream& is, char* data, std::size_t bytes)
{
    const std::int64_t chunkBytes = vdbclay::io_detail::requireChunkFits(is, bytes, "blosc");
    if (data) vdbclay::io_detail::requireBloscHeaderAgrees(is, chunkBytes);
    __real__ZN7openvdb5v10_02io15bloscFromStreamERSiPcm(is, data, bytes);
}

void __wrap__ZN7openvdb5v10_02io15unzipFromStreamERSiPcm(std::istream& is, char* data, std::size_t bytes)
{
    vdbclay::io_detail::requireChunkFits(is, bytes, "zip");
    __real__ZN7openvdb5v10_02io15unzipFromStreamERSiPcm(is, data, bytes);
}
}
