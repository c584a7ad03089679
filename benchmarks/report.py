"""docs/benchmarks.md from the suite's figures: the targets met or missed, the tables, the plots
(matplotlib)."""

from __future__ import annotations

import math
import os
import pathlib
import platform
import statistics

from . import behaviours
from .dependencies import pyplot
from .scenarios import DEFAULT_CAP, DEFAULT_THRESHOLD

LAYERS = (("large_scale_displacement", "LS"), ("mass_conservation", "MC"), ("surface_tension", "ST"))


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    mem = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2**30
    try:
        load = " / ".join(f"{v:.1f}" for v in os.getloadavg())
    except OSError:
        load = "?"
    return (f"{cpu}, {os.cpu_count()} cores, {mem:.0f} GiB, {platform.system()} {platform.release()}, "
            f"Python {platform.python_version()}; load average at the end of the run {load}")


def _f(value, digits=1, pct=False):
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "-"
    if isinstance(value, float) and (abs(value) >= 1e5 or (0 < abs(value) < 10 ** -digits)):
        return f"{value:.1e}"
    return f"{value:.{digits}f}" + ("%" if pct else "")


def _cap(cap):
    return "unlimited" if cap >= 9 * 10**15 else f"{cap:.0e}".replace("+0", "").replace("e", "e")


def _ok(runs):
    return [r for r in runs if r and "error" not in r]


def _find(runs, scenario, n, partial=None):
    for r in _ok(runs):
        if r.get("scenario") == scenario and r.get("n") == n and (partial is None or r.get("partial") == partial):
            return r
    return None


def _layer_text(r):
    ms = r.get("layer_ms", {})
    parts = [f"{tag} {ms[k]:.1f}" for k, tag in LAYERS if k in ms]
    if "step_ms" in r and ms:
        other = r["step_ms"] - sum(ms.get(k, 0.0) for k, _ in LAYERS)
        parts.append(f"rest {other:.1f}")
    return " / ".join(parts)


def _bound(r):
    """The layer that bounds a step: its share of the step's median time."""
    ms = r.get("layer_ms", {})
    if not ms or not r.get("step_ms"):
        return ""
    key, tag = max(((k, t) for k, t in LAYERS if k in ms), key=lambda kt: ms[kt[0]])
    return f"; bounded by {tag}, {100 * ms[key] / r['step_ms']:.0f}% of the step"


def _throughput(r):
    """Clay cells per second through the layers: cells touched over the layers' time."""
    layers = sum(r.get("layer_ms", {}).get(k, 0.0) for k, _ in LAYERS)
    return r["cells_touched"] / (layers / 1e3) if layers > 0 else float("nan")


def _rate_over(sparse, dense):
    """The sparse run's steps per second over the same first contact steps as the dense run."""
    times = sparse.get("contact_step_ms", [])[: dense["contact_steps"]]
    return 1e3 / statistics.median(times) if times else float("nan")


def _speed(results, scenario, n):
    r = _find(results["runs"], scenario, n)
    if not r:
        return None, "not in this plan (`--full` runs it)"
    note = f"first {r['contact_steps']} contact steps only" if r.get("partial") else "whole press"
    floor = (f"; the bandwidth floor, one pass over its {r['active_voxels'] / 1e6:.1f} M active voxels, is "
             f"{r['stream_pass_ms']:.2g} ms" if "stream_pass_ms" in r else "")
    return r["steps_per_s"], f"{note}; ms per layer {_layer_text(r)}{_bound(r)}{floor}"


def _reach_label(fraction):
    return "none" if fraction is None else f"n/{round(1 / fraction)}"


def _reach_runs(results, scenario, n=None, partial=None):
    return [r for r in _ok(results.get("reaches", [])) if r["scenario"] == scenario and (n is None or r["n"] == n)
            and (partial is None or bool(r.get("partial")) == partial)]


def _reach_speed_rows(results, add):
    """The speed targets again, with layer 1's reach: a local model, its error measured at reach_n."""
    plan = results["plan"]
    for scenario, n, goal in (("P", 256, 40), ("P", 512, 10), ("B", 256, 25), ("B", 512, 4)):
        fraction = plan.get("partial_reach", {}).get(scenario)
        if fraction is None:
            continue
        r = next((r for r in _reach_runs(results, scenario, n) if r.get("reach_fraction") == fraction), None)
        name = f"{scenario}({n}) >= {goal} steps/s with layer 1's reach {_reach_label(fraction)}"
        if not r:
            add(name, None, goal)
            continue
        small = next((x for x in _reach_runs(results, scenario, plan.get("reach_n"), partial=False)
                      if x.get("reach_fraction") == fraction and "mean_pct" in x), None)
        paper = _find(results["runs"], scenario, plan.get("reach_n"), partial=False)
        error = (f"; at n = {small['n']} this reach is {small['mean_pct']:.3f}% mean / {small['hausdorff_pct']:.3f}% "
                 f"Hausdorff from the reference" + (f", the paper's rule {paper['mean_pct']:.3f}% / "
                                                     f"{paper['hausdorff_pct']:.3f}%" if paper and "mean_pct" in paper else "")
                 if small else "")
        add(name, r["steps_per_s"], goal,
            notes=f"first {r['contact_steps']} contact steps; ms per layer {_layer_text(r)}{_bound(r)}; "
                  f"{r['cells_touched']:.0f} cells touched per step{error}")


class _Targets:
    """The rows of the targets table: (target, figure, status, notes)."""

    def __init__(self):
        self.rows = []

    def add(self, name, value, goal, higher=True, fmt="{:.2f}", notes=""):
        if value is None or (isinstance(value, float) and math.isnan(value)):
            self.rows.append((name, "-", "not measured", notes))
            return
        met = value >= goal if higher else value <= goal
        self.rows.append((name, fmt.format(value), "met" if met else "missed", notes))


def _default_settings_rows(results, add):
    """P's speed targets again under the default settings: pushes stop at the fixed bottom."""
    for n, goal in ((256, 40), (512, 10)):
        r = _find(results.get("defaults", []), "P", n)
        name = f"P({n}) >= {goal} steps/s under the default settings (pushes stop at supports)"
        if not r:
            add(name, None, goal)
            continue
        add(name, r["steps_per_s"], goal,
            notes=f"first {r['contact_steps']} contact steps; ms per layer {_layer_text(r)}{_bound(r)}; in "
                  f"{r.get('pushes_stopped_steps', 0)} of them every push stopped at the fixed bottom, so layer 1 "
                  f"computed no field (its ms by stage: {_stages_text(r)}); not the paper's k-rule: the dent's "
                  f"matter rises beside the tool (the behaviours section)")


