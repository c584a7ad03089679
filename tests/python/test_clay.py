"""The Clay surface of vdbclay: sculpting, measures, undo/redo, dense exchange, files and pickling."""

import concurrent.futures
import copy
import math
import multiprocessing
import operator
import pathlib
import pickle
import threading
import time

import numpy as np
import pytest

import vdbclay
from conftest import (
    EDIT_REGION,
    assert_same_density,
    cube_mesh,
    make_sphere_clay,
    random_edit,
    snapshot,
    sphere_volume,
)


def test_version_is_the_one_of_the_source_tree():
    # One version: the project's in CMakeLists.txt, which pyproject.toml reads (a regex provider).
    cmake = (pathlib.Path(__file__).parents[2] / "CMakeLists.txt").read_text()
    assert f"project(vdbclay VERSION {vdbclay.__version__} " in cmake


# --- Sculpting and mass ---------------------------------------------------------------------------


@pytest.mark.parametrize("voxel_size", [1.0, 0.25])
def test_sphere_mass_matches_its_volume(voxel_size):
    radius = 16 * voxel_size  # 16 voxels whatever the voxel size: the mass is in world units
    clay = make_sphere_clay(radius, center=(0.3 * voxel_size, -0.2 * voxel_size, 0.1 * voxel_size), voxel_size=voxel_size)
    assert clay.mass() == pytest.approx(sphere_volume(radius), rel=0.01)


def test_box_and_capsule_masses_match_their_volumes():
    box = vdbclay.Clay()
    box.add_box((-5.3, -2.1, 0.4), (7.7, 6.2, 9.9))
    assert box.mass() == pytest.approx(13.0 * 8.3 * 9.5, rel=0.01)

    capsule = vdbclay.Clay()
    capsule.add_capsule((0.0, 0.0, 0.0), (20.0, 0.0, 0.0), 6.0)
    assert capsule.mass() == pytest.approx(math.pi * 36.0 * 20.0 + sphere_volume(6.0), rel=0.01)


def test_mesh_tool_mass_matches_the_mesh_volume():
    vertices, faces = cube_mesh((-6.2, -5.9, -6.1), 12.0)
    assert vdbclay.Mesh(vertices, faces).volume() == pytest.approx(12.0**3)
    clay = vdbclay.Clay()
    clay.add_mesh(vertices, faces)
    assert clay.mass() == pytest.approx(12.0**3, rel=0.03)
    assert clay.sample([[0.0, 0.0, 0.0], [0.0, 0.0, 9.0]]).tolist() == [1.0, 0.0]


def sphere_tool(clay, verb):
    getattr(clay, f"{verb}_sphere")((0.4, 0.1, -0.3), 7.0)


def box_tool(clay, verb):
    getattr(clay, f"{verb}_box")((-4.2, -3.0, -1.5), (5.1, 2.7, 6.3))


def capsule_tool(clay, verb):
    getattr(clay, f"{verb}_capsule")((-5.0, 0.0, 1.0), (6.0, 3.0, -2.0), 2.5)


def mesh_tool(clay, verb):
    getattr(clay, f"{verb}_mesh")(*cube_mesh((-4.6, -4.3, -4.1), 9.0))


@pytest.mark.parametrize("tool", [sphere_tool, box_tool, capsule_tool, mesh_tool])
def test_remove_undoes_add_of_the_same_shape(tool):
    clay = vdbclay.Clay()
    tool(clay, "add")
    assert clay.mass() > 100
    tool(clay, "remove")
    assert clay.mass() < 1e-6
    assert clay.active_voxel_count() == 0
    assert clay.bounds() is None


def test_strength_scales_the_added_density():
    clay = vdbclay.Clay()
    clay.add_sphere((0, 0, 0), 10.0, strength=0.5)
    assert clay.sample([[0, 0, 0]])[0] == pytest.approx(0.5)
    assert clay.mass() == pytest.approx(0.5 * sphere_volume(10.0), rel=0.01)
    clay.add_sphere((0, 0, 0), 10.0, strength=0.5)
    assert clay.sample([[0, 0, 0]])[0] == pytest.approx(1.0)
    clay.remove_sphere((0, 0, 0), 10.0, strength=0.25)
    assert clay.sample([[0, 0, 0]])[0] == pytest.approx(0.75)


