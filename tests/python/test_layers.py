"""The layers from Python: parameters read and set by name from the layers' descriptions, keywords
of Scene() and configure() applied all or nothing, step statistics per layer, built-in layers
added by name, plug-in loading's errors, and Python layers that declare their traits."""

import math
import os
import pathlib
import random

import numpy as np
import pytest

import vdbclay
from conftest import assert_same_density, snapshot

# The paper's three layers come first, in its order; a layer added to the build comes after them
# (engine/src/layers/CMakeLists.txt lists them), and these tests need no change for it.
PAPER = ["large_scale_displacement", "mass_conservation", "surface_tension"]
BUILTIN = vdbclay.builtin_layer_names()
WITHOUT_TENSION = [name for name in BUILTIN if name != "surface_tension"]


def block_on_support(**kwargs):
    clay = vdbclay.Clay()
    clay.add_box((-8.5, -8.5, -0.5), (8.5, 8.5, 7.5))
    scene = vdbclay.Scene(clay, **kwargs)
    scene.add_tool(vdbclay.Tool.box((-12, -12, -4), (12, 12, -0.5)), static=True)
    finger = scene.add_tool(vdbclay.Tool.sphere(3.0), position=(0, 0, 11.0))
    return clay, scene, finger


def all_params(scene):
    return {name: dict(scene.layers[name].params) for name in scene.layers}


def test_the_builtin_layers_describe_their_parameters():
    scene = block_on_support()[1]
    assert BUILTIN[:3] == PAPER and list(scene.layers) == BUILTIN
    described = {name: scene.layers[name].params.describe() for name in PAPER}
    assert [d["name"] for d in described["mass_conservation"]] == [
        "excess_threshold", "max_relax_iterations", "over_move", "route_radius", "fill_first", "window_cells",
        "settle_later_changes"]
    assert set(dict(scene.layers["large_scale_displacement"].params)) == {
        "fluidity", "distance_offset", "border_density", "reach", "splat", "rigid_whole_voxels", "sharpen_splat",
        "pushes_stop_at_supports", "fields_only_where_pushes_go_on"}
    for rows in described.values():
        for row in rows:
            assert set(row) >= {"name", "type", "default", "allowed", "doc"} and row["doc"], row
            assert row["value"] == row["default"]  # a new scene has the defaults
    fluidity = next(d for d in described["large_scale_displacement"] if d["name"] == "fluidity")
    assert fluidity["type"] == "real" and fluidity["allowed"] == "[0, 1]" and fluidity["default"] == 1.0
    splat = next(d for d in described["large_scale_displacement"] if d["name"] == "splat")
    assert splat["type"] == "choice" and "cell" in splat["allowed"] and "point" in splat["allowed"]
    assert scene.layers["large_scale_displacement"].params["reach"] == math.inf


def test_a_parameter_set_by_name_reads_back_and_a_bad_one_names_the_range_and_changes_nothing():
    scene = block_on_support()[1]
    layer = scene.layers["mass_conservation"]
    assert layer.name == "mass_conservation" and layer.enabled
    params = layer.params
    params["excess_threshold"] = 1.02
    params["max_relax_iterations"] = 1000
    params["over_move"] = False
    assert params["excess_threshold"] == 1.02 and params["max_relax_iterations"] == 1000
    assert params["over_move"] is False and isinstance(params["max_relax_iterations"], int)
    before = dict(params)
    with pytest.raises(ValueError, match=r"excess_threshold.*\[1, inf"):
        params["excess_threshold"] = 0.5
    with pytest.raises(ValueError, match="route_radius"):
        params["route_radius"] = 65
    with pytest.raises(ValueError, match="whole number"):
        params["route_radius"] = 2.5
    with pytest.raises(ValueError):
        params["over_move"] = "yes"
    with pytest.raises(KeyError, match="excess_threshold"):  # the message lists the layer's parameters
        params["no_such_parameter"] = 1
    with pytest.raises(KeyError):
        params["no_such_parameter"]
    assert dict(params) == before
    splat = scene.layers["large_scale_displacement"].params
    splat["splat"] = "point"
    with pytest.raises(ValueError, match="cell"):
        splat["splat"] = "trilinear"
    assert splat["splat"] == "point"
    params["excess_threshold"] = np.float64(1.05)  # NumPy scalars too
    params["route_radius"] = np.int32(4)
    assert params["excess_threshold"] == 1.05 and params["route_radius"] == 4


