# scene: the deformation scene and its pipeline of layers.
#   Scene.cpp   tools, supports, fixed cells, sub-steps, the step pipeline, undo of steps
#   Layers.cpp  the built-in layers as pipeline stages
target_sources(vdbclay PRIVATE Scene.cpp Layers.cpp)
