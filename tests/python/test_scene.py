"""The deformation scene from Python: tools, supports, fixed cells, layers and step statistics."""

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import vdbclay
from conftest import assert_same_density, cube_mesh, snapshot

NAN = float("nan")


def block_on_support(fluidity=1.0, **kwargs):
    clay = vdbclay.Clay()
    clay.add_box((-8.5, -8.5, -0.5), (8.5, 8.5, 7.5))
    scene = vdbclay.Scene(clay, fluidity=fluidity, **kwargs)
    scene.add_tool(vdbclay.Tool.box((-12, -12, -4), (12, 12, -0.5)), static=True)
    finger = scene.add_tool(vdbclay.Tool.sphere(3.0), position=(0, 0, 11.0))
    return clay, scene, finger


def test_press_keeps_the_mass_and_reports_each_step():
    clay, scene, finger = block_on_support()
    mass = clay.mass()
    for i in range(1, 13):
        stats = scene.move_tool(finger, position=(0, 0, 11.0 - 0.25 * i))
        assert abs(stats["mass_after"] - mass) <= 1e-6 * mass
        assert abs(stats["mass_before"] - stats["mass_after"]) <= 1e-6 * mass
    assert stats["contact"]
    assert set(stats["layer_ms"]) == set(vdbclay.builtin_layer_names())
    assert stats["relax_iterations"] > 0 and stats["cells_touched"] > 0
    assert stats["components"] == 1
    assert abs(clay.mass() - mass) <= 1e-6 * mass
    # The finger's bottom went from the top (8) down to 5: the surface under it followed.
    column = clay.to_dense((0, 0, 0), (0, 0, 12))[0, 0]
    assert column[6] < 0.6 and column[3] >= 0.6


def test_undo_puts_back_the_clay_and_the_tool_of_each_step_and_redo_replays_it():
    clay, scene, finger = block_on_support(fluidity=0.5)
    for i in range(1, 9):
        scene.move_tool(finger, position=(0, 0, 11.0 - 0.25 * i))
    before, pose = snapshot(clay), scene.pose(finger)[0]
    for i in range(9, 13):
        scene.move_tool(finger, position=(0, 0, 11.0 - 0.25 * i))
    after = snapshot(clay)
    assert not np.array_equal(before["dense"], after["dense"])
    for _ in range(4):
        assert scene.undo()
    assert_same_density(before, snapshot(clay))
    assert scene.pose(finger)[0] == pytest.approx(pose, abs=1e-12)
    for _ in range(4):
        assert scene.redo()
    assert_same_density(after, snapshot(clay))
    assert scene.pose(finger)[0] == pytest.approx((0, 0, 8.0), abs=1e-12)
    assert not scene.redo()

    scene.undoable = False
    scene.move_tool(finger, position=(0, 0, 7.75))
    assert not scene.undoable and clay.undo_depth == 0 and not scene.undo()


def test_every_tool_kind_can_press():
    vertices, faces = cube_mesh((-2, -2, -2), 4)
    piece = vdbclay.Clay()
    piece.add_sphere((0, 0, 0), 2.5)
    for tool in [vdbclay.Tool.sphere(2.5), vdbclay.Tool.box((-2, -2, -2), (2, 2, 2)),
                 vdbclay.Tool.capsule((0, 0, -1), (0, 0, 1), 2.0), vdbclay.Tool.cylinder((0, 0, -2), (0, 0, 2), 2.0),
                 vdbclay.Tool.from_mesh(vertices, faces), vdbclay.Tool.from_clay(piece)]:
        clay, scene, _ = block_on_support()
        mass = clay.mass()
        t = scene.add_tool(tool, position=(4.0, 4.0, 10.5))
        for i in range(1, 9):
            scene.move_tool(t, position=(4.0, 4.0, 10.5 - 0.25 * i))
        assert abs(clay.mass() - mass) <= 1e-6 * mass, repr(tool)
        assert clay.sample([(4.0, 4.0, 8.0)])[0] < 0.6, repr(tool)  # the tool made room where it went


def test_rotation_as_matrix_or_quaternion_is_the_same():
    angle = math.pi / 6
    matrix = np.array([[math.cos(angle), -math.sin(angle), 0], [math.sin(angle), math.cos(angle), 0], [0, 0, 1]])
    quaternion = (math.cos(angle / 2), 0.0, 0.0, math.sin(angle / 2))  # (w, x, y, z)
    results = []
    for rotation in (matrix, quaternion):
        clay, scene, _ = block_on_support()
        t = scene.add_tool(vdbclay.Tool.box((-4, -1, -1), (4, 1, 1)), position=(0, 0, 9.0), rotation=rotation)
        for i in range(1, 7):
            scene.move_tool(t, position=(0, 0, 9.0 - 0.25 * i), rotation=rotation)
        results.append(clay.to_dense((-10, -10, -2), (10, 10, 12)))
    assert np.array_equal(results[0], results[1])


