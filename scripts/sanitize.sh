#!/usr/bin/env bash
# Builds the C++ tests with AddressSanitizer and UndefinedBehaviorSanitizer and runs them.
# Anyone can run it locally; the README's test command (and so CI) runs it too.
set -euo pipefail
cd "$(dirname "$0")/.."
cmake -S . -B build/sanitize -G Ninja -DCMAKE_BUILD_TYPE=Release -DCMAKE_CXX_FLAGS_RELEASE="-O1 -g1 -DNDEBUG" \
  -DVDBCLAY_SANITIZE=ON -DVDBCLAY_BUILD_TESTS=ON -DVDBCLAY_BUILD_PYTHON=OFF > /dev/null
cmake --build build/sanitize --target vdbclay_tests
# TBB keeps thread-local caches alive at exit; they are not leaks of ours.
export ASAN_OPTIONS=detect_leaks=0:abort_on_error=1
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
ctest --test-dir build/sanitize --output-on-failure -j "$(nproc)"
