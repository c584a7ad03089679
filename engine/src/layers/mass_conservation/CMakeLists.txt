# Layer 2, mass conservation (§3.2).
#   MassConservation.cpp       excess out of the tools and over-full cells, relaxed outwards
#   MassConservationLayer.cpp  the layer as a pipeline stage: parameters, seeds near the changes, counters
#   WindowRelaxation.cpp     the relaxation over a dense window of cells
#   RoomRoutes.cpp           routes towards the closest free surface (route_radius)
#   RelaxationRules.h        the rule of one relaxation pop, shared by both
#   DenseMassConservation.h  the dense reference the tests check it against
target_sources(vdbclay PRIVATE MassConservation.cpp MassConservationLayer.cpp RoomRoutes.cpp WindowRelaxation.cpp)
