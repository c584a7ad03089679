#!/usr/bin/env bash
# Installs the engine from the release build into build/install and builds examples/embed
# against it with find_package(vdbclay), then runs it: proof that a C++ program can embed it.
set -euo pipefail
cd "$(dirname "$0")/.."
cmake --install build/release --prefix build/install > /dev/null
cmake -S examples/embed -B build/embed -G Ninja -DCMAKE_PREFIX_PATH="$PWD/build/install" \
  -DCMAKE_CXX_COMPILER_LAUNCHER="$(command -v ccache || true)" > /dev/null
cmake --build build/embed
mkdir -p build/embed/out
build/embed/embed build/embed/out
