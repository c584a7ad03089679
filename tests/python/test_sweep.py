"""vdbclay sweep: a bad sweep file is refused before any task runs; a sweep on a LocalCluster of
two worker processes gives a serial run's figures (the densities' hashes bit for bit); a killed
worker loses no result; a cached rerun computes nothing and a changed value only its tasks;
Ctrl-C keeps what finished; the table and plots are written; the command line runs it."""

import copy
import csv
import math
import os
import signal

import pytest

pytest.importorskip("distributed")
pytest.importorskip("pydantic")

from vdbclay import cli, sweep, taskgraph  # noqa: E402
from vdbclay.sweep import SweepFileError  # noqa: E402

# A press as in examples/sweeps: a block 2 x 2 x 1 on a table, a sphere pressed 0.2 into it.
# Under the paper's k-rule in layer 1, so that the fluidity the sweeps vary changes the result
# (with the pushes stopped at the table, the default, a press straight down is the same at any).
SCENE = {
    "version": 1, "name": "press",
    "clay": {"resolution": 6, "shapes": [{"add_box": {"min_corner": [-1, -1, 0], "max_corner": [1, 1, 1]}}]},
    "scene": {"fluidity": 0.1, "pushes_stop_at_supports": False, "count_components": False, "undoable": False,
              "fixed_boxes": [{"min_corner": [-2, -2, -0.5], "max_corner": [2, 2, 0.1]}],
              "tools": [{"name": "table", "box": {"min_corner": [-2, -2, -0.5], "max_corner": [2, 2, -0.05]},
                         "static": True},
                        {"name": "finger", "sphere": {"radius": 0.3}, "position": [0, 0, 1.4]}]},
    "actions": [{"move": {"tool": "finger", "to": [0, 0, 0.8], "steps": 6}}],
}
# What differs between two runs of the same scene: its times and where it ran.
TIMINGS = {"steps_per_s", "step_ms", "run_s", "wall_s", "host", "worker", "others_on_host", "load_start", "load_end",
           "peak_memory_bytes", "timing_note", "status"}


def sweep_file(tmp_path, **changes):
    data = dict(scene=copy.deepcopy(SCENE), vary={"clay.resolution": [6, 8], "scene.fluidity": [0.1, 1.0]},
                reference={"clay.resolution": 10}, cache=str(tmp_path / "cache"),
                output=dict(table=str(tmp_path / "press.csv"), plots=str(tmp_path / "plots")))
    data.update(changes)
    return data


def untimed(rows):
    return [{k: v for k, v in row.items() if k not in TIMINGS and not k.startswith("ms_")} for row in rows]


def test_a_sweep_on_dask_gives_the_figures_of_a_serial_run(dask_client, tmp_path):
    on_dask = sweep.run_sweep(sweep_file(tmp_path / "a"), scheduler=dask_client, progress=False, log=None)
    serial = sweep.run_sweep(sweep_file(tmp_path / "b"), scheduler="serial", progress=False, log=None)
    assert [r["case"] for r in on_dask.rows] == ["reference 0", "reference 1", 0, 1, 2, 3]
    assert all(r["status"] == "computed" and r["error"] == "" for r in on_dask.rows)
    assert untimed(on_dask.rows) == untimed(serial.rows)
    hashes = [r["density_sha256"] for r in on_dask.rows]
    assert len(set(hashes)) == 6  # each run its own clay, and the same bits as the serial run's
    run = on_dask.rows[2]
    assert run["reference"] == "reference 0" and run["distance_mean_pct"] > 0
    assert run["distance_hausdorff_pct"] >= run["distance_mean_pct"]
    assert run["contact_steps"] > 0 and run["steps_per_s"] > 0 and run["peak_memory_bytes"] > 0
    assert 0 <= run["mass_drift"] < 1e-4 and run["max_density"] > 0.9 and math.isfinite(run["volume_change_pct"])
    assert {"ms_large_scale_displacement", "ms_mass_conservation", "ms_surface_tension"} <= set(run)
    # Finer runs are closer to the reference (the distance measures the resolution's error).
    assert on_dask.rows[4]["distance_mean_pct"] < on_dask.rows[2]["distance_mean_pct"]
    with open(on_dask.table) as f:
        table = list(csv.DictReader(f))
    assert [row["case"] for row in table] == ["reference 0", "reference 1", "0", "1", "2", "3"]
    assert table[2]["density_sha256"] == run["density_sha256"] and table[2]["host"]
    assert sorted(p.name for p in on_dask.plots) == ["pareto.png", "speed_vs_error.png"]
    assert all(p.stat().st_size > 1000 for p in on_dask.plots)


