# Layer 1, large-scale displacement (§3.1).
#   LargeScaleDisplacement.cpp       pseudo-distances, the k-rule, fluidity and the splat
#   LargeScaleDisplacementLayer.cpp  the layer as a pipeline stage: parameters, context, counters
#   DenseLargeScale.h           the dense reference the tests check it against
target_sources(vdbclay PRIVATE LargeScaleDisplacement.cpp LargeScaleDisplacementLayer.cpp)
