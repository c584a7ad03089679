"""The plan of the benchmark suite as a graph of tasks (vdbclay.taskgraph): every job runs in a
process of its own on a Dask worker (its peak resident memory is its own), the reference runs are
tasks that the distance tasks depend on, the final shapes travel as .vdb bytes; the figures go to
the report. The embedded default is a LocalCluster with one worker process per core;
--scheduler gives the same plan to an existing cluster, --serial runs it one job after another."""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import pathlib
import tempfile

import numpy as np

from vdbclay import Clay
from vdbclay.taskgraph import Task, run_graph

from . import meshing, report, scenarios, view
from .dependencies import native
from .scenarios import DEFAULT_CAP, DEFAULT_THRESHOLD, UNLIMITED

THRESHOLDS = (1.1, 1.05, 1.01, 1.001)
CAPS = (10_000, 30_000, 100_000, 300_000, DEFAULT_CAP, UNLIMITED)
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
    # The companion benchmarks (incremental meshing during P(512), the heightfield view).
    companions: bool = True
    # The clay's behaviours (benchmarks/behaviours.py) on scenes of their own, and the bend whose
    # side is looked at for a zigzag.
    behaviours: bool = True
    bend_n: int = 128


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


def _mesh_of(vdb: bytes):
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "clay.vdb")
        pathlib.Path(path).write_bytes(vdb)
        return Clay.load(path).mesh()


def surface_distance(a: bytes, b: bytes, samples: int = 100_000) -> dict:
    """Symmetric distances between two final surfaces (.vdb bytes), in percent of the second's
    bounding-box diagonal: mean of the two one-sided means, and the Hausdorff distance (the
    larger max)."""
    mesh_a, mesh_b = _mesh_of(a), _mesh_of(b)
    vertices = np.asarray(mesh_b.vertices)
    diagonal = float(np.linalg.norm(vertices.max(axis=0) - vertices.min(axis=0)))
    mean_ab, max_ab = native().one_sided_distance(mesh_a, mesh_b, samples)
    mean_ba, max_ba = native().one_sided_distance(mesh_b, mesh_a, samples)
    return dict(mean_pct=100.0 * 0.5 * (mean_ab + mean_ba) / diagonal,
                hausdorff_pct=100.0 * max(max_ab, max_ba) / diagonal)


def finest_reference(references: list, n: int) -> dict | None:
    """The finest successful reference finer than n: only a finer solution measures an error
    (a coarser one is the less accurate of the two)."""
    finer = [r for r in references if r and "error" not in r and r["n"] > n]
    return max(finer, key=lambda r: r["n"]) if finer else None


def distance_to_reference(run: dict, **references) -> dict | None:
    """A task: the run's final surface against the finest of its references finer than itself
    (those that failed come as None), or None when there is none."""
    if run is None:
        raise ValueError("the run failed: it has no final shape to compare")
    ref = finest_reference(list(references.values()), run["n"])
    if ref is None:
        return None
    return dict(surface_distance(run["vdb"], ref["vdb"]), reference_n=ref["n"])


def static_distance(name: str, n: int, **references) -> dict | None:
    """A task: the distance between the undeformed shapes at n and at the finest reference's n,
    the part of a run's distance to the reference that resolution alone explains."""
    ref = finest_reference(list(references.values()), n)
    if ref is None:
        return None
    with tempfile.TemporaryDirectory() as tmp:
        shapes = []
        for m in (n, ref["n"]):
            path = os.path.join(tmp, f"{m}.vdb")
            scenarios.build_clay(scenarios.BUILDERS[name](m)).save(path)
            shapes.append(pathlib.Path(path).read_bytes())
    return dict(scenario=name, n=n, reference_n=ref["n"], **surface_distance(*shapes))


