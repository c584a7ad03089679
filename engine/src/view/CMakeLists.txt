# view: pictures and the fast heightfield view (§4.2, §4.3).
#   HeightfieldView.cpp  the raycast heightfield, updated only over the rows that changed
#   Render.cpp           a z-buffer rasteriser, PNG and GIF writers
#   SurfaceNormals.cpp   smooth normals from the density gradient, for the pictures
#   RenderPolicy.cpp     marching cubes or heightfield, from measured times
target_sources(vdbclay PRIVATE HeightfieldView.cpp Render.cpp SurfaceNormals.cpp RenderPolicy.cpp)
