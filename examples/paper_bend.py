"""Paper §5.1, bending: a bar of clay against a support tool; a second tool pushes the bar
beyond the support, and the bar bends like real clay.

    PYTHONPATH=. python examples/paper_bend.py --out out   (from the repository root)
"""

import argparse

import vdbclay
from benchmarks.experiment import Experiment


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--out", default="out")
    parser.add_argument("--length", type=int, default=48, help="bar length in voxels")
    args = parser.parse_args()
    n = args.length
    half = n // 16 + 1
    clay = vdbclay.Clay()
    clay.add_box((-0.5, -half - 0.5, -half - 0.5), (n - 0.5, half - 0.5, half - 0.5))
    scene = vdbclay.Scene(clay)
    # The support: a post the bar leans on, and the bar's far end held.
    scene.add_tool(vdbclay.Tool.cylinder((0, 0, -n), (0, 0, n), 2.5), position=(n * 0.35, half + 3.0, 0), static=True)
    scene.fix_box((-1, -n, -n), (n * 0.15, n, n))
    finger = scene.add_tool(vdbclay.Tool.sphere(n / 16 + 1.5), position=(n * 0.9, -half - n / 16 - 2.5, 0))
    run = Experiment("bend", clay, args.out)
    start_y = -half - n / 16 - 2.5
    steps = int(n / 4 / 0.25)  # push by n / 4, a quarter voxel a step
    run.move_along(scene, finger, (n * 0.9, start_y, 0), (n * 0.9, start_y + n / 4, 0), steps=steps)
    run.finish()


if __name__ == "__main__":
    main()
