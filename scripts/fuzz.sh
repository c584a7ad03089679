#!/usr/bin/env bash
# The coverage-guided fuzz target of the .vdb loader (and a Clay pickle's state), under libFuzzer
# with AddressSanitizer and UndefinedBehaviorSanitizer (clang).
#   scripts/fuzz.sh                 a fixed number of runs from the seed corpus (the test command's)
#   scripts/fuzz.sh --runs N        N runs
#   scripts/fuzz.sh --time SECONDS  as long as that; new inputs it finds go to build/fuzz/corpus
#   scripts/fuzz.sh --make-corpus   writes the seed corpus again (tests/fuzz/make_corpus.cpp)
# Inputs are read from tests/fuzz/corpus/load (kept in the repository) and never written there:
# a crash leaves its input as build/fuzz/crash-*; add it to the corpus with a regression test.
set -euo pipefail
cd "$(dirname "$0")/.."
runs=5000 seconds=0 make_corpus=0
fork=()
case "${1:-}" in
  --runs) runs=$2 ;;
  --time) seconds=$2 runs=-1 fork=(-fork=1 -ignore_crashes=0) ;;
  --make-corpus) make_corpus=1 ;;
  "") ;;
  *) echo "usage: scripts/fuzz.sh [--runs N | --time SECONDS | --make-corpus]" >&2; exit 2 ;;
esac
CC=clang CXX=clang++ cmake -S . -B build/fuzz -G Ninja -DCMAKE_BUILD_TYPE=Release \
  -DCMAKE_CXX_FLAGS_RELEASE="-O1 -g1 -DNDEBUG" -DVDBCLAY_FUZZ=ON -DVDBCLAY_BUILD_TESTS=OFF \
  -DVDBCLAY_BUILD_PYTHON=OFF > /dev/null
cmake --build build/fuzz --target vdbclay_fuzz_load vdbclay_fuzz_make_corpus
if [ "$make_corpus" = 1 ]; then
  mkdir -p tests/fuzz/corpus/load
  ASAN_OPTIONS=detect_leaks=0 build/fuzz/tests/fuzz/vdbclay_fuzz_make_corpus tests/fuzz/corpus/load
  exit 0
fi
mkdir -p build/fuzz/corpus
# The target's operator new[] (tests/fuzz/fuzz_load.cpp) frees with free(): ASan's check that
# new[] and delete[] pair up is off, its other checks stay.
export ASAN_OPTIONS=detect_leaks=0:abort_on_error=1:alloc_dealloc_mismatch=0
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
# One process, a fixed seed (the short run is the same every time), 10 s per input at most,
# 3 GB of resident memory (the engine's budget inside the target is 256 MB), inputs up to 32 KB.
# The resident size stays flat (408 MB after 1000 inputs, 455 MB after 10 000): the reader walks
# a grid's topology before OpenVDB reads it, whose RootNode::readTopology leaked 264 KB for every
# input refused inside a root child (2.5 GB after 2000 inputs). --time runs in restarting jobs
# (-fork), each with these limits.
build/fuzz/tests/fuzz/vdbclay_fuzz_load "${fork[@]}" -seed=1 -runs="$runs" -max_total_time="$seconds" -timeout=10 \
  -rss_limit_mb=3072 -max_len=32768 -print_final_stats=1 -artifact_prefix=build/fuzz/ \
  build/fuzz/corpus tests/fuzz/corpus/load