def _stages_text(r):
    return " / ".join(f"{k} {v:.1f}" for k, v in r.get("ls_stage_ms", {}).items() if v >= 0.05) or "-"


def _speed_targets(results, t: _Targets) -> None:
    for scenario, n, goal in (("P", 256, 40), ("P", 512, 10), ("B", 256, 25), ("B", 512, 4)):
        value, note = _speed(results, scenario, n)
        t.add(f"{scenario}({n}) >= {goal} steps/s", value, goal, notes=note)
    _default_settings_rows(results, t.add)
    _reach_speed_rows(results, t.add)
    runs = [r for r in _ok(results["runs"]) if r["scenario"] == "P" and r.get("cells_touched")]
    if runs:
        r = max(runs, key=lambda r: r["n"])
        t.add(">= 50 M clay cells/s through the layers", _throughput(r) / 1e6, 50, fmt="{:.2f} M/s",
              notes=f"P({r['n']}): {r['cells_touched']:.0f} cells touched per step; ms per layer {_layer_text(r)}"
                    f"{_bound(r)}")


def _layer1_throughput_target(results, t: _Targets) -> None:
    """Layer 1 alone at P(256): the clay cells its tools reach over its time, beside the memory floor."""
    name = ">= 200 M clay cells/s through layer 1 at P(256)"
    r = next((r for r in _ok(results["runs"]) if r["scenario"] == "P" and r["n"] == 256), None)
    ms = r and r.get("layer_ms", {}).get("large_scale_displacement")
    if not r or not ms or not r.get("cells_reached"):
        t.add(name, None, 200)
        return
    cells = r["cells_reached"]
    stages = " / ".join(f"{k} {v:.0f}" for k, v in r.get("ls_stage_ms", {}).items())
    floor = (f" against {1e6 * r['stream_pass_ms'] / r['active_voxels']:.2f} ns for one read-modify-write pass"
             if "stream_pass_ms" in r else "")
    t.add(name, cells / (ms * 1e3), 200, fmt="{:.1f} M/s",
          notes=f"{cells / 1e6:.2f} M cells reached per step in {ms:.0f} ms, {1e6 * ms / cells:.0f} ns a cell{floor}; "
                f"ms by stage {stages}")


def _mass_conservation_target(results, t: _Targets) -> None:
    """Layer 2 at P(128): its pops over its time, and where that time goes."""
    name = ">= 20 M pops/s through mass conservation at P(128)"
    r = next((r for r in _ok(results["runs"]) if r["scenario"] == "P" and r["n"] == 128), None)
    if not r or not r.get("mc_ms"):
        t.add(name, None, 20)
        return
    stages = " / ".join(f"{k} {v:.0f}" for k, v in sorted(r.get("mc_stage_ms", {}).items()))
    t.add(name, r["mc_pops_per_s"] / 1e6, 20, fmt="{:.2f} M/s",
          notes=f"{r['mc_pops']:.3g} pops over {r['contact_steps']} contact steps in {r['mc_ms'] / 1e3:.1f} s; "
                f"median ms a step by part: {stages} (routes: the walks of up to route_radius steps from every "
                f"cell holding excess through full cells, on flat arrays over the box around them; relax: the pops "
                f"on the dense window, with its copies in and out)")


def _locality_target(results, t: _Targets) -> None:
    """L for each clay the suite ran it with (fluid and dry): the large block against the small."""
    runs = _ok(results["locality"])
    kinds = sorted({(bool(r.get("defaults")), r.get("fluidity", 0.1)) for r in runs}) or [(False, 0.1)]
    for defaults, fluidity in kinds:
        loc = sorted((r for r in runs if r.get("fluidity", 0.1) == fluidity and bool(r.get("defaults")) == defaults),
                     key=lambda r: r["active_voxels"])
        settings = " under the default settings, no reach" if defaults else ""
        name = f"L (fluidity {fluidity:g}){settings}: large block's step <= 2x the small block's"
        if len(loc) != 2:
            t.add(name, None, 2.0)
            continue
        small, large = loc
        big = "x".join(map(str, results["plan"]["locality_large"]))
        t.add(name, large["step_ms"] / small["step_ms"], 2.0, higher=False, fmt="{:.1f}x",
              notes=f"{small['step_ms']:.1f} ms on 64^3 ({_layer_text(small)}), {large['step_ms']:.1f} ms on "
                    f"{big}" + ("" if big == "512x512x256" else " (the issue's 512x512x256: --full)")
                    + f" ({_layer_text(large)}); medians over {large['contact_steps']} contact steps"
                    + _locality_option(results, large))


def _locality_option(results, run) -> str:
    """Which option makes the locality scene local, and the error that option brings where measured."""
    reach = run.get("reach")
    if reach is None and run.get("defaults"):
        return (f"; no option: every push stopped at the fixed base in {run.get('pushes_stopped_steps', 0)} of the "
                f"large block's {run['contact_steps']} contact steps, so layer 1 computed no field (not the paper's "
                f"k-rule: the pushes stop at supports, docs/design.md)")
    if reach is None:
        return "; the paper's rule (no reach)"
    text = f"; with layer 1's reach of {reach:g} voxels on both blocks"
    errors = []
    for scenario in ("P", "B", "H"):
        paper = _find(results["runs"], scenario, results["plan"].get("reach_n"), partial=False)
        for r in _reach_runs(results, scenario, results["plan"].get("reach_n"), partial=False):
            if r.get("reach") == reach and "mean_pct" in r and paper and "mean_pct" in paper:
                errors.append(f"{scenario}({r['n']}) {r['mean_pct']:.3f}% mean / {r['hausdorff_pct']:.3f}% "
                              f"Hausdorff (paper's rule {paper['mean_pct']:.3f}% / {paper['hausdorff_pct']:.3f}%)")
    if errors:
        text += f"; the same reach in voxels on the scenes of the reach table: " + ", ".join(errors)
    return text


