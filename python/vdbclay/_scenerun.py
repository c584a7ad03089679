"""Runs a validated scene file (vdbclay.scenefile): builds the clay and the scene, applies the actions
in order, each through the Python API's own call, and writes the outputs."""

from __future__ import annotations

import dataclasses
import logging
import pathlib
import time
from typing import Any, Callable, Optional

import numpy as np

from ._core import Camera, Clay, Scene, Tool
from .render import render, turntable
from .scenefile import SceneSpec

log = logging.getLogger("vdbclay.scene")


@dataclasses.dataclass
class RunResult:
    """What a run made: the clay and the scene as the last action left them, one statistics dict per
    scene step (Scene.step's keys, plus "action": the action's index and "wall_ms": the step's wall
    time), the paths written, and the spec run."""
    clay: Clay
    scene: Scene
    steps: list[dict]
    outputs: list[pathlib.Path]
    spec: SceneSpec

    def summary(self) -> dict[str, Any]:
        """Steps, steps per second while the tools touched the clay, the worst relative mass drift."""
        contact = [s for s in self.steps if s["contact"]]
        seconds = sum(s["wall_ms"] for s in contact) / 1e3
        mass0 = self.steps[0]["mass_before"] if self.steps else self.clay.mass()
        drift = max((abs(s["mass_after"] - mass0) / mass0 for s in self.steps), default=0.0) if mass0 else 0.0
        return {"steps": len(self.steps), "contact_steps": len(contact),
                "steps_per_second_in_contact": len(contact) / seconds if seconds > 0 else float("nan"),
                "worst_mass_drift": drift, "mass": self.clay.mass(),
                "seconds": sum(s["wall_ms"] for s in self.steps) / 1e3}


