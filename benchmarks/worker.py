"""One benchmark job, the function of the suite's tasks (benchmarks.worker:run): vdbclay.taskgraph
runs it in a process of its own, so that each scenario's peak resident memory is its own."""

from __future__ import annotations

import os
import pathlib
import tempfile

from . import scenarios


def _sparse(job: dict) -> dict:
    """A sparse run; with save, its final shape comes back as .vdb bytes (the distance tasks,
    maybe on another machine, take it from there: no task reads a file another one wrote)."""
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "final.vdb") if job.get("save") else None
        result = scenarios.run_sparse(job["spec"], job["threshold"], job["cap"], job.get("max_contact_steps"),
                                      path, job.get("remesh", True), tuple(job.get("disable", ())))
        if path:
            result["vdb"] = pathlib.Path(path).read_bytes()
    return result


def run(job: dict) -> dict:
    kind = job["kind"]
    if kind == "sparse":
        return _sparse(job)
    if kind == "dense":
        return scenarios.run_dense(job["spec"], job["threshold"], job["cap"], job.get("max_contact_steps"))
    if kind == "memory":
        return scenarios.shape_memory(job["spec"], job.get("steps", 0))
    if kind == "mass":
        return scenarios.mass_cycles(job["n"], job["steps"])
    raise ValueError(f"unknown job kind {kind!r}: sparse, dense, memory or mass")
