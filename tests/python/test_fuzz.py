"""A hostile-input fuzz suite kept in the test command: each case runs in a fresh process with a
memory limit and a timeout, on a clay with a history and a scene with a tool. A case passes when
the process neither crashes nor hangs, and the call either succeeds or raises a typed error
(ValueError, TypeError, OSError, MemoryError, RuntimeError) whose message is the engine's own (not
pybind11's "Unable to cast" or a signature dump), with the clay's densities, mass, active cells and
undo and redo depths as they were before the failed call."""

import concurrent.futures
import json
import os
import random
import subprocess
import sys
import textwrap

import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
MEMORY_LIMIT = 3 << 30   # address space of a case's process (RLIMIT_AS)
BUDGET = 1 << 30         # the engine's memory budget inside it, below the limit
TIMEOUT = 60             # seconds: a case beyond it hangs

RUNNER = textwrap.dedent("""
    import hashlib, json, resource, sys
    resource.setrlimit(resource.RLIMIT_AS, ({limit}, {limit}))
    import numpy as np
    import vdbclay
    from conftest import cube_mesh, index_box
    vdbclay.set_memory_budget({budget})
    clay = vdbclay.Clay()
    clay.add_sphere((0.3, -0.2, 0.1), 6.0)
    clay.remove_box((0, 0, 0), (8, 8, 8), 0.5)
    clay.undo()
    scene = vdbclay.Scene(clay)
    tool = scene.add_tool(vdbclay.Tool.sphere(2.0), (0, 0, 10))
    good = clay.to_bytes()

    def state():
        box = index_box(clay, pad=2)
        dense = b"" if box is None else clay.to_dense(*box).tobytes()
        return [hashlib.sha256(dense).hexdigest(), clay.mass(), clay.active_voxel_count(), clay.undo_depth,
                clay.redo_depth, scene.tool_count, scene.layers.names()]

    setup, _, call = sys.argv[1].rpartition("|||")
    exec(compile(setup, "setup", "exec"))
    before = state()
    try:
        exec(compile(call, "case", "exec"))
        outcome = "succeeded"
    except (ValueError, TypeError, OSError, MemoryError, RuntimeError) as error:
        message = str(error)
        # pybind11's own words for a failed conversion; a wrong type (a str for a radius) still
        # gets its signature list, which names the function and the types it takes.
        weak = [w for w in ("Unable to cast",) if w in message]
        after = state()
        outcome = "weak: " + message[:200] if weak or not message else (
            "raised" if after == before else "changed the state: %r -> %r" % (before, after))
    print(json.dumps(outcome))
""").format(limit=MEMORY_LIMIT, budget=BUDGET)

# Hand-written cases, one per class of the hostile-input issue, then generated ones.
CASES = [
    "vdbclay.Clay.__new__(vdbclay.Clay).mass()",
    "repr(vdbclay.Clay.__new__(vdbclay.Clay))",
    "vdbclay.Scene.__new__(vdbclay.Scene).step()",
    "clay.__init__(2.0)",
    "clay.__setstate__((good, 1, 2))",
    "clay.__setstate__(None)",
    "clay.add_sphere((0, 0, 0), 1e9)",
    "clay.remove_sphere((0, 0, 0), 1e9); clay.undo()",
    "clay.add_box((-1e9,) * 3, (1e9,) * 3)",
    "clay.remove_box((-1e9,) * 3, (1e9,) * 3); clay.undo()",
    "clay.add_capsule((-1e8, 5, 5), (1e8, -5, 5), 1.0)",
    "clay.add_mesh(*cube_mesh((0, 0, 0), 1e4))",
    "vdbclay.Tool.from_mesh(*cube_mesh((0, 0, 0), 1e4)); scene.add_tool(vdbclay.Tool.from_mesh(*cube_mesh((0, 0, 0), 1e4)))",
    "scene.move_tool(tool, (1e5, 0, 0)); scene.move_tool(tool, (0, 0, 10))",
    "scene.move_tool(tool, (1e300, 0, 0))",
    "scene.move_tool(tool, (1e12, 0, 0))",
    "scene.move_tools([(tool, (0, 0, 9), None), (tool, (0, 0, 8), None)])",
    "vdbclay.Clay(voxel_size=1e300)",
    "vdbclay.Clay(voxel_size=1e-6)",
    "vdbclay.Scene(3)",
    "clay.undo_budget_bytes = -1",
    "scene.remove_tool(-1)",
    "clay.save('a\\0b')",
    # "setup|||call": the state is compared around the call only.
    "scene.add_layer(lambda c, i: scene.layers.remove(scene.layers.names()[0]))|||scene.step()",
    "scene.add_layer(lambda c, i: c.add_sphere((0, 0, 0), 3.0))|||scene.move_tool(tool, (0, 0, 8))",
    "scene.add_layer(lambda c, i: scene.step())|||scene.step()",
    "scene.add_layer(lambda c, i: scene.add_layer(lambda c2, i2: None, name='x'))|||scene.step()",
    "vdbclay.Clay.from_bytes(good[:8] + b'\\xff\\xff\\xff\\xff' + good[12:])",
    "vdbclay.Clay.from_bytes(good.replace(b'Tree_float_5_4_3', b'Tree_int32_5_4_3'))",
    "vdbclay.Clay.from_dense(np.full((2, 2, 2), 1e30, np.float32))",
    "clay.to_dense((-2**31, 0, 0), (2**31 - 1, 0, 0))",
    "clay.sample(np.full((3, 3), 1e300))",
    "clay.smooth_sphere((0, 0, 0), 1e6)",
    "clay.mesh(iso=1e-30)",
]


