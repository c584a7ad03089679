"""Hostile calls, class by class (crashes, hangs, silent changes, weak errors): each raises a typed
error whose message names what to change, and leaves the clay, its history and the scene as they
were. Cases that could hang or take the process down before the fix run in a subprocess with a
timeout (test_fuzz.py holds the broad randomised suite)."""

import json
import os
import pickle
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import vdbclay
from conftest import assert_unchanged, cube_mesh, make_sphere_clay, snapshot


def run_isolated(code, timeout=60):
    """Runs code in a fresh interpreter (tests/python importable); returns (returncode, stdout, stderr)."""
    here = os.path.dirname(os.path.abspath(__file__))
    env = dict(os.environ, PYTHONPATH=here + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True,
                          timeout=timeout, env=env)
    return proc.returncode, proc.stdout, proc.stderr


# --- Objects made without their constructor --------------------------------------------------

def bare(cls):
    return cls.__new__(cls)


class _NoState:
    """Pickles as a `cls` made by cls.__new__ alone, as copyreg.__newobj__ makes it, with the given
    state (None: no state at all, so unpickling never calls __setstate__)."""

    def __init__(self, cls, state):
        self.cls, self.state = cls, state

    def __reduce__(self):
        return (bare, (self.cls,), self.state)


BARE_CALLS = [
    ("Clay repr", lambda: repr(bare(vdbclay.Clay))),
    ("Clay mass", lambda: bare(vdbclay.Clay).mass()),
    ("Clay add_sphere", lambda: bare(vdbclay.Clay).add_sphere((0, 0, 0), 2.0)),
    ("Clay voxel_size", lambda: bare(vdbclay.Clay).voxel_size),
    ("Scene step", lambda: bare(vdbclay.Scene).step()),
    ("Scene layers", lambda: len(bare(vdbclay.Scene).layers)),
    ("Tool repr", lambda: repr(bare(vdbclay.Tool))),
    ("Mesh vertices", lambda: bare(vdbclay.Mesh).vertices),
    ("Mesh volume", lambda: bare(vdbclay.Mesh).volume()),
    ("Layer name", lambda: bare(vdbclay.Layer).name),
    ("LayerList names", lambda: bare(vdbclay.LayerList).names()),
    ("IncrementalMesher update", lambda: bare(vdbclay.IncrementalMesher).update()),
    ("HeightfieldView update", lambda: bare(vdbclay.HeightfieldView).update()),
    ("Tool from a bare clay", lambda: vdbclay.Tool.from_clay(bare(vdbclay.Clay))),
    ("Scene of a bare clay", lambda: vdbclay.Scene(bare(vdbclay.Clay))),
]


@pytest.mark.parametrize("name, call", BARE_CALLS, ids=[c[0] for c in BARE_CALLS])
def test_objects_made_without_their_constructor_raise_type_error(name, call):
    with pytest.raises(TypeError, match="without its constructor"):
        call()


@pytest.mark.parametrize("state", [None, ()], ids=["no state", "empty state"])
def test_a_clay_pickle_without_its_state_raises_instead_of_crashing(state):
    data = pickle.dumps(_NoState(vdbclay.Clay, state))
    if state is None:
        clay = pickle.loads(data)  # pickle makes the object and never calls __setstate__
        with pytest.raises(TypeError, match="without its constructor"):
            repr(clay)
        with pytest.raises(TypeError, match="without its constructor"):
            clay.mass()
    else:
        with pytest.raises(TypeError, match=r"pickle state must be a tuple \(vdb_bytes"):
            pickle.loads(data)


BAD_STATES = [
    ((1, 2, 3), TypeError, "first part must be the .vdb bytes, got int"),
    ((b"garbage", 1, 2), OSError, "the .vdb bytes is truncated"),
    ((b"garbage and more garbage", 1, 2), OSError, "is not a .vdb file"),
    ((vdbclay.Clay().to_bytes(), -1, 2), ValueError, "undo_budget_bytes must be in"),
    ((vdbclay.Clay().to_bytes(), 1, "x"), TypeError, "dense_budget_bytes must be a whole number"),
    ("state", TypeError, "pickle state must be a tuple"),
]


