"""Benchmarks of the engine, written to docs/benchmarks.md.

    python -m vdbclay.bench [--out docs/benchmarks.md] [--repeat 5]

Benchmarks are not tests: nothing here asserts a time. Each figure is the median of
--repeat runs on this machine, described at the top of the report.
"""

from __future__ import annotations

import argparse
import os
import pathlib
import platform
import statistics
import tempfile
import time

import numpy as np

import vdbclay
from vdbclay import Clay, Scene, Tool


def _median_seconds(run, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        run()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def _machine() -> str:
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
    return f"{cpu}, {os.cpu_count()} cores, {mem:.0f} GiB, Python {platform.python_version()}"


def sphere_rows(repeat: int) -> list[tuple]:
    rows = []
    for radius in (32, 64, 128):
        clay = vdbclay.Clay()
        build = _median_seconds(lambda: vdbclay.Clay().add_sphere((0, 0, 0), radius), repeat)
        clay.add_sphere((0, 0, 0), radius)
        dense = (2 * radius + 1) ** 3 * 4
        mesh_time = _median_seconds(lambda: clay.mesh(), repeat)
        mesh = clay.mesh()
        error = (mesh.volume() - 4 / 3 * np.pi * radius**3) / (4 / 3 * np.pi * radius**3)
        mass_time = _median_seconds(clay.mass, repeat)
        with tempfile.TemporaryDirectory() as tmp:
            path = os.path.join(tmp, "s.vdb")
            save_time = _median_seconds(lambda: clay.save(path), repeat)
            size = os.path.getsize(path)
        rows.append((radius, build * 1e3, clay.memory_bytes() / 1e6, dense / 1e6, dense / clay.memory_bytes(),
                     mesh_time * 1e3, len(mesh.faces), 100 * error, mass_time * 1e3, save_time * 1e3, size / 1e6))
    return rows


def edit_rows(repeat: int) -> list[tuple]:
    base = vdbclay.Clay()
    base.add_sphere((0, 0, 0), 128)
    rows = []
    for name, edit in [
        ("add sphere r=8 on the r=128 surface", lambda c: c.add_sphere((128, 0, 0), 8)),
        ("remove sphere r=8 at the surface", lambda c: c.remove_sphere((128, 0, 0), 8)),
        ("smooth sphere r=8 at the surface", lambda c: c.smooth_sphere((128, 0, 0), 8, 0.5)),
        ("undo of the add", None),
    ]:
        times, deltas = [], []
        for _ in range(repeat):
            clay = base.copy()
            before = clay.undo_memory_bytes
            start = time.perf_counter()
            if edit is None:
                clay.add_sphere((128, 0, 0), 8)
                start = time.perf_counter()
                clay.undo()
            else:
                edit(clay)
            times.append(time.perf_counter() - start)
            deltas.append(clay.undo_memory_bytes - before)
        rows.append((name, statistics.median(times) * 1e3, statistics.median(deltas) / 1e3))
    return rows


def press_rows(sizes=(32, 64)) -> list[tuple]:
    """P(n): a block n x n x n/2 on a support, a sphere of radius n/8 pressed n/16 deep, 0.25
    voxel a step, in fluid clay (fluidity 0.1)."""
    rows = []
    for n in sizes:
        clay = Clay()
        clay.add_box((-n / 2 + 0.5, -n / 2 + 0.5, -0.5), (n / 2 - 0.5, n / 2 - 0.5, n / 2 - 0.5))
        scene = Scene(clay, fluidity=0.1)
        scene.add_tool(Tool.box((-n, -n, -4), (n, n, -0.5)), static=True)
        radius = n / 8
        top = n / 2 - 0.5
        finger = scene.add_tool(Tool.sphere(radius), position=(0, 0, top + radius + 0.5))
        mass = clay.mass()
        times, layer_ms, drift = [], {}, 0.0
        steps = int(n / 16 / 0.25)
        for i in range(1, steps + 3):
            start = time.perf_counter()
            stats = scene.move_tool(finger, position=(0, 0, top + radius + 0.5 - 0.25 * i))
            if stats["contact"]:
                times.append(time.perf_counter() - start)
                for k, v in stats["layer_ms"].items():
                    layer_ms.setdefault(k, []).append(v)
            drift = max(drift, abs(stats["mass_after"] - mass) / mass)
        per_layer = " / ".join(f"{statistics.median(v):.1f}" for v in layer_ms.values())
        rows.append((n, 1.0 / statistics.median(times), per_layer, clay.active_voxel_count(), drift))
    return rows


def report(repeat: int) -> str:
    lines = [
        "# Benchmarks",
        "",
        f"Machine: {_machine()}. Reproduce with `python -m vdbclay.bench` (medians of {repeat} runs).",
        "",
        "## Solid spheres (voxel size 1)",
        "",
        "| radius | build ms | sparse MB | dense box MB | dense / sparse | mesh ms | triangles "
        "| mesh volume error % | mass ms | save ms | file MB |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in sphere_rows(repeat):
        lines.append("| {} | {:.1f} | {:.1f} | {:.1f} | {:.1f} | {:.1f} | {} | {:+.3f} | {:.2f} | {:.1f} | {:.2f} |"
                     .format(*r))
    lines += [
        "",
        "The mesh volume error is that of the iso-0.6 surface against 4/3 pi r^3: the soft edge's middle",
        "is on the sphere, and the iso surface lies 0.1 to 0.2 voxel inside it (0.1 from the iso value,",
        "the rest from marching cubes' linear interpolation of the clamped soft edge). At radius 32 the",
        "sparse grid is larger than its dense box: a grid straddling the origin has eight top-level nodes.",
        "",
        "## Local edits on a sphere of radius 128",
        "",
        "| edit | ms | undo memory added KB |",
        "|---|---|---|",
    ]
    for name, ms, kb in edit_rows(repeat):
        lines.append(f"| {name} | {ms:.2f} | {kb:.1f} |")
    lines += [
        "",
        "## Deformation steps: press P(n) in fluid clay",
        "",
        "Steps per second: median over the steps in contact; layer times in the pipeline's order",
        "(large-scale displacement / mass conservation / surface tension), medians in ms.",
        "",
        "| n | steps/s | ms per layer | active voxels | worst mass drift |",
        "|---|---|---|---|---|",
    ]
    for n, rate, per_layer, voxels, drift in press_rows():
        lines.append(f"| {n} | {rate:.1f} | {per_layer} | {voxels} | {drift:.1e} |")
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", default="docs/benchmarks.md")
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    text = report(args.repeat)
    out = pathlib.Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name("." + out.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, out)
    print(text)


if __name__ == "__main__":
    main()