def test_killing_a_worker_mid_sweep_still_gives_every_result_once(dask_client, tmp_path):
    pids = dask_client.run(os.getpid)
    killed = []

    def kill_the_other(task, outcome):
        if not killed:
            other = next(w for w in pids if w != outcome["worker"])
            os.kill(pids[other], signal.SIGKILL)
            killed.append(other)

    result = sweep.run_sweep(sweep_file(tmp_path, cache=None), scheduler=dask_client, progress=False, log=None,
                             cache=False, on_outcome=kill_the_other)
    assert killed
    assert sorted(result.graph.computed) == sorted(set(result.graph.computed))  # each task once
    assert len(result.graph.computed) == 2 + 4 + 4  # references, runs, distances
    assert all(r["status"] == "computed" and r["error"] == "" for r in result.rows)
    serial = sweep.run_sweep(sweep_file(tmp_path / "serial", cache=None), scheduler="serial", progress=False,
                             log=None, cache=False)
    assert untimed(result.rows) == untimed(serial.rows)
    dask_client.wait_for_workers(2, timeout=60)


def test_a_cached_rerun_computes_nothing_and_a_changed_value_only_its_tasks(dask_client, tmp_path):
    vary = {"clay.resolution": [6, 8], "scene.fluidity": [0.1]}
    first = sweep.run_sweep(sweep_file(tmp_path, vary=vary), scheduler=dask_client, progress=False, log=None)
    assert len(first.graph.computed) == 1 + 2 + 2
    again = sweep.run_sweep(sweep_file(tmp_path, vary=vary), scheduler=dask_client, progress=False, log=None)
    assert again.graph.computed == [] and {r["status"] for r in again.rows} == {"cached"}
    assert untimed(again.rows) == untimed(first.rows)
    changed = dict(vary, **{"clay.resolution": [6, 7]})
    third = sweep.run_sweep(sweep_file(tmp_path, vary=changed), scheduler=dask_client, progress=False, log=None)
    # The run at 7 and its distance; the run at 6, its distance and the shared reference are cached.
    assert sorted(third.graph.computed) == ["distance 1", "run 1 (clay.resolution=7, scene.fluidity=0.1)"]
    assert [r["status"] for r in third.rows] == ["cached", "cached", "computed"]


def test_a_failing_run_is_reported_in_the_table_and_the_sweep_goes_on(dask_client, tmp_path):
    # A sphere added after the press: of radius 1e9 it lies beyond the grid's index range, and
    # that run raises in the engine (the file is valid); the other runs to the end.
    data = sweep_file(tmp_path, vary={"actions.1.add_sphere.radius": [1e9, 0.1]},
                      collect=["steps_per_s", "mass_drift"], reference={})
    data["scene"]["actions"].append({"add_sphere": {"center": [0, 0, 0.5], "radius": 0.1}})
    result = sweep.run_sweep(data, scheduler=dask_client, progress=False, log=None)
    assert [r["status"] for r in result.rows] == ["failed", "computed"]
    assert result.rows[0]["error"].startswith("ValueError: the shape's lower corner")
    assert "beyond the grid's index range" in result.rows[0]["error"]
    assert result.rows[1]["error"] == "" and result.rows[1]["mass_drift"] < 1e-4
    with open(result.table) as f:
        assert [row["status"] for row in csv.DictReader(f)] == ["failed", "computed"]


