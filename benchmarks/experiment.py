"""Helpers for the scripts that reproduce the paper's results: run steps, keep a few frames as
shaded pictures, follow the run with the fast heightfield view, write the final mesh, and report
the figures (steps per second, mass drift, heightfield update time)."""

from __future__ import annotations

import pathlib
import time

import numpy as np

from vdbclay import Camera, HeightfieldView, RenderPolicy, render

# The side each view looks from, tilted a little so that relief reads in the picture.
_VIEW_DIRECTIONS = {
    "+z": (0.25, -0.45, 1.0), "-z": (0.25, 0.45, -1.0),
    "+y": (0.35, 1.0, 0.45), "-y": (0.35, -1.0, 0.45),
    "+x": (1.0, 0.35, 0.45), "-x": (-1.0, -0.35, 0.45),
}


class Experiment:
    """Records one deformation experiment under out_dir with file names starting with `name`."""

    def __init__(self, name: str, clay, out_dir: str | pathlib.Path, views=("+z",)):
        self.name = name
        self.clay = clay
        self.out = pathlib.Path(out_dir)
        self.out.mkdir(parents=True, exist_ok=True)
        self.views = views
        self.mass0 = clay.mass()
        self.worst_drift = 0.0
        self.steps = 0
        self.contact_seconds = 0.0
        self.contact_steps = 0
        self.frames = 0
        self.cameras = {}
        # The paper's fast view during interaction, kept up to date after every step (section 4.3).
        self.view = HeightfieldView(clay, axis=views[0])
        self.view.update()
        self.view_ms = []
        # The switch of section 4.2 between marching cubes and the heightfield, fed with the measured
        # times. Marching cubes here remeshes the whole clay (no incremental mesher yet), so its time
        # per marked cell is an upper bound and the policy leans to the heightfield.
        self.policy = RenderPolicy(frame_budget_ms=40.0)
        self.modes = {"marching_cubes": 0, "heightfield": 0}

    def step(self, run):
        """Runs one step (a callable returning the step's statistics) and tracks its figures."""
        start = time.perf_counter()
        stats = run()
        elapsed = time.perf_counter() - start
        self.policy.record_simulation(elapsed * 1e3)
        self.steps += 1
        if stats["contact"]:
            self.contact_seconds += elapsed
            self.contact_steps += 1
        self.worst_drift = max(self.worst_drift, abs(stats["mass_after"] - self.mass0) / self.mass0)
        return stats

    def move_along(self, scene, tool, start, end, steps: int, frames: int = 4):
        """Moves `tool` in a straight line from `start` to `end` in `steps` steps (one scene step
        each), writing a frame before the first and `frames` more evenly spaced along the way."""
        start, end = np.asarray(start, dtype=float), np.asarray(end, dtype=float)
        self.frame()
        every = max(1, steps // frames)
        for i in range(1, steps + 1):
            position = tuple(start + (end - start) * (i / steps))
            stats = self.step(lambda: scene.move_tool(tool, position=position))
            self.draw(stats)
            if i % every == 0:
                self.frame()

    def draw(self, stats):
        """Updates the surface the policy chooses for this frame, as an interactive session would."""
        dirty = stats["cells_touched"]
        mode = self.policy.choose(dirty, stats["contact"])
        self.modes[mode] += 1
        if mode == "marching_cubes" and dirty > 0:  # nothing marked: the last mesh is current
            start = time.perf_counter()
            self.clay.mesh()
            self.policy.record_marching_cubes((time.perf_counter() - start) * 1e3, dirty)
        # The heightfield follows every step, so that its cache stays small to update.
        ms = self.view.update()["ms"]
        self.view_ms.append(ms)
        if mode == "heightfield":
            self.policy.record_heightfield(ms)

    def camera(self, view: str) -> Camera:
        """The camera of a view, framed on the clay at its first frame (with room for the matter to
        move) and kept for the later frames so that they compare."""
        if view not in self.cameras:
            lo, hi = (np.asarray(c) for c in self.clay.bounds())
            pad = 0.15 * (hi - lo)
            self.cameras[view] = Camera.framing(tuple(lo - pad), tuple(hi + pad), width=480, height=360,
                                                direction=_VIEW_DIRECTIONS[view])
        return self.cameras[view]

    def frame(self):
        """Writes a shaded picture of the clay from each view."""
        for view in self.views:
            tag = view.replace("+", "p").replace("-", "m")
            render(self.clay, self.out / f"{self.name}_{tag}_{self.frames:02d}.png", self.camera(view),
                   width=480, height=360)
        self.frames += 1

    def finish(self):
        """Writes the final mesh and prints the figures."""
        mesh = self.clay.mesh()
        mesh.save(str(self.out / f"{self.name}.glb"))
        mesh.save(str(self.out / f"{self.name}.obj"))
        rate = self.contact_steps / self.contact_seconds if self.contact_seconds > 0 else float("nan")
        view_ms = float(np.median(self.view_ms)) if self.view_ms else float("nan")
        print(f"{self.name}: {self.steps} steps, {rate:.1f} steps/s in contact, worst mass drift "
              f"{self.worst_drift:.2e}, {len(mesh.faces)} triangles, {self.frames} frames, heightfield "
              f"update {view_ms:.2f} ms a step; frames drawn with marching cubes / heightfield: "
              f"{self.modes['marching_cubes']} / {self.modes['heightfield']}")
        return rate
