"""Sculpts a small figure with every edit of the engine and writes it under --out:
the mesh in the formats DCC tools read (OBJ, PLY, STL, GLB), the clay as .vdb (Blender and
Houdini open it as a fog volume), shaded pictures from the front and from above, a turntable
GIF, and the fast heightfield view of the paper's section 4.2 (its mesh and shaded image).

    python examples/sculpt_demo.py --out out
"""

import argparse
import pathlib
import time

import numpy as np

import vdbclay


def sculpt(voxel_size: float) -> vdbclay.Clay:
    clay = vdbclay.Clay(voxel_size=voxel_size)
    clay.add_sphere((0.0, 0.0, 0.0), 10.0)                        # body
    clay.add_sphere((0.0, 0.0, 14.0), 6.0)                        # head
    clay.add_capsule((-8.0, 0.0, 4.0), (-16.0, 0.0, -4.0), 2.5)   # arms
    clay.add_capsule((8.0, 0.0, 4.0), (16.0, 0.0, 10.0), 2.5)
    clay.add_box((-12.0, -12.0, -14.0), (12.0, 12.0, -9.0))      # plinth
    clay.remove_sphere((-2.2, -5.6, 15.5), 1.3)                   # eyes
    clay.remove_sphere((2.2, -5.6, 15.5), 1.3)
    clay.remove_box((-1.5, -7.0, 11.0), (1.5, -4.5, 12.0), strength=0.8)   # mouth
    clay.add_sphere((0.0, -6.5, 13.5), 1.2)                       # nose
    clay.smooth_sphere((0.0, 0.0, 7.5), 5.0, strength=0.6)        # soften the neck
    # A tetrahedral crest from a closed triangle mesh.
    crest = np.array([[0, 0, 24], [-3, -2, 18], [3, -2, 18], [0, 3, 18]], dtype=np.float32)
    faces = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]], dtype=np.int32)
    clay.add_mesh(crest, faces)
    return clay


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", default="out", help="output directory")
    parser.add_argument("--voxel-size", type=float, default=0.125, help="world units per voxel")
    args = parser.parse_args()
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    start = time.perf_counter()
    clay = sculpt(args.voxel_size)
    sculpted = time.perf_counter()
    mesh = clay.mesh()
    meshed = time.perf_counter()
    for ext in ("obj", "ply", "stl", "glb"):
        mesh.save(str(out / f"figure.{ext}"))
    clay.save(str(out / "figure.vdb"))
    pictured = time.perf_counter()
    lo, hi = clay.bounds()
    front = vdbclay.Camera.framing(lo, hi, width=640, height=480, direction=(0.3, -1.0, 0.25))
    top = vdbclay.Camera.framing(lo, hi, width=640, height=480, direction=(0.0, -0.35, 1.0))
    vdbclay.render(clay, out / "figure_front.png", front)
    vdbclay.render(clay, out / "figure_top.png", top)
    drawn = time.perf_counter()
    vdbclay.turntable(clay, out / "figure_turntable.gif", frames=36, camera=front, width=320, height=240)
    turned = time.perf_counter()
    # The fast view: a heightfield seen from the front, its mesh drawn from the same side.
    view = vdbclay.HeightfieldView(clay, axis="-y")
    view.update()
    view.mesh().save(str(out / "figure_heightfield.obj"))
    vdbclay.render(view.mesh(), out / "figure_heightfield.png", front)

    stats = clay.statistics()
    print(f"figure: {stats['active_voxels']} voxels holding matter, {stats['leaf_count']} leaves, "
          f"{stats['tile_count']} tiles, {clay.memory_bytes() / 1e6:.1f} MB")
    print(f"mass {clay.mass():.2f}, mesh volume {mesh.volume():.2f}, area {mesh.area():.1f}, "
          f"{len(mesh.faces)} triangles, closed {mesh.is_closed()}")
    print(f"sculpted in {sculpted - start:.2f} s, meshed in {meshed - sculpted:.2f} s, two pictures in "
          f"{drawn - pictured:.2f} s, a 36-frame turntable in {turned - drawn:.2f} s; wrote {out}/figure*")


if __name__ == "__main__":
    main()