def test_layers_can_be_listed_disabled_reordered_and_written_in_python():
    clay, scene, finger = block_on_support()
    assert list(scene.layers) == vdbclay.builtin_layer_names()
    assert list(scene.layers)[:3] == ["large_scale_displacement", "mass_conservation", "surface_tension"]
    calls = []

    def count_calls(clay_in_step, info):
        calls.append(info["voxel_size"])
        assert clay_in_step.mass() > 0  # the clay can be read from a Python layer

    scene.add_layer(count_calls)
    assert scene.layers.names()[-1] == "count_calls"
    scene.step()
    assert calls == [1.0]
    scene.layers.disable("count_calls")
    scene.step()
    assert calls == [1.0]
    scene.layers.enable("count_calls")
    scene.layers.move("count_calls", 0)
    assert scene.layers[0] == "count_calls"
    scene.layers.disable("mass_conservation")
    assert not scene.layers.is_enabled("mass_conservation")
    scene.step()
    assert len(calls) == 2


def test_a_failing_python_layer_rolls_the_step_back():
    clay, scene, finger = block_on_support()
    scene.move_tool(finger, position=(0, 0, 10.5))
    before = snapshot(clay)

    def fail(clay_in_step, info):
        raise RuntimeError("asked to fail")

    scene.add_layer(fail)
    with pytest.raises(RuntimeError, match="asked to fail"):
        scene.move_tool(finger, position=(0, 0, 10.25))
    assert_same_density(before, snapshot(clay))
    assert scene.pose(finger)[0] == (0.0, 0.0, 10.5)


BAD_SCENE_CALLS = [
    ("NaN position", lambda s, f: s.move_tool(f, position=(NAN, 0, 0)), ValueError),
    ("position of 2 values", lambda s, f: s.move_tool(f, position=(0, 0)), ValueError),
    ("non-unit quaternion", lambda s, f: s.move_tool(f, position=(0, 0, 10), rotation=(1, 1, 0, 0)), ValueError),
    ("skewed matrix", lambda s, f: s.move_tool(f, position=(0, 0, 10), rotation=np.eye(3) * 2), ValueError),
    ("unknown tool", lambda s, f: s.move_tool(99, position=(0, 0, 10)), ValueError),
    ("moving a support", lambda s, f: s.move_tool(0, position=(0, 0, 0)), ValueError),
    ("fluidity above 1", lambda s, f: s.configure(fluidity=1.5), ValueError),
    ("negative fluidity", lambda s, f: s.configure(fluidity=-0.1), ValueError),
    ("negative excess threshold", lambda s, f: s.configure(excess_threshold=-1.0), ValueError),
    ("excess threshold below 1", lambda s, f: s.configure(excess_threshold=0.5), ValueError),
    ("zero relaxation cap", lambda s, f: s.configure(max_relax_iterations=0), ValueError),
    ("negative route radius", lambda s, f: s.configure(route_radius=-1), ValueError),
    ("unknown splat", lambda s, f: s.configure(splat="trilinear"), ValueError),
    ("negative tension threshold", lambda s, f: s.configure(tension_threshold=-0.3), ValueError),
    ("fixed box inverted", lambda s, f: s.fix_box((1, 1, 1), (0, 0, 0)), ValueError),
    ("unknown layer", lambda s, f: s.layers.disable("no such layer"), ValueError),
    ("layer not callable", lambda s, f: s.add_layer(42), ValueError),
]


@pytest.mark.parametrize("call, error", [pytest.param(c, e, id=n) for n, c, e in BAD_SCENE_CALLS])
def test_bad_scene_input_raises_and_leaves_scene_and_clay_unchanged(call, error):
    clay, scene, finger = block_on_support()
    scene.move_tool(finger, position=(0, 0, 10.5))
    before, pose, layers = snapshot(clay), scene.pose(finger), list(scene.layers)
    with pytest.raises(error):
        call(scene, finger)
    assert_same_density(before, snapshot(clay))
    assert scene.pose(finger)[0] == pose[0]
    assert list(scene.layers) == layers
    # And the scene still steps with its old settings.
    stats = scene.move_tool(finger, position=(0, 0, 10.25))
    assert abs(stats["mass_after"] - stats["mass_before"]) <= 1e-6 * stats["mass_before"]


