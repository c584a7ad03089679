#include "vdbclay/LargeScaleDisplacement.h"

#include "vdbclay/Errors.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <queue>
#include <string>
#include <tuple>

namespace vdbclay {

using openvdb::Coord;

namespace {

constexpr float kFar = std::numeric_limits<float>::infinity();
const Coord kSixNeighbours[6] = {Coord(1, 0, 0), Coord(-1, 0, 0), Coord(0, 1, 0),
                                 Coord(0, -1, 0), Coord(0, 0, 1), Coord(0, 0, -1)};

/// Which source (a moving tool, or the immobile set of supports and fixed cells) holds each
/// clay cell: the cells a tool covers and those touching it.
class Attachments {
public:
    static constexpr int kNone = -1;

    Attachments() : mOwner(openvdb::Int32Grid::create(kNone)), mAcc(mOwner->tree()) {}

    /// Attaches to `source` the clay cells where `tool` is, and their six neighbours. Cells
    /// already attached keep their first source, so the order of calls decides overlaps.
    void attachTool(int source, const openvdb::FloatGrid& tool, const openvdb::FloatGrid::ConstAccessor& clay,
                    float border)
    {
        for (auto it = tool.cbeginValueOn(); it; ++it) {
            if (!(*it > 0.0f)) continue;
            if (it.isVoxelValue()) {
                attachAround(source, it.getCoord(), clay, border);
            } else {
                openvdb::CoordBBox box;
                it.getBoundingBox(box);
                for (auto c = box.begin(); c; ++c) attachAround(source, *c, clay, border);
            }
        }
    }

    void attachCells(int source, const openvdb::BoolGrid& cells, const openvdb::FloatGrid::ConstAccessor& clay,
                     float border)
    {
        for (auto it = cells.cbeginValueOn(); it; ++it) {
            openvdb::CoordBBox box;
            it.getBoundingBox(box);
            for (auto c = box.begin(); c; ++c) attach(source, *c, clay, border);
        }
    }

    int owner(const Coord& c) const { return mAcc.getValue(c); }
    /// Cells of `source`, in the owner grid's order (deterministic).
    std::vector<Coord> cellsOf(int source) const
    {
        std::vector<Coord> cells;
        for (auto it = mOwner->cbeginValueOn(); it; ++it)
            if (*it == source) cells.push_back(it.getCoord());
        return cells;
    }

private:
    void attachAround(int source, const Coord& c, const openvdb::FloatGrid::ConstAccessor& clay, float border)
    {
        attach(source, c, clay, border);
        for (const Coord& step : kSixNeighbours) attach(source, c + step, clay, border);
    }
    void attach(int source, const Coord& c, const openvdb::FloatGrid::ConstAccessor& clay, float border)
    {
        if (clay.getValue(c) > border && mAcc.getValue(c) == kNone) mAcc.setValueOn(c, source);
    }

