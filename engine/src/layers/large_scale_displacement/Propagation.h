// Layer 1 (§3.1), the pseudo-distance field of one source: from the cells it holds through
// the clay, each step into a cell adding 1 / density, up to the border, the cells of the other
// sources and the limits of a finite reach. Cell by cell in Dijkstra's order: what a finite
// reach needs (it stops at a distance, and the immobile set's field only enters where a tool
// reached). Under the paper's rule BlockSweeps.h computes the same fields block by block.
#pragma once

#include "layers/large_scale_displacement/Attachments.h"

#include <cstdint>
#include <functional>
#include <limits>
#include <optional>
#include <queue>
#include <stdexcept>
#include <vector>

namespace vdbclay::detail::large_scale {

using openvdb::Coord;

inline constexpr float kFar = std::numeric_limits<float>::infinity();

/// The pseudo-distance field of one source (§3.1) and the distances at which it met the others.
struct Propagation {
    BlockArray<float> distance{kFar};
    std::vector<double> toSource;   // pseudo-distance to each other source's cells
    std::vector<Coord> metImmobile; // cells of the immobile set met (finite reach only)
};

/// Limits of one propagation: how far it may go, and (for the immobile set under a finite
/// reach) which cells it may enter.
struct PropagationLimits {
    float maxDistance = kFar;
    const std::vector<Propagation>* within = nullptr; // enter only cells these reach
    std::size_t withinCount = 0;
    bool recordImmobile = false;
};

/// Dijkstra's order, with buckets instead of a heap (Dinitz): every step into a cell adds
/// 1 / density >= `width`, so no cell of a bucket can lower another cell of the same bucket
/// and a bucket's cells may settle in any order. The distances are those of a binary heap,
/// bit for bit (each is the least of the same float sums), at the cost of a vector push per
/// cell instead of a heap operation. Buckets beyond a ring's horizon wait in a small heap.
class BucketQueue {
public:
    explicit BucketQueue(double width) : mScale(1.0 / width), mRing(kRing) {}

    std::uint64_t bucketOf(float distance) const { return std::uint64_t(double(distance) * mScale); }
    void push(float distance, CellId cell)
    {
        const std::uint64_t b = bucketOf(distance);
        if (b - mCurrent < kRing) {
            mRing[b & (kRing - 1)].push_back(cell);
            ++mInRing;
        } else {
            mFar.emplace(b, cell);
        }
    }
    /// The next bucket's cells, or false when none is left.
    bool next(std::vector<CellId>& out, std::uint64_t& bucket)
    {
        out.clear();
        while (true) {
            if (mInRing == 0) {
                if (mFar.empty()) return false;
                mCurrent = mFar.top().first;
            }
            while (!mFar.empty() && mFar.top().first - mCurrent < kRing) {
                mRing[mFar.top().first & (kRing - 1)].push_back(mFar.top().second);
                ++mInRing;
                mFar.pop();
            }
            auto& cells = mRing[mCurrent & (kRing - 1)];
            bucket = mCurrent++;
            if (cells.empty()) continue;
            mInRing -= cells.size();
            out.swap(cells);
            return true;
        }
    }

private:
    static constexpr std::uint64_t kRing = 1024;
    double mScale;
    std::uint64_t mCurrent = 0;
    std::size_t mInRing = 0;
    std::vector<std::vector<CellId>> mRing;
    using Far = std::pair<std::uint64_t, CellId>;
    std::priority_queue<Far, std::vector<Far>, std::greater<Far>> mFar;
};

/// One propagation with a bucket width (§3.1): from a source's cells, through the clay in
/// Dijkstra's order, each step into a cell adding 1 / density, stopping at the clay's border, at
/// the cells of the other sources (recording the distance met) and at the limits. A class so
/// that the hot loop's state (the queue, the two block views) is shared by its small steps
/// without a call through a pointer.
class Propagator {
public:
    Propagator(int source, int sourceCount, int immobile, Owners& ownerOf, ClayBlocks& blocks, float border,
               const PropagationLimits& limits, float width)
        : mSource(source), mImmobile(immobile), mOwnerOf(ownerOf), mBlocks(blocks), mBorder(border),
          mLimits(limits), mWidth(width), mQueue(width)
    {
        mField.toSource.assign(sourceCount, double(kFar));
    }

