# Layer 1, large-scale displacement (§3.1).
#   LargeScaleDisplacement.cpp  pseudo-distances, the k-rule, fluidity and the splat
#   DenseLargeScale.h           the dense reference the tests check it against
target_sources(vdbclay PRIVATE LargeScaleDisplacement.cpp)
