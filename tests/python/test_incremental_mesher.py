"""IncrementalMesher from Python: the surface of clay.mesh() after every update, re-meshing only what changed."""

import numpy as np
import pytest

import vdbclay
from conftest import make_sphere_clay, random_edit


def sorted_rows(array):
    return array[np.lexsort(array.T[::-1])]


def assert_same_surface(incremental, full):
    assert incremental.vertices.shape == full.vertices.shape
    assert incremental.faces.shape == full.faces.shape
    if len(full.faces) == 0:
        return
    assert np.max(np.abs(sorted_rows(incremental.vertices) - sorted_rows(full.vertices))) <= 1e-5
    assert incremental.is_closed()
    assert incremental.area() == pytest.approx(full.area(), rel=1e-9)
    assert incremental.volume() == pytest.approx(full.volume(), rel=1e-9)


@pytest.mark.parametrize("seed, chunk_size", [(1, 8), (2, 16), (3, 32)])
def test_updates_after_random_edits_equal_a_full_remesh(seed, chunk_size):
    rng = np.random.default_rng(seed)
    clay = make_sphere_clay(12.0)
    mesher = vdbclay.IncrementalMesher(clay, chunk_size=chunk_size)
    assert_same_surface(mesher.update(), clay.mesh())
    assert mesher.stats["full"]
    kept = 0
    for _ in range(8):
        random_edit(clay, rng)
        if rng.uniform() < 0.2:
            clay.undo()
        assert_same_surface(mesher.update(), clay.mesh())
        assert not mesher.stats["full"]
        assert mesher.stats["chunks_by_volume_to_mesh"] == 0  # the clay's own cells, never the fallback
        kept += mesher.stats["chunks_kept"]
    assert kept > 0


def test_deformation_steps_are_followed():
    clay = vdbclay.Clay()
    clay.add_box((-8.5, -8.5, -0.5), (8.5, 8.5, 7.5))
    scene = vdbclay.Scene(clay, fluidity=0.0)
    scene.add_tool(vdbclay.Tool.box((-12, -12, -4), (12, 12, -0.5)), static=True)
    finger = scene.add_tool(vdbclay.Tool.sphere(3.0), position=(1.0, 0.5, 11.0))
    mesher = vdbclay.IncrementalMesher(clay, chunk_size=8)
    mesher.update()
    for i in range(1, 11):
        scene.move_tool(finger, position=(1.0, 0.5, 11.0 - 0.25 * i))
        assert_same_surface(mesher.update(), clay.mesh())


def test_a_local_edit_remeshes_a_few_chunks():
    clay = vdbclay.Clay()
    clay.add_box((-0.5, -0.5, -0.5), (95.5, 95.5, 47.5))
    mesher = vdbclay.IncrementalMesher(clay)
    mesher.update()
    chunks = mesher.chunks
    assert chunks >= 18  # the 3 x 3 x 2 chunks of the block, and more below its lower faces
    clay.remove_sphere((48.0, 48.0, 50.0), 4.0)  # its 8^3 blocks stay 2 voxels clear of the chunk borders
    assert_same_surface(mesher.update(), clay.mesh())
    assert 1 <= mesher.chunks_remeshed <= 4
    assert mesher.stats["chunks_kept"] >= chunks - 4
    assert 0 < mesher.stats["shared_vertices"] < mesher.stats["vertices"]
    assert mesher.milliseconds >= 0.0
    mesher.update()
    assert mesher.chunks_remeshed == 0


def test_empty_and_emptied_clay():
    clay = vdbclay.Clay()
    mesher = vdbclay.IncrementalMesher(clay)
    mesh = mesher.update()
    assert mesh.vertices.shape == (0, 3) and mesh.faces.shape == (0, 3)
    clay.add_sphere((0, 0, 0), 6.0)
    assert_same_surface(mesher.update(), clay.mesh())
    clay.remove_box((-10, -10, -10), (10, 10, 10))
    assert len(mesher.update().faces) == 0
    assert mesher.chunks == 0


def test_full_remesh_and_another_iso():
    clay = make_sphere_clay(10.0)
    mesher = vdbclay.IncrementalMesher(clay, iso=0.3, chunk_size=16)
    assert mesher.iso == 0.3 and mesher.chunk_size == 16
    mesher.update()
    clay.add_sphere((9.0, 0.0, 0.0), 4.0, 0.5)
    assert_same_surface(mesher.update(), clay.mesh(iso=0.3))
    assert_same_surface(mesher.full_remesh(), clay.mesh(iso=0.3))
    assert mesher.stats["full"]


def test_the_mesher_keeps_its_clay_alive():
    mesher = vdbclay.IncrementalMesher(make_sphere_clay(6.0))
    clay = mesher.clay
    assert_same_surface(mesher.update(), clay.mesh())


@pytest.mark.parametrize("kwargs", [{"chunk_size": 12}, {"chunk_size": 4}, {"chunk_size": 512}, {"iso": 0.0},
                                    {"iso": 1.5}, {"iso": float("nan")}])
def test_bad_settings_are_refused(kwargs):
    clay = make_sphere_clay(5.0)
    with pytest.raises(ValueError):
        vdbclay.IncrementalMesher(clay, **kwargs)
    assert_same_surface(vdbclay.IncrementalMesher(clay).update(), clay.mesh())


def test_a_clay_is_required():
    with pytest.raises(TypeError):
        vdbclay.IncrementalMesher("not a clay")