def test_densities_stay_between_0_and_1_after_overlapping_edits():
    clay = vdbclay.Clay()
    rng = np.random.default_rng(7)
    for _ in range(12):
        random_edit(clay, rng)
    dense = clay.to_dense(*EDIT_REGION)
    assert dense.min() >= 0.0 and dense.max() <= 1.0


def test_overlapping_adds_saturate_at_1():
    clay = vdbclay.Clay()
    clay.add_sphere((0, 0, 0), 6.0, strength=0.7)
    clay.add_sphere((2, 0, 0), 6.0, strength=0.7)
    assert clay.sample([(1, 0, 0), (-5, 0, 0)]) == pytest.approx([1.0, 0.7])
    assert clay.to_dense((-8, -8, -8), (10, 8, 8)).max() == 1.0


def test_smoothing_keeps_the_mass_and_softens_the_surface():
    clay = vdbclay.Clay()
    clay.add_box((-10, -10, -10), (10, 10, 10))
    before = clay.to_dense((-16, -16, -16), (16, 16, 16))
    mass_before = clay.mass()

    clay.smooth_sphere((10, 0, 0), 6.0, strength=1.0)
    after = clay.to_dense((-16, -16, -16), (16, 16, 16))
    assert clay.mass() == pytest.approx(mass_before, rel=1e-5)
    assert after.min() >= 0.0 and after.max() <= 1.0

    # Across the face near the sphere's centre (x from 5 to 15, |y|, |z| <= 2), the steepest step
    # between neighbours: a ramp one voxel wide before, a blur of about 2 voxels after.
    def steepest_step(dense):
        return np.abs(np.diff(dense[16 + 5 : 16 + 16, 16 - 2 : 16 + 3, 16 - 2 : 16 + 3], axis=0)).max()

    assert steepest_step(before) >= 0.5
    assert steepest_step(after) < 0.35
    # Far from the sphere nothing moved.
    assert np.array_equal(before[:10], after[:10])


# --- Undo and redo -------------------------------------------------------------------------------


def test_undo_and_redo_restore_every_state_bit_for_bit():
    clay = vdbclay.Clay()
    rng = np.random.default_rng(2024)
    states = [clay.to_dense(*EDIT_REGION)]
    for _ in range(20):
        random_edit(clay, rng)
        states.append(clay.to_dense(*EDIT_REGION))
    assert clay.undo_depth == 20

    for k in range(19, -1, -1):
        assert clay.undo()
        assert np.array_equal(clay.to_dense(*EDIT_REGION), states[k]), f"undo to state {k}"
    assert not clay.undo()
    assert (clay.undo_depth, clay.redo_depth) == (0, 20)
    assert clay.active_voxel_count() == 0

    for k in range(1, 21):
        assert clay.redo()
        assert np.array_equal(clay.to_dense(*EDIT_REGION), states[k]), f"redo to state {k}"
    assert not clay.redo()
    assert (clay.undo_depth, clay.redo_depth) == (20, 0)


def test_a_new_edit_clears_the_redo_stack():
    clay = make_sphere_clay(5.0)
    clay.add_box((0, 0, 0), (3, 3, 3))
    assert clay.undo()
    assert clay.redo_depth == 1
    clay.add_sphere((10, 0, 0), 2.0)
    assert (clay.undo_depth, clay.redo_depth) == (2, 0)
    assert not clay.redo()


def test_undo_memory_follows_what_changed():
    big = make_sphere_clay(40.0).copy()  # a copy starts with an empty history
    assert big.undo_memory_bytes == 0
    big.add_sphere((40.0, 0.0, 0.0), 2.0)
    assert 0 < big.undo_memory_bytes < 0.1 * big.memory_bytes()


