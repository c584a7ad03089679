"""vdbclay's benchmarks and measuring helpers, run from a source tree (not part of the library).

    python -m benchmarks [--full] [--out docs/benchmarks.md] [--json figures.json]
                         [--scheduler ADDRESS | --workers N | --serial] [--cache DIR] [--progress]
    python -m benchmarks.meshing     # incremental against full remeshing
    python -m benchmarks.view        # the heightfield view's update per step

The suite: scenarios P (press), B (bend), H (hole) at several resolutions n, the threshold and
relaxation-cap sweeps against a reference run, the dense reference layers as a baseline, locality
(L), memory against n and mass drift over 1000 steps; writes docs/benchmarks.md and its plots.
The default plan takes about ten minutes on a 2-core machine; --full is the issue's full
specification. The plan is a graph of Dask tasks (vdbclay.taskgraph): an embedded LocalCluster
by default, an existing cluster with --scheduler (its workers need this source tree, built, on
their PYTHONPATH), one job after the other with --serial. Benchmarks are not tests: nothing here
asserts a time.

The suite's C++ helpers are the module benchmarks._native (see benchmarks/native/); experiment
holds the helpers of the paper's example scripts (pictures, the fast view, figures).
"""