@pytest.mark.parametrize("state, error, message", BAD_STATES, ids=[str(i) for i in range(len(BAD_STATES))])
def test_bad_pickle_states_raise_typed_errors(state, error, message):
    with pytest.raises(error, match=message):
        pickle.loads(pickle.dumps(_NoState(vdbclay.Clay, state)))


def test_init_and_setstate_again_on_a_live_clay_are_refused():
    clay = make_sphere_clay(5.0)
    before = snapshot(clay)
    with pytest.raises(TypeError, match="exists already"):
        clay.__init__(2.0)
    with pytest.raises(TypeError, match="exists already"):
        clay.__setstate__(make_sphere_clay(3.0).__getstate__())
    assert clay.voxel_size == 1.0
    assert_unchanged(before, snapshot(clay))
    scene = vdbclay.Scene(clay)
    with pytest.raises(TypeError, match="exists already"):
        scene.__init__(vdbclay.Clay())
    assert scene.clay is clay


# --- Python layers: what they may do during a step ----------------------------------------------

def _scene_with_press():
    clay = make_sphere_clay(8.0)
    scene = vdbclay.Scene(clay)
    tool = scene.add_tool(vdbclay.Tool.sphere(3.0), (0, 0, 12))
    return clay, scene, tool


LAYER_ACTIONS = [
    ("removes itself", lambda scene, clay: scene.layers.remove("hostile"), "cannot remove a layer during a step"),
    ("removes a built-in", lambda scene, clay: scene.layers.remove(scene.layers.names()[0]), "cannot remove a layer"),
    ("adds a layer", lambda scene, clay: scene.add_layer(lambda c, i: None, name="other"), "cannot add a layer"),
    ("moves a layer", lambda scene, clay: scene.layers.move("hostile", 0), "cannot move a layer"),
    ("disables a layer", lambda scene, clay: scene.layers.disable("hostile"), "cannot enable or disable"),
    ("sculpts its clay", lambda scene, clay: clay.add_sphere((0, 0, 0), 3.0), "cannot add to the clay while a scene step"),
    ("removes from its clay", lambda scene, clay: clay.remove_sphere((0, 0, 0), 3.0), "cannot remove from the clay"),
    ("smooths its clay", lambda scene, clay: clay.smooth_sphere((0, 0, 0), 3.0), "cannot smooth the clay"),
    ("undoes", lambda scene, clay: clay.undo(), "cannot undo while a scene step"),
    ("steps re-entrantly", lambda scene, clay: scene.step(), "cannot step during a step"),
    ("moves a tool", lambda scene, clay: scene.move_tool(0, (0, 0, 9)), "cannot step during a step"),
    ("adds a tool", lambda scene, clay: scene.add_tool(vdbclay.Tool.sphere(1.0)), "cannot add a tool during a step"),
    ("fixes cells", lambda scene, clay: scene.fix_box((0, 0, 0), (1, 1, 1)), "cannot fix cells during a step"),
]


@pytest.mark.parametrize("name, action, message", LAYER_ACTIONS, ids=[a[0] for a in LAYER_ACTIONS])
def test_a_layer_calling_back_into_its_scene_raises_and_the_step_rolls_back(name, action, message):
    clay, scene, tool = _scene_with_press()
    scene.move_tool(tool, (0, 0, 10))  # one step in the history already
    seen = []

    def hostile(c, info):
        try:
            action(scene, c)
        except RuntimeError as error:
            seen.append(str(error))
            raise

    scene.add_layer(hostile, name="hostile")
    before, names, pose = snapshot(clay), scene.layers.names(), scene.pose(tool)[0]
    with pytest.raises(RuntimeError, match=message):
        scene.move_tool(tool, (0, 0, 8))
    assert len(seen) == 1 and message in seen[0]
    assert_unchanged(before, snapshot(clay))
    assert scene.layers.names() == names
    assert scene.pose(tool)[0] == pose
    assert scene.tool_count == 1
    # The scene works again once the layer is gone.
    scene.layers.remove("hostile")
    scene.move_tool(tool, (0, 0, 8))
    assert clay.undo_depth == before["undo_depth"] + 1


