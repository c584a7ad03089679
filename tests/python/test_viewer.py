"""The live viewer (vdbclay.view) driven in a real headless Chromium: the page loads, the tool moves
through the viewer's drag path (what its gizmo calls), the clay changes, and the mesh in the page
changes (its buffers and the page's own render); Undo and Redo pressed in the page undo and redo the
step. Skipped where viser, Playwright or a chromium executable is absent (run.sh test installs them)."""

from __future__ import annotations

import hashlib
import shutil
import time

import numpy as np
import pytest

import vdbclay

viser = pytest.importorskip("viser", reason="the viewer needs viser (pip install 'vdbclay[viewer]')")
playwright = pytest.importorskip("playwright.sync_api", reason="the browser test needs Playwright for Python")
CHROMIUM = next((shutil.which(n) for n in ("chromium", "chromium-browser") if shutil.which(n)), None)
pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="no chromium executable (Debian's chromium package)")

SCENE = """\
name: viewer-test
clay:
  shapes: [{add_box: {min_corner: [-10, -10, -3], max_corner: [10, 10, 3]}}]
scene:
  fluidity: 0.5
  fixed_boxes: [{min_corner: [-11, -11, -4], max_corner: [11, 11, -2]}]
  tools: [{name: finger, sphere: {radius: 3}, position: [0, 0, 7]}]
actions:
  - move: {tool: finger, by: [0, 0, -5], steps: 10}
"""


def density_hash(clay) -> str:
    lo, hi = clay.bounds()
    lo = tuple(int(np.floor(v)) - 1 for v in lo)
    hi = tuple(int(np.ceil(v)) + 1 for v in hi)
    return hashlib.sha256(clay.to_dense(lo, hi).tobytes()).hexdigest()


def buffer_hash(handle) -> str:
    return hashlib.sha256(np.ascontiguousarray(handle.vertices).tobytes()
                          + np.ascontiguousarray(handle.faces).tobytes()).hexdigest()


def sorted_rows(array):
    array = np.asarray(array)
    return array[np.lexsort(array.T[::-1])]


def wait_for(predicate, timeout=30.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.05)
    return False


@pytest.fixture
def page_and_viewer(tmp_path):
    path = tmp_path / "scene.yaml"
    path.write_text(SCENE)
    viewer = vdbclay.view(path, port=0)
    try:
        with playwright.sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, headless=True)
            page = browser.new_page(viewport={"width": 640, "height": 480})
            page.goto(f"http://127.0.0.1:{viewer.port}")
            assert wait_for(lambda: len(viewer.server.get_clients()) == 1), "the page never connected"
            yield page, viewer
            browser.close()
    finally:
        viewer.close()


def page_render(viewer):
    client = next(iter(viewer.server.get_clients().values()))
    return client.get_render(height=240, width=320, transport_format="png", timeout=30).astype(np.int16)


def test_the_page_shows_the_clay_and_follows_a_drag_undo_and_redo(page_and_viewer):
    page, viewer = page_and_viewer
    assert viewer.host == "127.0.0.1"  # this machine only unless told otherwise
    page.get_by_role("button", name="Undo").wait_for(timeout=30_000)
    assert page.get_by_text("fluidity").count() >= 1 and page.get_by_text("tension_threshold").count() >= 1
    before = (density_hash(viewer.clay), buffer_hash(viewer.mesh_handle), len(viewer.mesh_handle.vertices))
    mass = viewer.clay.mass()
    shown_before = page_render(viewer)

    viewer.drag_to((0.0, 0.0, 1.5))  # what the gizmo's update calls: the tool walks there, max_step a step
    assert viewer.wait_idle(120)
    assert np.allclose(viewer.scene.pose(viewer.tool)[0], (0.0, 0.0, 1.5))
    assert len(viewer.frames) == 11  # 5.5 world units in steps of at most half a voxel
    after = (density_hash(viewer.clay), buffer_hash(viewer.mesh_handle), len(viewer.mesh_handle.vertices))
    assert after[0] != before[0] and after[1] != before[1] and after[2] != before[2]
    assert viewer.clay.mass() == pytest.approx(mass, rel=1e-5)
    # The mesh sent is the clay's surface now, as IncrementalMesher promises.
    assert len(viewer.mesh_handle.faces) == len(viewer.clay.mesh().faces)
    shown_after = page_render(viewer)
    changed = (np.abs(shown_after - shown_before).max(axis=-1) > 16).sum()
    assert changed > 200, f"{changed} pixels of the page's render changed"  # the page drew the pressed clay
    assert "step 11" in page.inner_text("body")
    after_faces, after_vertices = np.array(viewer.mesh_handle.faces), sorted_rows(viewer.mesh_handle.vertices)

    page.get_by_role("button", name="Undo").click()
    assert wait_for(lambda: viewer.clay.redo_depth == 1)
    undone = density_hash(viewer.clay)
    assert undone not in (after[0], before[0])
    page.get_by_role("button", name="Redo").click()
    assert wait_for(lambda: viewer.clay.redo_depth == 0)
    assert density_hash(viewer.clay) == after[0]
    # The same surface again (the chunks may come in another order).
    assert len(viewer.mesh_handle.faces) == len(after_faces)
    assert np.array_equal(sorted_rows(viewer.mesh_handle.vertices), after_vertices)


def test_the_sliders_are_fluidity_and_the_thresholds_within_their_ranges():
    clay = vdbclay.Clay()
    clay.add_sphere((0, 0, 0), 5)
    scene = vdbclay.Scene(clay)
    from vdbclay.viewer import slider_parameters
    sliders = slider_parameters(scene)
    assert sliders["fluidity"] == (0.0, 1.0, 1.0)
    assert sliders["tension_threshold"] == pytest.approx((0.01, 0.99, 0.3))  # an open interval, stepped in
    assert sliders["excess_threshold"][:2] == (1.0, 2.02)
