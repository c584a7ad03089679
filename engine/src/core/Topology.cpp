// Pieces are counted on the leaves' buffers and masks, not voxel by voxel through accessors: the
// scene counts them every step by default. The old count (a mask grid set cell by cell, then
// OpenVDB's segmentation into one grid per piece) took 161-233 ms on P(256) after one or two
// contact steps, this one 22-34 ms (the same count; tests/cpp/core/test_topology.cpp compares them).
#include "vdbclay/core/Topology.h"

#include <tbb/parallel_for.h>

#include <array>
#include <cstdint>
#include <memory>
#include <numeric>
#include <optional>
#include <unordered_map>
#include <vector>

namespace vdbclay {

namespace {

using openvdb::Coord;
using Leaf = openvdb::FloatTree::LeafNodeType;
using Cells = Leaf::NodeMaskType;

/// Union-find over whole numbers; a set is named by its smallest member, so the sets do not
/// depend on the order the links come in.
class DisjointSets {
public:
    explicit DisjointSets(std::size_t count) : mParent(count) { std::iota(mParent.begin(), mParent.end(), 0u); }

    std::uint32_t find(std::uint32_t x)
    {
        while (mParent[x] != x) x = mParent[x] = mParent[mParent[x]]; // path halving
        return x;
    }
    void join(std::uint32_t a, std::uint32_t b)
    {
        a = find(a);
        b = find(b);
        if (a < b) mParent[b] = a;
        else if (b < a) mParent[a] = b;
    }
    std::size_t setCount()
    {
        std::size_t count = 0;
        for (std::uint32_t x = 0; x < mParent.size(); ++x) count += find(x) == x;
        return count;
    }

private:
    std::vector<std::uint32_t> mParent;
};

/// The pieces inside one leaf block: each cell >= iso labelled with its 6-connected piece within
/// the block (0, 1, ... in the order of their first cells), the others with kNone.
struct LeafPieces {
    static constexpr std::uint16_t kNone = 0xffff;
    using Labels = std::array<std::uint16_t, Leaf::SIZE>;
    // Only a leaf that is neither full nor empty keeps labels: the memory follows the surface.
    std::unique_ptr<Labels> label;
    std::uint32_t count = 0;
    bool full = false;
    std::uint16_t at(int offset) const
    {
        return full ? 0 : label ? (*label)[std::size_t(offset)] : kNone;
    }
};

Cells cellsAtIso(const Leaf& leaf, float iso)
{
    Cells cells;
    const float* v = leaf.buffer().data();
    for (openvdb::Index i = 0; i < Leaf::SIZE; ++i)
        if (v[i] >= iso) cells.setOn(i);
    cells &= leaf.getValueMask();
    return cells;
}

void labelLeaf(const Cells& cells, LeafPieces& out)
{
    if (cells.isOn()) { // an interior leaf: one piece (the common case inside deformed clay)
        out.full = true;
        out.count = 1;
        return;
    }
    if (cells.isOff()) return; // no matter: no piece
    out.label = std::make_unique<LeafPieces::Labels>();
    LeafPieces::Labels& label = *out.label;
    label.fill(LeafPieces::kNone);
    // Within a block the offset is x * 64 + y * 8 + z; a cell joins its -z, -y and -x neighbours.
    std::array<std::uint16_t, Leaf::SIZE> parent;
    std::iota(parent.begin(), parent.end(), std::uint16_t(0));
    const auto find = [&](std::uint16_t x) {
        while (parent[x] != x) x = parent[x] = parent[parent[x]];
        return x;
    };
    const auto join = [&](std::uint16_t a, std::uint16_t b) {
        a = find(a);
        b = find(b);
        if (a != b) parent[std::max(a, b)] = std::min(a, b);
    };
    for (std::uint16_t i = 0; i < Leaf::SIZE; ++i) {
        if (!cells.isOn(i)) continue;
        if ((i & 7) && cells.isOn(i - 1)) join(i, i - 1);
        if ((i & 56) && cells.isOn(i - 8)) join(i, i - 8);
        if (i >= 64 && cells.isOn(i - 64)) join(i, i - 64);
    }
    out.count = 0;
    for (std::uint16_t i = 0; i < Leaf::SIZE; ++i) {
        if (!cells.isOn(i)) continue;
        const std::uint16_t root = find(i);
        label[i] = root == i ? std::uint16_t(out.count++) : label[root];
    }
}

/// Every piece of every leaf and every tile >= iso is a node; touching nodes are joined.
class PieceGraph {
public:
    PieceGraph(const openvdb::FloatGrid& density, float iso) : mTree(density.tree()), mIso(iso)
    {
        mTree.getNodes(mLeaves);
        mPieces.resize(mLeaves.size());
        tbb::parallel_for(std::size_t(0), mLeaves.size(),
                          [&](std::size_t i) { labelLeaf(cellsAtIso(*mLeaves[i], mIso), mPieces[i]); });
        mFirst.resize(mLeaves.size() + 1, 0);
        for (std::size_t i = 0; i < mLeaves.size(); ++i) {
            mFirst[i + 1] = mFirst[i] + mPieces[i].count;
            mLeafAt.emplace(mLeaves[i]->origin(), std::uint32_t(i));
        }
        collectTiles();
    }