    /// The field from `seeds`; empty when a step into some cell was shorter than the width (a
    /// density above 1 / width), so the caller retries with a finer width.
    std::optional<Propagation> run(const std::vector<Coord>& seeds)
    {
        for (const Coord& s : seeds) {
            const CellId c = mBlocks.idOf(s);
            mField.distance[c] = 0.0f;
            mQueue.push(0.0f, c);
        }
        std::vector<CellId> bucket;
        std::uint64_t current;
        while (mQueue.next(bucket, current))
            for (const CellId c : bucket)
                if (!settle(c, current)) return std::nullopt;
        return std::move(mField);
    }

private:
    // Most neighbours lie in the cell's own block: its arrays are looked up once per cell, and
    // those of the last other block met are kept too.
    struct BlockView {
        std::uint32_t block = kNoBlock;
        const float* density = nullptr;
        const std::int32_t* attached = nullptr;
        float* distance = nullptr; // nullptr: no distance in this block yet
    };

    void look(std::uint32_t b, BlockView& view)
    {
        if (view.block == b) return;
        view.block = b;
        view.density = mBlocks.block(b).density;
        view.attached = mOwnerOf.attachedOf(b);
        view.distance = mField.distance.find(b);
    }

    /// Steps from a cell of the bucket `current` into its six neighbours; false: a step was
    /// shorter than the width.
    bool settle(CellId c, std::uint64_t current)
    {
        const std::uint32_t cb = blockOf(c);
        look(cb, mCentre);
        const float d = mCentre.distance[offsetOf(c)]; // queued, so it has a distance
        // An entry left behind when the cell came nearer, into a bucket already done. (A
        // cell lowered within its bucket settles twice, the second time changing nothing.)
        if (mQueue.bucketOf(d) != current) return true;
        for (int dir = 0; dir < kFaceDirections; ++dir)
            if (!stepInto(mBlocks.neighbour(c, dir), cb, d)) return false;
        return true;
    }

    /// The step from a cell of block `cb` at distance `d` into its neighbour `n`; false: the
    /// step was shorter than the width.
    bool stepInto(CellId n, std::uint32_t cb, float d)
    {
        const std::uint32_t nb = blockOf(n);
        BlockView& view = nb == cb ? mCentre : mOther;
        look(nb, view);
        const int at = offsetOf(n);
        const float density = view.density[at];
        if (!(density > mBorder)) return true; // the clay's border
        const float step = 1.0f / density;
        if (step < mWidth) return false;
        const float nd = d + step;
        if (heldBySource(view, n, at, nd)) return true;
        if (nd > mLimits.maxDistance || !withinLimits(n)) return true;
        if (!(nd < (view.distance ? view.distance[at] : kFar))) return true;
        if (!view.distance) {
            view.distance = mField.distance.touch(nb);
            for (BlockView* v : {&mCentre, &mOther})
                if (v->block == nb) v->distance = view.distance;
        }
        view.distance[at] = nd;
        mQueue.push(nd, n);
        return true;
    }

    /// Whether a source holds the cell `n`, met at distance `nd`: the propagation stops there.
    /// Another source's cell records the distance at which it was met.
    bool heldBySource(const BlockView& view, CellId n, int at, float nd)
    {
        int owner = view.attached ? view.attached[at] : Attachments::kNone;
        if (owner == Attachments::kNone) owner = mOwnerOf.probed(n);
        if (owner == mSource) return true;
        if (owner == Attachments::kNone) return false;
        // Another tool, or the immobile set.
        mField.toSource[owner] = std::min(mField.toSource[owner], double(nd));
        if (mLimits.recordImmobile && owner == mImmobile) mField.metImmobile.push_back(mBlocks.coord(n));
        return true;
    }

    /// Whether the cell lies where the limits let the propagation enter.
    bool withinLimits(CellId c) const
    {
        if (!mLimits.within) return true;
        for (std::size_t f = 0; f < mLimits.withinCount; ++f)
            if ((*mLimits.within)[f].distance.value(c) < kFar) return true;
        return false;
    }

    const int mSource, mImmobile;
    Owners& mOwnerOf;
    ClayBlocks& mBlocks;
    const float mBorder;
    const PropagationLimits& mLimits;
    const float mWidth;
    BucketQueue mQueue;
    Propagation mField;
    BlockView mCentre, mOther;
};

inline Propagation propagate(int source, int sourceCount, int immobile, const std::vector<Coord>& seeds,
                             Owners& ownerOf, ClayBlocks& blocks, float border, const PropagationLimits& limits)
{
    // Widths are powers of two, so a distance's bucket is computed exactly; 1/4 suits any
    // density up to 4, and over-full clay beyond that only costs a retry.
    for (float width = 0.25f;; width *= 0.5f) {
        if (auto p = Propagator(source, sourceCount, immobile, ownerOf, blocks, border, limits, width).run(seeds))
            return std::move(*p);
        if (width < 1e-30f) throw std::logic_error("large-scale displacement: a density beyond float range");
    }
}

} // namespace vdbclay::detail::large_scale
