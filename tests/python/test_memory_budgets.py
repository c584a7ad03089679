"""The memory budget of what grows besides sculpting: a step's snapshot, the three layers' working
memory, fixed boxes, tool rasterisation, pictures and a level set saved beside the density. Each
raises MemoryError naming the budget before allocating, and leaves the clay, its history, the tools
and the scene as they were."""

import numpy as np
import pytest

import vdbclay
from conftest import assert_same_density, assert_unchanged, cube_mesh, snapshot


@pytest.fixture
def budget():
    """Sets the process's memory budget for one test (a function of bytes), restored after it."""
    previous = vdbclay.memory_budget()
    yield vdbclay.set_memory_budget
    vdbclay.set_memory_budget(previous)


def press(half=40.0):
    """A block with a finger above it, and the finger's id."""
    clay = vdbclay.Clay()
    clay.add_box((-half,) * 3, (half,) * 3)
    scene = vdbclay.Scene(clay)
    finger = scene.add_tool(vdbclay.Tool.sphere(3.0), position=(0, 0, half + 5.0))
    return clay, scene, finger


def refused(call, what):
    with pytest.raises(MemoryError) as raised:
        call()
    message = str(raised.value)
    assert what in message, message
    assert f"above the memory budget of {vdbclay.memory_budget()} bytes" in message, message
    assert "vdbclay.set_memory_budget" in message, message


def forget_the_history(clay):
    """Empties the edit history, so that a budget can be set from the clay's memory alone."""
    undo_budget = clay.undo_budget_bytes
    clay.undo_budget_bytes = 0
    clay.undo_budget_bytes = undo_budget
    assert clay.undo_memory_bytes == 0


def test_a_step_whose_snapshot_would_pass_the_budget_changes_nothing(budget):
    clay, scene, finger = press()
    before = snapshot(clay)
    budget(int(1.5 * clay.statistics()["memory_bytes"]))
    refused(lambda: scene.move_tool(finger, position=(0, 0, 42.5)), "this step's snapshot of the clay")
    assert_unchanged(before, snapshot(clay))
    assert tuple(scene.pose(finger)[0]) == (0, 0, 45.0)


def test_layer_one_s_working_fields_are_checked_and_the_step_rolls_back(budget):
    clay, scene, finger = press()
    # Layer 2 on the tree: its dense window (16 MB for this press) is checked on its own below.
    scene.layers["mass_conservation"].params["window_cells"] = 0
    before = snapshot(clay)
    budget(int(4 * clay.statistics()["memory_bytes"] + 10 * clay.active_voxel_count()))
    refused(lambda: scene.move_tool(finger, position=(0, 0, 42.5)), "layer 1's working fields")
    assert_unchanged(before, snapshot(clay))
    assert tuple(scene.pose(finger)[0]) == (0, 0, 45.0)
    # With a reach the fields stay near the finger: the same budget suffices.
    scene.layers["large_scale_displacement"].params["reach"] = 6.0
    assert scene.move_tool(finger, position=(0, 0, 42.5))["contact"]
    assert clay.undo_depth == before["undo_depth"] + 1


def test_a_fixed_box_beyond_the_budget_is_refused_and_fixes_nothing(budget):
    clay, scene, finger = press(10.0)
    twin_clay, twin, twin_finger = press(10.0)
    budget(64 << 20)
    refused(lambda: scene.fix_box((-1e8,) * 3, (1e8,) * 3), "fixing this box of cells")
    scene.move_tool(finger, position=(0, 0, 12.5))
    twin.move_tool(twin_finger, position=(0, 0, 12.5))
    assert np.array_equal(clay.to_dense((-14,) * 3, (14,) * 3), twin_clay.to_dense((-14,) * 3, (14,) * 3))


TOOLS = [
    ("sphere of radius 100", lambda: vdbclay.Tool.sphere(100.0)),
    ("box 300 wide", lambda: vdbclay.Tool.box((0, 0, 0), (300, 300, 100))),
    ("capsule 2e6 long", lambda: vdbclay.Tool.capsule((-1e6, 0, 0), (1e6, 0, 0), 10.0)),
    ("cylinder of radius 150", lambda: vdbclay.Tool.cylinder((0, 0, 0), (0, 0, 40), 150.0)),
    ("mesh cube of 250", lambda: vdbclay.Tool.from_mesh(*cube_mesh((0, 0, 0), 250.0))),
]


@pytest.mark.parametrize("name, make", TOOLS, ids=[t[0] for t in TOOLS])
def test_tools_are_rasterised_only_within_the_budget(budget, name, make):
    clay, scene, finger = press(10.0)
    before = snapshot(clay)
    budget(64 << 20)
    # A tool is rasterised at the voxel size of the scene it joins.
    refused(lambda: scene.add_tool(make(), position=(0, 0, 60)), "rasterising this")
    assert scene.tool_count == 1
    assert_unchanged(before, snapshot(clay))
    scene.add_tool(vdbclay.Tool.sphere(20.0), position=(0, 0, 60))  # a small one joins
    assert scene.tool_count == 2