def _memory_targets(results, t: _Targets) -> None:
    mem = [m for m in _ok(results["memory"]) if "after_memory_bytes" in m and m["scenario"] == "P"]
    if mem:
        m = max(mem, key=lambda m: m["n"])
        t.add("persistent memory <= 6 bytes per active voxel (with tiles)",
              m["after_memory_bytes"] / m["after_active_voxels"], 6.0, higher=False,
              notes=f"{m['scenario']}({m['n']}) after {m['after_steps']} steps; initial shape "
                    f"{m['memory_bytes'] / m['active_voxels']:.2f} B/voxel")
    s, d = _find(results["runs"], "P", 128, partial=False), _find(results["dense"], "P", 128)
    t.add("sparse >= dense speed at P(128)", _rate_over(s, d) / d["steps_per_s"] if s and d else None, 1.0,
          fmt="{:.2f}x", notes=(f"over the first {d['contact_steps']} contact steps: sparse {_rate_over(s, d):.2f} "
                                f"steps/s, dense {d['steps_per_s']:.2f}; dense ms per layer {_layer_text(d)}")
          if s and d else "")
    m512 = [m for m in _ok(results["memory"]) if m["n"] == 512 and m["scenario"] == "P"]
    if m512:
        m = m512[0]
        t.add("sparse >= 10x less memory than dense at n = 512", m["dense_bytes"] / m["memory_bytes"], 10.0,
              fmt="{:.0f}x", notes=f"P(512) initial block: sparse {m['memory_bytes'] / 1e6:.1f} MB against a dense "
                                   f"float array over its bounds, {m['dense_bytes'] / 1e6:.0f} MB (4 B x cells, computed)")


def _meshing_and_mass_targets(results, t: _Targets) -> None:
    meshing = results.get("meshing")
    name = "incremental meshing >= 50x faster than a full remesh during P(512)"
    if meshing and "speedup" in meshing:
        t.add(name, meshing["speedup"], 50.0, fmt="{:.0f}x", notes=f"during P({meshing.get('n', '?')})")
    else:
        p = [r for r in _ok(results["runs"]) if r["scenario"] == "P" and "full_remesh_ms" in r]
        r = max(p, key=lambda r: r["n"]) if p else None
        note = f"incremental mesher pending; full remesh of P({r['n']}) {r['full_remesh_ms']:.0f} ms" if r else ""
        t.rows.append((name, "-", "pending", note))
    mass = results.get("mass")
    if mass and "error" not in mass:
        t.add(f"mass drift <= 1e-6 over {mass['steps']} steps", mass["mass_drift_worst"], 1e-6, higher=False,
              fmt="{:.1e}", notes=f"P({mass['n']}) pressed in and out; at the end {mass['mass_drift_end']:.1e}")
    r = _find(results["runs"], "P", 128)
    t.add("mesh volume error <= 0.5% after P(128)", abs(r["volume_change_pct"]) if r else None, 0.5, higher=False,
          fmt="{:.2f}%", notes=f"final mesh against the initial mesh ({r['volume_change_pct']:+.2f}%)" if r else "")


def _distance_targets(results, t: _Targets) -> None:
    for scenario in results["plan"]["scenarios"]:
        r = _find(results["runs"], scenario, 128)
        r = r if r and "mean_pct" in r else None
        finest = max((ref["n"] for ref in _ok(results["references"].get(scenario, []))), default=0)
        label = (f"reference at n = {r['reference_n']}" if r else
                 f"needs a reference finer than 128; this plan's finest for {scenario} is at n = {finest}") + (
                 "" if finest == 512 else " (the issue's reference at 512: `--full`)")
        t.add(f"{scenario}(128): mean distance to the reference <= 0.5% of the diagonal",
              r.get("mean_pct") if r else None, 0.5, higher=False, fmt="{:.3f}%", notes=label)
        t.add(f"{scenario}(128): Hausdorff distance to the reference <= 2% of the diagonal",
              r.get("hausdorff_pct") if r else None, 2.0, higher=False, fmt="{:.3f}%", notes=label)


def targets(results) -> list:
    """(target, figure, status, notes) rows; status met / missed / not measured / pending."""
    t = _Targets()
    for rows in (_speed_targets, _layer1_throughput_target, _mass_conservation_target, _locality_target, _memory_targets, _meshing_and_mass_targets, _distance_targets):
        rows(results, t)
    return t.rows


def _table(header, rows):
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return lines


def _pareto(points):
    """Indices of the points no other point beats in both error (lower) and speed (higher)."""
    keep = []
    for i, (e, s) in enumerate(points):
        if not any((e2 <= e and s2 >= s) and (e2 < e or s2 > s) for j, (e2, s2) in enumerate(points) if j != i):
            keep.append(i)
    return keep


def _front(ax, runs, label, colour, marker=lambda r: "o"):
    """The runs as points of error against speed, their Pareto front joined by a line."""
    pts = [(r["mean_pct"], r["steps_per_s"]) for r in runs]
    if pts:
        front = sorted((pts[i] for i in _pareto(pts)))
        ax.plot([p[0] for p in front], [p[1] for p in front], "-", color="tab:blue", lw=1)
    for r, (e, v) in zip(runs, pts):
        ax.plot(e, v, marker(r), color=colour(r), ms=4)
        ax.annotate(label(r), (e, v), fontsize=6, xytext=(2, 2), textcoords="offset points")
    ax.set_xlabel("mean distance to reference, % diag", fontsize=8)
    ax.tick_params(labelsize=7)


def _sweep_fronts(results, axes) -> None:
    default_cap = DEFAULT_CAP
    for ax, name in zip(axes, results["plan"]["scenarios"]):
        runs = [r for r in _ok(results["sweeps"]) if r["scenario"] == name and "mean_pct" in r]
        _front(ax, runs, label=lambda r: f"t{r['threshold']}" if r["cap"] == default_cap else f"c{_cap(r['cap'])}",
               colour=lambda r: "tab:orange" if r["cap"] == default_cap else "tab:green",
               marker=lambda r: "o" if r["cap"] == default_cap else "s")
        ax.set_title(f"{name}({results['plan']['sweep_n']})", fontsize=9)
    axes[0].set_ylabel("steps/s", fontsize=8)


