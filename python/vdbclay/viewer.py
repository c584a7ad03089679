"""A live viewer of a scene in the browser (viser, the optional extra `vdbclay[viewer]`).

    viewer = vdbclay.view("examples/scenes/folds.yaml")   # or a SceneSpec, or a Scene (vdbclay.viewer.view)
    # open http://127.0.0.1:8080: drag the tool's gizmo, move the sliders, undo and redo

The clay's surface is kept by an IncrementalMesher (only the chunks a step reached are meshed again)
and sent after every step; the moving tool has a transform gizmo; sliders set fluidity and the
layers' thresholds (Scene.configure); buttons undo and redo (Scene.undo / redo) and play the file's
actions; the last step's statistics are shown. One worker thread runs the steps, so that a drag
never blocks the page: a drag sets a target and the worker walks the tool to it in steps of at most
`max_step` voxels. It listens on 127.0.0.1 unless another host is given.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import pathlib
import threading
import time
from typing import Optional, Union

import numpy as np

from ._core import IncrementalMesher, Scene

log = logging.getLogger("vdbclay.view")

CLAY_COLOR = (214, 160, 112)
TOOL_COLOR = (90, 140, 220)


@dataclasses.dataclass
class Frame:
    """One viewer frame: the step, the mesh update and the send to the browser, in milliseconds."""
    step_ms: float
    mesh_ms: float
    send_ms: float
    triangles: int

    @property
    def total_ms(self) -> float:
        return self.step_ms + self.mesh_ms + self.send_ms


def _viser():
    try:
        import viser
    except ImportError:
        raise ImportError("the viewer needs viser: pip install 'vdbclay[viewer]'") from None
    return viser


def _sphere_mesh(radius: float, rings: int = 12, segments: int = 24):
    """(vertices, faces) of a UV sphere, for the drawing of a round tool."""
    theta = np.linspace(0, np.pi, rings + 1)
    phi = np.linspace(0, 2 * np.pi, segments, endpoint=False)
    t, p = np.meshgrid(theta, phi, indexing="ij")
    vertices = radius * np.stack([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)], -1).reshape(-1, 3)
    faces = []
    for i in range(rings):
        for j in range(segments):
            a, b = i * segments + j, i * segments + (j + 1) % segments
            faces += [(a, a + segments, b), (b, a + segments, b + segments)]
    return vertices.astype(np.float32), np.asarray(faces, dtype=np.uint32)


def _segment_mesh(a, b, radius: float, segments: int = 24):
    """(vertices, faces) of a closed cylinder around a-b, for capsules and cylinders."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    axis = b - a
    axis /= max(np.linalg.norm(axis), 1e-12)
    u = np.cross(axis, (1, 0, 0) if abs(axis[0]) < 0.9 else (0, 1, 0))
    u /= np.linalg.norm(u)
    v = np.cross(axis, u)
    angles = np.linspace(0, 2 * np.pi, segments, endpoint=False)
    ring = radius * (np.cos(angles)[:, None] * u + np.sin(angles)[:, None] * v)
    vertices = np.vstack([a + ring, b + ring, [a, b]]).astype(np.float32)
    faces = []
    for j in range(segments):
        k = (j + 1) % segments
        faces += [(j, k, k + segments), (j, k + segments, j + segments),
                  (2 * segments, k, j), (2 * segments + 1, j + segments, k + segments)]
    return vertices, np.asarray(faces, dtype=np.uint32)


def tool_drawing(tool_spec, unit: float = 1.0, resolve=pathlib.Path):
    """(vertices, faces) drawing a scene file's tool in its own frame (world units); resolve: a mesh
    tool's path to its file."""
    shape = tool_spec.shape
    body = getattr(tool_spec, shape)
    if shape == "sphere":
        return _sphere_mesh(body.radius * unit)
    if shape in ("capsule", "cylinder"):
        return _segment_mesh(np.multiply(body.a, unit), np.multiply(body.b, unit), body.radius * unit)
    if shape == "box":
        lo, hi = np.multiply(body.min_corner, unit), np.multiply(body.max_corner, unit)
        corners = np.array([[(lo, hi)[i & 1][0], (lo, hi)[i >> 1 & 1][1], (lo, hi)[i >> 2 & 1][2]] for i in range(8)])
        quads = [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)]
        faces = [t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))]
        return corners.astype(np.float32), np.asarray(faces, dtype=np.uint32)
    if shape == "mesh":
        from ._scenerun import read_mesh
        vertices, faces = read_mesh(resolve(body.path))
        return (vertices * unit).astype(np.float32), faces.astype(np.uint32)
    return _sphere_mesh(2.0 * unit)  # a clay tool: a marker at its origin