def test_pictures_and_turntables_are_checked_before_any_frame_is_drawn(budget):
    clay = vdbclay.Clay()
    clay.add_sphere((0, 0, 0), 6.0)
    before = snapshot(clay)
    budget(256 << 20)
    refused(lambda: vdbclay.turntable(clay, frames=3600, width=2000, height=2000), "drawing these turntable frames")
    refused(lambda: vdbclay.render(clay, width=4000, height=4000, supersample=4), "drawing this picture")
    assert_unchanged(before, snapshot(clay))
    assert vdbclay.turntable(clay, frames=3, width=48, height=32).shape == (3, 32, 48, 3)


def test_layer_two_s_dense_window_is_checked_and_the_step_rolls_back(budget):
    clay, scene, finger = press(20.0)
    scene.layers["large_scale_displacement"].enabled = False
    scene.layers["mass_conservation"].params["route_radius"] = 0  # their search is charged on its own
    forget_the_history(clay)
    before = snapshot(clay)
    # The step's snapshot fits (the clay again), and 16 KB more: not the window around the
    # excess under the finger (13^3 cells at least, 23 bytes each: 50 KB).
    held = 2 * clay.memory_bytes()
    budget(held + (16 << 10))
    refused(lambda: scene.move_tool(finger, position=(0, 0, 22.5)), "layer 2's dense window")
    assert_unchanged(before, snapshot(clay))
    assert tuple(scene.pose(finger)[0]) == (0, 0, 25.0)
    budget(held + (64 << 20))
    assert scene.move_tool(finger, position=(0, 0, 22.5))["contact"]
    assert clay.undo_depth == before["undo_depth"] + 1


def haze_around_a_ball():
    """A faint haze (one tile of 128^3 cells at density 0.1, as from_dense prunes it) and a ball of
    clay in its face that the faint cells beside it give to."""
    clay = vdbclay.Clay.from_dense(np.full((128, 128, 128), 0.1, np.float32))
    clay.add_sphere((0.0, 64.0, 64.0), 8.0)
    forget_the_history(clay)
    return clay


def test_layer_three_s_scratch_is_checked_before_faint_tiles_are_split(budget):
    clay = haze_around_a_ball()
    scene = vdbclay.Scene(clay)
    for name in ("large_scale_displacement", "mass_conservation"):  # layer 3 alone
        scene.layers[name].enabled = False
    # One cell around each faint cell: the haze's 2 M cells take a fraction of a second (40 s at 8).
    scene.layers["surface_tension"].params["search_radius"] = 1
    before = snapshot(clay)
    leaves = clay.statistics()["leaf_count"]
    held = 2 * clay.memory_bytes()
    # Split, what is left of the haze's tile is 4000 leaves and more, of about 2.1 KB (8.4 MB).
    budget(held + (1 << 20))
    refused(scene.step, "layer 3's scratch")
    assert_unchanged(before, snapshot(clay))
    assert clay.statistics()["leaf_count"] == leaves
    budget(held + (64 << 20))
    assert scene.step()["cells_touched"] > 100  # the haze around the ball gathers on it
    assert abs(clay.mass() - before["mass"]) < 1e-2


def test_a_level_set_is_written_beside_the_density_only_within_the_budget(budget, tmp_path):
    clay = vdbclay.Clay()
    clay.add_sphere((0, 0, 0), 24.0)
    before = snapshot(clay)
    path = tmp_path / "with_surface.vdb"
    # The negated copy of the density alone is the clay's size again.
    budget(int(1.5 * clay.memory_bytes()))
    refused(lambda: clay.save(str(path), level_set=True), "writing the clay's level set")
    assert not path.exists()  # refused before the file was begun
    clay.save(str(path))  # the density alone writes within it
    assert_unchanged(before, snapshot(clay))
    budget(256 << 20)
    clay.save(str(path), level_set=True)
    surface = vdbclay.Clay.load(str(path), grid="surface")
    assert abs(surface.mass() / clay.mass() - 1.0) < 0.01


def smallest_budget(budget, attempt, low, high):
    """The smallest budget within which attempt() (on objects of its own) goes through, by bisection
    from a budget that refuses it (low) and one that does not (high): below the budget that refuses
    it, an attempt makes the same checks whatever the budget, so one byte less is refused by the
    largest of them."""

    def fits(bytes_):
        budget(bytes_)
        try:
            attempt()
            return True
        except MemoryError:
            return False

    assert not fits(low) and fits(high)
    while high - low > 1:
        middle = (low + high) // 2
        low, high = (low, middle) if fits(middle) else (middle, high)
    return high


