"""The benchmark suite's scene builders and measures at a tiny size: three steps in contact give
sane, finite figures. No timing assertions: benchmarks are not tests."""

import json
import math

import pytest

from benchmarks import report, scenarios, suite


@pytest.mark.parametrize("build", [scenarios.press, scenarios.bend, scenarios.hole])
def test_scene_runs_and_measures(build, tmp_path):
    spec = build(16)
    json.dumps(spec)  # a spec must cross to a child process
    path = str(tmp_path / "end.vdb")
    r = scenarios.run_sparse(spec, max_contact_steps=3, save=path)
    assert r["contact_steps"] == 3
    for key in ("steps_per_s", "step_ms", "cells_touched", "memory_bytes", "volume_change_pct", "full_remesh_ms",
                "stream_pass_ms", "peak_rss_bytes"):
        assert math.isfinite(r[key]) and r[key] >= 0 or key == "volume_change_pct", key
    assert set(r["layer_ms"]) >= {"large_scale_displacement", "mass_conservation", "surface_tension"}
    assert r["mass_drift_worst"] < 1e-4
    assert 0.5 < r["max_density_worst"] < 2.0
    assert 0.0 <= r["above_fraction_worst"] <= 1.0
    shape = tmp_path.joinpath("end.vdb").read_bytes()
    d = suite.surface_distance(shape, shape, samples=2000)
    assert d["mean_pct"] == pytest.approx(0.0, abs=1e-9) and d["hausdorff_pct"] == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("build", [scenarios.press, scenarios.bend, scenarios.hole])
def test_dense_baseline_runs_the_same_scene(build):
    r = scenarios.run_dense(build(16), max_contact_steps=3)
    assert r["contact_steps"] == 3
    assert math.isfinite(r["steps_per_s"]) and r["memory_bytes"] > 0
    assert r["mass_drift_end"] < 1e-4


def test_a_run_is_compared_with_the_finest_reference_finer_than_itself():
    refs = [dict(n=64), dict(n=256), dict(n=512, error="stopped")]
    assert suite.finest_reference(refs, 128)["n"] == 256
    assert suite.finest_reference(refs, 32)["n"] == 256
    assert suite.finest_reference(refs, 256) is None  # the failed 512 does not count
    assert suite.finest_reference([], 32) is None


def test_report_writes_tables_from_figures(tmp_path):
    spec = scenarios.press(16)
    run = scenarios.run_sparse(spec, max_contact_steps=3)
    run.update(mean_pct=0.1, hausdorff_pct=0.5)
    results = dict(plan=dict(suite.DEFAULT.__dict__, sizes=(16,), partial={}, sweep_n=16, reference_n=16),
                   runs=[run], sweeps=[run], dense=[scenarios.run_dense(spec, max_contact_steps=3)],
                   memory=[scenarios.shape_memory(spec, 2)], locality=[], references={"P": [dict(run, n=32)]}, static=[],
                   mass=scenarios.mass_cycles(16, 5), meshing=None, view=None, wall_s=1.0, machine="test")
    text = report.write(results, tmp_path / "benchmarks.md")
    assert "## Targets" in text and "P(16)" in text
    assert "pending" in text  # no incremental mesher yet: marked, not invented


def test_a_reach_keeps_the_press_local_and_the_report_shows_it(tmp_path):
    spec = scenarios.press(16)
    paper = scenarios.run_sparse(spec, max_contact_steps=3, remesh=False)
    local = scenarios.run_sparse(scenarios.with_reach(spec, 1 / 8), max_contact_steps=3, remesh=False)
    assert local["reach"] == pytest.approx(2.0) and local["reach_fraction"] == pytest.approx(0.125)
    assert paper["reach"] is None
    # Under the paper's rule the press moves the block's every cell; with a reach of 2 voxels,
    # the tool's neighbourhood only.
    assert local["cells_touched"] < 0.5 * paper["cells_touched"]
    assert local["mass_drift_worst"] < 1e-6
    # As if pressed to the end and compared with a reference at 32.
    paper.update(mean_pct=0.1, hausdorff_pct=0.5, reference_n=32, partial=False)
    local.update(mean_pct=0.2, hausdorff_pct=0.7, reference_n=32, partial=False)
    results = dict(plan=dict(suite.DEFAULT.__dict__, sizes=(16,), partial={}, sweep_n=16, reference_n=16, reach_n=16),
                   runs=[paper], sweeps=[paper], reaches=[local], dense=[], memory=[], locality=[],
                   references={"P": []}, static=[], mass=None, meshing=None, view=None, wall_s=1.0, machine="test")
    text = report.write(results, tmp_path / "benchmarks.md")
    assert "## Speed against error: layer 1's reach at n = 16" in text
    row = next(line for line in text.splitlines() if line.startswith("| P(16) | n/8 |"))
    assert "| 0.200 | 0.700 | 32 |" in row
    assert "P(256) >= 40 steps/s with layer 1's reach n/8 | - | not measured" in text