def companion(name: str) -> dict:
    """A task: the figures of a companion benchmark (meshing: incremental_ms, full_ms and speedup
    during P(n); view: the heightfield's update per step), a dict of name -> figure."""
    return dict({"meshing.incremental_vs_full": meshing.incremental_vs_full, "view.measure": view.measure}[name]())


def _log(text: str) -> None:
    print(text, flush=True)  # progress of a long run, also when stdout is a file


class _Planner:
    """The suite's plan as tasks: each job once (the same job asked twice is one task), and the
    sections of the results each task's figures go to."""

    def __init__(self, plan: Plan):
        self.plan = plan
        self.tasks, self.sections, self._keys = [], {}, {}

    def add(self, section: str | None, key: str, function: str, params: dict, depends=None, accepts_failed=False):
        identity = json.dumps([function, params, depends or {}], sort_keys=True)
        if identity not in self._keys:
            taken = set(self._keys.values())
            key = next(k for k in [key] + [f"{key} #{i}" for i in range(2, len(taken) + 3)] if k not in taken)
            self._keys[identity] = key
            self.tasks.append(Task(key=key, function=function, params=params, depends=depends or {},
                                   accepts_failed=accepts_failed))
        key = self._keys[identity]
        keys = self.sections.setdefault(section, []) if section else []
        if section and key not in keys:  # a job asked again for its own section is there once
            keys.append(key)
        return key

    def job(self, section, job: dict) -> str:
        what = job["kind"] + "".join(f" {k}={job[k]}" for k in ("n", "threshold", "cap", "steps") if k in job)
        if "spec" in job:
            spec = job["spec"]
            size = "x".join(map(str, spec["size"])) if spec.get("size") else spec["n"]
            what += f" {spec['name']}({size})" + "".join(
                f" {k}={job[k]}" for k in ("max_contact_steps", "disable") if job.get(k))
            what += f" reach={spec['reach']:g}" if spec.get("reach") else ""
            what += " under the default settings" if spec.get("defaults") else ""
        return self.add(section, what, "benchmarks.worker:run", dict(job=job))

    def sparse(self, section, spec, threshold=DEFAULT_THRESHOLD, cap=DEFAULT_CAP, **job) -> str:
        return self.job(section, dict(kind="sparse", spec=spec, threshold=threshold, cap=cap, **job))


def _references(p: _Planner, names=None) -> dict:
    """name -> the keys of its reference runs (relaxation uncapped, threshold 1.001), for the
    plan's scenarios or those named."""
    plan, refs = p.plan, {}
    for name in names or plan.scenarios:
        sizes = sorted({plan.reference_n, plan.fine_references.get(name, plan.reference_n)})
        refs[name] = [p.sparse(f"references/{name}", scenarios.BUILDERS[name](n), 1.001, UNLIMITED, save=True,
                               remesh=False) for n in sizes]
    return refs


def _default_runs(p: _Planner) -> None:
    plan = p.plan
    for name in plan.scenarios:
        for n in plan.sizes:
            p.sparse("runs", scenarios.BUILDERS[name](n), save=True)
        if name in ("P", "B"):
            for n, steps in plan.partial.items():
                p.sparse("runs", scenarios.BUILDERS[name](n), max_contact_steps=steps)


def _reach_runs(p: _Planner) -> None:
    plan = p.plan
    for name in plan.scenarios:
        for fraction in REACHES:
            spec = scenarios.with_reach(scenarios.BUILDERS[name](plan.reach_n), fraction)
            p.sparse("reaches", spec, save=True, remesh=False)
        if name in plan.partial_reach:
            # A local step is cheap: more contact steps than the paper's rule can afford, so
            # that the median is not the first contact's (its bisection places the tool 8 times).
            for n, steps in plan.partial.items():
                spec = scenarios.with_reach(scenarios.BUILDERS[name](n), plan.partial_reach[name])
                p.sparse("reaches", spec, max_contact_steps=max(steps, 6))