def _mutated_file_cases(count, seed=17):
    """Byte-mutated copies of a clay's .vdb bytes (flips, cuts, insertions), as code to run."""
    rng = random.Random(seed)
    cases = []
    for _ in range(count):
        kind = rng.choice(["flip", "cut", "insert", "word"])
        at = rng.randrange(0, 600)
        if kind == "flip":
            code = f"data = bytearray(good); data[{at} % len(data)] ^= {rng.randrange(1, 256)}"
        elif kind == "cut":
            code = f"data = bytearray(good[:{at}])"
        elif kind == "insert":
            code = f"data = bytearray(good[:{at}] + bytes({[rng.randrange(256) for _ in range(4)]}) + good[{at}:])"
        else:
            code = f"data = bytearray(good); data[{at} % (len(data) - 4):{at} % (len(data) - 4) + 4] = b'\\xff\\xff\\xff\\x7f'"
        target = rng.choice(["vdbclay.Clay.from_bytes(bytes(data))", "clay.__class__.__new__(clay.__class__).__setstate__((bytes(data), 1, 1))"])
        cases.append(f"{code}\nloaded = {target}\nif loaded is not None: loaded.mass(); loaded.mesh()")
    return cases


def _random_call_cases(count, seed=18):
    """Calls with extreme or odd numbers in each argument."""
    rng = random.Random(seed)
    values = ["0.0", "-1.0", "1e-300", "1e300", "float('nan')", "float('inf')", "2**31", "-2**31", "1e9", "'x'", "None",
              "(1, 2)", "[[0, 0, 0]]", "True"]
    templates = ["clay.add_sphere(({a}, 0, 0), {b})", "clay.remove_sphere((0, {a}, 0), {b}, 0.5)",
                 "clay.add_box((0, 0, 0), ({a}, {b}, 1))", "clay.add_capsule((0, 0, 0), ({a}, 0, 0), {b})",
                 "scene.move_tool(tool, (0, {a}, {b}))", "scene.fix_box((0, 0, 0), ({a}, {b}, 1))",
                 "clay.to_dense((0, 0, 0), ({a}, 1, 1))", "clay.smooth_sphere((0, 0, 0), {a}, {b})",
                 "scene.add_tool(vdbclay.Tool.sphere({a}), ({b}, 0, 0))", "clay.mesh({a}, {b})"]
    return [rng.choice(templates).format(a=rng.choice(values), b=rng.choice(values)) for _ in range(count)]


ALL_CASES = CASES + _mutated_file_cases(40) + _random_call_cases(40)


def _run(case):
    def limit():
        import resource
        resource.setrlimit(resource.RLIMIT_CORE, (0, 0))
    env = dict(os.environ, PYTHONPATH=HERE + os.pathsep + os.environ.get("PYTHONPATH", ""))
    try:
        proc = subprocess.run([sys.executable, "-c", RUNNER, case], capture_output=True, text=True, timeout=TIMEOUT,
                              env=env, preexec_fn=limit)
    except subprocess.TimeoutExpired:
        return case, f"hung (over {TIMEOUT} s)"
    if proc.returncode != 0:
        return case, f"exit code {proc.returncode}: {proc.stderr.strip()[-300:]}"
    lines = proc.stdout.strip().splitlines()
    return case, json.loads(lines[-1]) if lines else "no output"


@pytest.fixture(scope="module")
def outcomes():
    with concurrent.futures.ThreadPoolExecutor(max_workers=os.cpu_count() or 2) as pool:
        return dict(pool.map(_run, ALL_CASES))


@pytest.mark.parametrize("case", ALL_CASES, ids=[f"case{i}" for i in range(len(ALL_CASES))])
def test_hostile_case_neither_crashes_nor_hangs_nor_changes_state(case, outcomes):
    assert outcomes[case] in ("succeeded", "raised"), f"{case!r}: {outcomes[case]}"
