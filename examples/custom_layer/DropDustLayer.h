// A custom deformation layer, written against the installed engine's layer interface only
// (vdbclay/scene/LayerParams.h): it removes dust, cells whose density is below `floor`, and
// reports the matter it removed. It shows each part of the interface: a name, a parameter
// described as data, declared traits, the cells it changed, and named counters.
#pragma once

#include <vdbclay/scene/LayerParams.h>

#include <cstdint>
#include <vector>

struct DropDustParams {
    double floor = 0.02; // densities below this are dust
};

class DropDustLayer final : public vdbclay::ParameterisedLayer<DropDustParams> {
public:
    std::string name() const override { return "drop_dust"; }
    // It reports every cell it empties, so undo, meshing and the views follow those cells only.
    vdbclay::LayerTraits traits() const override { return {true, false}; }

    void apply(vdbclay::LayerContext& context) override
    {
        double removed = 0.0;
        std::vector<openvdb::Coord> dust;
        // Leaf by leaf, over the raw buffers: dust is never a tile (a tile is uniform clay).
        for (auto leaf = context.density.tree().beginLeaf(); leaf; ++leaf)
            for (auto v = leaf->beginValueOn(); v; ++v)
                if (*v < params().floor) {
                    removed += *v;
                    dust.push_back(v.getCoord());
                }
        auto accessor = context.density.getAccessor();
        for (const openvdb::Coord& c : dust) accessor.setValueOff(c, 0.0f);
        context.changed.insert(context.changed.end(), dust.begin(), dust.end());
        context.report.count("dust_cells", double(dust.size()));
        context.report.count("dust_mass", removed * context.voxelSize * context.voxelSize * context.voxelSize);
    }

protected:
    const vdbclay::ParamTable<DropDustParams>& table() const override
    {
        static const auto t = vdbclay::ParamTable<DropDustParams>().real(
            "floor", &DropDustParams::floor, 0, 1, "densities below this are dust, removed at each step", false, true);
        return t;
    }
};
