"""Volumes in and out: Clay.load(path, grid=...) chooses a grid or converts a level set, and
Clay.save(path, level_set=True) writes a level set beside the density, read back by OpenVDB's own
vdb_print and by the loader."""

import shutil
import subprocess

import numpy as np
import pytest

import vdbclay
from conftest import make_sphere_clay, snapshot, assert_same_density, sphere_volume


def test_a_level_set_saved_beside_the_density_loads_back_as_the_same_surface(tmp_path):
    clay = make_sphere_clay(8.0, voxel_size=0.5)
    path = tmp_path / "both.vdb"
    clay.save(path, level_set=True)
    # The default load takes the density grid, bit for bit.
    assert_same_density(snapshot(clay), snapshot(vdbclay.Clay.load(path)))
    surface = vdbclay.Clay.load(path, grid="surface")
    assert surface.voxel_size == 0.5
    # The same surface, meshed again from the one-voxel ramp the level set becomes: -0.6 % at a
    # radius of 16 voxels (marching cubes meets the ramp's clamp just inside the surface).
    assert surface.mesh().volume() == pytest.approx(clay.mesh().volume(), rel=1e-2)
    # The converted level set's soft edge: full one voxel inside the surface, empty one outside.
    center = np.array((0.3, -0.2, 0.1))
    inside, outside = center + (8.0 - 1.0, 0, 0), center + (8.0 + 1.0, 0, 0)
    assert surface.sample([center, inside, outside]).tolist() == [1.0, 1.0, 0.0]


@pytest.mark.skipif(shutil.which("vdb_print") is None, reason="OpenVDB's vdb_print (libopenvdb-tools) is not installed")
def test_vdb_print_reads_the_density_and_the_level_set(tmp_path):
    path = tmp_path / "both.vdb"
    make_sphere_clay(6.0).save(path, level_set=True)
    # One line a grid: name, value type, index box.
    listing = subprocess.run(["vdb_print", str(path)], capture_output=True, text=True, check=True).stdout
    assert [line.split()[:2] for line in listing.splitlines()] == [["density", "float"], ["surface", "float"]], listing
    # With metadata: the classes, in the same order.
    meta = subprocess.run(["vdb_print", "-m", str(path)], capture_output=True, text=True, check=True).stdout
    classes = [line.split(":", 1)[1].strip() for line in meta.splitlines() if line.strip().startswith("class:")]
    assert classes == ["fog volume", "level set"], meta


def test_a_missing_or_ambiguous_grid_is_refused_listing_the_grids(tmp_path):
    path = tmp_path / "both.vdb"
    make_sphere_clay(4.0).save(path, level_set=True)
    with pytest.raises(OSError, match=r'no grid named "temperature": its grids are "density" \(float, fog volume\), '
                                      r'"surface" \(float, level set\)'):
        vdbclay.Clay.load(path, grid="temperature")
    # Renamed, neither grid is the default: the message lists both and says how to choose.
    renamed = tmp_path / "renamed.vdb"
    renamed.write_bytes(path.read_bytes().replace(b"density", b"dencity"))
    with pytest.raises(OSError, match=r'several float grids and none named "density": "dencity" \(float, fog volume\), '
                                      r'"surface" \(float, level set\); choose one by name'):
        vdbclay.Clay.load(renamed)
    assert vdbclay.Clay.load(renamed, grid="dencity").active_voxel_count() > 0
    with pytest.raises(ValueError, match="grid must name a grid"):
        vdbclay.Clay.load(path, grid="")


def test_a_patched_second_grid_type_is_refused_naming_the_grid(tmp_path):
    data = make_sphere_clay(4.0).to_bytes()
    path = tmp_path / "both.vdb"
    make_sphere_clay(4.0).save(path, level_set=True)
    data = path.read_bytes()
    first = data.index(b"Tree_float_5_4_3")
    second = data.index(b"Tree_float_5_4_3", first + 1)
    patched = data[:second] + b"Tree_int32_5_4_3" + data[second + 16:]
    with pytest.raises(OSError, match='holds the grid "surface" of type Tree_int32_5_4_3 and no grid offsets'):
        vdbclay.Clay.from_bytes(patched)
