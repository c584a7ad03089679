# An example layer: counts the clay's active cells at each step (it changes nothing).
#   ActiveCellsLayer.cpp  the layer, its one parameter and its counter
target_sources(vdbclay PRIVATE ActiveCellsLayer.cpp)