def test_keywords_go_to_the_layer_that_declares_them_all_or_nothing():
    clay, scene, _ = block_on_support(fluidity=0.5, excess_threshold=1.02, crumb_max_cells=4, splat="point")
    assert scene.layers["large_scale_displacement"].params["fluidity"] == 0.5
    assert scene.layers["mass_conservation"].params["excess_threshold"] == 1.02
    assert scene.layers["surface_tension"].params["crumb_max_cells"] == 4
    scene.configure(reach=None, fluidity=None)  # None keeps the value (reach None: still the paper's rule)
    assert scene.layers["large_scale_displacement"].params["reach"] == math.inf
    assert scene.layers["large_scale_displacement"].params["fluidity"] == 0.5
    before = all_params(scene)
    with pytest.raises(ValueError, match="tension_threshold"):
        scene.configure(fluidity=0.25, excess_threshold=1.5, tension_threshold=2.0)
    assert all_params(scene) == before  # the two good ones were put back
    with pytest.raises(TypeError, match="fluidity"):  # the message lists the known keywords
        scene.configure(fluidity=0.25, fluidty=0.3)
    assert all_params(scene) == before
    with pytest.raises(TypeError):
        vdbclay.Scene(clay, no_such_setting=1)


def test_step_statistics_are_kept_per_layer_and_summed():
    clay, scene, finger = block_on_support()
    for i in range(1, 6):
        stats = scene.move_tool(finger, position=(0, 0, 11.0 - 0.25 * i))
    assert stats["contact"] and list(stats["layers"]) == BUILTIN
    for name, figures in stats["layers"].items():
        assert figures["ms"] == stats["layer_ms"][name] and figures["ms"] >= 0
    per_layer = sum(figures.get("cells_touched", 0) for figures in stats["layers"].values())
    assert stats["cells_touched"] == per_layer > 0
    assert stats["relax_iterations"] == stats["layers"]["mass_conservation"]["relax_iterations"] > 0
    assert stats["crumbs"] == stats["layers"]["surface_tension"]["crumbs"]
    assert "cells_reached" in stats["layers"]["large_scale_displacement"]
    scene.layers.disable("mass_conservation")
    stats = scene.move_tool(finger, position=(0, 0, 9.5))
    assert "mass_conservation" not in stats["layers"] and stats["relax_iterations"] == 0  # still there


def test_a_deeper_press_whose_pushes_go_on_asks_the_fields_only_there_and_moves_the_clay_as_the_whole_fields_do():
    # Pressed 4 voxels in, the finger raises a rim whose cells can overhang nearly empty ones:
    # there the pushes go on. Layer 1 then asks its fields only at the cells whose pushes go on
    # (tens of them, where the whole fields reach the block's 2,300 cells), with the same result
    # bit for bit as the whole fields.
    runs = {}
    for alone in (True, False):
        clay, scene, finger = block_on_support()
        scene.layers["large_scale_displacement"].params["fields_only_where_pushes_go_on"] = alone
        asked, moved = [], []
        for i in range(1, 29):
            layer1 = scene.move_tool(finger, position=(0, 0, 11.0 - 0.25 * i))["layers"]["large_scale_displacement"]
            if not layer1["pushes_stopped_everywhere"]:
                asked.append((layer1["fields_only_where_pushes_go_on"], layer1["cells_where_pushes_go_on"]))
                moved.append(layer1["cells_touched"])
        runs[alone] = (snapshot(clay), asked, moved)
    (alone, asked, moved), (whole, asked_whole, moved_whole) = runs[True], runs[False]
    assert len(asked) >= 10, asked  # measured: 16 of the 28 steps
    assert all(only == 1 and 0 < cells < 100 for only, cells in asked), asked
    assert all(only == 0 for only, _ in asked_whole), asked_whole
    assert moved == moved_whole and sum(moved) > 100, (moved, moved_whole)
    assert_same_density(whole, alone)