def test_a_layer_reading_its_clay_is_allowed():
    clay, scene, tool = _scene_with_press()
    masses = []
    scene.add_layer(lambda c, info: masses.append((c.mass(), c.to_dense((-2, -2, -2), (2, 2, 2)).sum())), name="reader")
    scene.move_tool(tool, (0, 0, 9))
    assert len(masses) >= 1 and masses[0][0] > 0


def test_a_layer_that_waits_for_a_thread_using_the_clay_does_not_deadlock():
    # Before: the thread blocked on the clay's lock held by the step, the layer on the thread.
    code = """
        import threading
        import vdbclay
        from conftest import make_sphere_clay
        clay = make_sphere_clay(6.0)
        scene = vdbclay.Scene(clay)
        errors = []
        def read():
            try:
                clay.mass()
            except RuntimeError as error:
                errors.append(str(error))
        def layer(c, info):
            thread = threading.Thread(target=read)
            thread.start()
            thread.join()
        scene.add_layer(layer, name="waits")
        scene.step()
        print(len(errors), errors[0] if errors else "")
    """
    rc, out, err = run_isolated(code)
    assert rc == 0, err
    count, message = out.strip().split(" ", 1)
    assert count == "1"
    assert "Python layer is running on another thread" in message


# --- Huge extents: clipped to where they matter, or refused against the budget ----------------------

def test_removing_huge_shapes_visits_only_the_clay():
    # Before: minutes of work over empty space (run isolated so that a regression times out).
    code = """
        import vdbclay
        from conftest import make_sphere_clay
        for call in (lambda c: c.remove_sphere((0, 0, 0), 1e9), lambda c: c.remove_box((-1e9,) * 3, (1e9,) * 3),
                     lambda c: c.remove_capsule((-1e9, 0, 0), (1e9, 0, 0), 1e7)):
            clay = make_sphere_clay(6.0)
            mass = clay.mass()
            call(clay)
            assert clay.mass() == 0.0 and clay.undo_depth == 2
            clay.undo()
            assert clay.mass() == mass
        print("ok")
    """
    rc, out, err = run_isolated(code, timeout=120)
    assert (rc, out.strip()) == (0, "ok"), err


HUGE_ADDS = [
    ("sphere of radius 1e9", lambda c: c.add_sphere((0, 0, 0), 1e9)),
    ("box of +-1e9", lambda c: c.add_box((-1e9,) * 3, (1e9,) * 3)),
    ("thin capsule 2e8 long", lambda c: c.add_capsule((-1e8, 0, 0), (1e8, 0, 0), 2.0)),
    ("half-strength box of 1e5", lambda c: c.add_box((0, 0, 0), (1e5, 1e5, 1e5), 0.5)),
    ("mesh of 1e4 voxels", lambda c: c.add_mesh(*cube_mesh((0, 0, 0), 1e4))),
]


@pytest.mark.parametrize("name, call", HUGE_ADDS, ids=[a[0] for a in HUGE_ADDS])
def test_huge_additions_are_refused_against_the_memory_budget(name, call):
    code = f"""
        import vdbclay
        from conftest import make_sphere_clay, cube_mesh, snapshot, assert_unchanged
        from test_hostile import HUGE_ADDS
        vdbclay.set_memory_budget(1 << 30)
        clay = make_sphere_clay(6.0)
        before = snapshot(clay)
        try:
            dict(HUGE_ADDS)[{name!r}](clay)
        except MemoryError as error:
            assert "memory budget of 1073741824 bytes" in str(error), str(error)
            assert "vdbclay.set_memory_budget" in str(error)
            assert_unchanged(before, snapshot(clay))
            print("refused")
    """
    rc, out, err = run_isolated(code, timeout=120)
    assert (rc, out.strip()) == (0, "refused"), err