def test_undo_budget_forgets_the_oldest_edits():
    clay = vdbclay.Clay()
    centers = [(20.0 * i, 0.0, 0.0) for i in range(5)]
    states = [snapshot(clay)]
    for c in centers:
        clay.add_sphere(c, 6.0)
        states.append(snapshot(clay))
    full = clay.undo_memory_bytes
    clay.undo_budget_bytes = full // 2
    assert clay.undo_budget_bytes == full // 2
    assert 0 < clay.undo_depth < 5
    assert clay.undo_memory_bytes <= full // 2

    # The edits kept are still undone exactly; the forgotten ones stay.
    kept = clay.undo_depth
    for k in range(kept):
        assert clay.undo()
        assert_same_density(states[4 - k], snapshot(clay))
    assert not clay.undo()
    assert clay.mass() == pytest.approx(states[5 - kept]["mass"])


# --- Measures ---------------------------------------------------------------------------------------


def test_bounds_cover_the_sphere():
    assert vdbclay.Clay().bounds() is None
    clay = make_sphere_clay(8.0, center=(10.0, -20.0, 30.0))
    lo, hi = clay.bounds()
    assert len(lo) == len(hi) == 3
    np.testing.assert_allclose(lo, (2.0, -28.0, 22.0), atol=1.5)
    np.testing.assert_allclose(hi, (18.0, -12.0, 38.0), atol=1.5)


def test_statistics_agree_with_the_measures():
    clay = make_sphere_clay(32.0, center=(100.0, 100.0, 100.0))
    stats = clay.statistics()
    assert set(stats) == {"active_voxels", "leaf_count", "tile_count", "memory_bytes"}
    assert stats["active_voxels"] == clay.active_voxel_count()
    assert stats["memory_bytes"] == clay.memory_bytes()
    assert stats["tile_count"] > 0  # the full interior is kept as tiles
    assert stats["leaf_count"] > 0 and stats["memory_bytes"] > 0
    dense = clay.to_dense((60, 60, 60), (140, 140, 140))
    assert clay.active_voxel_count() >= np.count_nonzero(dense) > 0.99 * sphere_volume(32.0)


def test_sample_is_one_at_the_centre_and_zero_far_away():
    clay = make_sphere_clay(6.0, center=(2.0, 3.0, 4.0))
    values = clay.sample([(2.0, 3.0, 4.0), (50.0, 0.0, 0.0), (-1e6, 1e6, 0.0)])
    assert values.dtype == np.float32 and values.shape == (3,)
    assert values.tolist() == [1.0, 0.0, 0.0]
    assert clay.sample(np.empty((0, 3))).shape == (0,)


def test_sample_is_trilinear_between_cells():
    dense = np.zeros((2, 2, 2), dtype=np.float32)
    dense[1, 0, 0] = 0.8
    clay = vdbclay.Clay.from_dense(dense, voxel_size=2.0)
    # Cell (1, 0, 0) is centred at world x = 2: halfway to it the density is half its value.
    assert clay.sample([(1.0, 0.0, 0.0), (2.0, 0.0, 0.0), (2.0, 1.0, 1.0)]) == pytest.approx([0.4, 0.8, 0.2])


# --- Dense exchange ---------------------------------------------------------------------------------


def test_to_dense_axis_order_follows_index_order():
    # Radius 1.2: the centre cell is the only one at density 1, its neighbours are at 0.7.
    clay = make_sphere_clay(1.2, center=(7.0, -3.0, 12.0))
    lo, hi = (0, -10, 2), (14, 0, 29)  # a different extent on each axis
    dense = clay.to_dense(lo, hi)
    assert dense.dtype == np.float32
    assert dense.shape == (15, 11, 28)
    assert dense.flags.c_contiguous
    expected = (7 - 0, -3 + 10, 12 - 2)
    assert dense[expected] == 1.0 and np.count_nonzero(dense == 1.0) == 1
    assert tuple(int(i) for i in np.unravel_index(np.argmax(dense), dense.shape)) == expected
    # The centre of mass of the array, in array indices, is the sphere's centre too.
    indices = np.indices(dense.shape).reshape(3, -1)
    np.testing.assert_allclose(indices @ dense.ravel() / dense.sum(), expected, atol=1e-6)


