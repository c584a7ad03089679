"""The plan of the benchmark suite and its orchestration: every job runs in a child process
(its peak resident memory is its own), the parent compares the saved final shapes with the
reference run and hands everything to the report."""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import pathlib
import subprocess
import sys
import tempfile
import time

import numpy as np

from vdbclay import Clay

from . import meshing, report, scenarios, view
from .dependencies import native
from .scenarios import DEFAULT_CAP, DEFAULT_THRESHOLD, UNLIMITED

THRESHOLDS = (1.1, 1.05, 1.01, 1.001)
CAPS = (10_000, 30_000, 100_000, 300_000, UNLIMITED)
# Layer 1's reach (the rule the paper names and sets aside: matter far from the tool does not
# move), as fractions of n: "model only what a scene needs". The default, no reach, is the
# paper's rule.
REACHES = (1 / 8, 1 / 4, 1 / 2)
# The folder holding the benchmarks package: a job's interpreter imports it from there.
_SOURCE_TREE = pathlib.Path(__file__).resolve().parents[1]


@dataclasses.dataclass
class Plan:
    """What a run of the suite measures. `partial` runs a size only for its first contact steps
    (their speed, not the end shape): the sizes too slow today to press to the end in minutes."""

    label: str
    sizes: tuple            # P, B, H pressed to the end with the default settings
    partial: dict           # n -> contact steps, for P and B at sizes too slow to finish
    sweep_n: int            # the threshold and cap sweeps (Pareto fronts)
    reference_n: int        # the reference run: relaxation uncapped, threshold 1.001
    dense_sizes: tuple      # the dense baseline on P, B, H
    memory_sizes: tuple     # initial shapes (and a few steps) for memory against n
    mass_n: int
    mass_steps: int
    dense_steps: dict          # n -> contact steps of each dense run (absent: the whole press)
    locality_large: tuple      # the large block of L (the small one is 64^3)
    locality_steps: int | None
    scenarios: tuple = ("P", "B", "H")
    # Finer reference runs of some scenarios (name -> n); a run is compared with the finest
    # reference of its scenario that is finer than itself.
    fine_references: dict = dataclasses.field(default_factory=dict)
    # The reach sweep: each scenario pressed to the end at reach_n with each reach of REACHES,
    # and P and B at the partial sizes with the reach given here (a fraction of n) for their speed.
    reach_n: int = 128
    partial_reach: dict = dataclasses.field(default_factory=lambda: {"P": 1 / 8, "B": 1 / 2})


# About 10 minutes here. Under the paper's rule a press moves every cell of its block at every
# step, and the reference's uncapped relaxation at threshold 1.001 pops millions of cells a step
# (P(128)'s took over 7 minutes before it was stopped; with the relaxation's routes to room a
# reference at n = 256 was tried, and its P(256) alone had not finished after 18 minutes), so the
# default compares the sweeps at n = 32 with a reference at 2n = 64, and measures P and B at
# n = 256 and 512 on their first contact steps only (their speed, not their end shape); each
# departure from the specification is labelled in the report. B and H also get a
# reference at 256 (48 s and 85 s measured), and P one at 192 (231 s measured; its reference at
# 256 had not finished after 17 minutes), so that the runs at 128 are compared with a finer
# solution.
DEFAULT = Plan(label="default", sizes=(32, 64, 128), partial={256: 3, 512: 2}, sweep_n=32, reference_n=64,
               dense_sizes=(32, 64, 128), memory_sizes=(64, 128, 256, 512), mass_n=32, mass_steps=1000,
               dense_steps={128: 6}, locality_large=(512, 512, 256), locality_steps=4,
               fine_references={"B": 256, "H": 256, "P": 192})
FULL = Plan(label="full", sizes=(64, 128, 256, 512), partial={}, sweep_n=128, reference_n=512,
            dense_sizes=(64, 128, 256), memory_sizes=(64, 128, 256, 512), mass_n=64, mass_steps=1000,
            dense_steps={}, locality_large=(512, 512, 256), locality_steps=None)


def run_job(job: dict, log) -> dict:
    """Runs one job in a fresh interpreter; a failure is reported, not fatal to the suite."""
    start = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "benchmarks.worker"], input=json.dumps(job), capture_output=True,
                          text=True, cwd=_SOURCE_TREE)
    seconds = time.perf_counter() - start
    what = job["kind"] + " " + " ".join(f"{k}={job[k]}" for k in ("n", "threshold", "cap") if k in job)
    if "spec" in job:
        what += f" {job['spec']['name']}({job['spec']['n']})"
    if proc.returncode != 0 or not proc.stdout.strip():
        log(f"  FAILED {what} after {seconds:.0f} s: {proc.stderr.strip().splitlines()[-1:] }")
        return {"error": (proc.stderr.strip().splitlines() or ["no output"])[-1], "wall_s": seconds}
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    result["wall_s"] = seconds
    log(f"  {what}: {seconds:.0f} s")
    return result