def test_the_memory_budget_is_settable_and_checked_before_allocating():
    previous = vdbclay.memory_budget()
    clay = make_sphere_clay(6.0)
    before = snapshot(clay)
    try:
        vdbclay.set_memory_budget(8 << 20)
        assert vdbclay.memory_budget() == 8 << 20
        with pytest.raises(MemoryError, match="memory budget of 8388608 bytes"):
            clay.add_box((0, 0, 0), (300, 300, 300), 0.5)
        assert_unchanged(before, snapshot(clay))
        with pytest.raises(ValueError, match="must be > 0"):
            vdbclay.set_memory_budget(0)
        with pytest.raises(ValueError, match="bytes must be in"):
            vdbclay.set_memory_budget(-5)
    finally:
        vdbclay.set_memory_budget(previous)
    clay.add_box((0, 0, 0), (30, 30, 30), 0.5)
    assert clay.undo_depth == before["undo_depth"] + 1


# --- Tool motions: positions in range, sub-steps only near the clay ----------------------------------

def test_a_far_motion_through_empty_space_takes_one_step():
    clay = make_sphere_clay(6.0)
    scene = vdbclay.Scene(clay)
    tool = scene.add_tool(vdbclay.Tool.sphere(2.0), (20, 0, 0))
    mass = clay.mass()
    stats = scene.move_tool(tool, (1e5, 0, 0))
    assert stats["substeps"] == 1 and not stats["contact"]
    assert clay.mass() == mass
    back = scene.move_tool(tool, (20, 0, 0))
    assert back["substeps"] == 1


def test_a_motion_towards_the_clay_steps_only_near_it():
    clay = make_sphere_clay(6.0)
    scene = vdbclay.Scene(clay)
    tool = scene.add_tool(vdbclay.Tool.sphere(2.0), (1e4, 0, 0))
    stats = scene.move_tool(tool, (5, 0, 0))
    # Half-voxel steps over the last stretch (from about 6 + 2 + 2 + 2 voxels out), one jump before.
    assert stats["contact"]
    assert 10 <= stats["substeps"] <= 30


@pytest.mark.parametrize("position", [(1e12, 0, 0), (1e300, 0, 0), (0, -6e8, 0)])
def test_tool_positions_beyond_the_index_range_are_refused(position):
    clay = make_sphere_clay(6.0)
    scene = vdbclay.Scene(clay)
    tool = scene.add_tool(vdbclay.Tool.sphere(2.0), (20, 0, 0))
    before = snapshot(clay)
    with pytest.raises(ValueError, match=r"within \+-2\^29 voxels"):
        scene.move_tool(tool, position)
    with pytest.raises(ValueError, match=r"within \+-2\^29 voxels"):
        scene.add_tool(vdbclay.Tool.sphere(2.0), position)
    assert_unchanged(before, snapshot(clay))
    assert scene.pose(tool)[0] == (20.0, 0.0, 0.0)


# --- Settings, files and arguments --------------------------------------------------------------

@pytest.mark.parametrize("voxel_size", [1e300, 1e7, 1e-6, 5e-5])
def test_voxel_sizes_outside_the_supported_range_are_refused(voxel_size):
    with pytest.raises(ValueError, match=r"voxel_size must be in \[1e-4, 1e6\]"):
        vdbclay.Clay(voxel_size=voxel_size)
    with pytest.raises(ValueError, match=r"voxel_size must be in \[1e-4, 1e6\]"):
        vdbclay.Clay.from_dense(np.ones((2, 2, 2), np.float32), voxel_size=voxel_size)


