"""Incremental against full remeshing during a local press (paper §4.1).

    python -m benchmarks.meshing [--sizes 256 512] [--steps 6] [--chunk-size 32]

A block n x n x n/2 (pruned: full interior as tiles) is pressed a few voxels into its top by a
sphere tool through a Scene (fluid clay, components not counted), one step at a time. After each
step, IncrementalMesher.update() re-meshes what the step changed; the full remesh is clay.mesh().
Two incremental figures: the engine's own time for the update (stats["total_ms"]), and the wall
time of the Python call, which also copies the whole mesh into the returned Mesh (the engine
edits its mesh in place; a Python Mesh must own its arrays). measure() returns the figures as a
dict for the benchmark suite; nothing here asserts a time.
"""

from __future__ import annotations

import argparse
import statistics
import time

from vdbclay import Clay, IncrementalMesher, Scene, Tool


def _timed(call):
    start = time.perf_counter()
    result = call()
    return result, (time.perf_counter() - start) * 1e3


def press_figures(n: int, steps: int = 6, chunk_size: int = 32, radius: float = 6.0, depth_per_step: float = 0.5,
                  full_repeat: int = 2) -> dict:
    """Figures of one press into a block n x n x n/2: times in ms (wall clock, from Python)."""
    height = n // 2
    clay = Clay()
    clay.add_box((-0.5, -0.5, -0.5), (n - 0.5, n - 0.5, height - 0.5))
    top = height - 0.5
    centre = (n / 2 + 0.3, n / 2 - 0.2)
    scene = Scene(clay, fluidity=0.0)
    scene.set_count_components(False)
    scene.add_tool(Tool.box((-1.0, -1.0, -4.0), (n, n, -0.5)), static=True)
    finger = scene.add_tool(Tool.sphere(radius), position=(*centre, top + radius + 0.5))

    mesher = IncrementalMesher(clay, chunk_size=chunk_size)
    first, first_ms = _timed(mesher.update)
    full_ms = []
    for _ in range(full_repeat):
        full, ms = _timed(clay.mesh)
        full_ms.append(ms)

    step_ms, update_ms, engine_ms, remeshed = [], [], [], []
    z = top + radius + 0.5
    for _ in range(steps):
        z -= depth_per_step
        _, ms = _timed(lambda: scene.move_tool(finger, position=(*centre, z)))
        step_ms.append(ms)
        mesh, ms = _timed(mesher.update)
        update_ms.append(ms)
        engine_ms.append(mesher.stats["total_ms"])
        remeshed.append(mesher.stats["chunks_remeshed"])
    full = clay.mesh()
    return {
        "n": n,
        "block": (n, n, height),
        "chunk_size": chunk_size,
        "press_depth": steps * depth_per_step - 0.5,
        "chunks": mesher.stats["chunks"],
        "triangles": len(full.faces),
        "first_update_ms": first_ms,
        "full_remesh_ms": statistics.median(full_ms),
        "incremental_ms": statistics.median(update_ms),
        "incremental_max_ms": max(update_ms),
        "incremental_engine_ms": statistics.median(engine_ms),
        "chunks_remeshed": statistics.median(remeshed),
        "chunks_remeshed_max": max(remeshed),
        "scene_step_ms": statistics.median(step_ms),
        "speedup": statistics.median(full_ms) / statistics.median(engine_ms),
        "speedup_python": statistics.median(full_ms) / statistics.median(update_ms),
        "same_counts": len(mesh.faces) == len(full.faces) and len(mesh.vertices) == len(full.vertices),
    }


def incremental_vs_full(n: int = 512) -> dict:
    """The benchmark suite's figure: incremental against full remesh during a press at n."""
    return press_figures(n)


def measure(sizes=(256, 512), steps: int = 6, chunk_size: int = 32) -> dict:
    """{n: figures} for each size, figures as press_figures returns them."""
    return {n: press_figures(n, steps=steps, chunk_size=chunk_size) for n in sizes}


def table(figures: dict) -> str:
    head = ("| n | block | triangles | chunks | full remesh ms | incremental ms, engine | speed-up | "
            "incremental ms, Python call with the copy | speed-up | chunks re-meshed (median / max) | scene step ms |")
    rows = [head, "|" + "---|" * 11]
    for f in figures.values():
        rows.append(f"| {f['n']} | {'x'.join(map(str, f['block']))} | {f['triangles']} | {f['chunks']} | "
                    f"{f['full_remesh_ms']:.0f} | {f['incremental_engine_ms']:.1f} | {f['speedup']:.0f}x | "
                    f"{f['incremental_ms']:.1f} | {f['speedup_python']:.0f}x | "
                    f"{f['chunks_remeshed']:g} / {f['chunks_remeshed_max']} | {f['scene_step_ms']:.0f} |")
    return "\n".join(rows)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sizes", type=int, nargs="+", default=[256, 512])
    parser.add_argument("--steps", type=int, default=6)
    parser.add_argument("--chunk-size", type=int, default=32)
    args = parser.parse_args(argv)
    figures = measure(args.sizes, steps=args.steps, chunk_size=args.chunk_size)
    print(table(figures))
    if not all(f["same_counts"] for f in figures.values()):
        print("WARNING: an incremental mesh and the full remesh differ in size")


if __name__ == "__main__":
    main()
