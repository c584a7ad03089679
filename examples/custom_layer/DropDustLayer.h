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
        openvdb::FloatTree& tree = context.density.tree();
        const float floor = float(params().floor);
        double removed = 0.0, cells = 0.0;
        // Leaf cells, through each leaf's buffer and value mask.
        for (auto leaf = tree.beginLeaf(); leaf; ++leaf) {
            float* values = leaf->buffer().data();
            for (auto on = leaf->getValueMask().beginOn(); on; ++on)
                if (values[on.pos()] < floor) {
                    removed += values[on.pos()];
                    cells += 1.0;
                    context.changed.push_back(leaf->offsetToGlobalCoord(on.pos()));
                    leaf->setValueOff(on.pos(), 0.0f); // the mask's iterator looks past this bit next
                }
        }
        // Tiles: the value iterator stopped above the leaves.
        std::vector<openvdb::CoordBBox> faintTiles;
        auto tile = tree.cbeginValueOn();
        tile.setMaxDepth(tile.getLeafDepth() - 1);
        for (; tile; ++tile)
            if (*tile < floor) {
                removed += double(*tile) * double(tile.getVoxelCount());
                cells += double(tile.getVoxelCount());
                faintTiles.push_back(tile.getBoundingBox());
            }
        for (const openvdb::CoordBBox& box : faintTiles) {
            tree.fill(box, 0.0f, false);
            // One cell per 8^3 block tells the scene which blocks changed.
            for (int x = box.min().x(); x <= box.max().x(); x += 8)
                for (int y = box.min().y(); y <= box.max().y(); y += 8)
                    for (int z = box.min().z(); z <= box.max().z(); z += 8) context.changed.emplace_back(x, y, z);
        }
        const double cellVolume = context.voxelSize * context.voxelSize * context.voxelSize;
        context.report.count("dust_cells", cells);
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
