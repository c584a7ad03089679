# Layer 3, surface tension (§3.3).
#   SurfaceTension.cpp       faint cells give their matter to the clay; crumbs join the closest piece
#   SurfaceTensionLayer.cpp  the layer as a pipeline stage: parameters, a search near the changes, counters
#   DenseSurfaceTension.h  the dense reference the tests check it against
target_sources(vdbclay PRIVATE SurfaceTension.cpp SurfaceTensionLayer.cpp)
