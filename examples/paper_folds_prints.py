"""Paper §5.3, folds and prints: a tool moved against a sphere of clay fixed at its centre
pushes up folds; a tool of complex shape (a mesh) pressed into fluid clay leaves its print.

    PYTHONPATH=. python examples/paper_folds_prints.py --out out   (from the repository root)
"""

import argparse

import numpy as np

import vdbclay
from benchmarks.experiment import Experiment


def folds(out):
    clay = vdbclay.Clay()
    clay.add_sphere((0, 0, 0), 12.0)
    scene = vdbclay.Scene(clay)
    scene.fix_box((-3, -3, -3), (3, 3, 3))
    finger = scene.add_tool(vdbclay.Tool.sphere(4.0), position=(-18.0, 0, 8.0))
    run = Experiment("folds", clay, out, views=("+z", "-y"))
    run.move_along(scene, finger, (-18.0, 0, 8.0), (2.0, 0, 5.6), steps=80)  # along the surface, into it
    run.finish()


def star_mesh(radius, thickness, points=5):
    """A closed star prism: the 'complex tool' of the print experiment."""
    outline = []
    for k in range(2 * points):
        r = radius if k % 2 == 0 else radius * 0.45
        a = np.pi * k / points
        outline.append((r * np.cos(a), r * np.sin(a)))
    m = len(outline)
    vertices = [(x, y, 0.0) for x, y in outline] + [(x, y, thickness) for x, y in outline]
    vertices += [(0.0, 0.0, 0.0), (0.0, 0.0, thickness)]
    bottom, top = 2 * m, 2 * m + 1
    faces = []
    for k in range(m):
        j = (k + 1) % m
        faces += [(k, j, j + m), (k, j + m, k + m)]       # sides
        faces += [(bottom, j, k), (top, k + m, j + m)]    # caps
    return np.array(vertices, dtype=np.float32), np.array(faces, dtype=np.int32)


def prints(out):
    clay = vdbclay.Clay()
    clay.add_box((-14.5, -14.5, -0.5), (14.5, 14.5, 7.5))
    scene = vdbclay.Scene(clay, fluidity=0.1)
    scene.add_tool(vdbclay.Tool.box((-20, -20, -4), (20, 20, -0.5)), static=True)
    vertices, faces = star_mesh(9.0, 4.0)
    stamp = scene.add_tool(vdbclay.Tool.from_mesh(vertices, faces), position=(0, 0, 8.5))
    run = Experiment("prints", clay, out)
    run.move_along(scene, stamp, (0, 0, 8.5), (0, 0, 5.5), steps=12, frames=1)
    scene.remove_tool(stamp)  # take the stamp away to show its print
    run.step(scene.step)
    run.frame()
    run.finish()


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--out", default="out")
    args = parser.parse_args()
    folds(args.out)
    prints(args.out)


if __name__ == "__main__":
    main()