def _reach_fronts(results, axes) -> None:
    reach_n = results["plan"].get("reach_n")
    for ax, name in zip(axes, results["plan"]["scenarios"]):
        paper = _find(results["runs"], name, reach_n, partial=False)
        runs = ([paper] if paper else []) + _reach_runs(results, name, reach_n, partial=False)
        _front(ax, [r for r in runs if "mean_pct" in r], label=lambda r: f"reach {_reach_label(r.get('reach_fraction'))}",
               colour=lambda r: "tab:red" if r.get("reach_fraction") else "tab:gray")
        ax.set_title(f"{name}({reach_n}), layer 1's reach", fontsize=9)
    axes[0].set_ylabel("steps/s", fontsize=8)


def _saved(plt, fig, out_dir: pathlib.Path, name: str) -> str:
    fig.tight_layout()
    fig.savefig(out_dir / name, dpi=80)
    plt.close(fig)
    return name


def _pareto_plot(plt, results, out_dir: pathlib.Path) -> str:
    names = results["plan"]["scenarios"]
    with_reach = bool(results.get("reaches"))
    fig, grid = plt.subplots(2 if with_reach else 1, len(names), figsize=(10, 6.6 if with_reach else 3.4),
                             squeeze=False)
    _sweep_fronts(results, grid[0])
    if with_reach:
        _reach_fronts(results, grid[1])
    return _saved(plt, fig, out_dir, "bench_pareto.png")


def _log_log(ax, ylabel: str) -> None:
    ax.set_xscale("log", base=2)
    ax.set_yscale("log")
    ax.set_xlabel("n", fontsize=8)
    ax.set_ylabel(ylabel, fontsize=8)
    ax.tick_params(labelsize=7)
    ax.legend(fontsize=6)


def _speed_plot(plt, results, out_dir: pathlib.Path) -> str:
    fig, ax = plt.subplots(figsize=(5, 3.4))
    for name, colour in zip(results["plan"]["scenarios"], ("tab:blue", "tab:orange", "tab:green")):
        for group, style, kind in (("runs", "o-", "sparse"), ("dense", "x--", "dense")):
            runs = sorted((r for r in _ok(results[group]) if r["scenario"] == name), key=lambda r: r["n"])
            if runs:
                ax.plot([r["n"] for r in runs], [r["steps_per_s"] for r in runs], style, color=colour,
                        label=f"{name} {kind}")
    ax.plot([256, 512], [40, 10], "v", color="tab:blue", label="P targets")
    ax.plot([256, 512], [25, 4], "v", color="tab:orange", label="B targets")
    _log_log(ax, "steps/s")
    return _saved(plt, fig, out_dir, "bench_speed.png")


def _memory_plot(plt, results, out_dir: pathlib.Path) -> str:
    fig, ax = plt.subplots(figsize=(5, 3.4))
    for name, colour in zip(results["plan"]["scenarios"], ("tab:blue", "tab:orange", "tab:green")):
        mem = sorted((m for m in _ok(results["memory"]) if m["scenario"] == name), key=lambda m: m["n"])
        if mem:
            ax.plot([m["n"] for m in mem], [m["memory_bytes"] / 1e6 for m in mem], "o-", color=colour,
                    label=f"{name} sparse grid")
            ax.plot([m["n"] for m in mem], [m["dense_bytes"] / 1e6 for m in mem], "x--", color=colour,
                    label=f"{name} dense array")
    _log_log(ax, "MB")
    return _saved(plt, fig, out_dir, "bench_memory.png")


def plots(results, out_dir: pathlib.Path) -> list:
    """Small PNGs beside the report: speed against error, speed and memory against n."""
    plt = pyplot()
    return [plot(plt, results, out_dir) for plot in (_pareto_plot, _speed_plot, _memory_plot)]


def _how_it_ran(results) -> str:
    """Where the jobs ran (a Dask cluster or one after the other) and how many shared a host."""
    if not results.get("cluster"):
        return ""
    jobs = [r for group in ("runs", "sweeps", "reaches", "dense", "locality", "memory") for r in results.get(group, [])]
    shared = sum(1 for r in _ok(jobs) if r.get("others_on_host"))
    serial = results["cluster"].startswith("serial")
    text = ", one after the other (--serial)" if serial else f", as tasks on the {results['cluster']}"
    if results.get("cached"):
        text += f" ({results['cached']} tasks read from the cache of an earlier run)"
    if shared:
        text += (f"; {shared} of {len(_ok(jobs))} jobs ran while other jobs ran on the same host, so their timings "
                 "shared its cores")
    return text


def _intro(results) -> list:
    """How the figures were made: the command, the machine, the plan."""
    plan = results["plan"]
    lines = []
    lines += ["# Benchmarks", "",
             "Generated by `" + results.get("command", "python -m benchmarks") + "` (the whole suite; `--full` runs the "
             "issue's full specification, far longer today). Benchmarks are not tests: nothing asserts a time.", "",
             f"Machine: {results.get('machine', '?')}. The run took {results.get('wall_s', 0) / 60:.1f} minutes. "
             "Each job runs in a process of its own (its peak resident memory is its own)" + _how_it_ran(results)
             + ". Steps per second are medians over the steps in contact; on a shared 2-core machine, timings taken "
             "while other work runs are noisy (the load average above says how busy it was).", "",
             f"Plan ({plan['label']}): P, B, H pressed to the end at n = {', '.join(map(str, plan['sizes']))}; "
             + (f"P and B at n = {', '.join(f'{n} (first {s} contact steps)' for n, s in plan['partial'].items())} "
                "for their speed only; " if plan["partial"] else "")
             + f"the threshold and cap sweeps at n = {plan['sweep_n']}; "
             + (f"layer 1's reach at n = {plan['reach_n']} (n/8, n/4, n/2), and on "
                + ", ".join(f"{k} at n/{round(1 / f)}" for k, f in plan.get("partial_reach", {}).items())
                + " at the partial sizes; " if plan.get("reach_n") else "")
             + "the reference runs (relaxation uncapped, "
             f"threshold 1.001) at n = {plan['reference_n']}"
             + "".join(f", and {name} also at {n}" for name, n in plan.get("fine_references", {}).items()
                       if n != plan["reference_n"])
             + ("" if plan["reference_n"] == 512 else ", instead of the issue's 512, which `--full` runs")
             + ". Scenes live in a unit world (voxel size 1/n), so runs at different n compare in the same units. "
             "Counting pieces each step (a diagnostic, not a layer) is off in every run.", "",
             "Layer abbreviations: LS large-scale displacement, MC mass conservation, ST surface tension, rest "
             "what the step spends outside the layers (placing tools, the rollback snapshot, change tracking, "
             "the Python call). Each part is a median over the steps, so the parts need not add up to the "
             "median step.", ""]
    return lines


