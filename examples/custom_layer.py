"""A layer written in Python, in the pipeline beside the built-in ones: after the three layers of
each step it measures the clay (its mass, the surface's height under the tool) and reports that it changed nothing,
so the scene keeps tracking only the cells the built-in layers moved. The built-in layers'
parameters are read and set by name from their descriptions.

    python examples/custom_layer.py --out out
"""

import argparse
import pathlib

import numpy as np

import vdbclay


class MassRecorder:
    """Records the mass and the surface's height under the finger after each step's layers have run."""

    # It changes no cell and says so: returning an empty list of cells keeps the scene incremental
    # (a layer that does not declare it makes the scene compare the whole clay after each step).
    reports_every_change = True
    name = "mass_recorder"

    def __init__(self):
        self.masses, self.tops = [], []

    def __call__(self, clay, info):
        self.masses.append(clay.mass())
        column = clay.to_dense((0, 0, 0), (0, 0, 12))[0, 0]  # under the finger
        self.tops.append(int(np.flatnonzero(column >= clay.iso).max()))
        return np.empty((0, 3), dtype=np.int32)


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--out", default="out")
    args = parser.parse_args()
    clay = vdbclay.Clay()
    clay.add_box((-8.5, -8.5, -0.5), (8.5, 8.5, 7.5))
    scene = vdbclay.Scene(clay, fluidity=0.8)
    scene.add_tool(vdbclay.Tool.box((-12, -12, -4), (12, 12, -0.5)), static=True)
    finger = scene.add_tool(vdbclay.Tool.sphere(3.0), position=(0, 0, 11.0))

    # Parameters by name, checked by the layer that declares them.
    mass = scene.layers["mass_conservation"].params
    mass["excess_threshold"] = 1.02
    try:
        mass["excess_threshold"] = 0.5
    except ValueError as error:
        print(f"refused: {error}")
    print(f"excess_threshold is {mass['excess_threshold']}")

    recorder = MassRecorder()
    scene.add_layer(recorder)
    print("pipeline:", " -> ".join(scene.layers))
    for i in range(1, 13):
        stats = scene.move_tool(finger, position=(0, 0, 11.0 - 0.25 * i))
    drift = max(abs(m - recorder.masses[0]) for m in recorder.masses) / recorder.masses[0]
    print(f"{len(recorder.masses)} steps recorded: mass {recorder.masses[-1]:.3f} (worst drift {drift:.1e}), "
          f"surface under the finger from z = {recorder.tops[0]} to {recorder.tops[-1]}")
    print("last step, per layer:", {name: round(figures["ms"], 2) for name, figures in stats["layers"].items()})
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "custom_layer_mass.csv").write_text(
        "step,mass,surface_z\n"
        + "".join(f"{i + 1},{m:.6f},{t}\n" for i, (m, t) in enumerate(zip(recorder.masses, recorder.tops))))
    print(f"wrote {out / 'custom_layer_mass.csv'}")


if __name__ == "__main__":
    main()
