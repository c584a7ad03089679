# scene: the deformation scene and its pipeline of layers.
#   Scene.cpp          tools, supports, fixed cells, sub-steps, the step pipeline, undo of steps
#   Layer.cpp          the layer interface's parameter checks and named counters (Layer.h)
#   LayerRegistry.cpp  the built-in layers the build lists, and layers from shared libraries
#   BuiltinLayers.h    the list the build generates (private)
target_sources(vdbclay PRIVATE Scene.cpp Layer.cpp LayerRegistry.cpp)
target_link_libraries(vdbclay PUBLIC ${CMAKE_DL_LIBS})
