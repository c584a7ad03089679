#!/usr/bin/env bash
# Installs the engine from the release build into build/install and builds the C++ examples
# against it with find_package(vdbclay), then runs them: proof that a C++ program can embed the
# engine (examples/embed) and add a layer of its own, compiled in and as a plug-in
# (examples/custom_layer).
set -euo pipefail
cd "$(dirname "$0")/.."
cmake --install build/release --prefix build/install > /dev/null
launcher="$(command -v ccache || true)"
for example in embed custom_layer; do
  cmake -S examples/$example -B build/$example -G Ninja -DCMAKE_PREFIX_PATH="$PWD/build/install" \
    -DCMAKE_CXX_COMPILER_LAUNCHER="$launcher" > /dev/null
  cmake --build build/$example
done
mkdir -p build/embed/out
build/embed/embed build/embed/out
build/custom_layer/custom_layer build/custom_layer/libdrop_dust_layer.so