def read_mesh(path: pathlib.Path) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (#V,3) float64, faces (#F,3) int64) of a closed mesh file: OBJ read here (polygons
    fanned into triangles), other formats through trimesh when it is installed."""
    if path.suffix.lower() == ".obj":
        vertices, faces = [], []
        for line in path.read_text(encoding="utf-8").splitlines():
            fields = line.split()
            if fields and fields[0] == "v":
                vertices.append([float(v) for v in fields[1:4]])
            elif fields and fields[0] == "f":
                corners = [int(f.split("/")[0]) for f in fields[1:]]
                corners = [c - 1 if c > 0 else len(vertices) + c for c in corners]
                faces += [(corners[0], corners[k], corners[k + 1]) for k in range(1, len(corners) - 1)]
        return np.asarray(vertices, dtype=np.float64).reshape(-1, 3), np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    try:
        import trimesh
    except ImportError:
        raise ImportError(f"reading {path.name} needs trimesh (pip install 'vdbclay[trimesh]'); .obj needs nothing")
    mesh = trimesh.load(str(path), force="mesh")
    return np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int64)


class _Runner:
    """One run: the spec's lengths scaled to world units, the tools by name, the cameras kept."""

    def __init__(self, spec: SceneSpec, out_dir: pathlib.Path, write_outputs: bool, bar):
        self.spec, self.out, self.write, self.bar = spec, out_dir, write_outputs, bar
        self.unit = spec.clay.size if spec.clay.units == "voxels" else 1.0
        self.tools: dict[str, int] = {}
        self.steps: list[dict] = []
        self.outputs: list[pathlib.Path] = []
        self.cameras: dict[tuple, Camera] = {}
        self.clay = self.build_clay()
        self.scene = self.build_scene()

    def length(self, value):
        """A length or a point of the file in world units."""
        return None if value is None else (tuple(v * self.unit for v in value) if isinstance(value, tuple)
                                           else value * self.unit)

    def build_clay(self) -> Clay:
        c = self.spec.clay
        origin = self.length(c.origin) or (0.0, 0.0, 0.0)
        clay = Clay.load(str(self.spec.resolve(c.vdb))) if c.vdb else Clay(voxel_size=c.size, iso=c.iso, origin=origin)
        for edit in c.shapes:
            self.sculpt(clay, edit)
        log.info("clay: %d active voxels, mass %.2f", clay.active_voxel_count(), clay.mass())
        return clay

    def sculpt(self, clay: Clay, edit):
        """One of Clay's sculpting calls, with the edit's keywords."""
        kwargs = {"strength": edit.strength} if edit.strength is not None else {}
        if edit.kind.endswith("_mesh"):
            vertices, faces = read_mesh(self.spec.resolve(edit.path))
            getattr(clay, edit.kind)(vertices * self.unit, faces, **kwargs)
        elif edit.kind.endswith("_sphere"):
            getattr(clay, edit.kind)(self.length(edit.center), self.length(edit.radius), **kwargs)
        elif edit.kind.endswith("_box"):
            getattr(clay, edit.kind)(self.length(edit.min_corner), self.length(edit.max_corner), **kwargs)
        else:
            getattr(clay, edit.kind)(self.length(edit.a), self.length(edit.b), self.length(edit.radius), **kwargs)

    def make_tool(self, spec) -> Tool:
        shape = spec.shape
        body = getattr(spec, shape)
        if shape == "sphere":
            return Tool.sphere(self.length(body.radius))
        if shape == "box":
            return Tool.box(self.length(body.min_corner), self.length(body.max_corner))
        if shape in ("capsule", "cylinder"):
            return getattr(Tool, shape)(self.length(body.a), self.length(body.b), self.length(body.radius))
        if shape == "mesh":
            vertices, faces = read_mesh(self.spec.resolve(body.path))
            return Tool.from_mesh(vertices * self.unit, faces)
        return Tool.from_clay(Clay.load(str(self.spec.resolve(body.path))))

    def add_tool(self, spec):
        self.tools[spec.name] = self.scene.add_tool(self.make_tool(spec), position=self.length(spec.position),
                                                    rotation=spec.rotation, static=spec.static)

    def build_scene(self) -> Scene:
        s = self.spec.scene
        self.scene = Scene(self.clay, **s.settings())
        self.scene.undoable = s.undoable
        self.scene.set_count_components(s.count_components)
        for box in s.fixed_boxes:
            self.scene.fix_box(self.length(box.min_corner), self.length(box.max_corner))
        for tool in s.tools:
            self.add_tool(tool)
        return self.scene

    def timed_step(self, index: int, call: Callable[[], dict]):
        start = time.perf_counter()
        stats = call()
        stats["wall_ms"] = (time.perf_counter() - start) * 1e3
        stats["action"] = index
        self.steps.append(stats)
        self.bar.update(1)
        log.debug("step %d (action %d): %.1f ms, contact %s, mass %.4f", len(self.steps), index, stats["wall_ms"],
                  stats["contact"], stats["mass_after"])

    def move(self, index: int, action):
        tool = self.tools[action.tool]
        start, rotation = self.scene.pose(tool)
        start = np.asarray(start, dtype=float)
        end = np.asarray(self.length(action.to), dtype=float) if action.to is not None else \
            start + np.asarray(self.length(action.by), dtype=float)
        held = action.rotation if action.rotation is not None else rotation
        for i in range(1, action.steps + 1):
            position = tuple(start + (end - start) * (i / action.steps))
            self.timed_step(index, lambda: self.scene.move_tool(tool, position=position, rotation=held))

    def picture(self, picture) -> Optional[pathlib.Path]:
        """A PNG from a direction; its camera is framed on the clay (with room for the matter to move)
        at the first picture from that direction and kept, so that the pictures compare."""
        key = (tuple(picture.direction), picture.width, picture.height)
        if key not in self.cameras:
            lo, hi = (np.asarray(c) for c in self.clay.bounds())
            pad = 0.15 * (hi - lo)
            self.cameras[key] = Camera.framing(tuple(lo - pad), tuple(hi + pad), width=picture.width,
                                               height=picture.height, direction=picture.direction)
        if not self.write:
            return None
        path = self.out / picture.path.format(name=self.spec.name, step=len(self.steps))
        render(self.clay, path, self.cameras[key], width=picture.width, height=picture.height)
        self.outputs.append(path)
        return path

    def apply(self, index: int, action):
        kind = action.kind
        if kind == "move":
            self.move(index, action)
        elif kind == "step":
            for _ in range(action.count):
                self.timed_step(index, self.scene.step)
        elif kind in ("undo", "redo"):
            for _ in range(action.count):
                if not getattr(self.scene, kind)():
                    log.warning("action %d: nothing to %s", index, kind)
        elif kind == "add_tool":
            self.add_tool(action)
        elif kind == "remove_tool":
            self.scene.remove_tool(self.tools.pop(action.tool))
        elif kind == "configure":
            self.scene.configure(**dict(action.model_extra or {}))
        elif kind == "picture":
            self.picture(action)
        else:
            self.sculpt(self.clay, action)

    def write_outputs(self):
        o = self.spec.outputs
        if o.vdb is not None:
            self.saved(self.out / o.vdb, lambda path: self.clay.save(str(path)))
        if o.meshes:
            mesh = self.clay.mesh()
            for m in o.meshes:
                options = {} if isinstance(m, str) else {"up_axis": m.up_axis, "scale": m.scale, "name": m.name}
                self.saved(self.out / (m if isinstance(m, str) else m.path), lambda p: mesh.save(str(p), **options))
        for picture in o.pictures:
            self.picture(picture)
        if o.turntable is not None:
            t = o.turntable
            lo, hi = self.clay.bounds()
            camera = Camera.framing(lo, hi, width=t.width, height=t.height, direction=t.direction)
            self.saved(self.out / t.path, lambda p: turntable(self.clay, p, frames=t.frames, camera=camera,
                                                              width=t.width, height=t.height))

    def saved(self, path: pathlib.Path, write: Callable[[pathlib.Path], Any]):
        write(path)
        self.outputs.append(path)
        log.info("wrote %s", path)


def total_steps(spec: SceneSpec) -> int:
    """The scene steps a spec's actions run (the progress bar's length)."""
    return sum(a.steps if a.kind == "move" else a.count if a.kind == "step" else 0 for a in spec.actions)


def run(spec: SceneSpec, *, progress: bool = False, write_outputs: bool = True, out_dir=None) -> RunResult:
    """Builds the clay and the scene of `spec`, applies its actions in order, writes its outputs under
    out_dir (None: the spec's outputs.directory, relative to the working directory) unless
    write_outputs is False, and returns a RunResult. progress: a tqdm bar, shown once a run has taken
    a second."""
    from tqdm.auto import tqdm
    out = pathlib.Path(spec.outputs.directory if out_dir is None else out_dir)
    if write_outputs:
        out.mkdir(parents=True, exist_ok=True)
    with tqdm(total=total_steps(spec), disable=not progress, delay=1.0, unit="step", desc=spec.name) as bar:
        runner = _Runner(spec, out, write_outputs, bar)
        for index, action in enumerate(spec.actions):
            runner.apply(index, action)
    if write_outputs:
        runner.write_outputs()
    return RunResult(clay=runner.clay, scene=runner.scene, steps=runner.steps, outputs=runner.outputs, spec=spec)
