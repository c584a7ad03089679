#!/usr/bin/env bash
# The two commands of the README:
#   ./run.sh main   installs everything, then sculpts the examples and writes them under out/
#   ./run.sh test   installs everything, then runs the whole test suite (C++, Python, sanitizers)
# Installing is idempotent and quick when everything is already in place.
set -euo pipefail
cd "$(dirname "$0")"
here=$(pwd)

usage() { echo "usage: ./run.sh main|test|install" >&2; exit 2; }
[ $# -eq 1 ] || usage

APT_PACKAGES=(build-essential cmake ninja-build ccache git pkg-config
  python3 python3-venv python3-dev
  libopenvdb-dev libtbb-dev libboost-iostreams-dev libblosc-dev libimath-dev python3-imath
  libcgal-dev libgmp-dev libmpfr-dev libeigen3-dev zlib1g-dev googletest libgtest-dev
  clang libclang-rt-14-dev  # the .vdb loader's fuzz target: libFuzzer with ASan + UBSan (scripts/fuzz.sh)
  libopenvdb-tools)         # vdb_print, which a test reads the saved level set with
PY_PACKAGES=("pybind11>=3.0,<4" "scikit-build-core>=0.10,<2" "numpy>=2.0,<3" "pytest>=7" "hypothesis>=6"
  "matplotlib>=3.5"   # the benchmark plots (python -m benchmarks)
  "lizard==1.26.1"    # the function-length check of the test command, pinned: its counts are the rule
  "trimesh>=4"        # Mesh.to_trimesh / from_trimesh (an optional extra of the package)
  "usd-core"          # USD export (an optional extra of the package)
  "pybind11-stubgen>=2.5"  # the type stubs vdbclay/_core.pyi, generated at build time
  "pydantic>=2,<3" "pyyaml>=6" "tqdm>=4.60"  # scene files and the command line (package dependencies)
  "viser>=1.0"        # the live viewer (vdbclay view; an optional extra of the package)
  "playwright>=1.40"  # the viewer's browser test, on Debian's chromium (no browser download of its own)
  "dask[distributed]>=2024.1"  # vdbclay sweep and the benchmark suite run their jobs as Dask tasks
  "bokeh>=3.1"        # the Dask dashboard of a sweep (its address is printed)
  "mypy>=1.10")       # the signatures' test type-checks a script against the stubs
# Only for the test command: a real Blender imports the exports (Debian 12's blender, 3.4.1:
# about 35 s and 570 MB); VDBCLAY_NO_BLENDER=1 leaves it out, and its test then skips.
# chromium: the live viewer's test drives the page in it, headless.
TEST_APT_PACKAGES=(blender
  chromium)

install_system_packages() {
  local missing=() wanted=("${APT_PACKAGES[@]}")
  if [ "${1:-}" = test ]; then
    for p in "${TEST_APT_PACKAGES[@]}"; do
      [ "$p" = blender ] && [ "${VDBCLAY_NO_BLENDER:-0}" = 1 ] && continue
      wanted+=("$p")
    done
  fi
  for p in "${wanted[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
  done
  [ ${#missing[@]} -eq 0 ] && return
  echo "== installing system packages: ${missing[*]}"
  local sudo=""
  [ "$(id -u)" -eq 0 ] || sudo="sudo"
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}"
}

install_python_env() {
  local python=${PYTHON:-python3}
  if [ ! -x .venv/bin/python ]; then
    echo "== creating the virtual environment .venv"
    "$python" -m venv .venv
  fi
  # A stamp of the requirement list: pip runs again only when the list changes.
  local stamp=.venv/.vdbclay-requirements
  if [ "$(cat "$stamp" 2>/dev/null)" != "${PY_PACKAGES[*]}" ]; then
    echo "== installing Python packages"
    .venv/bin/python -m pip install -q --upgrade pip
    .venv/bin/python -m pip install -q "${PY_PACKAGES[@]}"
    echo "${PY_PACKAGES[*]}" > "$stamp"
  fi
}

# The Khronos glTF validator (npm's gltf-validator) for the export tests, where npm is present.
install_gltf_validator() {
  command -v npm > /dev/null || return 0
  [ -d .venv/node/node_modules/gltf-validator ] && return 0
  echo "== installing the glTF validator into .venv/node"
  npm install --silent --no-audit --no-fund --prefix .venv/node gltf-validator > /dev/null
}

build_and_install() {
  echo "== building the engine, its tests, the Python module and the benchmarks' native module"
  # One persistent build directory serves ctest and the wheel, so a no-op rebuild is quick.
  VDBCLAY_BUILD_TESTS=ON VDBCLAY_BUILD_BENCHMARKS=ON CMAKE_BUILD_PARALLEL_LEVEL="$(nproc)" \
    .venv/bin/python -m pip install -q --no-build-isolation --no-deps -Cbuild-dir=build/release .
  # benchmarks._native is no part of the wheel: it goes beside the benchmarks package.
  cmake --install build/release --component benchmarks --prefix "$here" > /dev/null
}

install_all() {
  install_system_packages "${1:-}"
  install_python_env
  build_and_install
}

case "$1" in
  install)
    install_all ;;
  main)
    install_all
    mkdir -p out
    # The paper's results as scene files, through the command line (examples/paper_*.py make the same
    # scenes through the Python API, with the heightfield view's figures: PYTHONPATH=. python examples/paper_bend.py).
    for scene in examples/scenes/*.yaml; do
      echo "== vdbclay run $scene"
      .venv/bin/vdbclay run "$scene" --out out
    done
    echo "== vdbclay sweep examples/sweeps/press.yaml"
    .venv/bin/vdbclay sweep examples/sweeps/press.yaml
    for example in examples/*.py; do
      case "$example" in examples/paper_*.py) continue ;; esac  # run above, as scene files
      echo "== $example"
      PYTHONPATH="$here${PYTHONPATH:+:$PYTHONPATH}" .venv/bin/python "$example" --out out
    done
    echo "== wrote: $(ls out | tr '\n' ' ')" ;;
  test)
    install_all test
    install_gltf_validator
    echo "== function length (no function over 80 lines; engine: cyclomatic complexity at most 25)"
    scripts/check_function_length.sh
    echo "== C++ tests"
    ctest --test-dir build/release --output-on-failure -j "$(nproc)"
    echo "== Python tests"
    .venv/bin/python -m pytest -q tests/python
    echo "== C++ programs embedding the installed engine (find_package): examples/embed, examples/custom_layer"
    scripts/check_embedding.sh
    echo "== C++ tests under AddressSanitizer + UndefinedBehaviorSanitizer"
    scripts/sanitize.sh
    echo "== the .vdb loader's fuzz target (libFuzzer, ASan + UBSan), a fixed number of runs from its corpus"
    scripts/fuzz.sh ;;
  *) usage ;;
esac
