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
# The fuzz corpus holds files whose tile flags are bytes other than 0 and 1: OpenVDB 10.0's
# RootNode::readTopology reads them straight into a bool, undefined behaviour in its header that
# GCC's UBSan cannot be told to leave out. The corpus runs in the release tests, and in the clang
# fuzz build, whose ignorelist (tests/fuzz/sanitizer_ignorelist.txt) names that one function.
ctest --test-dir build/sanitize --output-on-failure -j "$(nproc)" \
  -E '^FuzzCorpus\.EveryInputLoadsOrIsRefusedWithATypedError$'

