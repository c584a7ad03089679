"""What the suite needs beyond vdbclay, imported with an error that says how to get it."""

from __future__ import annotations

import importlib


def _require(module: str, how: str):
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as error:
        if error.name is None or not module.startswith(error.name):
            raise  # something the module itself imports is missing: its own error says what
        raise ModuleNotFoundError(f"the benchmarks need {module}: {how}", name=error.name) from error


def native():
    """benchmarks._native, the suite's C++ helpers (the dense baseline, measures, surface distance)."""
    return _require("benchmarks._native",
                    "build it with VDBCLAY_BUILD_BENCHMARKS=ON and install it beside the benchmarks package with "
                    "`cmake --install <build dir> --component benchmarks --prefix .` (./run.sh install does both)")


def pyplot():
    """matplotlib.pyplot on the Agg backend (files, no display), for the report's plots."""
    matplotlib = _require("matplotlib", "pip install matplotlib (or the project's extra vdbclay[bench])")
    matplotlib.use("Agg")
    return importlib.import_module("matplotlib.pyplot")
