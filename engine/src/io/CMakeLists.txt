# io: files in and out.
#   ClayIO.cpp          Clay::save and Clay::load (.vdb): the grid chosen, validated as hostile input
#   GridReader.cpp      reads a .vdb grid by grid, each descriptor checked before its data is read
#   GridConversion.cpp  level set to density and back; a whole-voxel translation moved into the cells
#   AtomicFile.cpp      every save writes a temporary file beside its target and renames it over
target_sources(vdbclay PRIVATE ClayIO.cpp GridReader.cpp GridConversion.cpp AtomicFile.cpp)
