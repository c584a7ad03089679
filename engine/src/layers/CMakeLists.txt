# layers: one folder per deformation layer (paper §3).
add_subdirectory(large_scale_displacement)
add_subdirectory(mass_conservation)
add_subdirectory(surface_tension)