def test_a_press_straight_down_into_clay_on_its_support_moves_nothing_in_layer_one_and_says_so():
    # Every cell's line of clay downwards reaches the table: layer 1 computes no field, and the
    # dent comes from mass conservation emptying the finger's cells. Under the paper's k-rule
    # the same press moves the whole block down.
    for stop in (True, False):
        clay, scene, finger = block_on_support()
        scene.layers["large_scale_displacement"].params["pushes_stop_at_supports"] = stop
        mass = clay.mass()
        asked_near = 0
        for i in range(1, 9):
            stats = scene.move_tool(finger, position=(0, 0, 11.0 - 0.25 * i))
            layer1 = stats["layers"]["large_scale_displacement"]
            asked_near += layer1["stops_asked_whole"] == 0 and layer1["stop_blocks_asked"] > 0
        assert layer1["pushes_stopped_everywhere"] == (1 if stop else 0)
        # The first step asks the whole clay; once it was found stopped, each later step asks only
        # the blocks near what changed.
        assert asked_near == (7 if stop else 0), asked_near
        if stop:
            assert layer1["cells_touched"] == 0 and layer1["cells_reached"] == 0
            assert stats["layers"]["mass_conservation"]["cells_touched"] > 0
        else:
            assert layer1["cells_touched"] > 1000, layer1["cells_touched"]
        assert abs(clay.mass() - mass) <= 1e-6 * mass
        top = float(clay.sample([(0.0, 0.0, 7.0)])[0])
        assert top < 0.5, f"the finger's cells keep {top:.3f} at the old top"


def _press_with_edits(seed, fresh_layer_one):
    """A finger pressed into a block on a table, mostly straight down, with sculpting edits and
    undos between the steps; `fresh_layer_one`: layer 1 is replaced before each step, so that it
    keeps nothing between steps. Returns each step's outcome and the densities after each action,
    and how many steps asked only the blocks near the changes."""
    rng = random.Random(seed)
    start = (rng.uniform(-4, 4), rng.uniform(-4, 4), 12.0)
    clay = vdbclay.Clay()
    clay.add_box((-10.5, -10.5, -0.5), (10.5, 10.5, 8.5))
    scene = vdbclay.Scene(clay)
    scene.add_tool(vdbclay.Tool.box((-14, -14, -4), (12 if seed % 3 else 3, 14, -0.5)), static=True)
    if seed % 2:
        scene.fix_box((-11, -11, -0.5), (-6, 11, 0.5))
    finger = scene.add_tool(vdbclay.Tool.sphere(3.0), position=start)
    p, record, near = np.array(start), [], 0
    for _ in range(30):
        action = rng.random()
        if action < 0.06:
            clay.add_sphere((rng.uniform(-8, 8), rng.uniform(-8, 8), rng.uniform(6, 10)), rng.uniform(1, 2.5))
        elif action < 0.09 and clay.undo_depth:
            clay.undo()
        else:
            p = p + np.array(rng.choice([(0, 0, -0.25)] * 30 + [(0.25, 0, -0.25), (0, 0, 0.25)]))
            if fresh_layer_one:
                at = list(scene.layers).index("large_scale_displacement")
                scene.layers.remove("large_scale_displacement")
                scene.layers.add("large_scale_displacement", index=at)
            layer1 = scene.move_tool(finger, position=tuple(p))["layers"].get("large_scale_displacement", {})
            record.append(layer1.get("pushes_stopped_everywhere", -1))
            near += layer1.get("stops_asked_whole", 1) == 0 and layer1.get("stop_blocks_asked", 0) > 0
        record.append(clay.to_dense((-16, -16, -6), (16, 16, 16)).tobytes())
    return record, near


def test_layer_one_s_memory_of_stopped_pushes_gives_the_steps_of_a_fresh_layer_through_edits_and_undos():
    # Layer 1 keeps which blocks' pushes go on and asks again only near what changed; edits and
    # undos make it ask the whole clay. Step for step, the clay is the same as with a layer 1
    # that is new at every step, on a table under the whole block or half of it.
    near_steps = stopped_steps = 0
    for seed in (1, 2, 4, 5):
        kept, near = _press_with_edits(seed, False)
        fresh, fresh_near = _press_with_edits(seed, True)
        assert kept == fresh, f"seed {seed}: the steps differ"
        assert fresh_near == 0
        near_steps += near
        stopped_steps += sum(1 for r in kept if r == 1)
    assert stopped_steps >= 10 and near_steps >= 10, (stopped_steps, near_steps)


