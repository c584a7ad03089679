"""One figure saved as GLB, OBJ, STL, PLY and .vdb, imported by a real Blender at its importers'
defaults: the five come in at the same place, upright, to within a voxel.

Runs where Debian's `blender` package (or any `blender` on PATH) is installed; `./run.sh test`
installs it unless VDBCLAY_NO_BLENDER=1.
"""

import json
import pathlib
import shutil
import subprocess

import numpy as np
import pytest

import vdbclay

BLENDER = shutil.which("blender")
VOXEL = 0.5

pytestmark = pytest.mark.skipif(BLENDER is None, reason="Blender is not installed (Debian: apt-get install blender); "
                                                        "this test imports the exports in a real Blender")


def figure(origin):
    """A figure taller than wide, wider than deep, with a nose towards -y: any axis swapped or flipped
    moves its bounding box. Sculpted at `origin` on a clay whose cell (0, 0, 0) is centred there."""
    clay = vdbclay.Clay(voxel_size=VOXEL, origin=origin)
    o = np.array(origin)
    clay.add_box(o + (-5.0, -3.0, 0.0), o + (5.0, 3.0, 14.0))    # body
    clay.add_sphere(o + (0.0, 0.0, 17.0), 3.5)                   # head
    clay.add_capsule(o + (0.0, -2.0, 17.0), o + (0.0, -6.0, 17.5), 1.0)  # nose
    clay.add_box(o + (3.0, -1.0, 8.0), o + (9.0, 1.0, 10.0))     # an arm towards +x
    return clay


# A clay at the world origin, and one whose cells are offset by whole voxels and fractions (as a
# file from elsewhere gives): the .vdb's transform carries the offset, the meshes their vertices.
@pytest.mark.parametrize("origin", [(0.0, 0.0, 0.0), (10.3, -4.15, 2.2)], ids=["at zero", "with an origin"])
def test_blender_imports_every_export_upright_and_in_place(tmp_path, origin):
    clay = figure(origin)
    mesh = clay.mesh()
    paths = [tmp_path / f"figure{extension}" for extension in (".glb", ".obj", ".stl", ".ply")]
    for path in paths:
        mesh.save(path, name="figure")
    clay.save(tmp_path / "figure.vdb")
    paths.append(tmp_path / "figure.vdb")

    out = tmp_path / "bounds.json"
    script = pathlib.Path(__file__).with_name("blender_bounds.py")
    result = subprocess.run([BLENDER, "-b", "--factory-startup", "--python-exit-code", "1", "--python", str(script),
                             "--", str(out), str(clay.iso)] + [str(p) for p in paths],
                            capture_output=True, text=True, timeout=600)
    assert result.returncode == 0 and out.exists(), result.stdout[-3000:] + result.stderr[-3000:]
    bounds = {pathlib.Path(k).suffix: np.array(v) for k, v in json.loads(out.read_text()).items()}
    assert sorted(bounds) == [".glb", ".obj", ".ply", ".stl", ".vdb"]

    expected = np.stack([mesh.vertices.min(axis=0), mesh.vertices.max(axis=0)]).astype(np.float64)
    # The meshes carry the same vertices: they agree with the engine's mesh to float precision.
    for extension in (".glb", ".obj", ".stl", ".ply"):
        np.testing.assert_allclose(bounds[extension], expected, atol=1e-4, err_msg=extension)
    # Blender's own surface of the volume at the iso value: within a voxel of the mesh. Blender
    # puts a voxel's value at the centre of the cell [i, i + 1) voxels, half a voxel along each axis
    # from OpenVDB's (the engine's, Houdini's) value at i voxels: the box measured comes out
    # shifted by that half voxel and no more.
    np.testing.assert_allclose(bounds[".vdb"], expected, atol=VOXEL, err_msg=".vdb")
    np.testing.assert_allclose(bounds[".vdb"] - expected, 0.5 * VOXEL, atol=0.1 * VOXEL, err_msg=".vdb")
    # Upright: the figure's height is along Blender's z.
    size = expected[1] - expected[0]
    assert size[2] > size[0] > size[1]
