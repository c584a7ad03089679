// The same layer as a shared library that a scene loads at run time: Scene::loadLayer from C++,
// scene.layers.load(path) from Python.
#include "DropDustLayer.h"

VDBCLAY_LAYER_PLUGIN(DropDustLayer)
