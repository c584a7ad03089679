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


def test_a_clay_with_an_origin_keeps_it_through_files_pickles_and_copies(tmp_path):
    import pickle

    origin = (0.1, -0.35, 2.2)  # fractions of the 0.5 voxel and whole voxels alike
    clay = vdbclay.Clay(voxel_size=0.5, origin=origin)
    assert clay.origin == origin and "origin=(0.1, -0.35, 2.2)" in repr(clay)
    center = np.array(origin) + (1.3, 0.4, -0.7)
    clay.add_sphere(center, 4.0)
    # Sculpted at a world point, the sphere's surface is centred there.
    lo, hi = clay.bounds()
    assert (np.array(lo) + np.array(hi)) / 2 == pytest.approx(center, abs=0.5 * 0.5)
    vertices = clay.mesh().vertices
    assert vertices.mean(axis=0) == pytest.approx(center, abs=0.02)
    assert np.linalg.norm(vertices - center, axis=1).max() < 4.0 + 0.5
    path = tmp_path / "moved.vdb"
    clay.save(path)
    for again in (vdbclay.Clay.load(path), pickle.loads(pickle.dumps(clay)), clay.copy()):
        assert again.origin == origin
        assert_same_density(snapshot(clay), snapshot(again))
        assert again.sample([center]).tolist() == clay.sample([center]).tolist()


def test_an_origin_given_out_of_range_is_refused_and_the_default_is_zero():
    assert vdbclay.Clay().origin == (0.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="origin"):
        vdbclay.Clay(origin=(float("nan"), 0.0, 0.0))
    with pytest.raises(ValueError, match="origin"):
        vdbclay.Clay(voxel_size=1.0, origin=(0.0, 3e9, 0.0))
    with pytest.raises(ValueError, match="origin"):
        vdbclay.Clay(origin=(0.0, 1.0))


@pytest.mark.skipif(shutil.which("vdb_print") is None, reason="OpenVDB's vdb_print (libopenvdb-tools) is not installed")
def test_vdb_print_reads_the_origin_of_a_saved_clay(tmp_path):
    clay = vdbclay.Clay(voxel_size=0.5, origin=(0.125, 0.0, -3.0))
    clay.add_sphere((0.125, 0.0, -3.0), 2.0)
    path = tmp_path / "moved.vdb"
    clay.save(path)
    meta = subprocess.run(["vdb_print", "-m", str(path)], capture_output=True, text=True, check=True).stdout
    # OpenVDB prints the index-to-world matrix row by row; the last row is the translation.
    rows = [line.strip() for line in meta.splitlines() if line.strip().startswith("[")]
    assert rows[:4] == ["[0.5, 0, 0, 0]", "[0, 0.5, 0, 0]", "[0, 0, 0.5, 0]", "[0.125, 0, -3, 1]"], meta
    # The sphere of radius 2 (4 voxels) is stored around index (0, 0, 0), not moved.
    assert "(-4,-4,-4)->(4,4,4)" in subprocess.run(["vdb_print", str(path)], capture_output=True, text=True,
                                                    check=True).stdout
