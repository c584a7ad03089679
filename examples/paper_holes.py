"""Paper §5.2, holes: a tool pushed through a thin plate with its four corners fixed (it folds,
then the tool goes through); and through a thick block of fluid clay, which leaves a bump
where the tool exits.

    PYTHONPATH=. python examples/paper_holes.py --out out   (from the repository root)
"""

import argparse

import vdbclay
from benchmarks.experiment import Experiment


def thin_plate(out):
    clay = vdbclay.Clay()
    clay.add_box((-16.5, -16.5, -1.5), (16.5, 16.5, 1.5))
    # Nearly fluid: drier clay stretches the plate into a cone that tears in many places.
    scene = vdbclay.Scene(clay, fluidity=0.1)
    for x0, x1 in ((-17, -12), (12, 17)):
        for y0, y1 in ((-17, -12), (12, 17)):
            scene.fix_box((x0, y0, -2), (x1, y1, 2))
    rod = scene.add_tool(vdbclay.Tool.capsule((0, 0, 3.5), (0, 0, 20), 3.5), position=(0, 0, 2.0))
    run = Experiment("hole_plate", clay, out, views=("+z", "-y"))
    run.move_along(scene, rod, (0, 0, 2.0), (0, 0, -18.0), steps=80)
    run.finish()


def thick_fluid_block(out):
    clay = vdbclay.Clay()
    clay.add_box((-12.5, -12.5, -6.5), (12.5, 12.5, 6.5))
    scene = vdbclay.Scene(clay, fluidity=0.2)
    scene.fix_box((-13, -13, -7), (-10, 13, 7))
    scene.fix_box((10, -13, -7), (13, 13, 7))
    rod = scene.add_tool(vdbclay.Tool.cylinder((0, 0, 0), (0, 0, 24), 3.0), position=(0, 0, 7.5))
    run = Experiment("hole_block_fluid", clay, out, views=("-z", "-y"))
    run.move_along(scene, rod, (0, 0, 7.5), (0, 0, -10.5), steps=72)
    run.finish()


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--out", default="out")
    args = parser.parse_args()
    thin_plate(args.out)
    thick_fluid_block(args.out)


if __name__ == "__main__":
    main()