def _default_settings_runs(p: _Planner) -> None:
    """P at the partial sizes under the default settings, for their speed: the paper's k-rule
    replaced by pushes that stop at the fixed bottom (docs/design.md)."""
    if "P" not in p.plan.scenarios:
        return
    for n, steps in p.plan.partial.items():
        p.sparse("defaults", scenarios.under_defaults(scenarios.BUILDERS["P"](n)), max_contact_steps=max(steps, 6))


def _sweeps(p: _Planner) -> None:
    plan = p.plan
    settings = [(t, DEFAULT_CAP) for t in THRESHOLDS] + [(DEFAULT_THRESHOLD, c) for c in CAPS if c != DEFAULT_CAP]
    for name in plan.scenarios:
        for threshold, cap in settings:
            if (threshold, cap) == (DEFAULT_THRESHOLD, DEFAULT_CAP) and plan.sweep_n in plan.sizes:
                p.sparse("sweeps", scenarios.BUILDERS[name](plan.sweep_n), save=True)  # the default run's task
            else:
                p.sparse("sweeps", scenarios.BUILDERS[name](plan.sweep_n), threshold, cap, save=True, remesh=False)


def _distance(p: _Planner, run: str, refs: list) -> str:
    """The task of a saved run's distance to its scenario's references."""
    depends = dict(run=run, **{f"reference_{i}": key for i, key in enumerate(refs)})
    return p.add(f"distance/{run}", f"distance {run}", "benchmarks.suite:distance_to_reference", {}, depends,
                 accepts_failed=True)


def _distances(p: _Planner, refs: dict) -> None:
    """A distance task for each saved run, after its scenario's references; the static ones."""
    plan = p.plan
    reference_keys = {key for keys in refs.values() for key in keys}
    for task in list(p.tasks):
        job = task.params.get("job", {})
        if job.get("kind") != "sparse" or not job.get("save") or task.key in reference_keys:
            continue
        _distance(p, task.key, refs[job["spec"]["name"]])
    for name in plan.scenarios:
        for n in sorted(set(plan.sizes) | {plan.sweep_n}):
            p.add("static", f"static distance {name}({n})", "benchmarks.suite:static_distance", dict(name=name, n=n),
                  {f"reference_{i}": key for i, key in enumerate(refs[name])}, accepts_failed=True)


def _diagnostics_and_baselines(p: _Planner) -> None:
    """The densest cell with surface tension off; the dense baseline, locality, memory against n,
    the mass drift over many steps and the companion benchmarks."""
    plan = p.plan
    # Surface tension gives faint cells' matter to denser cells after mass conservation has run;
    # the same scene without it shows how much of the over-full cells it accounts for.
    for name in ("B", "H"):
        p.sparse("diagnostics", scenarios.BUILDERS[name](plan.sweep_n), remesh=False, disable=["surface_tension"])
    for name in plan.scenarios:
        for n in plan.dense_sizes:
            p.job("dense", dict(kind="dense", spec=scenarios.BUILDERS[name](n), threshold=DEFAULT_THRESHOLD,
                                cap=DEFAULT_CAP, max_contact_steps=plan.dense_steps.get(n)))
    for fluidity in (0.1, 1.0):  # the issue asks for fluid and dry clay
        for size in ((64, 64, 64), plan.locality_large):
            p.sparse("locality", dict(scenarios.locality(size), fluidity=fluidity), remesh=False,
                     max_contact_steps=plan.locality_steps)
            # The issue's own settings: the defaults, no reach (the pushes then stop at the base).
            spec = dict(scenarios.under_defaults(scenarios.locality(size)), reach=None, fluidity=fluidity)
            p.sparse("locality", spec, remesh=False, max_contact_steps=plan.locality_steps)
    for name in plan.scenarios:
        for n in plan.memory_sizes:
            # A few steps show what deformation does to the tiles; beyond n = 128 they cost minutes.
            p.job("memory", dict(kind="memory", spec=scenarios.BUILDERS[name](n), steps=4 if n <= 128 else 0))
    p.job("mass", dict(kind="mass", n=plan.mass_n, steps=plan.mass_steps))
    for name in ("meshing.incremental_vs_full", "view.measure") if plan.companions else ():
        p.add(name.split(".")[0], name, "benchmarks.suite:companion", dict(name=name))