# What bounds the speed targets the table may show missed, and what was tried: the measurements
# of each attempt are in docs/design.md (Deformation, and What a step costs besides its layers).
MISSED_SPEED_NOTES = [
    "What bounds the missed speed targets, and what was tried (each attempt's figures: docs/design.md, "
    "*Deformation*):",
    "",
    "- **P(256), P(512), layer 1's cells per second.** Under the paper's rule every cell between the tool "
    "and the supports moves each step (by k times the tool's motion, 0 < k < 1), so layer 1 works on the "
    "whole clay; the profile (the stage times in the notes) is the two fields' sweeps, the displacements and "
    "boxes, and the cell splat (8 shares a cell). Tried and kept, each bit for bit: sweeps over leaf blocks "
    "instead of a heap, a bucket order, blocks that do not move skipped, the splat's landing blocks linked, "
    "a translating tool's displacement inline, the write and the step's mass block by block, the rollback "
    "snapshot and the pieces count following the change, the large block buffers kept for the next step "
    "(P(256) 534-536 -> 491-494 ms a step in a C++ driver), the changed blocks reported instead of millions "
    "of cells (479-494 -> 437-442 ms). Tried and not kept: the boxes' lengths fused into "
    "the splat block by block (320 -> 348 ms for the two stages at P(256): the arithmetic per cell, not the "
    "passes, is what costs), prefetching, the splat's copies in parallel, allocator settings. Not built: d2 "
    "kept between steps (under the paper's rule the press changes every cell's density), tiles as "
    "super-nodes (a pressed block's interior moves, and becomes leaves, at its first step), the k = 1 stop "
    "(exact, but it makes the tool's field wait for the supports', where the two now run side by side).",
    "- **B(256), B(512) and the reach rows.** The same stages on fewer cells; the steps' other parts are in "
    "the notes. On the machine of 2026-12-17, B(256) and B(512) lay within about 10% of their targets, on either "
    "side from one run of the suite to the next (its three runs: B(256) 26.82, 24.66 and 28.22 steps/s, B(512) 3.88, "
    "4.25 and 4.48). "
    "Outside the layers a moving tool is placed every step, each cell of its box sampled: now with the lerps "
    "shared between neighbouring points (a sphere of radius 64 voxels: 20 -> 14 ms); layer 3 finds the "
    "leaves near the change by a dilation instead of listing each leaf's neighbourhood (P(512) with a reach, "
    "late steps: 30-33 -> 11-12 ms).",
    "- **Mass conservation's pops per second.** The routes to room, not the pops, take most of the layer's "
    "time (the split in the notes): at P(128) a few thousand cells hold excess each step, spread over the "
    "block, so the walks' box is the whole block (about 2.7 M cells) and 420-790 thousand cells get a "
    "route, where the pops touch 28-104 thousand (a C++ driver, 30 contact steps). Kept, the same masks bit "
    "for bit: a state byte per cell filled leaf block by leaf block instead of three dense copies, and the "
    "routes handed to the relaxation as flat arrays instead of an int32 grid (the routes over P(128)'s 66 "
    "contact steps, C++ driver, 4 runs each: 3770-4375 -> 2764-3072 ms). The pops alone run at about "
    "19 M pops/s (perf's share of the window's relaxation); the routes' box and the window's copies "
    "scale with the spread of the excess.",
    "- **The splat's sharpening, the support lines and this machine.** Layer 1 takes the splat's "
    "numerical diffusion back (its `sharpen` stage, docs/design.md): at P(256) 46 ms of layer 1's 544 in "
    "a run of 2026-12-24, where the splat was 236 (this run's stages: the layer-1 row above). The blocks whose densities and their neighbours' lie within 0.01 of each "
    "other are skipped whole, the inside of a pressed block: in a C++ driver the stage went from 300-500 ms "
    "to 83-140 ms with that skip and with working arrays for the other blocks only. Layer 1's pushes now "
    "stop at supports by default (docs/design.md); P and L run the paper's k-rule (P's fingerprints are "
    "those of before, bit for bit), B and H the default, whose results it leaves bit for bit too and whose support "
    "lines cost, measured in one process against the k-rule over 12 contact steps, 0.4-0.5 ms a step at "
    "B(128), 1.1 ms at H(128), 2.2-3.3 ms at B(256). Runs of the suite on this AMD EPYC (2 cores) differ by "
    "up to 1.5 times with the machine's load: P(256)'s layer 1, the same code, took 563, 572, 826, 619, 544, "
    "741, 581, 539 and 510 ms a step in nine runs of the suite on this machine, the last five on 2026-12-24 "
    "(this run's: the rows above); B(256)'s steps, 42.3 ms in the run before this and 62.8 ms in this one, "
    "moved outside the layers (rest 2.5 and 21.9 ms) over its 3 contact steps. "
    "The one of 2026-12-17 ran on an Intel Xeon, where layer 1 was faster (P(256) 437 ms). L's steps take a "
    "few milliseconds, and its ratio moved between 0.94 and 1.58 for fluid clay over three reruns of the "
    "same two jobs in one process, against 2.2x, 1.5x, 1.1x, 1.7x, 1.5x and 1.7x in the reports with a reach.",
    "- **P under the default settings.** Its pushes head straight into the block's fixed bottom, so every "
    "one stops (docs/design.md): layer 1 asks, cell by cell of the leaves and face by face of the tiles, "
    "whether each cell a field may enter has a support's cell or clay below it, and then computes no field "
    "(its whole time is that check, the `attach` stage). The dent comes from mass conservation emptying the "
    "finger's cells outwards. A deeper press takes some full steps: over 40 contact steps of P(256) (a C++ "
    "driver) 8 ran the fields (213-252 ms) as the rim's faint fringe grew a cell denser than the border "
    "over one that is not, whose line down stops there; the other 32 took 14-43 ms. In such a step layer 1 "
    "now asks its fields only at the cells whose pushes go on (docs/design.md), with the same clay bit for "
    "bit: on L's press continued 16 steps deeper on the 512 x 512 x 256 block, with fill_first, 33-60 ms "
    "against 1474-2128 ms a step with the whole fields (a script stepping both side by side). These rows "
    "are not the issue's targets, which ask for the paper's k-rule (the rows above).",
    "- **L under the default settings, no reach.** Its press too stops at the fixed base, so layer 1 "
    "computes no field on either block. Asked of the whole clay every step, the check (with the supports "
    "attached to the immobile set, 18.7 ms, and the check itself, 7.3 ms, on the 512 x 512 x 256 block in a "
    "C++ driver) made the large block's step 12.8 and 13.0 times the small one's in the run before this. "
    "Layer 1 now keeps the check's answer block by block between steps and asks again only the blocks near "
    "what changed, with the supports attached only around them (docs/design.md): the rows above. These "
    "steps take 2 to 5 ms, and their ratios move with the machine: fluid 1.6x and dry 2.0x in the run of "
    "2026-12-24 morning; the next two runs, on the same code but with mass conservation's fill_first on, "
    "2.9x and 1.2x, then 2.0x and 2.0x; the run after, with it off again, 1.9x and 2.3x; a script of the same jobs, two runs with fill_first and two without, 2.1x and 2.3x against 2.6x "
    "and 3.0x (fluid), 1.5x and 1.2x against 1.9x and 1.5x (dry); this run, with fill_first on by default "
    "and layer 1 asking its fields only where pushes go on (docs/design.md; none of these 4 steps has one), "
    "2.0x and 1.3x. What remains of layer 1 on the large "
    "block (1.0-1.3 ms a step, 81-89 blocks asked again, against 0.3-0.4 ms on 64^3) was not profiled.",
]


