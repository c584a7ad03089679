"""The live viewer's frame time during a press: P(n) (benchmarks.scenarios.press) stepped through
vdbclay.Viewer with a headless Chromium showing the page, each frame timed as the step, the
IncrementalMesher's update and the send of the mesh to the page.

    PYTHONPATH=. python -m benchmarks.viewer_frames --n 128
"""

from __future__ import annotations

import argparse
import shutil
import time

import numpy as np

from benchmarks import scenarios
from vdbclay.viewer import Viewer


def measure(n: int, browser: bool = True) -> list:
    spec = scenarios.press(n)
    clay, scene, tool = scenarios.build_scene(spec, scenarios.DEFAULT_THRESHOLD, scenarios.DEFAULT_CAP)
    viewer = Viewer(scene, tool, port=0)
    chromium = shutil.which("chromium") if browser else None
    try:
        if chromium is None:
            return _steps(viewer, spec), "no browser"
        from playwright.sync_api import sync_playwright
        with sync_playwright() as p:
            page = p.chromium.launch(executable_path=chromium).new_page(viewport={"width": 800, "height": 600})
            page.goto(f"http://127.0.0.1:{viewer.port}")
            deadline = time.monotonic() + 30
            while not viewer.server.get_clients() and time.monotonic() < deadline:
                time.sleep(0.05)
            time.sleep(1.0)
            return _steps(viewer, spec), "headless chromium connected"
    finally:
        viewer.close()


def _steps(viewer, spec):
    for position in scenarios.positions(spec):
        viewer.step_to(position)
    return viewer.frames


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--n", type=int, default=128)
    parser.add_argument("--no-browser", action="store_true")
    args = parser.parse_args()
    frames, client = measure(args.n, not args.no_browser)
    contact = frames[2:]  # the first two steps reach the surface (scenarios.press)
    for name in ("step_ms", "mesh_ms", "send_ms", "total_ms"):
        values = np.array([getattr(f, name) for f in contact])
        print(f"{name:9s} median {np.median(values):7.1f}  p90 {np.percentile(values, 90):7.1f}  max {values.max():7.1f}")
    print(f"P({args.n}), {len(contact)} frames in contact ({client}); {contact[-1].triangles} triangles at the end")


if __name__ == "__main__":
    main()
