"""The benchmark scenes and one run of a scene, sparse (the engine) or dense (the reference layers).

A scene is a plain JSON-able dict (a "spec") so that a run can happen in a child process and the
dense baseline can rebuild exactly the same scene. Every scene lives in a unit-sized world: its
voxel size is 1/n, so runs at different n (and the reference run) are compared in the same units.

Specs: voxel_size; clay: list of (min, max) world boxes; support: a static box tool (min, max) or
None; fixed: world boxes of fixed cells; tool: ("sphere", [r]) or ("cylinder", [a, b, r]) in the
tool frame; start, end: the tool's straight path; steps: its number of steps; fluidity.
"""

from __future__ import annotations

import math
import resource
import statistics
import time

import numpy as np

from vdbclay import Clay, Scene, Tool
from vdbclay.sweep import density_hash

from .dependencies import native

_native = native()

UNLIMITED = 9 * 10**15  # "relaxation uncapped": the largest cap the layer takes, more pops than any run makes
DEFAULT_THRESHOLD = 1.01
DEFAULT_CAP = 10_000_000  # the layer's default max_relax_iterations


def press(n: int, depth_voxels: float | None = None, radius_voxels: float | None = None,
          size=None, voxel_size: float | None = None) -> dict:
    """P(n): a block n x n x n/2 on a support with a fixed bottom layer; a sphere of radius n/8
    pressed down at the centre by n/8, 0.25 voxel a step. `size` (nx, ny, nz) and the radius and
    depth overrides serve the locality scene; fluid clay (fluidity 0.1), as a press of soft clay.
    Layer 1 under the paper's k-rule, the global press the speed targets are about: by default
    the press's pushes stop at the fixed bottom and layer 1 moves none of the block's matter (the
    default's press is measured in the behaviours section)."""
    nx, ny, nz = size or (n, n, n // 2)
    h = voxel_size or 1.0 / n
    r = (radius_voxels or n / 8) * h
    depth = (depth_voxels or n / 8) * h
    top = (nz - 0.5) * h
    start = (0.0, 0.0, top + r + 0.5 * h)
    steps = int(round(depth / (0.25 * h))) + 2  # two steps to reach the surface
    end = (0.0, 0.0, start[2] - steps * 0.25 * h)
    return dict(name="P", n=n, voxel_size=h,
                clay=[(((-nx / 2 + 0.5) * h, (-ny / 2 + 0.5) * h, -0.5 * h),
                       ((nx / 2 - 0.5) * h, (ny / 2 - 0.5) * h, top))],
                support=((-nx * h, -ny * h, -4 * h), (nx * h, ny * h, -0.5 * h)),
                fixed=[((-nx * h, -ny * h, -0.5 * h), (nx * h, ny * h, 0.5 * h))],
                tool=("sphere", [r]), start=start, end=end, steps=steps, fluidity=0.1,
                params={"large_scale_displacement.pushes_stop_at_supports": False})


def bend(n: int) -> dict:
    """B(n): a bar n x n/8 x n/8 along x, its first n/8 fixed; a sphere of radius n/16 pushes the
    free end sideways (+y) by n/4, 0.25 voxel a step. Dry clay (fluidity 1): the bar bends as a whole."""
    h = 1.0 / n
    half = n / 16 * h
    r = n / 16 * h
    start = (0.5 - r - 1 * h, -half - r - 0.5 * h, 0.0)
    steps = int(round((n / 4) / 0.25)) + 2
    end = (start[0], start[1] + steps * 0.25 * h, 0.0)
    return dict(name="B", n=n, voxel_size=h,
                clay=[((-0.5 + 0.5 * h, -half + 0.5 * h, -half + 0.5 * h), (0.5 - 0.5 * h, half - 0.5 * h, half - 0.5 * h))],
                support=None, fixed=[((-1.0, -1.0, -1.0), (-0.5 + n / 8 * h, 1.0, 1.0))],
                tool=("sphere", [r]), start=start, end=end, steps=steps, fluidity=1.0)


def hole(n: int) -> dict:
    """H(n): a plate n x n x n/16 with its four corners (n/8 squares) fixed; a cylinder of radius
    n/10 along z pushed down through it (its thickness plus as much again). Fluidity 0.1, as the
    paper's hole examples."""
    h = 1.0 / n
    t = max(2, n // 16) * h
    r = n / 10 * h
    length = 4 * t
    start = (0.0, 0.0, t + 0.5 * h)  # the cylinder's lower cap just above the plate
    steps = int(round(2 * t / (0.25 * h))) + 2
    end = (0.0, 0.0, start[2] - steps * 0.25 * h)
    c = n / 8 * h

    def span(sign):
        return (0.5 - c, 1.0) if sign > 0 else (-1.0, -0.5 + c)

    boxes = [((span(sx)[0], span(sy)[0], -1.0), (span(sx)[1], span(sy)[1], 1.0)) for sx in (-1, 1) for sy in (-1, 1)]
    return dict(name="H", n=n, voxel_size=h,
                clay=[((-0.5 + 0.5 * h, -0.5 + 0.5 * h, -0.5 * h), (0.5 - 0.5 * h, 0.5 - 0.5 * h, t - 0.5 * h))],
                support=None, fixed=boxes, tool=("cylinder", [[0, 0, 0], [0, 0, length], r]),
                start=start, end=end, steps=steps, fluidity=0.1)


def locality(size=(64, 64, 64)) -> dict:
    """L: the same small press (a sphere of radius 8 voxels, 2 voxels deep) on a block of `size`
    voxels (the issue: 64^3 and 512 x 512 x 256), voxel size 1/64 in all (the tools are identical)."""
    size = tuple(size)
    spec = press(64, depth_voxels=2, radius_voxels=8, size=size, voxel_size=1.0 / 64)
    # A local press: the tool's influence fades out at two radii (layer 1's reach), so the
    # step's cost follows the tool's neighbourhood rather than the block.
    spec.update(name="L", n=size[0], size=list(size), reach=16.0)
    return spec


BUILDERS = {"P": press, "B": bend, "H": hole}


def under_defaults(spec: dict) -> dict:
    """The scene with every layer at its default settings (P's press then stops its pushes at
    the fixed bottom: layer 1 moves none of the block's matter)."""
    return dict(spec, params={}, defaults=True)


def with_reach(spec: dict, fraction: float) -> dict:
    """The scene with layer 1's reach at `fraction` of n (voxels of pseudo-distance)."""
    return dict(spec, reach=fraction * spec["n"], reach_fraction=fraction)


def _tool(kind, params):
    if kind == "sphere":
        return Tool.sphere(params[0])
    if kind == "cylinder":
        return Tool.cylinder(tuple(params[0]), tuple(params[1]), params[2])
    raise ValueError(f"unknown tool {kind}")


def build_clay(spec: dict) -> Clay:
    clay = Clay(voxel_size=spec["voxel_size"])
    for lo, hi in spec["clay"]:
        clay.add_box(tuple(lo), tuple(hi))
    return clay


def build_scene(spec: dict, threshold: float, cap: int):
    clay = build_clay(spec)
    scene = Scene(clay, fluidity=spec["fluidity"], excess_threshold=threshold, max_relax_iterations=int(cap),
                  reach=spec.get("reach"))
    # Counting pieces visits every cell each step: a diagnostic, not one of the paper's layers.
    scene.set_count_components(False)
    # A variant of the scene: layer parameters by "layer.name" (e.g. the paper's splat alone).
    for key, value in spec.get("params", {}).items():
        layer, name = key.split(".")
        scene.layers[layer].params[name] = value
    if spec["support"]:
        scene.add_tool(Tool.box(*map(tuple, spec["support"])), static=True)
    for lo, hi in spec["fixed"]:
        scene.fix_box(tuple(lo), tuple(hi))
    tool = scene.add_tool(_tool(*spec["tool"]), position=tuple(spec["start"]))
    return clay, scene, tool


def positions(spec: dict):
    start, end = np.asarray(spec["start"], float), np.asarray(spec["end"], float)
    for i in range(1, spec["steps"] + 1):
        yield tuple(start + (end - start) * (i / spec["steps"]))


def peak_rss_bytes() -> int:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # Linux: kilobytes


def _median(values):
    return statistics.median(values) if values else float("nan")


class _Steps:
    """The figures of a run's steps: the worst mass drift and densest cells over every step, and
    the times and counters of the steps in contact."""

    def __init__(self, mass0: float, threshold: float):
        self.mass0, self.threshold = mass0, threshold
        self.times, self.layers, self.touched, self.relax, self.excess = [], {}, [], [], []
        self.reached, self.stages = [], {}  # layer 1: cells its tools reached, ms of its stages
        self.all_stopped = 0  # layer 1: contact steps whose every push stopped at a support
        self.mc_pops, self.mc_ms, self.mc_stages = 0.0, 0.0, {}  # layer 2 over the contact steps
        self.worst_drift = self.worst_max = self.worst_above = 0.0
        self.steps = self.contact_steps = 0

    def add(self, clay, stats: dict, elapsed: float) -> None:
        self.steps += 1
        summary = _native.density_summary(clay, self.threshold)
        self.worst_drift = max(self.worst_drift, abs(stats["mass_after"] - self.mass0) / self.mass0)
        self.worst_max = max(self.worst_max, summary["max"])
        self.worst_above = max(self.worst_above, summary["above"] / max(1, summary["active"]))
        if not stats["contact"]:
            return
        self.contact_steps += 1
        self.times.append(elapsed)
        for k, v in stats["layer_ms"].items():
            self.layers.setdefault(k, []).append(v)
        self.touched.append(stats["cells_touched"])
        ls = stats["layers"].get("large_scale_displacement", {})
        self.reached.append(ls.get("cells_reached", 0))
        self.all_stopped += int(ls.get("pushes_stopped_everywhere", 0))
        for k, v in ls.items():
            if k.startswith("ms_"):
                self.stages.setdefault(k[3:], []).append(v)
        self.relax.append(stats["relax_iterations"])
        self.excess.append(stats["excess_left"])
        mc = stats["layers"].get("mass_conservation", {})
        self.mc_pops += mc.get("relax_iterations", 0)
        self.mc_ms += stats["layer_ms"].get("mass_conservation", 0.0)
        for k, v in mc.items():
            if k.startswith("ms_"):
                self.mc_stages.setdefault(k[3:], []).append(v)

    def figures(self) -> dict:
        times = self.times
        return dict(steps=self.steps, contact_steps=self.contact_steps,
                    steps_per_s=1.0 / _median(times) if times else float("nan"), step_ms=1e3 * _median(times),
                    layer_ms={k: _median(v) for k, v in self.layers.items()},
                    contact_step_ms=[1e3 * t for t in times], cells_touched=_median(self.touched),
                    cells_reached=_median(self.reached), pushes_stopped_steps=self.all_stopped,
                    ls_stage_ms={k: _median(v) for k, v in self.stages.items()},
                    relax_iterations=_median(self.relax), relax_max=max(self.relax or [0]),
                    mc_pops_per_s=self.mc_pops / (self.mc_ms / 1e3) if self.mc_ms > 0 else float("nan"),
                    mc_pops=self.mc_pops, mc_ms=self.mc_ms,
                    mc_stage_ms={k: _median(v) for k, v in self.mc_stages.items()},
                    excess_left_end=self.excess[-1] if self.excess else float("nan"),
                    mass_drift_worst=self.worst_drift, max_density_worst=self.worst_max,
                    above_fraction_worst=self.worst_above)


def _end_figures(clay, spec: dict, threshold: float, mass0: float, volume0: float) -> dict:
    """The clay after the run: memory, mass drift, densest cells, volume change."""
    grid = clay.statistics()
    summary = _native.density_summary(clay, threshold)
    mesh = clay.mesh()
    # The static marching-cubes error: the initial mesh against the world box the clay was made of.
    box_volume = float(np.prod(np.subtract(spec["clay"][0][1], spec["clay"][0][0])))
    return dict(active_voxels=grid["active_voxels"], memory_bytes=grid["memory_bytes"],
                leaf_count=grid["leaf_count"], tile_count=grid["tile_count"],
                mass_drift_end=abs(clay.mass() - mass0) / mass0, max_density_end=summary["max"],
                above_fraction_end=summary["above"] / max(1, summary["active"]),
                volume_change_pct=100.0 * (mesh.volume() / volume0 - 1.0),
                static_mc_error_pct=100.0 * (volume0 / box_volume - 1.0), triangles=len(mesh.faces))


def _remesh_figures(clay) -> dict:
    """A full remesh of the final clay, and OpenVDB's volumeToMesh alone (its floor)."""
    full = []
    for _ in range(3):
        t = time.perf_counter()
        clay.mesh()
        full.append(time.perf_counter() - t)
    vtm, polygons = _native.volume_to_mesh_seconds(clay, 3)
    return dict(full_remesh_ms=1e3 * _median(full), volume_to_mesh_ms=1e3 * vtm, polygons=polygons)


def run_sparse(spec: dict, threshold: float = DEFAULT_THRESHOLD, cap: int = DEFAULT_CAP,
               max_contact_steps: int | None = None, save: str | None = None, remesh: bool = True,
               disable: tuple = ()) -> dict:
    """One run of a scene through the engine; every figure the suite reports about it.
    max_contact_steps stops early (a partial run: its figures cover those steps only); disable
    names layers to switch off (a diagnostic: which layer causes what)."""
    clay, scene, tool = build_scene(spec, threshold, cap)
    for name in disable:
        scene.layers.disable(name)
    mass0, volume0 = clay.mass(), clay.mesh().volume()
    steps = _Steps(mass0, threshold)
    for position in positions(spec):
        start = time.perf_counter()
        stats = scene.move_tool(tool, position=position)
        steps.add(clay, stats, time.perf_counter() - start)
        if max_contact_steps and steps.contact_steps >= max_contact_steps:
            break
    result = dict(scenario=spec["name"], n=spec["n"], size=spec.get("size"), threshold=threshold, cap=cap,
                  disabled=list(disable), reach=spec.get("reach"), reach_fraction=spec.get("reach_fraction"),
                  defaults=bool(spec.get("defaults")),
                  fluidity=spec.get("fluidity"),
                  partial=bool(max_contact_steps and steps.contact_steps >= max_contact_steps
                               and steps.steps < spec["steps"]),
                  **steps.figures(), **_end_figures(clay, spec, threshold, mass0, volume0))
    if remesh:
        result.update(_remesh_figures(clay))
    # The memory-bandwidth floor: one read-modify-write pass over as many floats as active voxels.
    result["stream_pass_ms"] = 1e3 * _native.stream_pass_seconds(int(result["active_voxels"]), 5)
    # Equal hashes, bit-identical clays: the same run on another machine or worker gave the same.
    result["density_sha256"] = density_hash(clay)
    if save:
        clay.save(save)
    result["peak_rss_bytes"] = peak_rss_bytes()
    return result


def dense_box(spec: dict, clay: Clay):
    """The index box of the dense baseline: the clay's bounds padded by what moves (the tool's
    travel and reach) so that no matter reaches the box's border."""
    h = spec["voxel_size"]
    lo, hi = clay.bounds()
    travel = np.abs(np.subtract(spec["end"], spec["start"])).max() / h
    pad = int(math.ceil(travel + 6))
    lo_i = np.floor(np.asarray(lo) / h).astype(int) - pad
    hi_i = np.ceil(np.asarray(hi) / h).astype(int) + pad
    return tuple(int(v) for v in lo_i), tuple(int(v) for v in hi_i)


def run_dense(spec: dict, threshold: float = DEFAULT_THRESHOLD, cap: int = DEFAULT_CAP,
              max_contact_steps: int | None = None) -> dict:
    """The same scene through the dense reference layers (the tests' references) on a dense box."""
    clay = build_clay(spec)
    h = spec["voxel_size"]
    lo, hi = dense_box(spec, clay)
    dense = _native.DenseScene(clay, lo, hi, fluidity=spec["fluidity"], excess_threshold=threshold,
                              max_relax_iterations=int(cap))
    dense.pushes_stop_at_supports = spec.get("params", {}).get("large_scale_displacement.pushes_stop_at_supports", True)
    if spec["support"]:
        slo, shi = spec["support"]
        dense.add_support("box", list(slo) + list(shi), h)
    for flo, fhi in spec["fixed"]:
        dense.fix_box(tuple(flo), tuple(fhi))
    kind, params = spec["tool"]
    flat = [v for p in params for v in (p if isinstance(p, (list, tuple)) else [p])]
    dense.set_tool(kind, flat, h, tuple(spec["start"]))
    mass0 = dense.mass()
    times, layers, steps, contact_steps = [], {}, 0, 0
    for position in positions(spec):
        start = time.perf_counter()
        stats = dense.move_tool(position)
        elapsed = time.perf_counter() - start
        steps += 1
        if stats["contact"]:
            contact_steps += 1
            times.append(elapsed)
            for k, v in stats["layer_ms"].items():
                layers.setdefault(k, []).append(v)
            if max_contact_steps and contact_steps >= max_contact_steps:
                break
    return dict(scenario=spec["name"], n=spec["n"], threshold=threshold, cap=cap, steps=steps,
                contact_steps=contact_steps, partial=steps < spec["steps"],
                steps_per_s=1.0 / _median(times) if times else float("nan"), step_ms=1e3 * _median(times),
                layer_ms={k: _median(v) for k, v in layers.items()}, dense_cells=dense.cells(),
                memory_bytes=dense.memory_bytes(), density_array_bytes=4 * dense.cells(),
                mass_drift_end=abs(dense.mass() - mass0) / mass0, peak_rss_bytes=peak_rss_bytes())


def shape_memory(spec: dict, steps: int = 0) -> dict:
    """Memory of a scene's initial clay (and after `steps` steps): bytes per active voxel with
    tiles, and what a dense float array over its bounds would take."""
    clay = build_clay(spec)
    start = time.perf_counter()
    s = clay.statistics()
    lo, hi = clay.bounds()
    h = spec["voxel_size"]
    cells = float(np.prod(np.round((np.asarray(hi) - np.asarray(lo)) / h) + 1))
    result = dict(scenario=spec["name"], n=spec["n"], active_voxels=s["active_voxels"], memory_bytes=s["memory_bytes"],
                  leaf_count=s["leaf_count"], tile_count=s["tile_count"], dense_bytes=4 * cells)
    if steps:
        clay, scene, tool = build_scene(spec, DEFAULT_THRESHOLD, DEFAULT_CAP)
        for i, position in enumerate(positions(spec)):
            if i >= steps:
                break
            scene.move_tool(tool, position=position)
        s = clay.statistics()
        result.update(after_steps=steps, after_memory_bytes=s["memory_bytes"], after_active_voxels=s["active_voxels"],
                      after_tile_count=s["tile_count"])
    result["seconds"] = time.perf_counter() - start
    result["peak_rss_bytes"] = peak_rss_bytes()
    return result


def mass_cycles(n: int, steps: int) -> dict:
    """Mass drift over many steps: P(n)'s tool pressed in by n/16 and pulled out again, repeatedly."""
    spec = press(n)
    clay, scene, tool = build_scene(spec, DEFAULT_THRESHOLD, DEFAULT_CAP)
    mass0 = clay.mass()
    h = spec["voxel_size"]
    top = np.asarray(spec["start"], float)
    cycle = int(n / 16 / 0.25) + 2
    worst = 0.0
    start = time.perf_counter()
    for i in range(steps):
        phase = i % (2 * cycle)
        depth = phase if phase <= cycle else 2 * cycle - phase
        stats = scene.move_tool(tool, position=tuple(top - (0, 0, 0.25 * h * depth)))
        worst = max(worst, abs(stats["mass_after"] - mass0) / mass0)
    return dict(n=n, steps=steps, mass_drift_end=abs(clay.mass() - mass0) / mass0, mass_drift_worst=worst,
                seconds=time.perf_counter() - start, peak_rss_bytes=peak_rss_bytes())