def _targets_and_plots(results, out: pathlib.Path) -> list:
    """The targets met or missed, and the plots written beside the report."""
    lines = []
    lines += ["## Targets", ""]
    lines += _table(("target", "figure", "status", "notes"), targets(results))
    lines += ["", *MISSED_SPEED_NOTES]

    images = plots(results, out.parent)
    lines += ["", "## Plots", ""] + [f"![{name}]({name})" for name in images]
    return lines


def _scenarios(results) -> list:
    """Every scenario at every n with the default settings."""
    plan = results["plan"]
    lines = []
    lines += ["", f"## Scenarios against n (default settings: threshold {DEFAULT_THRESHOLD}, cap {_cap(DEFAULT_CAP)})", "",
              "Cells touched: median per contact step. Throughput: cells touched over the layers' time. Memory: the "
              "sparse grid at the end. Mass drift: worst over the steps. Max density and the fraction above the "
              "threshold: worst at the end of a step. Excess carried: what a capped relaxation leaves to the next "
              "step (density units). Volume change: final mesh against the initial mesh (the same "
              "marching-cubes error on both), with the initial mesh's static error against the box beside it. "
              "Distances: to the finest reference of the scenario finer than the run (its n in the last column), "
              "% of its bounding-box diagonal.", ""]
    rows = []
    for r in sorted(_ok(results["runs"]), key=lambda r: (r["scenario"], r["n"])):
        rows.append((f"{r['scenario']}({r['n']})" + (" partial" if r.get("partial") else ""),
                     f"{r['contact_steps']}/{r['steps']}", _f(r["steps_per_s"], 2), _f(r["step_ms"]), _layer_text(r),
                     _f(r["cells_touched"], 0), _f(_throughput(r) / 1e6, 1), _f(r["relax_iterations"], 0),
                     f"{r['memory_bytes'] / 1e6:.1f} / {r['memory_bytes'] / r['active_voxels']:.2f}",
                     _f(r["peak_rss_bytes"] / 1e6, 0), f"{r['mass_drift_worst']:.1e}", _f(r["max_density_worst"], 3),
                     _f(100 * r["above_fraction_worst"], 3), _f(r["excess_left_end"], 1),
                     f"{r['volume_change_pct']:+.2f} ({r['static_mc_error_pct']:+.2f})",
                     _f(r.get("mean_pct"), 3), _f(r.get("hausdorff_pct"), 3), r.get("reference_n", "-")))
    lines += _table(("scene", "contact/steps", "steps/s", "ms/step", "ms per layer", "cells touched", "M cells/s",
                     "relax pops", "MB / B per voxel", "peak RSS MB", "mass drift", "max density", "% above thr.",
                     "excess carried at the end", "volume change % (static)", "mean dist %", "Hausdorff %",
                     "reference n"), rows)
    if results["static"]:
        lines += ["", "Resolution alone: distance between the undeformed shapes at n and at the reference's n: "
                  + "; ".join(f"{s['scenario']}({s['n']}) against {s.get('reference_n', plan['reference_n'])}: mean "
                              f"{s['mean_pct']:.3f}% / Hausdorff {s['hausdorff_pct']:.3f}%"
                              for s in results["static"]) + "."]
    return lines


def _sweeps(results) -> list:
    """The threshold and cap sweeps."""
    plan = results["plan"]
    lines = []
    lines += ["", f"## Speed against error: threshold and cap sweeps at n = {plan['sweep_n']}", "",
              f"Threshold sweep at cap {_cap(DEFAULT_CAP)}; cap sweep at threshold {DEFAULT_THRESHOLD}. Error: distance of the final surface to the "
              "finest reference run of the scenario (its n in the last column). A cap above the pops a step needs gives the same result "
              "as no cap: the speed differences between such rows are the machine's noise.", ""]
    rows = []
    for r in sorted(_ok(results["sweeps"]), key=lambda r: (r["scenario"], -r["threshold"], r["cap"])):
        rows.append((r["scenario"], r["threshold"], _cap(r["cap"]), _f(r["steps_per_s"], 2), _layer_text(r),
                     _f(r["relax_iterations"], 0), _f(r["relax_max"], 0), f"{r['mass_drift_worst']:.1e}",
                     _f(r["max_density_worst"], 3), _f(100 * r["above_fraction_worst"], 3),
                     f"{r['volume_change_pct']:+.2f}", _f(r.get("mean_pct"), 3), _f(r.get("hausdorff_pct"), 3),
                     r.get("reference_n", "-")))
    lines += _table(("scene", "threshold", "cap", "steps/s", "ms per layer", "relax pops (median)", "relax pops (max)",
                     "mass drift", "max density", "% above thr.", "volume change %", "mean dist %", "Hausdorff %",
                     "reference n"), rows)
    return lines