def test_ctrl_c_keeps_what_finished(dask_client, tmp_path):
    def interrupt(task, outcome):
        raise KeyboardInterrupt

    result = sweep.run_sweep(sweep_file(tmp_path, reference={}, collect=["mass_drift"]), scheduler=dask_client,
                             progress=False, log=None, on_outcome=interrupt)
    assert result.graph.interrupted
    statuses = [r["status"] for r in result.rows]
    assert statuses.count("computed") == 1 and statuses.count("not run (the sweep was stopped)") == 3
    again = sweep.run_sweep(sweep_file(tmp_path, reference={}, collect=["mass_drift"]), scheduler=dask_client,
                            progress=False, log=None)
    assert len(again.graph.cached) == 1 and len(again.graph.computed) == 3  # the finished run was kept


BAD = [
    (dict(varry={"scene.fluidity": [0.1]}), "varry: unknown key (allowed here: scene, vary, collect"),
    (dict(vary={"scene.fluidity": "fast"}),
     "vary.scene.fluidity: a list of values or a range {from, to, step or count}, got 'fast'"),
    (dict(vary={"clay.resolution": {"from": 8, "to": 4, "step": 2}}), "an empty range: to (4) is below from (8)"),
    (dict(vary={"clay.resolution": []}), "clay.resolution: an empty list of values"),
    (dict(vary={"clay.resolution": {"from": 4, "to": 8}}), "one of step (> 0) or count (>= 1)"),
    (dict(vary={}), "vary needs at least one key"),
    (dict(collect=["speed"]), "collect.0: Input should be 'steps_per_s', 'ms_per_layer'"),
    (dict(output={"table": "x.xlsx"}), "output.table: the table must be a .csv or .parquet file, got 'x.xlsx'"),
    (dict(output={"table": "x.csv", "plot": "p"}), "output.plot: unknown key (allowed here: table, plots)"),
    (dict(vary={"clay.resolutoin": [6]}), "vary.clay.resolutoin = 6: unknown key 'clay.resolutoin': clay has no "
                                          "'resolutoin'; allowed there: voxel_size, resolution"),
    (dict(vary={"scene.fluidity": [0.1, 7.0]}), "vary.scene.fluidity = 7.0: layer \"large_scale_displacement\": "
                                                "parameter fluidity cannot be 7 (allowed: [0, 1])"),
    (dict(reference={"clay.resolution": -3}), "reference.clay.resolution = -3: "),
    (dict(reference={}), "collecting distance needs a reference run"),
]


@pytest.mark.parametrize("changes,message", BAD)
def test_a_bad_sweep_file_fails_before_any_task_runs(changes, message, tmp_path, monkeypatch):
    def no_task(*args, **kwargs):
        raise AssertionError("a task graph ran for a bad sweep file")

    monkeypatch.setattr(taskgraph, "run_graph", no_task)
    with pytest.raises(SweepFileError, match=None) as error:
        sweep.run_sweep(sweep_file(tmp_path, **changes), progress=False, log=None)
    assert message in str(error.value)
    assert not (tmp_path / "press.csv").exists() and not (tmp_path / "cache").exists()


def test_a_parquet_table_without_pyarrow_is_refused_before_any_task_runs(tmp_path):
    try:
        import pyarrow  # noqa: F401
        pytest.skip("pyarrow is installed here: a .parquet table is written")
    except ImportError:
        pass
    with pytest.raises(SweepFileError, match="a .parquet table needs pyarrow: pip install pyarrow"):
        sweep.load(sweep_file(tmp_path, output={"table": str(tmp_path / "t.parquet")}))


def test_a_bad_key_in_a_sweep_file_is_named_with_its_line(tmp_path):
    path = tmp_path / "sweep.yaml"
    path.write_text("scene: scene.yaml\nvary:\n  clay.resolution: [6]\noutput:\n  table: t.csv\n  colour: red\n")
    (tmp_path / "scene.yaml").write_text("version: 1\n")
    with pytest.raises(SweepFileError, match=r"sweep.yaml:6: output.colour: unknown key \(allowed here: table, plots"):
        sweep.load(path)
    path.write_text("scene: scene.yaml\nvary:\n  clay.resolutoin: [6]\ncollect: [mass_drift]\noutput:\n  table: t.csv\n")
    with pytest.raises(SweepFileError, match="clay.resolutoin"):
        sweep.load(path)


