// A custom deformation layer, written against the installed engine's layer interface only
// (vdbclay/scene/LayerParams.h): it removes dust, cells whose density is below `floor`, and
// reports the matter it removed. It shows each part of the interface: a name, a parameter
// described as data, declared traits, the cells it changed, and named counters.
#pragma once

#include <vdbclay/scene/LayerParams.h>

#include <cstddef>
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
        std::vector<openvdb::CoordBBox> dust; // a cell, or a tile's box
        for (auto v = context.density.tree().cbeginValueOn(); v; ++v)
            if (*v < params().floor) {
                removed += double(*v) * double(v.getVoxelCount());
                dust.push_back(v.getBoundingBox());
            }
        std::size_t cells = 0;
        for (const openvdb::CoordBBox& box : dust) {
            context.density.tree().fill(box, 0.0f, false);
            cells += box.volume();
            // One cell per 8^3 block is enough to tell the scene which blocks changed.
            for (int x = box.min().x(); x <= box.max().x(); x += 8)
                for (int y = box.min().y(); y <= box.max().y(); y += 8)
                    for (int z = box.min().z(); z <= box.max().z(); z += 8) context.changed.emplace_back(x, y, z);
        }
        const double cellVolume = context.voxelSize * context.voxelSize * context.voxelSize;
        context.report.count("dust_cells", double(cells));
        context.report.count("dust_mass", removed * cellVolume);
    }

protected:
    const vdbclay::ParamTable<DropDustParams>& table() const override
    {
        static const auto t = vdbclay::ParamTable<DropDustParams>().real(
            "floor", &DropDustParams::floor, 0, 1, "densities below this are dust, removed at each step", false, true);
        return t;
    }
};