def _reaches(results) -> list:
    """Layer 1's reach against the paper's rule."""
    plan = results["plan"]
    lines = []
    if results.get("reaches"):
        reach_n = plan.get("reach_n")
        lines += ["", f"## Speed against error: layer 1's reach at n = {reach_n}", "",
                  "The paper's layer 1 moves every cell of the clay at every step (§3.1's k-rule interpolates between "
                  "the tool and the supports across the whole piece). The paper names, and sets aside, a second rule: "
                  "the displacement fades with the pseudo-distance to the tool, so that matter far from it does not "
                  "move. `Scene(reach=...)` is that rule; here the reach is a fraction of n, in voxels of "
                  "pseudo-distance, and \"none\" is the paper's rule (the default run above). A step then costs "
                  "what the tool's neighbourhood holds. Whether a scene allows it is in the error: a press stays "
                  "local, a bend of dry clay does not. The rows at 256 and 512 are partial runs (speed only).", ""]
        rows = []
        for name in plan["scenarios"]:
            paper = _find(results["runs"], name, reach_n, partial=False)
            group = ([paper] if paper else []) + sorted(_reach_runs(results, name, reach_n, partial=False),
                                                         key=lambda r: -r["reach_fraction"])
            group += sorted(_reach_runs(results, name, partial=True), key=lambda r: r["n"])
            for r in group:
                rows.append((f"{name}({r['n']})" + (" partial" if r.get("partial") else ""),
                             _reach_label(r.get("reach_fraction")), _f(r.get("reach"), 0),
                             _f(r["steps_per_s"], 2), _f(r["step_ms"]), _layer_text(r), _f(r["cells_touched"], 0),
                             f"{r['mass_drift_worst']:.1e}", f"{r['volume_change_pct']:+.2f}" if not r.get("partial") else "-",
                             _f(r.get("mean_pct"), 3), _f(r.get("hausdorff_pct"), 3), r.get("reference_n", "-")))
        lines += _table(("scene", "reach", "reach voxels", "steps/s", "ms/step", "ms per layer", "cells touched",
                         "mass drift", "volume change %", "mean dist %", "Hausdorff %", "reference n"), rows)
    return lines


def _references(results) -> list:
    """The reference runs, in one line."""
    lines = []
    refs = [(k, r) for k, runs in results["references"].items() for r in _ok(runs)]
    lines += ["", "Reference runs: " + "; ".join(
        f"{k}({r['n']}) {r['steps_per_s']:.2f} steps/s, {r['relax_iterations']:.0f} relax pops per step (max "
        f"{r['relax_max']:.0f}), max density {r['max_density_worst']:.4f}, {r.get('wall_s', 0):.0f} s" for k, r in refs) + "."]
    return lines


def _dense(results) -> list:
    """The dense baseline against the sparse runs."""
    lines = []
    lines += ["", "## Dense baseline (the reference layers of the tests, on dense arrays)", "",
              "The same scenes through the dense implementations the tests check the sparse layers against "
              "(`engine/src/layers/<name>/Dense*.h`), on a dense box around the clay padded by the tool's travel. Their Dijkstra "
              "uses a binary heap and their faint-cell search resets only what it visited, so they run whole "
              "scenes; they are otherwise the obvious code. Dense memory: the arrays the dense scene keeps "
              "(density, supports, tools, directions, fixed mask); sparse memory: the grid. Speeds are medians over "
              "the dense run's contact steps and the same first steps of the sparse run.", ""]
    rows = []
    for d in sorted(_ok(results["dense"]), key=lambda r: (r["scenario"], r["n"])):
        s = _find(results["runs"], d["scenario"], d["n"], partial=False)
        rows.append((f"{d['scenario']}({d['n']})", d["contact_steps"], _f(_rate_over(s, d), 2) if s else "-",
                     _f(d["steps_per_s"], 2), _f(_rate_over(s, d) / d["steps_per_s"], 2) if s else "-", _layer_text(d),
                     _f(s["memory_bytes"] / 1e6, 1) if s else "-", _f(d["memory_bytes"] / 1e6, 1),
                     _f(d["memory_bytes"] / s["memory_bytes"], 1) if s else "-",
                     f"{s['peak_rss_bytes'] / 1e6:.0f} / {d['peak_rss_bytes'] / 1e6:.0f}" if s else "-",
                     f"{d['mass_drift_end']:.1e}"))
    lines += _table(("scene", "contact steps", "sparse steps/s", "dense steps/s", "speed sparse/dense", "dense ms per layer",
                     "sparse MB", "dense MB", "memory dense/sparse", "peak RSS MB sparse / dense", "dense mass drift"), rows)
    return lines


def _meshing(results) -> list:
    """Meshing, the companions' figures and the memory-bandwidth floor."""
    lines = []
    lines += ["", "## Meshing and the memory-bandwidth limit", "",
              "Full remesh: `Clay.mesh()` of the final shape (median of 3); volumeToMesh: OpenVDB's alone. Stream pass: "
              "one read-modify-write pass over as many floats as the clay has active voxels, the floor of any layer "
              "that visits every cell once (arrays that fit in the cache, up to a few million floats here, pass at "
              "cache speed, faster than the memory bandwidth).", ""]
    rows = []
    for r in sorted(_ok(results["runs"]), key=lambda r: (r["scenario"], r["n"])):
        if "full_remesh_ms" in r and not r.get("partial"):
            rows.append((f"{r['scenario']}({r['n']})", r["triangles"], _f(r["full_remesh_ms"]), _f(r["volume_to_mesh_ms"]),
                         f"{r['active_voxels']:.0f}", _f(r["stream_pass_ms"], 2), _f(r["step_ms"]),
                         _f(r["step_ms"] / r["stream_pass_ms"], 0)))
    lines += _table(("scene", "triangles", "full remesh ms", "volumeToMesh ms", "active voxels", "stream pass ms",
                     "step ms", "step / stream pass"), rows)
    meshing = results.get("meshing")
    lines += ["", "Incremental meshing: " + (
        ", ".join(f"{k} {v}" for k, v in meshing.items()) if meshing else
        "not measured (the suite calls `benchmarks.meshing.incremental_vs_full()`).")]
    view = results.get("view")
    if view:
        lines += ["", "Heightfield view: " + ", ".join(f"{k} {v}" for k, v in view.items())]
    return lines


