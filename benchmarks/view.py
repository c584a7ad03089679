"""The heightfield's incremental update (paper section 4.3) against a full scan of every row, during
a press on a large block, and the time of each picture.

    python -m benchmarks.view                 # prints the figures
    python -m benchmarks.view      --quick    # a smaller block, for a smoke run

run() (the press) and run_local_edits() (a carving stroke) return the figures as dicts, for the
benchmark suite. In the press every column's surface moves a little each step (fluid clay moves
as a whole), so every row under the block must be redone; the stroke changes a few rows.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from vdbclay import Clay, HeightfieldView, Scene, Tool
from vdbclay import render


def _ms(run):
    start = time.perf_counter()
    result = run()
    return (time.perf_counter() - start) * 1e3, result


def run(size=(256, 256, 128), steps: int = 8, step: float = 0.25) -> dict:
    """Presses a sphere of radius nx / 16 into a block of size[0] x size[1] x size[2] voxels (fluid
    clay, fluidity 0.1, on a support), `step` voxels a step, starting at contact. After each step,
    one view updates through its row cache and a second one rescans every row; their depths must be
    identical. Returns medians over the steps (ms) and the last step's row counts."""
    nx, ny, nz = size
    clay = Clay()
    clay.add_box((-nx / 2 + 0.5, -ny / 2 + 0.5, -0.5), (nx / 2 - 0.5, ny / 2 - 0.5, nz - 0.5))
    scene = Scene(clay, fluidity=0.1)
    scene.set_count_components(False)  # counting pieces visits every cell each step
    scene.add_tool(Tool.box((-nx, -ny, -4), (nx, ny, -0.5)), static=True)
    radius = nx / 16
    top = nz - 0.5
    z0 = top + radius + 0.25  # a quarter voxel above the surface: the first step touches
    finger = scene.add_tool(Tool.sphere(radius), position=(0.3, -0.2, z0))
    cached = HeightfieldView(clay, axis="z")
    scanned = HeightfieldView(clay, axis="z")
    first_ms = cached.update()["ms"]
    scanned.update()
    step_ms, update_ms, scan_ms, touched, cells, identical = [], [], [], [], [], True
    for i in range(1, steps + 1):
        ms, _ = _ms(lambda: scene.move_tool(finger, position=(0.3, -0.2, z0 - step * i)))
        step_ms.append(ms)
        u = cached.update()
        f = scanned.rebuild()
        update_ms.append(u["ms"])
        scan_ms.append(f["ms"])
        touched.append(u["rows_touched"])
        cells.append(u["cells_read"])
        a, b = cached.depth(), scanned.depth()
        identical &= bool(np.array_equal(a, b, equal_nan=True))
    rows = cached.width * cached.height
    mesh_ms, mesh = _ms(clay.mesh)
    view_mesh_ms, _ = _ms(cached.mesh)
    view_image_ms, _ = _ms(cached.image)
    render_ms, _ = _ms(lambda: render(mesh, width=640, height=480))
    return {
        "block": f"{nx}x{ny}x{nz}",
        "steps": steps,
        "rows": rows,
        "first_update_ms": first_ms,
        "step_ms": statistics.median(step_ms),
        "update_ms": statistics.median(update_ms),
        "full_scan_ms": statistics.median(scan_ms),
        "speedup": statistics.median(scan_ms) / max(1e-9, statistics.median(update_ms)),
        "rows_touched": int(statistics.median(touched)),
        "cells_read": int(statistics.median(cells)),
        "identical": identical,
        "marching_cubes_ms": mesh_ms,
        "triangles": len(mesh.faces),
        "heightfield_mesh_ms": view_mesh_ms,
        "heightfield_image_ms": view_image_ms,
        "render_640x480_ms": render_ms,
    }


def run_local_edits(size=(256, 256, 128), edits: int = 8) -> dict:
    """A carving stroke on the same block: `edits` small spheres (radius 4) removed along the top
    surface, each followed by an incremental update and a full scan (ms, medians)."""
    nx, ny, nz = size
    clay = Clay()
    clay.add_box((-nx / 2 + 0.5, -ny / 2 + 0.5, -0.5), (nx / 2 - 0.5, ny / 2 - 0.5, nz - 0.5))
    cached = HeightfieldView(clay, axis="z")
    scanned = HeightfieldView(clay, axis="z")
    cached.update()
    scanned.update()
    update_ms, scan_ms, touched, identical = [], [], [], True
    for i in range(edits):
        clay.remove_sphere((-nx / 4 + i * nx / (2 * edits), 0.3, nz - 0.5), 4.0)
        u = cached.update()
        f = scanned.rebuild()
        update_ms.append(u["ms"])
        scan_ms.append(f["ms"])
        touched.append(u["rows_touched"])
        identical &= bool(np.array_equal(cached.depth(), scanned.depth(), equal_nan=True))
    return {
        "edits": edits,
        "edit_update_ms": statistics.median(update_ms),
        "edit_full_scan_ms": statistics.median(scan_ms),
        "edit_speedup": statistics.median(scan_ms) / max(1e-9, statistics.median(update_ms)),
        "edit_rows_touched": int(statistics.median(touched)),
        "edit_identical": identical,
    }


def measure() -> dict:
    """The benchmark suite's figures: the heightfield update per press step against a full scan,
    and per step of a local carving stroke."""
    press = run()
    local = run_local_edits()
    return {f"press {k}": v for k, v in press.items()} | {f"carving {k}": v for k, v in local.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="a 64 x 64 x 32 block")
    parser.add_argument("--steps", type=int, default=8)
    args = parser.parse_args()
    size = (64, 64, 32) if args.quick else (256, 256, 128)
    figures = run(size, steps=args.steps)
    figures.update(run_local_edits(size))
    for key, value in figures.items():
        print(f"{key:>22}: {value:.2f}" if isinstance(value, float) else f"{key:>22}: {value}")


if __name__ == "__main__":
    main()