def test_the_command_line_runs_a_sweep_on_a_given_scheduler(dask_client, tmp_path, capsys):
    import yaml
    path = tmp_path / "sweep.yaml"
    path.write_text(yaml.safe_dump(sweep_file(tmp_path, vary={"clay.resolution": [6]}, reference={},
                                              collect=["steps_per_s", "mass_drift"])))
    assert cli.main(["sweep", str(path), "--scheduler", dask_client.scheduler.address, "--quiet"]) == 0
    with open(tmp_path / "press.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 1 and rows[0]["status"] == "computed" and float(rows[0]["mass_drift"]) < 1e-4
    assert cli.main(["sweep", str(path), "--workers", "0", "--quiet"]) == 2
    assert "--workers must be at least 1, got 0" in capsys.readouterr().err
    path.write_text("scene: {}\nvary: {}\noutput: {table: t.csv}\n")
    assert cli.main(["sweep", str(path), "--quiet"]) == 2
    assert "vary needs at least one key" in capsys.readouterr().err


def test_the_densities_hash_in_slabs_is_the_hash_of_the_whole_box():
    from test_fingerprints import density_hash as whole_box_hash

    import vdbclay
    clay = vdbclay.Clay(voxel_size=0.05)
    clay.add_sphere((0.1, 0.0, 0.0), 2.0)  # 80+ voxels along x: several slabs
    assert sweep.density_hash(clay) == whole_box_hash(clay)
    assert sweep.max_density(clay) == pytest.approx(1.0)


def test_the_pareto_front_keeps_the_points_nothing_beats():
    points = [(0.5, 10.0, "a"), (0.2, 5.0, "b"), (0.3, 12.0, "c"), (0.1, 1.0, "d"), (0.4, 2.0, "e")]
    assert [p[2] for p in sweep.pareto_front(points)] == ["d", "b", "c"]


def test_the_distance_between_two_surfaces_is_the_shift_between_them():
    import vdbclay
    a, b = vdbclay.Clay(voxel_size=0.1), vdbclay.Clay(voxel_size=0.1)
    a.add_sphere((0.0, 0.0, 0.0), 2.0)
    b.add_sphere((0.5, 0.0, 0.0), 2.0)
    ma, mb = a.mesh(), b.mesh()
    assert ma.distance_to(ma, samples=2000) == pytest.approx((0.0, 0.0), abs=1e-9)
    mean, worst = ma.distance_to(mb, samples=20000)
    assert worst == pytest.approx(0.5, abs=0.05)  # the points ahead of the shift
    assert 0.1 < mean < worst
    assert ma.distance_to(mb, samples=20000) == (mean, worst)  # seeded: the same figures
    empty = vdbclay.Clay(voxel_size=0.1).mesh()
    with pytest.raises(ValueError, match="non-degenerate triangle"):
        ma.distance_to(empty)


def test_a_changed_input_file_runs_its_tasks_again(tmp_path):
    import yaml
    from conftest import cube_mesh

    def write_stamp(size):
        vertices, faces = cube_mesh((-size / 2, -size / 2, -size / 2), size)
        lines = [f"v {x} {y} {z}" for x, y, z in vertices] + [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces]
        (tmp_path / "stamp.obj").write_text("\n".join(lines) + "\n")

    data = sweep_file(tmp_path, vary={"clay.resolution": [6]}, reference={}, collect=["mass_drift"])
    data["scene"]["scene"]["tools"].append({"name": "stamp", "mesh": {"path": "stamp.obj"}, "position": [0, 0, 3]})
    path = tmp_path / "sweep.yaml"
    path.write_text(yaml.safe_dump(data))
    write_stamp(0.5)
    assert len(sweep.run_sweep(path, scheduler="serial", progress=False, log=None).graph.computed) == 1
    assert sweep.run_sweep(path, scheduler="serial", progress=False, log=None).graph.computed == []
    write_stamp(0.6)  # the same scene file, another mesh in the file it names
    assert len(sweep.run_sweep(path, scheduler="serial", progress=False, log=None).graph.computed) == 1
    assert list(sweep.input_files(data["scene"], tmp_path)) == ["stamp.obj"]