def press_on_the_tree():
    """A press whose excess layer 2 relaxes on the tree by the paper's rule alone (no routes, no
    filling first: the most pops), layer 1 off."""
    clay, scene, finger = press(20.0)
    scene.layers["large_scale_displacement"].enabled = False
    scene.layers["mass_conservation"].params["window_cells"] = 0
    scene.layers["mass_conservation"].params["route_radius"] = 0
    scene.layers["mass_conservation"].params["fill_first"] = False
    forget_the_history(clay)
    return clay, scene, finger


def refused_below_its_need_and_the_same_within_it(budget, make, z, message):
    """A press step made by `make` (clay, scene, finger), moved to height z: one byte below the
    budget it needs (found by bisection) it is refused naming `message` and changes nothing; at
    the need it gives the cells a step without a budget gives. Returns the step's stats."""
    def attempt():
        _, scene, finger = make()
        scene.move_tool(finger, position=(0, 0, z))

    clay, scene, finger = make()
    held = 2 * clay.memory_bytes()
    need = smallest_budget(budget, attempt, held, held + (256 << 20))
    before = snapshot(clay)
    budget(need - 1)
    refused(lambda: scene.move_tool(finger, position=(0, 0, z)), message)
    assert_unchanged(before, snapshot(clay))
    assert tuple(scene.pose(finger)[0]) == (0, 0, 25.0)
    budget(need)
    stats = scene.move_tool(finger, position=(0, 0, z))
    budget(held + (256 << 20))
    twin_clay, twin, twin_finger = make()
    twin.move_tool(twin_finger, position=(0, 0, z))
    assert_same_density(snapshot(twin_clay), snapshot(clay))
    return stats


def test_layer_two_s_relaxation_on_the_tree_is_charged_as_it_grows_and_the_step_rolls_back(budget):
    stats = refused_below_its_need_and_the_same_within_it(budget, press_on_the_tree, 19.5,
                                                           "layer 2's relaxation on the tree")
    assert stats["relax_iterations"] > 150_000  # 11 sub-steps; the budget is checked every 8192 pops


def press_with_routes():
    """A press whose excess layer 2 sends along routes to room, layer 1 off. The routes reach 40
    cells: their search's flat arrays (6 bytes a cell over the box around the excess) then need
    more than the relaxation's window, so the smallest budget is the search's."""
    clay, scene, finger = press(20.0)
    scene.layers["large_scale_displacement"].enabled = False
    scene.layers["mass_conservation"].params["route_radius"] = 40
    forget_the_history(clay)
    return clay, scene, finger


def test_layer_two_s_route_search_is_charged_as_it_grows_and_the_step_rolls_back(budget):
    refused_below_its_need_and_the_same_within_it(budget, press_with_routes, 21.0, "layer 2's routes to room")


def ball_with_crumbs():
    """A ball of clay of radius 10, a block of faint haze beside it that gathers on it, and 60 crumbs
    around it (lone cells 2.5 cells off its surface) that surface tension gives back to it."""
    n = 40
    x, y, z = np.meshgrid(*(np.arange(n) - n // 2,) * 3, indexing="ij")
    dense = np.clip(10.5 - np.sqrt(x * x + y * y + z * z), 0.0, 1.0).astype(np.float32)
    dense[36:40, 18:22, 18:22] = 0.1
    for i in range(60):  # a spiral over the sphere of radius 13, about 6 cells apart
        h = 1.0 - (2.0 * i + 1.0) / 60
        r, phi = np.sqrt(1.0 - h * h), 2.39996323 * i
        p = np.rint(13.0 * np.array([r * np.cos(phi), r * np.sin(phi), h])).astype(int) + n // 2
        dense[tuple(p)] = 1.0
    clay = vdbclay.Clay.from_dense(dense)
    forget_the_history(clay)
    scene = vdbclay.Scene(clay)
    for name in ("large_scale_displacement", "mass_conservation"):  # layer 3 alone
        scene.layers[name].enabled = False
    return clay, scene


def test_layer_three_s_crumb_search_is_charged_as_it_grows_and_the_step_rolls_back(budget):
    def attempt():
        ball_with_crumbs()[1].step()

    clay, scene = ball_with_crumbs()
    held = 2 * clay.memory_bytes()
    need = smallest_budget(budget, attempt, held, held + (256 << 20))
    before = snapshot(clay)
    budget(need - 1)
    refused(scene.step, "layer 3's crumb search")
    assert_unchanged(before, snapshot(clay))
    budget(need)
    stats = scene.step()
    assert stats["crumbs"] == 60
    budget(held + (256 << 20))
    twin_clay, twin = ball_with_crumbs()
    twin.step()
    assert_same_density(snapshot(twin_clay), snapshot(clay))