def _mesh(path: str):
    return Clay.load(path).mesh()


def surface_distance(path: str, reference_path: str, samples: int = 100_000) -> dict:
    """Symmetric distances between the final surfaces, in percent of the reference's bounding-box
    diagonal: mean of the two one-sided means, and the Hausdorff distance (the larger max)."""
    a, b = _mesh(path), _mesh(reference_path)
    vertices = np.asarray(b.vertices)
    diagonal = float(np.linalg.norm(vertices.max(axis=0) - vertices.min(axis=0)))
    mean_ab, max_ab = native().one_sided_distance(a, b, samples)
    mean_ba, max_ba = native().one_sided_distance(b, a, samples)
    return dict(mean_pct=100.0 * 0.5 * (mean_ab + mean_ba) / diagonal,
                hausdorff_pct=100.0 * max(max_ab, max_ba) / diagonal)


def finest_reference(references: list, n: int) -> dict | None:
    """The finest successful reference finer than n: only a finer solution measures an error
    (a coarser one is the less accurate of the two)."""
    finer = [r for r in references if "error" not in r and r["n"] > n]
    return max(finer, key=lambda r: r["n"]) if finer else None


def static_distance(name: str, n: int, reference_n: int) -> dict:
    """The distance between the undeformed shapes at n and at the reference's n: the part of a
    run's distance to the reference that resolution alone explains."""
    with tempfile.TemporaryDirectory() as tmp:
        paths = []
        for m in (n, reference_n):
            path = os.path.join(tmp, f"{m}.vdb")
            scenarios.build_clay(scenarios.BUILDERS[name](m)).save(path)
            paths.append(path)
        return surface_distance(paths[0], paths[1])


def _log(text: str) -> None:
    print(text, flush=True)  # progress of a long run, also when stdout is a file


class _Run:
    """One run of the suite: its plan, the figures so far, the folder of the saved shapes."""

    def __init__(self, plan: Plan, tmp: str, log):
        self.plan, self.tmp, self.log = plan, tmp, log
        self.results = dict(plan=dataclasses.asdict(plan), runs=[], sweeps=[], reaches=[], dense=[], memory=[],
                            locality=[], references={}, static=[], mass=None, diagnostics=[])

    def saved(self, name, n, tag):
        return os.path.join(self.tmp, f"{name}{n}_{tag}.vdb")

    def sparse(self, spec, threshold=DEFAULT_THRESHOLD, cap=DEFAULT_CAP, save=None, **job):
        """A sparse run; its final shape saved under `save` (a tag) when given, for the distances."""
        path = self.saved(spec["name"], spec["n"], save) if save else None
        r = run_job(dict(kind="sparse", spec=spec, threshold=threshold, cap=cap, save=path, **job), self.log)
        if path:
            r["path"] = path
        return r


def _references(run: _Run) -> None:
    plan = run.plan
    run.log("== reference runs (relaxation uncapped, threshold 1.001)")
    for name in plan.scenarios:
        sizes = sorted({plan.reference_n, plan.fine_references.get(name, plan.reference_n)})
        run.results["references"][name] = [run.sparse(scenarios.BUILDERS[name](n), 1.001, UNLIMITED, save="ref",
                                                      remesh=False) for n in sizes]


def _default_runs(run: _Run) -> None:
    plan = run.plan
    run.log("== scenarios against n, default settings")
    for name in plan.scenarios:
        for n in plan.sizes:
            run.results["runs"].append(run.sparse(scenarios.BUILDERS[name](n), save="default"))
        if name in ("P", "B"):
            for n, steps in plan.partial.items():
                run.results["runs"].append(run.sparse(scenarios.BUILDERS[name](n), max_contact_steps=steps))


def _reach_runs(run: _Run) -> None:
    plan = run.plan
    run.log(f"== layer 1's reach at n = {plan.reach_n}, and on the partial sizes")
    for name in plan.scenarios:
        for fraction in REACHES:
            spec = scenarios.with_reach(scenarios.BUILDERS[name](plan.reach_n), fraction)
            run.results["reaches"].append(run.sparse(spec, save=f"reach{fraction}", remesh=False))
        if name in plan.partial_reach:
            # A local step is cheap: more contact steps than the paper's rule can afford, so
            # that the median is not the first contact's (its bisection places the tool 8 times).
            for n, steps in plan.partial.items():
                spec = scenarios.with_reach(scenarios.BUILDERS[name](n), plan.partial_reach[name])
                run.results["reaches"].append(run.sparse(spec, max_contact_steps=max(steps, 6)))


def _sweeps(run: _Run) -> None:
    plan, results = run.plan, run.results
    run.log(f"== sweeps at n = {plan.sweep_n}")
    settings = [(t, DEFAULT_CAP) for t in THRESHOLDS] + [(DEFAULT_THRESHOLD, c) for c in CAPS if c != DEFAULT_CAP]
    for name in plan.scenarios:
        for threshold, cap in settings:
            default = (threshold, cap) == (DEFAULT_THRESHOLD, DEFAULT_CAP)
            same = _find_run(results["runs"], name, plan.sweep_n) if default else None
            # The default setting at this n ran already.
            results["sweeps"].append(same or run.sparse(scenarios.BUILDERS[name](plan.sweep_n), threshold, cap,
                                                        save=f"{threshold}_{cap}", remesh=False))