# Each behaviour's scenes: (function of benchmarks.behaviours, its parameters).
BEHAVIOURS = [("rigid_push", {})] + [("press", dict(kind=kind, fluidity=f, fill_first=ff)) for ff in (None, False)
                                     for kind in ("sphere", "capsule") for f in (1.0, 0.1)] + [
    ("folds", {}), ("sculpted_all", {})]


def _behaviours(p: _Planner) -> None:
    """The behaviours' own scenes, and the zigzag of the bend's run at bend_n (the run's task:
    the same job as the scenarios table's)."""
    for function, params in BEHAVIOURS:
        what = " ".join([function] + [f"{k}={v}" for k, v in params.items()])
        p.add("behaviours", f"behaviour {what}", f"benchmarks.behaviours:{function}", params)
    bend = p.sparse("runs", scenarios.BUILDERS["B"](p.plan.bend_n), save=True)
    p.add("behaviours", f"behaviour zigzag of {bend}", "benchmarks.behaviours:zigzag_of_run", {}, dict(run=bend),
          accepts_failed=True)


def plan_tasks(plan: Plan) -> _Planner:
    """Every job of the plan as a task; references before the runs measured against them."""
    p = _Planner(plan)
    refs = _references(p)
    for phase in (_default_runs, _reach_runs, _default_settings_runs, _sweeps):
        phase(p)
    _distances(p, refs)
    _diagnostics_and_baselines(p)
    if plan.behaviours:
        _behaviours(p)
    return p


def plan_behaviour_tasks(plan: Plan) -> _Planner:
    """What the behaviours section reads, alone: the scenario runs (their volume change and
    densest cell), the bend's references and its run's distance to them, the behaviours' scenes."""
    p = _Planner(plan)
    refs = _references(p, ["B"])
    _default_runs(p)
    _distance(p, p.sparse("runs", scenarios.BUILDERS["B"](plan.bend_n), save=True), refs["B"])
    _behaviours(p)
    return p


def _figures(outcome: dict | None) -> dict:
    """A job's figures as the report reads them: its result with where and how it ran, or its
    error (a job that failed is reported, not fatal to the suite)."""
    if outcome is None:
        return dict(error="did not finish (the suite was stopped)")
    ran = {k: outcome.get(k) for k in ("wall_s", "host", "worker", "load_start", "load_end", "others_on_host")}
    if outcome["error"]:
        return dict(error=outcome["error"], **ran)
    value = outcome["value"]
    return dict(value, **ran) if isinstance(value, dict) else value


def assemble(p: _Planner, graph) -> dict:
    """The suite's results (as report.write reads them) from the outcomes of its tasks; a task
    shared by two sections is one dict in both."""
    figures = {t.key: _figures(graph.outcomes.get(t.key)) for t in p.tasks}
    section = lambda name: [figures[k] for k in p.sections.get(name, [])]  # noqa: E731
    for name, keys in p.sections.items():
        if name.startswith("distance/") and isinstance(figures[keys[0]], dict) and "error" not in figures[keys[0]]:
            figures[name.split("/", 1)[1]].update(figures[keys[0]])
    results = dict(plan=dataclasses.asdict(p.plan), runs=section("runs"), sweeps=section("sweeps"),
                   reaches=section("reaches"), defaults=section("defaults"), dense=section("dense"), memory=section("memory"),
                   locality=section("locality"), diagnostics=section("diagnostics"),
                   references={name: section(f"references/{name}") for name in p.plan.scenarios},
                   static=[s for s in section("static") if s and "error" not in s],
                   mass=(section("mass") or [None])[0], meshing=(section("meshing") or [None])[0],
                   view=(section("view") or [None])[0], behaviours=section("behaviours"))
    for figure in figures.values():
        if isinstance(figure, dict):
            figure.pop("vdb", None)  # the final shapes served the distances; the report takes figures
    return results