def test_a_file_of_a_newer_format_version_is_refused():
    data = bytearray(make_sphere_clay(4.0).to_bytes())
    data[8:12] = (0xFFFFFFFF).to_bytes(4, "little")
    with pytest.raises(OSError, match="file format version 4294967295; this OpenVDB reads versions 222 to 224"):
        vdbclay.Clay.from_bytes(bytes(data))


@pytest.mark.parametrize("patched", [b"Tree_int32_5_4_3", b"Tree_float_5_5_3", b"Tree_vec3s_5_4_3",
                                     b"Tree_double_5_4_3"])
def test_a_patched_grid_type_is_refused_before_reading(patched):
    data = make_sphere_clay(4.0).to_bytes()
    original = b"Tree_float_5_4_3"
    assert data.count(original) == 1
    if len(patched) != len(original):  # keep the length field right
        at = data.index(original)
        data = data[:at - 4] + len(patched).to_bytes(4, "little") + patched + data[at + len(original):]
    else:
        data = data.replace(original, patched)
    with pytest.raises(OSError, match="holds the grid \"density\" of type " + patched.decode()):
        vdbclay.Clay.from_bytes(data)
    state = (data, 1 << 20, 1 << 20)
    with pytest.raises(OSError, match="holds the grid \"density\" of type"):
        pickle.loads(pickle.dumps(_NoState(vdbclay.Clay, state)))


CORPUS = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "fuzz", "corpus", "load")


def test_a_metadata_count_of_billions_is_refused_within_a_few_megabytes():
    # A 21 KB file (a fuzz finding) whose metadata count OpenVDB reads as 4194304000 entries: it
    # drove OpenVDB's reader to 5.9 GB resident before it was refused. In a fresh process, under an
    # address-space limit, the peak resident size grows by a few megabytes at most.
    code = f"""
        import json, resource
        resource.setrlimit(resource.RLIMIT_AS, (3 << 30, 3 << 30))
        import vdbclay
        vdbclay.Clay.from_bytes(vdbclay.Clay().to_bytes())  # OpenVDB's registries made
        data = open({os.path.join(CORPUS, "crash_metadata_count.vdb")!r}, "rb").read()
        before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        try:
            vdbclay.Clay.from_bytes(data)
            message = "loaded"
        except OSError as error:
            message = str(error)
        grown = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before
        print(json.dumps([message, grown, len(data)]))
    """
    code_, out, err = run_isolated(code)
    assert code_ == 0, err
    message, grown_kib, size = json.loads(out.strip().splitlines()[-1])
    assert size == 21101
    assert "announces 4194304000 metadata entries (12 bytes each at least) where 21040 bytes are left" in message, message
    assert grown_kib < 8 * 1024, f"the peak resident size grew by {grown_kib} KiB"


def test_densities_above_the_maximum_are_refused():
    with pytest.raises(ValueError, match=r"finite and in \[0, 16\]"):
        vdbclay.Clay.from_dense(np.full((2, 2, 2), 1e30, np.float32))


WEAK_CALLS = [
    ("negative undo budget", lambda c, s: setattr(c, "undo_budget_bytes", -1), ValueError, "undo_budget_bytes must be in"),
    ("negative dense budget", lambda c, s: setattr(c, "dense_budget_bytes", -7), ValueError, "dense_budget_bytes must be"),
    ("float undo budget", lambda c, s: setattr(c, "undo_budget_bytes", 1.5), TypeError, "whole number of bytes"),
    ("negative tool id", lambda c, s: s.remove_tool(-1), ValueError, "tool must be >= 0, got -1"),
    ("negative pose id", lambda c, s: s.pose(-3), ValueError, "tool must be >= 0, got -3"),
    ("move_tools with a negative id", lambda c, s: s.move_tools([(-1, (0, 0, 0), None)]), ValueError, "tool must be >= 0"),
    ("move_tools with a pair", lambda c, s: s.move_tools([(0, (0, 0, 0))]), TypeError, "triple"),
    ("NUL in a save path", lambda c, s: c.save("a\0b.vdb"), ValueError, "must not contain a NUL"),
    ("NUL in a load path", lambda c, s: vdbclay.Clay.load("a\0b.vdb"), ValueError, "must not contain a NUL"),
    ("int as a path", lambda c, s: c.save(3), TypeError, "path must be a str, bytes or os.PathLike"),
    ("Scene of an int", lambda c, s: vdbclay.Scene(3), TypeError, "Scene needs a vdbclay.Clay, got int"),
    ("Scene of None", lambda c, s: vdbclay.Scene(None), TypeError, "Scene needs a vdbclay.Clay, got NoneType"),
]


