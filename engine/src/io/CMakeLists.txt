# io: files in and out.
#   ClayIO.cpp      Clay::save and Clay::load (.vdb, grid "density"), checked as hostile input
#   AtomicFile.cpp  every save writes a temporary file beside its target and renames it over
target_sources(vdbclay PRIVATE ClayIO.cpp AtomicFile.cpp)