def _slider_range(spec: dict) -> tuple[float, float]:
    """A slider's range from a parameter's allowed interval ("[0, 1]", "(0, 1)", "[1, inf)"): open
    ends stepped in by a hundredth, an infinite end at twice the default (at least one above the low end)."""
    low_text, high_text = (part.strip() for part in spec["allowed"][1:-1].split(","))
    low, high = float(low_text), float(high_text)
    if math.isinf(high):
        high = max(2.0 * float(spec["default"]), low + 1.0)
    span = high - low
    if spec["allowed"].startswith("("):
        low += span / 100
    if spec["allowed"].endswith(")") and not high_text.endswith("inf"):
        high -= span / 100
    return low, high


def slider_parameters(scene: Scene) -> dict[str, tuple[float, float, float]]:
    """The layers' real parameters the viewer gives a slider, fluidity and the thresholds:
    name -> (low, high, value now)."""
    chosen = {}
    for layer in scene.layers.names():
        for spec in scene.layers[layer].params.describe():
            name = spec["name"]
            if (name == "fluidity" or "threshold" in name) and spec["type"] == "real" and name not in chosen:
                chosen[name] = (*_slider_range(spec), float(spec["value"]))
    return chosen


class Viewer:
    """A viser server showing one scene; see the module's documentation."""

    def __init__(self, scene: Scene, tool: Optional[int], *, host: str = "127.0.0.1", port: int = 8080,
                 tool_drawing_mesh=None, actions=None, max_step: float = 0.5, chunk_size: int = 32):
        viser = _viser()
        self.scene, self.clay, self.tool, self.host = scene, scene.clay, tool, host
        self.max_step = max_step * self.clay.voxel_size
        self.frames: list[Frame] = []
        self.last_stats: dict = {}
        self._actions = list(actions or [])
        self._lock = threading.Lock()          # the scene, the mesher and the frames
        self._wake = threading.Condition()
        self._target: Optional[np.ndarray] = None
        self._stop = False
        self.server = viser.ViserServer(host=host, port=port, verbose=False)
        self.port = self.server.get_port()
        self.mesher = IncrementalMesher(self.clay, chunk_size=chunk_size)
        mesh = self.mesher.update()
        self.server.scene.set_up_direction("+z")
        self.mesh_handle = self.server.scene.add_mesh_simple("/clay", mesh.vertices, mesh.faces, color=CLAY_COLOR)
        self._add_tool(tool_drawing_mesh)
        self._add_gui()
        self.server.on_client_connect(self._frame_camera)
        self._worker = threading.Thread(target=self._work, name="vdbclay-viewer", daemon=True)
        self._worker.start()

    # -- the scene in the page ------------------------------------------------------------------------
    def _add_tool(self, drawing):
        self.gizmo = None
        if self.tool is None:
            return
        position, _ = self.scene.pose(self.tool)
        size = float(np.max(np.subtract(*self.clay.bounds()[::-1]))) if self.clay.bounds() else 10.0
        self.gizmo = self.server.scene.add_transform_controls("/tool", scale=0.25 * size, position=position,
                                                              disable_rotations=True)
        vertices, faces = drawing if drawing is not None else _sphere_mesh(self.clay.voxel_size * 2)
        self.server.scene.add_mesh_simple("/tool/shape", vertices, faces, color=TOOL_COLOR, opacity=0.6)
        self.gizmo.on_update(self._on_gizmo)

    def _on_gizmo(self, event):
        # The gizmo also reports poses the viewer set itself (after an undo): a target where the tool
        # already is asks for no step.
        with self._lock:
            here = np.asarray(self.scene.pose(self.tool)[0], dtype=float)
        if not np.allclose(np.asarray(event.target.position, dtype=float), here, atol=1e-6):
            self.drag_to(event.target.position)

    def _add_gui(self):
        gui = self.server.gui
        self.sliders = {}
        for name, (low, high, value) in slider_parameters(self.scene).items():
            slider = gui.add_slider(name, min=low, max=high, step=(high - low) / 100, initial_value=value)
            slider.on_update(lambda event, name=name: self.configure(**{name: float(event.target.value)}))
            self.sliders[name] = slider
        gui.add_button("Undo").on_click(lambda _: self.undo())
        gui.add_button("Redo").on_click(lambda _: self.redo())
        if self._actions:
            gui.add_button("Play the file's actions").on_click(lambda _: self.play())
        self.stats_text = gui.add_markdown("no step yet")

    def _frame_camera(self, client):
        """Points a new page's camera at the clay from the front right, above, at three times its size."""
        bounds = self.clay.bounds()
        if bounds is None:
            return
        lo, hi = np.asarray(bounds[0]), np.asarray(bounds[1])
        centre, size = (lo + hi) / 2, float(np.linalg.norm(hi - lo))
        client.camera.up_direction = (0.0, 0.0, 1.0)
        client.camera.position = tuple(centre + size * np.array([0.45, -1.2, 0.7]))
        client.camera.look_at = tuple(centre)

    def _send_mesh(self) -> tuple[float, float, int]:
        """Meshes what changed and sends it; (mesh ms, send ms, triangles)."""
        start = time.perf_counter()
        mesh = self.mesher.update()
        meshed = time.perf_counter()
        vertices = np.asarray(mesh.vertices, dtype=np.float32)
        faces = np.asarray(mesh.faces, dtype=np.uint32)
        with self.server.atomic():
            self.mesh_handle.vertices = vertices
            self.mesh_handle.faces = faces
        self.server.flush()
        sent = time.perf_counter()
        return (meshed - start) * 1e3, (sent - meshed) * 1e3, len(faces)

    def _show(self, stats: dict, frame: Optional[Frame]):
        lines = [f"**step {len(self.frames)}**"]
        if frame is not None:
            lines.append(f"frame {frame.total_ms:.1f} ms: step {frame.step_ms:.1f}, mesh {frame.mesh_ms:.1f}, "
                         f"send {frame.send_ms:.1f}; {frame.triangles} triangles")
        for key in ("contact", "mass_after", "cells_touched", "substeps", "components"):
            if key in stats:
                value = stats[key]
                lines.append(f"{key}: {value:.4f}" if isinstance(value, float) else f"{key}: {value}")
        self.stats_text.content = "  \n".join(lines)

    # -- what the page (or Python) asks ----------------------------------------------------------------
    def step_to(self, position) -> dict:
        """One step moving the tool to `position` (world), then the mesh update and the send."""
        with self._lock:
            start = time.perf_counter()
            _, rotation = self.scene.pose(self.tool)
            stats = self.scene.move_tool(self.tool, position=tuple(float(v) for v in position), rotation=rotation)
            step_ms = (time.perf_counter() - start) * 1e3
            mesh_ms, send_ms, triangles = self._send_mesh()
            frame = Frame(step_ms, mesh_ms, send_ms, triangles)
            self.frames.append(frame)
            self.last_stats = stats
            self._show(stats, frame)
            return stats

    def drag_to(self, position):
        """Sets the tool's target (what the gizmo calls): the worker walks the tool there."""
        with self._wake:
            self._target = np.asarray(position, dtype=float)
            self._wake.notify()

    def wait_idle(self, timeout: float = 60.0) -> bool:
        """Waits until the tool has reached its target; False on timeout."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            with self._wake:
                if self._target is None and not getattr(self, "_busy", False):
                    return True
            time.sleep(0.01)
        return False

    def _work(self):
        while True:
            with self._wake:
                while self._target is None and not self._stop:
                    self._wake.wait()
                if self._stop:
                    return
                target, self._busy = self._target, True
            try:
                self._walk(target)
            except Exception:  # noqa: BLE001 (a failed step is shown and logged; the viewer goes on)
                log.exception("a step of the viewer failed")
            finally:
                with self._wake:
                    if self._target is target:
                        self._target = None
                    self._busy = False

    def _walk(self, target: np.ndarray):
        """Steps the tool towards `target` in moves of at most max_step, until it is there or a new
        target arrives (the newest drag wins)."""
        while True:
            current = np.asarray(self.scene.pose(self.tool)[0], dtype=float)
            gap = target - current
            distance = float(np.linalg.norm(gap))
            if distance < 1e-9:
                return
            step = gap if distance <= self.max_step else gap * (self.max_step / distance)
            self.step_to(current + step)
            with self._wake:
                if self._target is not target:
                    return

    def configure(self, **settings):
        with self._lock:
            self.scene.configure(**settings)

    def _history(self, name: str) -> bool:
        with self._lock:
            done = getattr(self.scene, name)()
            mesh_ms, send_ms, triangles = self._send_mesh()
            if self.gizmo is not None:
                self.gizmo.position = tuple(self.scene.pose(self.tool)[0])
            self._show({}, Frame(0.0, mesh_ms, send_ms, triangles))
            return done

    def undo(self) -> bool:
        return self._history("undo")

    def redo(self) -> bool:
        return self._history("redo")

    def play(self):
        """Plays the scene file's moves of the viewer's tool (others' actions are skipped)."""
        threading.Thread(target=self._play, daemon=True).start()

    def _play(self):
        for action in self._actions:
            if action.kind == "move":
                for position in action.positions:
                    self.step_to(position)
                    if self.gizmo is not None:
                        self.gizmo.position = tuple(position)

    def serve_forever(self):
        try:
            while not self._stop:
                time.sleep(0.5)
        except KeyboardInterrupt:
            pass
        finally:
            self.close()

    def close(self):
        with self._wake:
            self._stop = True
            self._wake.notify()
        self.server.stop()


@dataclasses.dataclass
class _PlannedMove:
    kind: str
    positions: list


def _from_spec(spec, host, port, play: bool, **options) -> Viewer:
    """Builds the spec's clay and scene (no action run) and a viewer on its first moving tool."""
    from ._scenerun import _Runner
    from tqdm.auto import tqdm
    with tqdm(disable=True) as bar:
        runner = _Runner(spec, out_dir=None, write_outputs=False, bar=bar)
    moving = [t for t in spec.scene.tools if not t.static]
    tool_spec = moving[0] if moving else None
    tool = runner.tools[tool_spec.name] if tool_spec else None
    drawing = None
    if tool_spec is not None:
        drawing = tool_drawing(tool_spec, runner.unit, spec.resolve)
    planned = _plan_moves(spec, runner, tool_spec)
    viewer = Viewer(runner.scene, tool, host=host, port=port, tool_drawing_mesh=drawing, actions=planned, **options)
    viewer.spec = spec
    if play and planned:
        viewer.play()
    return viewer


def _plan_moves(spec, runner, tool_spec) -> list:
    """The positions of the file's moves of the viewer's tool, in world units, in order."""
    if tool_spec is None:
        return []
    current = np.asarray(runner.length(tool_spec.position), dtype=float)
    planned = []
    for action in spec.actions:
        if action.kind != "move" or action.tool != tool_spec.name:
            continue
        end = np.asarray(runner.length(action.to), float) if action.to is not None else \
            current + np.asarray(runner.length(action.by), float)
        positions = [tuple(current + (end - current) * (i / action.steps)) for i in range(1, action.steps + 1)]
        planned.append(_PlannedMove("move", positions))
        current = end
    return planned


def view(subject: Union[str, "object"], *, tool: Optional[int] = None, host: str = "127.0.0.1", port: int = 8080,
         play: bool = False, **options) -> Viewer:
    """Serves a live viewer and returns it (the server runs in the background; Viewer.close stops it).

    subject: a scene file's path, a SceneSpec (its clay and scene are built, its moves of the first
    moving tool played when `play`), or a Scene (`tool`: the id of the tool the gizmo drives).
    host: 127.0.0.1 (this machine only) unless told otherwise. options: max_step (voxels a step, 0.5),
    chunk_size (the IncrementalMesher's, 32)."""
    if isinstance(subject, Scene):
        return Viewer(subject, tool, host=host, port=port, **options)
    from . import scenefile
    spec = subject if isinstance(subject, scenefile.SceneSpec) else scenefile.load(subject)
    return _from_spec(spec, host, port, play, **options)