def _distances(run: _Run) -> None:
    plan, results = run.plan, run.results
    run.log("== surface distances to the references")
    for r in results["runs"] + results["reaches"] + [r for r in results["sweeps"] if r not in results["runs"]]:
        if "path" not in r or "error" in r:
            continue
        ref = finest_reference(results["references"].get(r["scenario"], []), r["n"])
        if ref:
            r.update(surface_distance(r["path"], ref["path"]), reference_n=ref["n"])
    for name in plan.scenarios:
        for n in sorted(set(plan.sizes) | {plan.sweep_n}):
            ref = finest_reference(results["references"].get(name, []), n)
            if ref:
                results["static"].append(dict(scenario=name, n=n, reference_n=ref["n"],
                                              **static_distance(name, n, ref["n"])))


def _diagnostics(run: _Run) -> None:
    run.log("== diagnostics: the densest cell with a layer switched off")
    # Surface tension gives faint cells' matter to denser cells after mass conservation has run;
    # the same scene without it shows how much of the over-full cells it accounts for.
    for name in ("B", "H"):
        run.results["diagnostics"].append(run.sparse(scenarios.BUILDERS[name](run.plan.sweep_n), remesh=False,
                                                     disable=["surface_tension"]))


def _baselines(run: _Run) -> None:
    """The dense baseline, locality, memory against n and the mass drift over many steps."""
    plan, results, log = run.plan, run.results, run.log
    log("== dense baseline")
    for name in plan.scenarios:
        for n in plan.dense_sizes:
            results["dense"].append(run_job(dict(kind="dense", spec=scenarios.BUILDERS[name](n),
                                                 threshold=DEFAULT_THRESHOLD, cap=DEFAULT_CAP,
                                                 max_contact_steps=plan.dense_steps.get(n)), log))
    log("== locality")
    for size in ((64, 64, 64), plan.locality_large):
        results["locality"].append(run.sparse(scenarios.locality(size), remesh=False,
                                              max_contact_steps=plan.locality_steps))
    log("== memory against n")
    for name in plan.scenarios:
        for n in plan.memory_sizes:
            # A few steps show what deformation does to the tiles; beyond n = 128 they cost minutes.
            results["memory"].append(run_job(dict(kind="memory", spec=scenarios.BUILDERS[name](n),
                                                  steps=4 if n <= 128 else 0), log))
    log(f"== mass drift over {plan.mass_steps} steps")
    results["mass"] = run_job(dict(kind="mass", n=plan.mass_n, steps=plan.mass_steps), log)


def run(plan: Plan, log=_log) -> dict:
    started = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        suite = _Run(plan, tmp, log)
        for phase in (_references, _default_runs, _reach_runs, _sweeps, _distances):
            phase(suite)  # the saved shapes live until the distances are measured
    for phase in (_diagnostics, _baselines):
        phase(suite)
    results = suite.results
    results["meshing"] = _companion("meshing.incremental_vs_full", meshing.incremental_vs_full, log)
    results["view"] = _companion("view.measure", view.measure, log)
    results["wall_s"] = time.perf_counter() - started
    return results


def _find_run(runs, scenario, n):
    for r in runs:
        if r.get("scenario") == scenario and r.get("n") == n and not r.get("partial") and "error" not in r:
            return r
    return None


def _companion(name: str, measure, log):
    """Figures from a companion benchmark (meshing: incremental_ms, full_ms and speedup during
    P(n), with the n it used; view: the heightfield's update per step): a dict of name -> figure."""
    log(f"== {name}")
    try:
        return dict(measure())
    except (RuntimeError, ValueError, MemoryError, OSError) as error:  # its failure must not lose the suite's figures
        return {"error": repr(error)}


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__)
    parser.add_argument("--out", default="docs/benchmarks.md", help="the report (plots go beside it)")
    parser.add_argument("--full", action="store_true",
                        help="the issue's full specification: n up to 512, reference at n = 512 (hours today)")
    parser.add_argument("--json", help="also write the raw figures here")
    parser.add_argument("--from-json", help="rewrite the report from raw figures written by --json, no runs")
    args = parser.parse_args(argv)
    if args.from_json:
        results = json.loads(pathlib.Path(args.from_json).read_text())
    else:
        results = run(FULL if args.full else DEFAULT)
        results["command"] = "python -m benchmarks" + (" --full" if args.full else "")
        results["machine"] = report.machine()
        if args.json:
            pathlib.Path(args.json).write_text(json.dumps(results, indent=1))
    out = pathlib.Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    text = report.write(results, out)
    print(f"wrote {out} ({len(text)} characters)")