    std::size_t count()
    {
        DisjointSets sets(mFirst.back() + mTiles.size());
        for (std::size_t i = 0; i < mLeaves.size(); ++i) joinLeafFaces(sets, i);
        for (std::size_t t = 0; t < mTiles.size(); ++t) joinTileFaces(sets, t);
        return sets.setCount();
    }

private:
    struct Tile {
        Coord origin;
        int dim;
    };

    void collectTiles()
    {
        auto it = mTree.cbeginValueOn();
        it.setMaxDepth(openvdb::FloatTree::ValueOnCIter::LEAF_DEPTH - 1);
        for (; it; ++it) {
            if (!(*it >= mIso)) continue;
            openvdb::CoordBBox box;
            it.getBoundingBox(box);
            mTileAt.emplace(TileKey{box.min(), box.dim().x()}, std::uint32_t(mTiles.size()));
            mTiles.push_back({box.min(), box.dim().x()});
        }
    }

    /// The width of the tile holding `c` (0 when `c` is in a leaf or in no node).
    int tileDimAt(const Coord& c) const
    {
        static constexpr int kDims[] = {int(openvdb::FloatTree::RootNodeType::ChildNodeType::DIM),
                                        int(openvdb::FloatTree::RootNodeType::ChildNodeType::ChildNodeType::DIM),
                                        int(Leaf::DIM)};
        const int depth = mTree.getValueDepth(c);
        return depth >= 0 && depth < int(openvdb::FloatTree::DEPTH) - 1 ? kDims[depth] : 0;
    }

    /// The node of the tile >= iso holding `c`, if `c` lies in one.
    std::optional<std::uint32_t> tileNodeAt(const Coord& c, int dim) const
    {
        if (dim == 0) return std::nullopt;
        const Coord origin(c.x() & ~(dim - 1), c.y() & ~(dim - 1), c.z() & ~(dim - 1));
        const auto found = mTileAt.find(TileKey{origin, dim}); // only the active tiles >= iso are there
        if (found == mTileAt.end()) return std::nullopt;
        return std::uint32_t(mFirst.back() + found->second);
    }

    /// Joins the pieces of leaf `i` to those across its faces: the leaves after it along +x, +y,
    /// +z (each pair of leaves is seen once) and the tiles on all six sides.
    void joinLeafFaces(DisjointSets& sets, std::size_t i)
    {
        const LeafPieces& mine = mPieces[i];
        if (mine.count == 0) return;
        const Coord origin = mLeaves[i]->origin();
        for (int axis = 0; axis < 3; ++axis) {
            const int stride = axis == 0 ? 64 : axis == 1 ? 8 : 1;
            for (int sign : {1, -1}) {
                Coord next = origin;
                next[axis] += sign * int(Leaf::DIM);
                const auto leaf = mLeafAt.find(next);
                if (leaf != mLeafAt.end()) {
                    if (sign > 0) joinLeaves(sets, i, leaf->second, stride);
                    continue;
                }
                const std::optional<std::uint32_t> tile = tileNodeAt(next, tileDimAt(next));
                if (!tile) continue;
                const int face = sign > 0 ? 7 * stride : 0;
                std::uint16_t last = LeafPieces::kNone; // a face is mostly one piece: join it once
                forFaceOffsets(stride, [&](int base) {
                    const std::uint16_t l = mine.at(base + face);
                    if (l == LeafPieces::kNone || l == last) return;
                    sets.join(std::uint32_t(mFirst[i] + l), *tile);
                    last = l;
                });
            }
        }
    }

