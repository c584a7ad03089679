// Adds a custom layer to a scene in both ways a C++ program can: compiled in (Scene::addLayer)
// and loaded from a shared library (Scene::loadLayer), then checks what each did with figures.
// Exits non-zero when a figure is wrong. Usage: custom_layer <path of the plug-in library>
#include "DropDustLayer.h"

#include <vdbclay/core/Clay.h>
#include <vdbclay/scene/Scene.h>

#include <cmath>
#include <iostream>

namespace {

/// A ball of clay and, beside it, a faint cloud of dust (density 0.01).
vdbclay::Clay dustyBall()
{
    vdbclay::Clay clay(1.0);
    clay.addSphere({0.0, 0.0, 0.0}, 6.0);
    clay.addBox({20.5, -2.5, -2.5}, {25.5, 2.5, 2.5}, 0.01);
    return clay;
}

/// The matter in cells below `floor` (world units), tiles included: what the layer must remove.
double massBelow(const vdbclay::Clay& clay, double floor)
{
    double sum = 0.0;
    for (auto v = clay.grid().tree().cbeginValueOn(); v; ++v)
        if (*v < floor) sum += double(*v) * double(v.getVoxelCount());
    return sum * clay.voxelSize() * clay.voxelSize() * clay.voxelSize();
}

bool check(bool ok, const std::string& what)
{
    std::cout << (ok ? "ok   " : "FAIL ") << what << "\n";
    return ok;
}

} // namespace

int main(int argc, char** argv)
{
    if (argc != 2) {
        std::cerr << "usage: custom_layer <path of libdrop_dust_layer.so>\n";
        return 2;
    }
    bool ok = true;
    try {
        vdbclay::Clay compiledIn = dustyBall();
        const double mass = compiledIn.mass(), dust = massBelow(compiledIn, 0.02);
        vdbclay::Scene scene(compiledIn);
        // First in the pipeline: it sees the clay as sculpted, before surface tension gathers
        // faint matter into the ball.
        scene.addLayer(std::make_unique<DropDustLayer>(), 0);
        const vdbclay::StepStats first = scene.step();
        std::cout << "compiled in: removed " << first.counter("dust_cells") << " cells below 0.02, mass "
                  << first.counter("dust_mass") << " of " << mass << "\n";
        ok &= check(std::abs(first.counter("dust_mass") - dust) < 1e-9 * mass, "it removes the matter below the floor");
        ok &= check(std::abs(compiledIn.mass() - (mass - dust)) < 1e-6 * mass, "the other layers keep the rest");
        ok &= check(scene.undo() && std::abs(compiledIn.mass() - mass) < 1e-9 * mass, "undo puts the dust back");

        vdbclay::Clay loaded = dustyBall();
        vdbclay::Scene pluginScene(loaded);
        pluginScene.loadLayer(argv[1], 0);
        vdbclay::Layer& layer = pluginScene.layer(pluginScene.layerIndex("drop_dust"));
        layer.setParam("floor", 0.02); // set by name, as any binding does
        const vdbclay::StepStats second = pluginScene.step();
        std::cout << "loaded: removed " << second.counter("dust_cells") << " dust cells\n";
        ok &= check(second.counter("dust_cells") == first.counter("dust_cells"), "the plug-in removes the same dust");
        try {
            layer.setParam("floor", 2.0);
            ok &= check(false, "a floor of 2 is refused");
        } catch (const vdbclay::InvalidArgument& e) {
            ok &= check(true, std::string("a floor of 2 is refused: ") + e.what());
        }
    } catch (const std::exception& e) {
        std::cerr << "error: " << e.what() << "\n";
        return 1;
    }
    return ok ? 0 : 1;
}