def test_from_dense_puts_the_first_value_at_origin_index():
    dense = np.zeros((4, 5, 6), dtype=np.float32)
    dense[2, 3, 4] = 1.0
    clay = vdbclay.Clay.from_dense(dense, voxel_size=0.5, origin_index=(10, 20, 30), iso=0.4)
    assert (clay.voxel_size, clay.iso) == (0.5, pytest.approx(0.4))
    assert clay.sample([(0.5 * 12, 0.5 * 23, 0.5 * 34)])[0] == 1.0
    assert clay.mass() == pytest.approx(0.125)
    assert np.array_equal(clay.to_dense((10, 20, 30), (13, 24, 35)), dense)


def test_dense_round_trip_is_exact():
    clay = make_sphere_clay(9.0, center=(1.3, 2.2, -0.7))
    clay.smooth_sphere((5.0, 2.0, 0.0), 5.0)  # densities that are not only 0, 1 and the ramp
    lo, hi = (-12, -10, -13), (13, 14, 11)
    dense = clay.to_dense(lo, hi)
    rebuilt = vdbclay.Clay.from_dense(dense, origin_index=lo)
    assert np.array_equal(rebuilt.to_dense(lo, hi), dense)
    assert rebuilt.mass() == pytest.approx(clay.mass(), rel=1e-9)
    assert rebuilt.active_voxel_count() == np.count_nonzero(dense)


def test_from_dense_of_a_full_block_keeps_its_mass():
    clay = vdbclay.Clay.from_dense(np.ones((16, 16, 16)), voxel_size=0.5)
    assert clay.mass() == pytest.approx(16**3 * 0.125)
    assert clay.active_voxel_count() == 16**3


# --- Files, bytes, copies -------------------------------------------------------------------------


@pytest.fixture
def detailed_clay():
    clay = vdbclay.Clay(voxel_size=0.5, iso=0.45)
    rng = np.random.default_rng(11)
    for _ in range(6):
        random_edit(clay, rng)
    clay.undo_budget_bytes = 12345678
    clay.dense_budget_bytes = 87654321
    return clay


def assert_same_clay_content(original, restored):
    assert (restored.voxel_size, restored.iso) == (original.voxel_size, original.iso)
    assert_same_density(snapshot(original), snapshot(restored))


def test_save_and_load_round_trip_exactly(detailed_clay, tmp_path):
    path = tmp_path / "clay.vdb"
    detailed_clay.save(path)
    assert path.read_bytes()[:4] == b" BDV"  # OpenVDB's magic number, little-endian
    assert_same_clay_content(detailed_clay, vdbclay.Clay.load(path))
    assert_same_clay_content(detailed_clay, vdbclay.Clay.load(str(path)))


def test_saving_again_replaces_the_file(detailed_clay, tmp_path):
    path = tmp_path / "clay.vdb"
    make_sphere_clay(3.0).save(str(path))
    detailed_clay.save(str(path))
    assert_same_clay_content(detailed_clay, vdbclay.Clay.load(path))
    assert [p.name for p in tmp_path.iterdir()] == ["clay.vdb"]  # no temporary file left behind


def test_bytes_round_trip_exactly(detailed_clay):
    data = detailed_clay.to_bytes()
    assert isinstance(data, bytes) and data[:4] == b" BDV"
    assert_same_clay_content(detailed_clay, vdbclay.Clay.from_bytes(data))


@pytest.mark.parametrize(
    "duplicate",
    [
        lambda clay: pickle.loads(pickle.dumps(clay)),
        lambda clay: pickle.loads(pickle.dumps(clay, protocol=pickle.HIGHEST_PROTOCOL)),
        copy.deepcopy,
        copy.copy,
        lambda clay: clay.copy(),
    ],
    ids=["pickle", "pickle-highest", "deepcopy", "copy", "method"],
)
def test_duplicates_are_exact_and_independent(detailed_clay, duplicate):
    twin = duplicate(detailed_clay)
    assert type(twin) is vdbclay.Clay
    assert_same_clay_content(detailed_clay, twin)
    assert (twin.undo_budget_bytes, twin.dense_budget_bytes) == (12345678, 87654321)
    assert (twin.undo_depth, twin.redo_depth) == (0, 0)

    original = snapshot(detailed_clay)
    twin.add_sphere((0.0, 0.0, 0.0), 10.0)
    assert twin.mass() != original["mass"]
    assert_same_density(original, snapshot(detailed_clay))