def _locality(results) -> list:
    """The same small press on a small and a large block."""
    lines = []
    lines += ["", "## Locality: the same small press on a small and a large block", ""]
    rows = []
    for r in _ok(results["locality"]):
        block = "x".join(map(str, r.get("size") or [r["n"]])) + " block"
        block += ", default settings, no reach" if r.get("defaults") else f", reach {r['reach']:g}" if r.get("reach") else ""
        rows.append((block, _f(r.get("fluidity", 0.1), 1),
                     r["active_voxels"], _f(r["steps_per_s"], 2), _f(r["step_ms"]), _layer_text(r),
                     _f(r["cells_touched"], 0), _f(r["memory_bytes"] / 1e6, 1), _f(r["peak_rss_bytes"] / 1e6, 0)))
    lines += _table(("block", "fluidity", "active voxels", "steps/s", "ms/step", "ms per layer", "cells touched", "MB",
                     "peak RSS MB"), rows)
    return lines


def _memory(results) -> list:
    """Memory of the shapes against n."""
    lines = []
    lines += ["", "## Memory against n", "",
              "The sparse grid of each initial shape (with tiles), and after 4 steps of its scene (n <= 256), against a "
              "dense float array over the shape's bounds (4 bytes a cell, computed).", ""]
    rows = []
    for m in sorted(_ok(results["memory"]), key=lambda m: (m["scenario"], m["n"])):
        after = (f"{m['after_memory_bytes'] / 1e6:.1f} / {m['after_memory_bytes'] / m['after_active_voxels']:.2f}"
                 if "after_memory_bytes" in m else "-")
        rows.append((f"{m['scenario']}({m['n']})", m["active_voxels"], m["leaf_count"], m["tile_count"],
                     f"{m['memory_bytes'] / 1e6:.1f} / {m['memory_bytes'] / m['active_voxels']:.2f}", after,
                     _f(m["dense_bytes"] / 1e6, 1), _f(m["dense_bytes"] / m["memory_bytes"], 1),
                     _f(m["peak_rss_bytes"] / 1e6, 0)))
    lines += _table(("shape", "active voxels", "leaves", "tiles", "MB / B per voxel", "after 4 steps MB / B per voxel",
                     "dense MB", "dense / sparse", "peak RSS MB"), rows)
    return lines


def _diagnostics(results) -> list:
    """Over-full cells with and without surface tension."""
    lines = []
    diagnostics = _ok(results.get("diagnostics", []))
    if diagnostics:
        lines += ["", "## Diagnostics: over-full cells with and without surface tension", "",
                  "The densest cell at the end of any step (mass conservation relaxes cells above the threshold, "
                  "surface tension runs after it and gives faint cells' matter to denser cells).", ""]
        rows = []
        for d in diagnostics:
            s = next((r for r in _ok(results["sweeps"]) if r["scenario"] == d["scenario"] and r["n"] == d["n"]
                      and r["threshold"] == d["threshold"] and r["cap"] == d["cap"]), None)
            rows.append((f"{d['scenario']}({d['n']})", _f(s["max_density_worst"], 3) if s else "-",
                         _f(100 * s["above_fraction_worst"], 3) if s else "-", _f(d["max_density_worst"], 3),
                         _f(100 * d["above_fraction_worst"], 3), f"{d['volume_change_pct']:+.2f}"))
        lines += _table(("scene (threshold 1.01)", "max density, all layers", "% above thr., all layers",
                         "max density, no surface tension", "% above thr., no surface tension",
                         "volume change %, no surface tension"), rows)
    return lines


def _mass_and_failures(results) -> list:
    """The mass drift over many steps, and the jobs that failed."""
    lines = []
    mass = results.get("mass")
    if mass and "error" not in mass:
        lines += ["", f"## Mass drift over {mass['steps']} steps", "",
                  f"P({mass['n']}), its tool pressed in by n/16 and pulled out again, repeatedly: worst relative drift "
                  f"{mass['mass_drift_worst']:.2e}, at the end {mass['mass_drift_end']:.2e} ({mass['seconds']:.0f} s)."]
    failures = [r for group in ("runs", "sweeps", "reaches", "dense", "locality", "memory") for r in results.get(group, [])
                if r and "error" in r]
    if failures:
        lines += ["", "## Failed jobs", ""] + [f"- {r['error']}" for r in failures]
    return lines


BEHAVIOURS_HEADING = "## Clay behaviours (the issue's targets)"


def _behaviours(results) -> list:
    """The issue's behaviours of the clay, a row per target (benchmarks/behaviours.py)."""
    if not results.get("behaviours"):
        return []
    command = results.get("command", "python -m benchmarks")
    return ["", BEHAVIOURS_HEADING, "",
            "Each behaviour on a scene of its own (the scene column), through the Python API; the volume, densest-"
            "cell and distance rows read the scenarios table's runs. None of these figures is a timing. Written by `"
            + command + f"` on {results.get('machine', '?')}.", ""] + _table(
        ("target", "figure(s)", "status", "scene"),
        [[str(cell).replace("|", "\\|") for cell in row] for row in behaviours.rows(results)])  # | ends a cell


def splice_behaviours(results, out: pathlib.Path) -> str:
    """Writes the behaviours section into the existing report at `out` where the whole report puts
    it (replacing the section if it is there), leaving every other byte as it was; returns the text."""
    lines = _behaviours(results)
    if not lines:
        raise ValueError("no behaviours among the figures: nothing to write")
    text = out.read_text()
    section = "\n" + "\n".join(lines)
    start = text.find("\n\n" + BEHAVIOURS_HEADING + "\n")
    if start >= 0:
        end = text.find("\n\n## ", start + 2)
        text = text[:start] + section + (text[end:] if end >= 0 else "\n")
    else:
        at = text.find("\n\n## Scenarios against n")
        text = text[:at] + section + text[at:] if at >= 0 else text.rstrip("\n") + section + "\n"
    tmp = out.with_name("." + out.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, out)
    return text


SECTIONS = (_intro, _behaviours, _scenarios, _sweeps, _reaches, _references, _dense, _meshing, _locality, _memory,
            _diagnostics, _mass_and_failures)


def write(results, out: pathlib.Path) -> str:
    """Writes the report to `out` (atomically), its plots beside it; returns its text."""
    sections = [_intro(results), _targets_and_plots(results, out)] + [section(results) for section in SECTIONS[1:]]
    lines = [line for section in sections for line in section]
    text = "\n".join(lines) + "\n"
    tmp = out.with_name("." + out.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, out)
    return text
