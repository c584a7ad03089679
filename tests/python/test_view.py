"""HeightfieldView (paper sections 4.2 and 4.3) from Python: the depth equals a brute-force scan of
every row after random edits, undo, redo and deformation steps; an update reads only the rows the
changes cross; objects one behind the other are never joined; bad input changes nothing."""

import gc

import numpy as np
import pytest
from conftest import assert_unchanged, random_edit, snapshot

import vdbclay


def brute_force(clay, view):
    """(first nodes, depth) of every row, from a dense copy of the view's domain with NumPy."""
    lo, hi = (np.array(c) for c in view.domain)
    dense = clay.to_dense(tuple(lo), tuple(hi))
    w, h, n = view.width, view.height, view.row_length
    s00 = np.array(view.row_start(0, 0))
    right = np.array(view.row_start(1, 0)) - s00
    up = np.array(view.row_start(0, 1)) - s00
    step = np.array(view.row_step)
    py, px, t = np.meshgrid(np.arange(h), np.arange(w), np.arange(n), indexing="ij")
    index = s00 + px[..., None] * right + py[..., None] * up + t[..., None] * step - lo
    rows = dense[index[..., 0], index[..., 1], index[..., 2]]
    inside = rows >= np.float32(clay.iso)
    hit = inside.any(axis=-1)
    first = np.where(hit, np.argmax(inside, axis=-1), n)
    f = np.minimum(first, n - 1)
    v1 = np.take_along_axis(rows, f[..., None], -1)[..., 0].astype(np.float64)
    v0 = np.take_along_axis(rows, np.maximum(f - 1, 0)[..., None], -1)[..., 0].astype(np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        along = np.where(f > 0, f - 1 + (np.float32(clay.iso) - v0) / (v1 - v0), f)
    a = int(np.flatnonzero(step)[0])
    depth = (s00[a] + step[a] * along) * clay.voxel_size
    return first.astype(np.int32), np.where(hit, depth, np.nan).astype(np.float32)


def assert_matches_brute_force(clay, view):
    first, depth = brute_force(clay, view)
    np.testing.assert_array_equal(view.first_nodes(), first)
    np.testing.assert_allclose(view.depth(), depth, rtol=1e-5, atol=1e-5, equal_nan=True)


@pytest.mark.parametrize("axis", ["z", "-z", "x", "-y"])
def test_depth_equals_brute_force_after_random_edits_and_undo(axis):
    rng = np.random.default_rng(11)
    clay = vdbclay.Clay()
    clay.add_sphere((0, 0, 0), 10.0)
    view = vdbclay.HeightfieldView(clay, axis=axis)
    assert view.update()["full_scan"]
    assert_matches_brute_force(clay, view)
    incremental = 0
    for i in range(25):
        if i % 5 == 3:
            clay.undo()
        elif i % 7 == 6:
            clay.redo()
        else:
            random_edit(clay, rng)
        stats = view.update()
        incremental += not stats["full_scan"]
        assert_matches_brute_force(clay, view)
    assert incremental >= 15


def test_depth_equals_brute_force_during_a_press():
    clay = vdbclay.Clay()
    clay.add_box((-11.5, -11.5, -0.5), (11.5, 11.5, 9.5))
    scene = vdbclay.Scene(clay, fluidity=0.1)
    scene.add_tool(vdbclay.Tool.box((-16, -16, -4), (16, 16, -0.5)), static=True)
    finger = scene.add_tool(vdbclay.Tool.sphere(4.0), position=(0.4, 0.7, 14.25))
    view = vdbclay.HeightfieldView(clay, axis="z")
    view.update()
    changed = 0
    for i in range(1, 11):
        scene.move_tool(finger, position=(0.4, 0.7, 14.25 - 0.25 * i))
        stats = view.update()
        assert not stats["full_scan"]
        assert stats["rows_touched"] < stats["rows"]
        changed += stats["rows_changed"]
        assert_matches_brute_force(clay, view)
    assert changed > 0


def test_an_update_reads_only_the_rows_the_changes_cross():
    clay = vdbclay.Clay()
    clay.add_sphere((0, 0, 0), 20.0)
    view = vdbclay.HeightfieldView(clay, axis="z")
    full = view.update()
    before = view.depth()
    clay.add_sphere((3.0, -2.0, 20.0), 2.5)
    stats = view.update()
    # The edit logs the leaf blocks (8 cells a side) it changed: at most two a side here.
    assert 0 < stats["rows_touched"] <= 16 * 16 and stats["rows_touched"] * 20 < stats["rows"]
    assert stats["cells_read"] * 20 < full["cells_read"]
    after = view.depth()
    moved = ~((before == after) | (np.isnan(before) & np.isnan(after)))
    assert moved.sum() > 10
    py, px = np.nonzero(moved)
    starts = np.array([view.row_start(int(x), int(y)) for x, y in zip(px, py)])
    assert np.all(np.abs(starts[:, 0] - 3) <= 4) and np.all(np.abs(starts[:, 1] + 2) <= 4)
    idle = view.update()
    assert idle["rows_touched"] == 0 and idle["cells_read"] == 0


def test_two_objects_one_behind_the_other_are_not_joined():
    clay = vdbclay.Clay()
    clay.add_sphere((0, 0, 16), 6.0)
    clay.add_sphere((3, 0, -8), 10.0)
    view = vdbclay.HeightfieldView(clay, axis="z")
    view.update()
    mesh = view.mesh()
    above = mesh.vertices[:, 2][mesh.faces] > 7.0
    count = above.sum(axis=1)
    assert np.all((count == 0) | (count == 3))
    assert (count == 3).sum() > 100 and (count == 0).sum() > 100


def test_image_is_shaded_where_rows_hold_clay():
    clay = vdbclay.Clay()
    clay.add_sphere((0, 0, 0), 10.0)
    view = vdbclay.HeightfieldView(clay, axis="-y")
    view.update()
    image = view.image()
    assert image.shape == (view.height, view.width, 3) and image.dtype == np.uint8
    grey = (image[..., 0] == image[..., 1]) & (image[..., 1] == image[..., 2])
    np.testing.assert_array_equal(~grey, ~np.isnan(view.depth()))
    assert len(np.unique(image[~grey][:, 0])) > 20


def test_the_view_keeps_its_clay_alive():
    clay = vdbclay.Clay()
    clay.add_sphere((0, 0, 0), 5.0)
    view = vdbclay.HeightfieldView(clay)
    del clay
    gc.collect()
    view.clay.add_sphere((0, 0, 6), 2.0)
    assert view.update()["full_scan"]
    assert np.isfinite(view.depth()).sum() > 50


def test_bad_input_raises_and_changes_nothing(sculpted_clay):
    before = snapshot(sculpted_clay)
    with pytest.raises(ValueError, match="axis must be one of"):
        vdbclay.HeightfieldView(sculpted_clay, axis="w")
    with pytest.raises(ValueError, match="margin"):
        vdbclay.HeightfieldView(sculpted_clay, margin=0)
    with pytest.raises(ValueError, match="max_jump"):
        vdbclay.HeightfieldView(sculpted_clay, max_jump=float("nan"))
    with pytest.raises(ValueError, match="refine"):
        vdbclay.HeightfieldView(sculpted_clay, refine=17)
    with pytest.raises(TypeError):
        vdbclay.HeightfieldView("not a clay")
    view = vdbclay.HeightfieldView(sculpted_clay)
    view.update()
    with pytest.raises(ValueError, match="outside"):
        view.row_start(view.width, 0)
    assert_unchanged(before, snapshot(sculpted_clay))


def test_render_policy_switches_on_measured_times():
    policy = vdbclay.RenderPolicy(frame_budget_ms=40.0)
    assert policy.choose(100000, True) == "marching_cubes"  # nothing measured yet
    policy.record_marching_cubes(20.0, 10000)
    policy.record_simulation(25.0)
    policy.record_heightfield(3.0)
    assert policy.predicted_marching_cubes_ms(5000) == pytest.approx(10.0)
    assert policy.choose(5000, True) == "marching_cubes"
    assert policy.choose(8000, True) == "heightfield"
    assert policy.choose(8000, False) == "marching_cubes"
    with pytest.raises(ValueError):
        policy.record_simulation(float("inf"))
    with pytest.raises(ValueError):
        vdbclay.RenderPolicy(frame_budget_ms=0.0)
