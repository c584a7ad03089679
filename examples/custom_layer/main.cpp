// Adds a custom layer to a scene in both ways a C++ program can: compiled in (Scene::addLayer)
// and loaded from a shared library (Scene::loadLayer), then checks what each did with figures.
// Exits non-zero when a figure is wrong. Usage: custom_layer <path of the plug-in library>
#include "DropDustLayer.h"

#include <vdbclay/core/Clay.h>
#include <vdbclay/scene/Scene.h>

#include <cmath>
#include <iostream>

namespace {

/// A ball of clay and, beside it, a cloud of dust (density 0.01) of `dustCells` cells.
vdbclay::Clay dustyBall(double& dustMass)
{
    vdbclay::Clay clay(1.0);
    clay.addSphere({0.0, 0.0, 0.0}, 6.0);
    const double before = clay.mass();
    clay.addBox({20.5, -2.5, -2.5}, {25.5, 2.5, 2.5}, 0.01);
    dustMass = clay.mass() - before;
    return clay;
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
        double dust = 0.0;
        vdbclay::Clay compiledIn = dustyBall(dust);
        const double ballMass = compiledIn.mass() - dust;
        vdbclay::Scene scene(compiledIn);
        scene.addLayer(std::make_unique<DropDustLayer>());
        const vdbclay::StepStats first = scene.step();
        std::cout << "compiled in: removed " << first.counter("dust_cells") << " dust cells, mass "
                  << first.counter("dust_mass") << " (added " << dust << ")\n";
        ok &= check(std::abs(first.counter("dust_mass") - dust) < 1e-6 * ballMass, "the dust's mass is what was removed");
        ok &= check(std::abs(compiledIn.mass() - ballMass) < 1e-6 * ballMass, "the ball's mass is kept");
        ok &= check(scene.undo() && std::abs(compiledIn.mass() - ballMass - dust) < 1e-9 * ballMass,
                    "undo puts the dust back");

        vdbclay::Clay loaded = dustyBall(dust);
        vdbclay::Scene pluginScene(loaded);
        pluginScene.loadLayer(argv[1]);
        vdbclay::Layer& layer = pluginScene.layer(pluginScene.layerIndex("drop_dust"));
        layer.setParam("floor", 0.005); // below the dust: it stays
        ok &= check(pluginScene.step().counter("dust_cells") == 0.0, "a floor below the dust keeps it");
        layer.setParam("floor", 0.02);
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
