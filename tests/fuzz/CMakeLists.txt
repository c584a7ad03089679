# The coverage-guided fuzz target of the .vdb loader (and so of a Clay pickle's state), built by
# scripts/fuzz.sh with clang: the engine's sources it reaches with
# -fsanitize=fuzzer-no-link,address,undefined, the target with libFuzzer's main. Only the core and
# io components and the meshing they call are compiled (a loaded clay is measured, saved, loaded
# and meshed), so that the instrumented build stays minutes on two cores. Its seed corpus is
# corpus/load.
set(engine ${PROJECT_SOURCE_DIR}/engine/src)
add_library(vdbclay_fuzz_engine STATIC
  ${engine}/core/Clay.cpp ${engine}/core/Shapes.cpp ${engine}/core/MeshShape.cpp ${engine}/core/EditHistory.cpp
  ${engine}/core/ChangeLog.cpp ${engine}/core/Topology.cpp ${engine}/core/MemoryBudget.cpp
  ${engine}/io/ClayIO.cpp ${engine}/io/GridReader.cpp ${engine}/io/GridConversion.cpp ${engine}/io/AtomicFile.cpp
  ${engine}/mesh/Meshing.cpp ${engine}/mesh/MeshMeasures.cpp)
target_include_directories(vdbclay_fuzz_engine PUBLIC ${PROJECT_SOURCE_DIR}/engine/include PRIVATE ${engine})
target_link_libraries(vdbclay_fuzz_engine PUBLIC OpenVDB::openvdb TBB::tbb TBB::tbbmalloc PRIVATE CGAL::CGAL Eigen3::Eigen)
target_link_options(vdbclay_fuzz_engine INTERFACE ${VDBCLAY_CHECKED_CHUNK_READERS})

add_executable(vdbclay_fuzz_load fuzz_load.cpp)
target_link_libraries(vdbclay_fuzz_load PRIVATE vdbclay_fuzz_engine)
target_link_options(vdbclay_fuzz_load PRIVATE -fsanitize=fuzzer)

# Writes the seed corpus (scripts/fuzz.sh --make-corpus).
add_executable(vdbclay_fuzz_make_corpus make_corpus.cpp)
target_link_libraries(vdbclay_fuzz_make_corpus PRIVATE vdbclay_fuzz_engine)
target_link_options(vdbclay_fuzz_make_corpus PRIVATE -fsanitize=fuzzer-no-link)