def run(plan: Plan, log=_log, scheduler=None, workers=None, cache_dir=None, progress=False,
        planner=plan_tasks) -> dict:
    """Runs the plan's tasks (`planner` makes them: all, or those of the behaviours section) on the
    embedded LocalCluster, a cluster at `scheduler`, or "serial", and returns the figures for the
    report."""
    p = planner(plan)
    log(f"== {len(p.tasks)} tasks")

    def done(task, outcome):
        state = f"FAILED ({outcome['error']})" if outcome["error"] else "done"
        log(f"  {task.key}: {state} after {outcome['wall_s']:.0f} s on {outcome['worker']}")

    graph = run_graph(p.tasks, scheduler=scheduler, workers=workers, cache_dir=cache_dir, progress=progress,
                      log=log, on_outcome=None if progress else done, description="benchmarks")
    results = assemble(p, graph)
    results.update(wall_s=graph.wall_s, cluster=graph.cluster, interrupted=graph.interrupted,
                   computed=len(graph.computed), cached=len(graph.cached))
    return results


def _arguments(argv):
    parser = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__)
    parser.add_argument("--out", default="docs/benchmarks.md", help="the report (plots go beside it)")
    parser.add_argument("--full", action="store_true",
                        help="the issue's full specification: n up to 512, reference at n = 512 (hours today)")
    parser.add_argument("--only", choices=["behaviours"],
                        help="run only what one section needs and rewrite that section alone in the existing report "
                             "(its other sections stay as they are, byte for byte)")
    parser.add_argument("--json", help="also write the raw figures here")
    parser.add_argument("--from-json", help="rewrite the report from raw figures written by --json, no runs")
    parser.add_argument("--scheduler", help="the address of an existing Dask scheduler (default: "
                        "DASK_SCHEDULER_ADDRESS, else an embedded LocalCluster); its workers need vdbclay and this "
                        "source tree on their PYTHONPATH")
    parser.add_argument("--workers", type=int, help="worker processes of the embedded LocalCluster (default: one per core)")
    parser.add_argument("--serial", action="store_true", help="one job after the other, without Dask (as before)")
    parser.add_argument("--cache", help="a folder of finished jobs' figures: a rerun computes only what changed")
    parser.add_argument("--progress", action="store_true", help="a progress bar instead of a line per job")
    args = parser.parse_args(argv)
    if args.workers is not None and args.workers < 1:
        parser.error(f"--workers must be at least 1, got {args.workers}")
    if args.only and not pathlib.Path(args.out).is_file():
        parser.error(f"--only rewrites a section of an existing report; {args.out} does not exist")
    return args


def _command(args) -> str:
    return "python -m benchmarks" + "".join(f" {flag}" for flag, on in (
        ("--full", args.full), ("--only behaviours", args.only == "behaviours"), ("--serial", args.serial)) if on)


def main(argv=None) -> None:
    args = _arguments(argv)
    if args.from_json:
        results = json.loads(pathlib.Path(args.from_json).read_text())
    else:
        results = run(FULL if args.full else DEFAULT, scheduler="serial" if args.serial else args.scheduler,
                      workers=args.workers, cache_dir=args.cache, progress=args.progress,
                      planner=plan_behaviour_tasks if args.only == "behaviours" else plan_tasks)
        results["command"] = _command(args)
        results["machine"] = report.machine()
        if args.json:
            pathlib.Path(args.json).write_text(json.dumps(results, indent=1))
    out = pathlib.Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    if args.only == "behaviours":
        text = report.splice_behaviours(results, out)
    else:
        text = report.write(results, out)
    print(f"wrote {out} ({len(text)} characters)")