    openvdb::Int32Grid::Ptr mOwner;
    openvdb::Int32Grid::Accessor mAcc;
};

/// The pseudo-distance field of one source (§3.1) and the distances at which it met the others.
struct Propagation {
    openvdb::FloatGrid::Ptr distance = openvdb::FloatGrid::create(kFar);
    std::vector<Coord> reached;          // in order of settlement
    std::vector<double> toSource;        // pseudo-distance to each other source's cells
    std::vector<Coord> metImmobile;      // cells of the immobile set met (finite reach only)
};

/// Limits of one propagation: how far it may go, and (for the immobile set under a finite
/// reach) which cells it may enter.
struct PropagationLimits {
    float maxDistance = kFar;
    const std::vector<openvdb::FloatGrid::ConstAccessor>* within = nullptr; // enter only cells these reach
    bool recordImmobile = false;
};

template<typename OwnerOf>
Propagation propagate(int source, int sourceCount, int immobile, const std::vector<Coord>& seeds, OwnerOf&& ownerOf,
                      const openvdb::FloatGrid::ConstAccessor& clay, float border, const PropagationLimits& limits)
{
    Propagation p;
    p.toSource.assign(sourceCount, double(kFar));
    auto dist = p.distance->getAccessor();
    const auto inside = [&](const Coord& c) {
        if (!limits.within) return true;
        for (const auto& field : *limits.within)
            if (field.getValue(c) < kFar) return true;
        return false;
    };
    // Ties are broken by coordinate, so the settlement order does not depend on the heap.
    using Entry = std::tuple<float, int, int, int>;
    std::priority_queue<Entry, std::vector<Entry>, std::greater<Entry>> heap;
    for (const Coord& c : seeds) {
        dist.setValueOn(c, 0.0f);
        heap.emplace(0.0f, c.x(), c.y(), c.z());
    }
    while (!heap.empty()) {
        const auto [d, x, y, z] = heap.top();
        heap.pop();
        const Coord c(x, y, z);
        if (d > dist.getValue(c)) continue; // a stale entry: the cell settled nearer
        p.reached.push_back(c);
        for (const Coord& step : kSixNeighbours) {
            const Coord n = c + step;
            const float density = clay.getValue(n);
            if (!(density > border)) continue; // the clay's border
            const float nd = d + 1.0f / density;
            const int owner = ownerOf(n);
            if (owner == source) continue;
            if (owner != Attachments::kNone) { // another tool, or the immobile set: stop there
                p.toSource[owner] = std::min(p.toSource[owner], double(nd));
                if (limits.recordImmobile && owner == immobile) p.metImmobile.push_back(n);
                continue;
            }
            if (nd > limits.maxDistance || !inside(n)) continue;
            if (nd < dist.getValue(n)) {
                dist.setValueOn(n, nd);
                heap.emplace(nd, n.x(), n.y(), n.z());
            }
        }
    }
    return p;
}

/// 1 at pseudo-distance 0, fading smoothly to 0 at `reach` (1 everywhere for an infinite reach).
double fade(double d, double reach)
{
    if (!std::isfinite(reach)) return 1.0;
    const double s = std::clamp(d / reach, 0.0, 1.0);
    return 1.0 - s * s * (3.0 - 2.0 * s);
}

/// Whether a clay cell belongs to the immobile set: a fixed cell, or a cell a support covers
/// or touches (the same rule as Attachments, asked cell by cell so that a finite reach never
/// visits the whole of a large support).
class ImmobileProbe {
public:
    ImmobileProbe(const openvdb::FloatGrid* staticDensity, const openvdb::BoolGrid* fixedCells)
    {
        if (staticDensity) mStatic.emplace(staticDensity->getConstAccessor());
        if (fixedCells) mFixed.emplace(fixedCells->getConstAccessor());
    }
    bool operator()(const Coord& c) const
    {
        if (mFixed && mFixed->isValueOn(c)) return true;
        if (!mStatic) return false;
        if (mStatic->getValue(c) > 0.0f) return true;
        for (const Coord& step : kSixNeighbours)
            if (mStatic->getValue(c + step) > 0.0f) return true;
        return false;
    }

private:
    std::optional<openvdb::FloatGrid::ConstAccessor> mStatic;
    std::optional<openvdb::BoolGrid::ConstAccessor> mFixed;
};

void requireParams(const LargeScaleParams& params)
{
    if (!std::isfinite(params.fluidity) || params.fluidity < 0.0 || params.fluidity > 1.0)
        throw InvalidArgument("fluidity must be in [0, 1] (1 dry, 0 fluid), got " + std::to_string(params.fluidity));
    if (!std::isfinite(params.distanceOffset) || params.distanceOffset < 0.0)
        throw InvalidArgument("distance_offset must be finite and >= 0, got " + std::to_string(params.distanceOffset));
    if (!std::isfinite(params.borderDensity) || params.borderDensity < 0.0 || params.borderDensity >= 1.0)
        throw InvalidArgument("border_density must be in [0, 1), got " + std::to_string(params.borderDensity));
    if (std::isnan(params.reach) || !(params.reach > 0.0))
        throw InvalidArgument("reach must be > 0 (infinity: no fading), got " + std::to_string(params.reach));
}

} // namespace

LargeScaleStats displaceLargeScale(openvdb::FloatGrid& density, const std::vector<MovingToolField>& tools,
                                   const openvdb::FloatGrid* staticDensity, const openvdb::BoolGrid* fixedCells,
                                   const LargeScaleParams& params, std::vector<Coord>* touched)
{
    requireParams(params);
    for (std::size_t i = 0; i < tools.size(); ++i)
        if (!tools[i].density || !tools[i].displacement)
            throw InvalidArgument("moving tool " + std::to_string(i) + " has no density or displacement");
    LargeScaleStats stats;
    if (tools.empty() || params.fluidity == 0.0) return stats;

    const float border = float(params.borderDensity);
    const int moving = int(tools.size());
    const int immobile = moving; // the index of the set of supports and fixed cells
    auto clay = density.getConstAccessor();
    Attachments attached;
    for (int i = 0; i < moving; ++i) attached.attachTool(i, *tools[i].density, clay, border);

    std::vector<Propagation> fields;
    bool hasImmobile = false;
    if (std::isfinite(params.reach)) {
        // Local mode: the moving tools first, each stopping at its reach; then the immobile set
        // from the supporting cells they met, only where they reached.
        const ImmobileProbe isImmobile(staticDensity, fixedCells);
        const auto ownerOf = [&](const Coord& c) {
            const int owner = attached.owner(c);
            return owner != Attachments::kNone ? owner : (isImmobile(c) ? immobile : Attachments::kNone);
        };
        PropagationLimits limits;
        limits.maxDistance = float(params.reach);
        limits.recordImmobile = true;
        std::vector<Coord> met;
        for (int i = 0; i < moving; ++i) {
            fields.push_back(propagate(i, moving + 1, immobile, attached.cellsOf(i), ownerOf, clay, border, limits));
            met.insert(met.end(), fields.back().metImmobile.begin(), fields.back().metImmobile.end());
        }
        std::sort(met.begin(), met.end());
        met.erase(std::unique(met.begin(), met.end()), met.end());
        hasImmobile = !met.empty();
        if (hasImmobile) {
            std::vector<openvdb::FloatGrid::ConstAccessor> reachedBy;
            for (const Propagation& f : fields) reachedBy.push_back(f.distance->getConstAccessor());
            PropagationLimits within;
            within.within = &reachedBy;
            fields.push_back(propagate(immobile, moving + 1, immobile, met, ownerOf, clay, border, within));
        } else {
            for (Propagation& f : fields) f.toSource.resize(moving);
        }
    } else {
        if (fixedCells) attached.attachCells(immobile, *fixedCells, clay, border);
        if (staticDensity) attached.attachTool(immobile, *staticDensity, clay, border);
        const std::vector<Coord> immobileCells = attached.cellsOf(immobile);
        hasImmobile = !immobileCells.empty();
        const int sources = moving + (hasImmobile ? 1 : 0);
        const auto ownerOf = [&](const Coord& c) { return attached.owner(c); };
        for (int s = 0; s < sources; ++s)
            fields.push_back(propagate(s, sources, immobile, s == immobile ? immobileCells : attached.cellsOf(s),
                                       ownerOf, clay, border, PropagationLimits{}));
    }
    const int sources = int(fields.size());
    // d_ij: the lowest pseudo-distance between the cells of two sources, from either side.
    auto between = [&](int i, int j) {
        return std::min(fields[i].toSource[j], fields[j].toSource[i]) + 2.0 * params.distanceOffset;
    };

    // Every cell a moving tool reached, once, in coordinate order.
    std::vector<Coord> cells;
    for (int i = 0; i < moving; ++i) cells.insert(cells.end(), fields[i].reached.begin(), fields[i].reached.end());
    std::sort(cells.begin(), cells.end());
    cells.erase(std::unique(cells.begin(), cells.end()), cells.end());
    stats.cellsReached = cells.size();

    std::vector<openvdb::FloatGrid::ConstAccessor> dist;
    for (const Propagation& f : fields) dist.push_back(f.distance->getConstAccessor());
    struct Move {
        Coord cell;
        float matter;
        openvdb::Vec3d destination;
    };
    std::vector<Move> moves;
    std::vector<int> reaching;
    std::vector<double> d, raw; // pseudo-distances with and without the constant offset
    for (const Coord& c : cells) {
        reaching.clear();
        d.clear();
        raw.clear();
        for (int s = 0; s < sources; ++s) {
            const float ds = dist[s].getValue(c);
            if (ds < kFar) {
                reaching.push_back(s);
                raw.push_back(ds);
                d.push_back(ds + (ds > 0.0f ? params.distanceOffset : 0.0));
            }
        }
        const openvdb::Vec3d p = c.asVec3d();
        openvdb::Vec3d delta(0.0);
        const std::size_t r = reaching.size();
        for (std::size_t a = 0; a < r; ++a) {
            if (reaching[a] == immobile && hasImmobile) continue; // the immobile set moves by 0
            double w = 1.0;
            if (r > 1) {
                w = 0.0;
                for (std::size_t b = 0; b < r; ++b) {
                    if (b == a) continue;
                    const double dab = between(reaching[a], reaching[b]);
                    const double k = dab > 0.0 && dab < double(kFar) ? std::clamp((d[a] - d[b]) / dab, -1.0, 1.0)
                                                                      : (d[a] < d[b] ? -1.0 : 1.0);
                    w += 0.5 * (1.0 - k);
                }
                w *= 2.0 / double(r * (r - 1));
            }
            delta += w * fade(raw[a], params.reach) * tools[reaching[a]].displacement(p);
        }
        delta *= params.fluidity;
        const float matter = clay.getValue(c);
        if (delta.lengthSqr() > 1e-14 && matter > 0.0f) moves.push_back({c, matter, p + delta});
    }
    stats.cellsMoved = moves.size();

    // §3.1.2: every moved cell gives all its matter; the 8 cells around its destination receive
    // it with trilinear weights. All reads were done above, so the order of writes is free.
    auto acc = density.getAccessor();
    for (const Move& m : moves) acc.setValueOff(m.cell, 0.0f);
    for (const Move& m : moves) {
        const openvdb::Vec3d& q = m.destination;
        const Coord base(int(std::floor(q[0])), int(std::floor(q[1])), int(std::floor(q[2])));
        const openvdb::Vec3d f = q - base.asVec3d();
        for (int corner = 0; corner < 8; ++corner) {
            const Coord n = base + Coord(corner & 1, (corner >> 1) & 1, (corner >> 2) & 1);
            const double w = (corner & 1 ? f[0] : 1.0 - f[0]) * ((corner >> 1) & 1 ? f[1] : 1.0 - f[1])
                             * ((corner >> 2) & 1 ? f[2] : 1.0 - f[2]);
            if (w <= 0.0) continue;
            acc.setValueOn(n, acc.getValue(n) + float(m.matter * w));
            if (touched) touched->push_back(n);
        }
    }
    if (touched)
        for (const Move& m : moves) touched->push_back(m.cell);
    return stats;
}

} // namespace vdbclay