def test_clay_crosses_process_boundaries(detailed_clay):
    # spawn, not fork: a forked child would inherit the TBB worker pool in an unusable state.
    context = multiprocessing.get_context("spawn")
    with concurrent.futures.ProcessPoolExecutor(max_workers=1, mp_context=context) as pool:
        mass = pool.submit(operator.methodcaller("mass"), detailed_clay).result(timeout=120)
        dense = pool.submit(operator.methodcaller("to_dense", *EDIT_REGION), detailed_clay).result(timeout=120)
    assert mass == pytest.approx(detailed_clay.mass(), rel=1e-12)
    assert np.array_equal(dense, detailed_clay.to_dense(*EDIT_REGION))


# --- Settings ---------------------------------------------------------------------------------------


def test_settings_are_exposed_and_fixed_ones_are_read_only():
    clay = vdbclay.Clay(voxel_size=0.25, iso=0.3)
    assert (clay.voxel_size, clay.iso) == (0.25, pytest.approx(0.3))
    with pytest.raises(AttributeError):
        clay.voxel_size = 1.0
    with pytest.raises(AttributeError):
        clay.iso = 0.5
    assert clay.dense_budget_bytes == 1 << 30
    clay.dense_budget_bytes = 4096
    assert clay.dense_budget_bytes == 4096
    clay.to_dense((0, 0, 0), (9, 9, 9))  # 4000 bytes: within the budget
    assert "voxel_size=0.25" in repr(clay)


# --- Threads ---------------------------------------------------------------------------------------


def test_long_edits_release_the_gil():
    """While other threads sculpt, Python code keeps running, and two clays sculpted at once come
    out as when sculpted one after the other."""
    vdbclay.Clay().add_sphere((0.0, 0.0, 0.0), 4.0)  # the first edit starts the thread pool
    # A sphere large enough that one edit lasts long enough to see a stall (interiors are tiles,
    # so the time follows the surface).
    radius = 40.0
    while True:
        serial = vdbclay.Clay()
        start = time.perf_counter()
        serial.add_sphere((0.5, 0.5, 0.5), radius)
        duration = time.perf_counter() - start
        if duration > 0.2 or radius > 700:
            break
        radius *= 1.5
    assert duration > 0.1, "the edit is too quick to tell whether the GIL was released"

    # A ticker thread notes the time every millisecond; were the GIL held during add_sphere, it
    # could not run for a whole edit.
    ticks, ticking = [], threading.Event()

    def tick():
        while ticking.is_set():
            ticks.append(time.perf_counter())
            time.sleep(0.001)

    ticking.set()
    ticker = threading.Thread(target=tick)
    ticker.start()
    clays = [vdbclay.Clay(), vdbclay.Clay()]
    workers = [threading.Thread(target=c.add_sphere, args=((0.5, 0.5, 0.5), radius)) for c in clays]
    for w in workers:
        w.start()
    for w in workers:
        w.join()
    finished = time.perf_counter()
    ticking.clear()
    ticker.join()
    longest_gap = np.diff([t for t in ticks if t < finished] + [finished]).max()
    assert longest_gap < 0.5 * duration
    for c in clays:
        assert c.statistics() == serial.statistics()
        assert c.mass() == pytest.approx(serial.mass(), rel=1e-12)


def test_calls_on_one_clay_from_several_threads_are_serialised():
    centers = [(8.0 * i, 0.0, 0.0) for i in range(32)]
    box = ((-4, -4, -4), (8 * len(centers) + 4, 4, 4))
    serial = vdbclay.Clay()
    for c in centers:
        serial.add_sphere(c, 3.0)
    expected = serial.to_dense(*box)
    # Unserialised edits of one tree lose voxels in about half the rounds: several rounds.
    for _ in range(6):
        clay = vdbclay.Clay()
        threads = [threading.Thread(target=clay.add_sphere, args=(c, 3.0)) for c in centers]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        assert clay.undo_depth == len(centers)
        assert np.array_equal(clay.to_dense(*box), expected)
