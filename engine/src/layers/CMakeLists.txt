# layers: one folder per deformation layer (paper §3), listed below in the order of the default
# pipeline. Adding a built-in layer is a folder and one line here: the folder's CMakeLists adds
# its sources to the engine, and one source defines vdbclay::layers::make_<folder>(), returning
# the layer. The list generates BuiltinLayers.cpp, which the scene's registry reads (no static
# self-registration: a static library's linker would drop it).
function(vdbclay_add_layer name)
  add_subdirectory(${name})
  set_property(GLOBAL APPEND PROPERTY VDBCLAY_BUILTIN_LAYERS ${name})
endfunction()

vdbclay_add_layer(large_scale_displacement)
vdbclay_add_layer(mass_conservation)
vdbclay_add_layer(surface_tension)

get_property(VDBCLAY_LAYERS GLOBAL PROPERTY VDBCLAY_BUILTIN_LAYERS)
set(VDBCLAY_LAYER_DECLARATIONS "")
set(VDBCLAY_LAYER_ENTRIES "")
foreach(layer IN LISTS VDBCLAY_LAYERS)
  string(APPEND VDBCLAY_LAYER_DECLARATIONS "std::unique_ptr<Layer> make_${layer}();\n")
  string(APPEND VDBCLAY_LAYER_ENTRIES "        {\"${layer}\", &layers::make_${layer}},\n")
endforeach()
configure_file(BuiltinLayers.cpp.in ${CMAKE_CURRENT_BINARY_DIR}/BuiltinLayers.cpp @ONLY)
target_sources(vdbclay PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/BuiltinLayers.cpp)
