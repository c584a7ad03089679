"""One benchmark job in a process of its own, so that each scenario's peak resident memory is its
own: reads a JSON job on stdin, prints the JSON result as the last line of stdout."""

from __future__ import annotations

import json
import sys

from . import scenarios


def run(job: dict) -> dict:
    kind = job["kind"]
    if kind == "sparse":
        return scenarios.run_sparse(job["spec"], job["threshold"], job["cap"], job.get("max_contact_steps"),
                                    job.get("save"), job.get("remesh", True), tuple(job.get("disable", ())))
    if kind == "dense":
        return scenarios.run_dense(job["spec"], job["threshold"], job["cap"], job.get("max_contact_steps"))
    if kind == "memory":
        return scenarios.shape_memory(job["spec"], job.get("steps", 0))
    if kind == "mass":
        return scenarios.mass_cycles(job["n"], job["steps"])
    raise ValueError(f"unknown job kind {kind}")


def main() -> None:
    job = json.loads(sys.stdin.read())
    print(json.dumps(run(job)))


if __name__ == "__main__":
    main()