def test_bad_tools_are_refused_when_made():
    with pytest.raises(ValueError):
        vdbclay.Tool.sphere(-1.0)
    with pytest.raises(ValueError):
        vdbclay.Tool.box((1, 0, 0), (0, 1, 1))
    with pytest.raises(ValueError):
        vdbclay.Tool.cylinder((0, 0, 0), (0, 0, 0), 1.0)
    vertices, faces = cube_mesh((0, 0, 0), 2)
    with pytest.raises(ValueError):
        vdbclay.Tool.from_mesh(vertices, faces[:-1])  # open
    with pytest.raises(ValueError):
        vdbclay.Tool.from_clay(vdbclay.Clay())  # empty


@settings(max_examples=12, deadline=None)
@given(
    motions=st.lists(st.tuples(st.floats(-0.6, 0.6), st.floats(-0.6, 0.6), st.floats(-0.9, 0.3)), min_size=1,
                     max_size=8),
    radius=st.floats(1.5, 3.5),
    fluidity=st.sampled_from([0.0, 0.5, 1.0]),
)
def test_random_scenes_keep_mass_stay_finite_and_repeat_exactly(motions, radius, fluidity):
    def run():
        clay = vdbclay.Clay()
        clay.add_box((-6.5, -6.5, -0.5), (6.5, 6.5, 5.5))
        scene = vdbclay.Scene(clay, fluidity=fluidity)
        scene.fix_box((-7, -7, -1), (7, 7, 0.5))
        t = scene.add_tool(vdbclay.Tool.sphere(radius), position=(0.3, -0.2, 6.0 + radius))
        position = np.array([0.3, -0.2, 6.0 + radius])
        for motion in motions:
            position = position + np.array(motion)
            scene.move_tool(t, position=tuple(position))
        return clay, position

    clay, position = run()
    again, _ = run()
    mass = 13.0 * 13.0 * 6.0
    assert abs(clay.mass() - mass) <= 1e-6 * mass
    dense = clay.to_dense((-20, -20, -10), (20, 20, 25))
    assert np.isfinite(dense).all() and (dense >= 0).all()
    assert np.array_equal(dense, again.to_dense((-20, -20, -10), (20, 20, 25)))
    # No clay in the tool's core (a voxel inside its surface).
    assert clay.sample([tuple(position)])[0] < 0.05 or radius < 2.0


def pulled_bar_row(splat):
    """The densities along the middle row of a bar 40 long after one step of layer 1 alone: boxes
    holding its two ends pull it apart, the left by 0.1 voxel and the right by 0.3."""
    clay = vdbclay.Clay()
    clay.add_box((-0.5, -1.5, -1.5), (39.5, 1.5, 1.5))
    scene = vdbclay.Scene(clay, splat=splat)
    scene.layers.disable("mass_conservation")
    scene.layers.disable("surface_tension")
    left = scene.add_tool(vdbclay.Tool.box((-3, -3, -3), (0, 3, 3)), position=(0, 0, 0))
    right = scene.add_tool(vdbclay.Tool.box((0, -3, -3), (3, 3, 3)), position=(39, 0, 0))
    mass = clay.mass()
    stats = scene.move_tools([(left, (-0.1, 0, 0), None), (right, (39.3, 0, 0), None)])
    assert abs(clay.mass() - mass) <= 1e-6 * mass
    assert stats["contact"]
    return np.array(clay.sample([(float(x), 0.0, 0.0) for x in range(6, 34)]))


def test_the_cell_splat_dilutes_a_pulled_bar_evenly_where_the_point_splat_keeps_a_full_cell():
    point, cell = pulled_bar_row("point"), pulled_bar_row("cell")
    # The bar grows by about 1%: each inner cell should hold about 0.99.
    assert point.max() > 0.995 and point.max() - point.min() > 0.005, point
    assert cell.max() - cell.min() < 1e-3 and abs(cell.mean() - 1 / 1.01) < 3e-3, cell


def test_a_tool_named_twice_in_one_move_is_refused_and_the_scene_kept():
    clay = vdbclay.Clay()
    clay.add_box((-4.5, -4.5, -0.5), (4.5, 4.5, 4.5))
    scene = vdbclay.Scene(clay)
    finger = scene.add_tool(vdbclay.Tool.sphere(2.0), position=(0, 0, 6.0))
    scene.move_tool(finger, position=(0, 0, 5.5))
    before = snapshot(clay)
    with pytest.raises(ValueError, match="named twice"):
        scene.move_tools([(finger, (0, 0, 5.0), None), (finger, (0, 0, 4.5), None)])
    after = snapshot(clay)
    assert_same_density(before, after)
    assert after["mass"] == before["mass"]
    assert scene.pose(finger)[0] == pytest.approx((0, 0, 5.5))
    scene.move_tool(finger, position=(0, 0, 5.0))  # and it still steps