@pytest.mark.parametrize("name, call, error, message", WEAK_CALLS, ids=[w[0] for w in WEAK_CALLS])
def test_bad_arguments_get_messages_naming_the_argument(name, call, error, message):
    clay = make_sphere_clay(5.0)
    scene = vdbclay.Scene(clay)
    scene.add_tool(vdbclay.Tool.sphere(2.0), (20, 0, 0))
    before = snapshot(clay)
    with pytest.raises(error, match=message):
        call(clay, scene)
    assert_unchanged(before, snapshot(clay))
    assert scene.tool_count == 1


# --- Saves ----------------------------------------------------------------------------------------

def test_a_save_keeps_the_permissions_of_the_file_it_replaces(tmp_path):
    path = tmp_path / "private.vdb"
    path.write_bytes(b"old")
    os.chmod(path, 0o600)
    make_sphere_clay(4.0).save(path)
    assert os.stat(path).st_mode & 0o777 == 0o600
    assert vdbclay.Clay.load(path).mass() == pytest.approx(make_sphere_clay(4.0).mass())


def test_a_save_writes_through_a_symbolic_link(tmp_path):
    target = tmp_path / "real.vdb"
    link = tmp_path / "link.vdb"
    target.write_bytes(b"old")
    link.symlink_to(target.name)
    clay = make_sphere_clay(4.0)
    clay.save(link)
    assert link.is_symlink() and os.readlink(link) == target.name
    assert target.read_bytes() != b"old"
    assert vdbclay.Clay.load(target).mass() == pytest.approx(clay.mass())


def test_a_long_file_name_saves(tmp_path):
    path = tmp_path / ("n" * 250 + ".vdb")
    make_sphere_clay(4.0).save(path)
    assert vdbclay.Clay.load(path).active_voxel_count() == make_sphere_clay(4.0).active_voxel_count()
    assert sorted(os.listdir(tmp_path)) == [path.name]


def test_stale_temporary_files_of_a_dead_writer_are_removed_by_the_next_save(tmp_path):
    path = tmp_path / "piece.vdb"
    clay = make_sphere_clay(4.0)
    clay.save(path)
    # A writer killed during its save leaves its temporary file, named after the target and the
    # writer's process: a process that has ended stands for the killed writer.
    dead_pid = int(subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True,
                                  text=True, check=True).stdout)
    alive_pid = os.getppid()
    prefix = f".piece.vdb.{_fnv(b'piece.vdb')}."
    stale = tmp_path / f"{prefix}{dead_pid}-0.tmp"
    live = tmp_path / f"{prefix}{alive_pid}-0.tmp"
    other = tmp_path / ".unrelated.tmp"
    for p in (stale, live, other):
        p.write_bytes(b"partial")
    clay.save(path)
    assert not stale.exists()
    assert live.exists() and other.exists()
    assert vdbclay.Clay.load(path).mass() == pytest.approx(clay.mass())


def _fnv(name):
    h = 1469598103934665603
    for byte in name:
        h = ((h ^ byte) * 1099511628211) % (1 << 64)
    return f"{h:016x}"