def test_the_default_settings_stop_the_press_at_its_fixed_bottom_and_the_report_shows_it(tmp_path):
    spec = scenarios.press(16)
    paper = scenarios.run_sparse(spec, max_contact_steps=3, remesh=False)
    default = scenarios.run_sparse(scenarios.under_defaults(spec), max_contact_steps=3, remesh=False)
    # P's block rests on its fixed bottom: under the default settings every push of the press
    # stops there and layer 1 reaches no cell; the paper's k-rule moves the whole block.
    assert default["pushes_stopped_steps"] == default["contact_steps"] == 3
    assert default["cells_reached"] == 0 and default["mass_drift_worst"] < 1e-6
    assert paper["pushes_stopped_steps"] == 0 and paper["cells_reached"] > 1000
    # The locality scene under the issue's own settings (the defaults, no reach): its press stops too.
    small = scenarios.run_sparse(dict(scenarios.under_defaults(scenarios.locality((24, 24, 16))), reach=None),
                                 max_contact_steps=2, remesh=False)
    assert small["defaults"] and small["reach"] is None and small["pushes_stopped_steps"] == 2
    large = dict(small, active_voxels=2 * small["active_voxels"], step_ms=1.5 * small["step_ms"])
    results = dict(plan=dict(suite.DEFAULT.__dict__, sizes=(16,), partial={}, sweep_n=16, reference_n=16),
                   runs=[paper], sweeps=[paper], defaults=[dict(default, n=256)], dense=[], memory=[],
                   locality=[small, large], references={"P": []}, static=[], mass=None, meshing=None, view=None,
                   wall_s=1.0, machine="test")
    text = report.write(results, tmp_path / "benchmarks.md")
    row = next(line for line in text.splitlines() if line.startswith(
        f"| L (fluidity {small['fluidity']:g}) under the default settings, no reach: large block's step <= 2x"))
    assert "| 1.5x | met |" in row and "every push stopped at the fixed base in 2 of the large block's 2" in row
    row = next(line for line in text.splitlines()
               if line.startswith("| P(256) >= 40 steps/s under the default settings (pushes stop at supports) |"))
    assert "in 3 of them every push stopped at the fixed bottom" in row
    assert "P(512) >= 10 steps/s under the default settings (pushes stop at supports) | - | not measured" in text


# What differs between two runs of the same job: its times and where it ran.
TIMINGS = {"steps_per_s", "step_ms", "layer_ms", "contact_step_ms", "ls_stage_ms", "mc_pops_per_s", "mc_ms",
           "mc_stage_ms", "full_remesh_ms",
           "volume_to_mesh_ms", "stream_pass_ms", "wall_s", "seconds", "peak_rss_bytes", "host", "worker",
           "load_start", "load_end", "others_on_host"}


def _untimed(figures):
    if isinstance(figures, list):
        return [_untimed(f) for f in figures]
    if isinstance(figures, dict):
        return {k: _untimed(v) for k, v in figures.items() if k not in TIMINGS}
    return figures


def test_the_suite_runs_as_tasks_on_dask_with_the_figures_of_a_serial_run(dask_client, tmp_path, monkeypatch):
    # A plan of B at n = 16 with a reference at 24, fewer sweep points: every kind of job and task.
    monkeypatch.setattr(suite, "THRESHOLDS", (1.01, 1.1))
    monkeypatch.setattr(suite, "CAPS", (suite.DEFAULT_CAP, 10_000))
    monkeypatch.setattr(suite, "REACHES", (1 / 4,))
    plan = suite.Plan(label="test", sizes=(16,), partial={}, sweep_n=16, reference_n=24, dense_sizes=(16,),
                      memory_sizes=(16,), mass_n=16, mass_steps=6, dense_steps={16: 2}, locality_large=(64, 64, 32),
                      locality_steps=2, scenarios=("B",), reach_n=16, partial_reach={}, companions=False)
    planned = suite.plan_tasks(plan)
    distances = [t for t in planned.tasks if t.function.endswith("distance_to_reference")]
    assert len(distances) == 4  # the default run (also the sweep's default point), 2 sweep points, 1 reach
    assert all(set(t.depends) == {"run", "reference_0"} for t in distances)
    on_dask = suite.run(plan, log=lambda text: None, scheduler=dask_client)
    serial = suite.run(plan, log=lambda text: None, scheduler="serial")
    assert not [r for r in on_dask["runs"] + on_dask["sweeps"] + on_dask["dense"] if "error" in r]
    run = on_dask["runs"][0]
    assert run["reference_n"] == 24 and run["mean_pct"] > 0 and len(run["density_sha256"]) == 64
    assert on_dask["sweeps"][0] is run  # one task, one dict
    for section in ("runs", "sweeps", "reaches", "references", "dense", "memory", "locality", "static", "mass",
                    "diagnostics"):
        assert _untimed(on_dask[section]) == _untimed(serial[section]), section
    text = report.write(on_dask, tmp_path / "benchmarks.md")
    assert "B(16)" in text and "Dask scheduler" in text
