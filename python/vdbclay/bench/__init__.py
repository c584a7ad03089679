"""The benchmark suite: speed against error, with reference solutions and baselines.

    python -m vdbclay.bench [--full] [--out docs/benchmarks.md] [--json figures.json]

Scenarios P (press), B (bend), H (hole) at several resolutions n, the threshold and relaxation-cap
sweeps against a reference run, the dense reference layers as a baseline, locality (L), memory
against n and mass drift over 1000 steps; writes docs/benchmarks.md and its plots. The default
plan takes about ten minutes on a 2-core machine; --full is the issue's full specification.
Benchmarks are not tests: nothing here asserts a time.
"""

from .suite import DEFAULT, FULL, Plan, main, run

__all__ = ["DEFAULT", "FULL", "Plan", "main", "run"]