def test_a_builtin_layer_is_removed_and_added_back_by_name():
    scene = block_on_support()[1]
    scene.layers.remove("surface_tension")
    assert list(scene.layers) == WITHOUT_TENSION
    layer = scene.layers.add("surface_tension", index=0)
    assert layer.name == "surface_tension" and list(scene.layers) == ["surface_tension"] + WITHOUT_TENSION
    assert dict(layer.params)["tension_threshold"] == 0.3  # its defaults
    with pytest.raises(ValueError, match="already"):
        scene.layers.add("surface_tension")
    with pytest.raises(ValueError, match="mass_conservation"):  # the message names the built-in layers
        scene.layers.add("no_such_layer")
    assert list(scene.layers) == ["surface_tension"] + WITHOUT_TENSION


def test_loading_a_plugin_that_is_not_there_or_not_a_layer_is_refused_and_changes_nothing(tmp_path):
    clay, scene, finger = block_on_support()
    before, layers = snapshot(clay), list(scene.layers)
    with pytest.raises(OSError):
        scene.layers.load(tmp_path / "libmissing.so")
    not_a_library = tmp_path / "libnotalayer.so"
    not_a_library.write_bytes(b"this is no shared library")
    with pytest.raises(OSError):
        scene.layers.load(not_a_library)
    assert list(scene.layers) == layers
    assert_same_density(before, snapshot(clay))
    scene.move_tool(finger, position=(0, 0, 10.5))  # and the scene still steps


def test_a_shared_library_without_the_entry_point_is_a_value_error():
    # The Python extension itself is a shared library, and no layer plug-in.
    import vdbclay._core as core
    scene = block_on_support()[1]
    with pytest.raises(ValueError, match="vdbclay_"):
        scene.layers.load(core.__file__)
    assert list(scene.layers) == BUILTIN


# The C++ tests' plug-in (tests/cpp/scene/plugins/sample_plugin.cpp): multiplies the clay by its
# parameter "factor". The test command builds it before the Python tests run.
SAMPLE_PLUGIN = pathlib.Path(os.environ.get("VDBCLAY_TEST_PLUGIN", "build/release/tests/cpp/libvdbclay_test_plugin_0.so"))


@pytest.mark.skipif(not SAMPLE_PLUGIN.exists(), reason="build the C++ tests first (./run.sh test does)")
def test_a_plugin_loaded_from_python_runs_with_its_parameters_and_its_step_undoes():
    clay, scene, finger = block_on_support()
    before, mass = snapshot(clay), clay.mass()
    layer = scene.layers.load(SAMPLE_PLUGIN, index=0)
    assert list(scene.layers)[0] == "scale_from_plugin"
    layer.params["factor"] = 0.5
    with pytest.raises(ValueError, match=r"\[0, 2\]"):
        layer.params["factor"] = 3.0
    for name in BUILTIN:
        scene.layers.disable(name)
    stats = scene.step()
    assert stats["layers"]["scale_from_plugin"]["scaled"] == 1
    assert clay.mass() == pytest.approx(0.5 * mass, rel=1e-6)
    assert scene.undo()
    assert_same_density(before, snapshot(clay))


def test_a_python_layer_declares_its_traits_and_reports_its_changes():
    clay, scene, finger = block_on_support()

    class Recorder:
        reports_every_change = True
        name = "recorder"

        def __init__(self):
            self.calls = 0

        def __call__(self, clay_in_step, info):
            self.calls += 1
            assert info["voxel_size"] == 1.0 and isinstance(info["whole_clay"], bool)
            return np.array([[0, 0, 0], [1, 0, 0]])

    recorder = Recorder()
    scene.add_layer(recorder)
    layer = scene.layers["recorder"]
    assert layer.traits.reports_every_change and not layer.traits.looks_near_changes
    assert dict(layer.params) == {}
    stats = scene.move_tool(finger, position=(0, 0, 10.75))
    assert recorder.calls == 1 and stats["layers"]["recorder"]["cells_touched"] == 2

    def plain(clay_in_step, info):
        return None

    scene.add_layer(plain)
    assert not scene.layers["plain"].traits.reports_every_change


def test_a_python_layer_that_returns_bad_cells_rolls_the_step_back():
    clay, scene, finger = block_on_support()
    scene.move_tool(finger, position=(0, 0, 10.5))
    before = snapshot(clay)

    def bad(clay_in_step, info):
        return np.array([[0.5, 0, 0]])

    bad.reports_every_change = True
    scene.add_layer(bad)
    with pytest.raises(ValueError, match="integers"):
        scene.move_tool(finger, position=(0, 0, 10.25))
    assert_same_density(before, snapshot(clay))
    assert scene.pose(finger)[0] == (0.0, 0.0, 10.5)