    void joinLeaves(DisjointSets& sets, std::size_t i, std::size_t j, int stride)
    {
        const LeafPieces& a = mPieces[i];
        const LeafPieces& b = mPieces[j];
        if (b.count == 0) return;
        if (a.full && b.full) {
            sets.join(std::uint32_t(mFirst[i]), std::uint32_t(mFirst[j]));
            return;
        }
        std::uint32_t last = ~0u; // the pair last joined: a face is mostly one pair of pieces
        forFaceOffsets(stride, [&](int base) {
            const std::uint16_t la = a.at(base + 7 * stride), lb = b.at(base);
            if (la == LeafPieces::kNone || lb == LeafPieces::kNone) return;
            const std::uint32_t pair = std::uint32_t(la) << 16 | lb;
            if (pair == last) return;
            sets.join(std::uint32_t(mFirst[i] + la), std::uint32_t(mFirst[j] + lb));
            last = pair;
        });
    }

    /// Calls f(offset) for the 64 offsets of a block's face across the axis of `stride`, on its
    /// low side (add 7 * stride for the high side).
    template<typename F>
    static void forFaceOffsets(int stride, F&& f)
    {
        const int u = stride == 64 ? 8 : 64, v = stride == 1 ? 8 : 1;
        for (int a = 0; a < 8; ++a)
            for (int b = 0; b < 8; ++b) f(a * u + b * v);
    }

    /// Joins tile `t` to the tiles after it along +x, +y, +z (leaves joined it from their side).
    void joinTileFaces(DisjointSets& sets, std::size_t t)
    {
        const Tile& tile = mTiles[t];
        const std::uint32_t node = std::uint32_t(mFirst.back() + t);
        const int step = int(Leaf::DIM); // the finest tile: every row of blocks along the face is looked at
        for (int axis = 0; axis < 3; ++axis) {
            const int u = (axis + 1) % 3, v = (axis + 2) % 3;
            Coord c = tile.origin;
            c[axis] += tile.dim;
            for (int a = 0; a < tile.dim; a += step)
                for (int b = 0; b < tile.dim;) {
                    Coord p = c;
                    p[u] += a;
                    p[v] += b;
                    const int dim = tileDimAt(p);
                    if (const std::optional<std::uint32_t> other = tileNodeAt(p, dim)) sets.join(node, *other);
                    // Along the row, the next block not in the same tile.
                    b = dim > step ? ((p[v] & ~(dim - 1)) + dim) - c[v] : b + step;
                }
        }
    }

    struct TileKey {
        Coord origin;
        int dim;
        bool operator==(const TileKey& o) const { return origin == o.origin && dim == o.dim; }
    };
    struct TileKeyHash {
        std::size_t operator()(const TileKey& k) const
        {
            return std::hash<Coord>()(k.origin) ^ (std::size_t(k.dim) * 0x9e3779b97f4a7c15ull);
        }
    };

    const openvdb::FloatTree& mTree;
    const float mIso;
    std::vector<const Leaf*> mLeaves;
    std::vector<LeafPieces> mPieces;
    std::vector<std::size_t> mFirst; // node of each leaf's first piece; the tiles' nodes follow the last
    std::unordered_map<Coord, std::uint32_t> mLeafAt;
    std::vector<Tile> mTiles;
    std::unordered_map<TileKey, std::uint32_t, TileKeyHash> mTileAt;
};

} // namespace

std::size_t countComponents(const openvdb::FloatGrid& density, double iso)
{
    return PieceGraph(density, float(iso)).count();
}

} // namespace vdbclay
