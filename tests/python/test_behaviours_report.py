"""The clay's behaviours of the benchmark report (benchmarks/behaviours.py), measured at small
sizes and held to figures, and their section of docs/benchmarks.md: its rows, and its rewriting
alone in an existing report. No timing assertions."""

import dataclasses
import os
import tempfile

import numpy as np
import pytest

from benchmarks import behaviours, report, scenarios, suite
from vdbclay import Clay


def test_a_ball_pushed_with_no_support_keeps_its_shape():
    b = behaviours.rigid_push(radius=12.0, steps=16)
    assert all(abs(g) <= 1 for g in b["extent_change"]), b
    assert b["densest"] >= 0.99
    assert b["inside_end"] == pytest.approx(b["inside_start"], abs=1e-3)


def test_a_press_dents_the_slab_to_its_depth_and_raises_a_rim_holding_the_dents_volume():
    # The finger's push stops at the table the slab rests on (the default), so dry and fluid clay
    # alike send the finger's matter to the surface beside it. With fill_first (beyond the paper,
    # on by default) excess with no route fills the hollows of the surface first, so the rim
    # rises as full cells. Measured: rim / dent 0.951 (sphere) and 0.958 (capsule), dry and fluid;
    # with fill_first off (the paper's six-way rule) 0.882 and 0.886, a haze of the same matter
    # staying below the iso value.
    for kind in ("sphere", "capsule"):
        for fluidity in (1.0, 0.1):
            filled, spread = behaviours.press(kind, fluidity), behaviours.press(kind, fluidity, fill_first=False)
            for b in (filled, spread):
                assert b["centre_depth"] == pytest.approx(behaviours.PRESS_DEPTH, abs=0.5), b
                assert b["rise_beside"] > 2.0 and b["rise_met"], b
                # By matter, all of what the finger moved out from under the old top lies above it.
                assert b["risen_over_left"] > 0.99, b
            assert filled["rim_over_dent"] >= 0.95 and filled["rim_met"], filled
            assert spread["rim_over_dent"] < filled["rim_over_dent"] - 0.05, spread
    # Under the paper's k-rule dry clay sinks the top around the finger with it: a larger dent,
    # and a rim that holds less of it (measured: 218 against 191 voxels, rim / dent 0.84).
    dry = behaviours.press("sphere", 1.0)
    paper = behaviours.press("sphere", 1.0, pushes_stop=False)
    assert paper["dent_volume"] > 1.1 * dry["dent_volume"], paper
    assert paper["rim_over_dent"] < dry["rim_over_dent"] - 0.05, paper


def test_the_pressed_sphere_shows_creases_and_the_undeformed_one_none():
    b = behaviours.folds()
    assert b["creases_undeformed"] == 0
    assert b["creases"] >= 2 and b["met"]


@pytest.mark.parametrize("radius", [5.0, 20.0])
@pytest.mark.parametrize("solid", ["sphere", "capsule"])
def test_a_curved_solid_sculpted_with_the_surface_edge_meshes_within_a_percent_below_its_exact_distance(solid, radius):
    surface = behaviours.sculpted(solid, "surface", radius, placements=2, with_floor=True)
    centred = behaviours.sculpted(solid, "centred", radius, placements=2)
    assert abs(surface["worst_error_pct"]) <= 1.0 and surface["met"], surface
    # Marching cubes on the exact distance misses these by 2.7 to 4.6% at radius 5, 0.17 to 0.29%
    # at 20: the edge's offset on curved surfaces does better than that floor.
    assert abs(surface["worst_error_pct"]) < abs(surface["exact_distance_error_pct"]) / 4, surface
    # The centred edge's iso surface lies inside the solid; its mass is the solid's volume.
    assert centred["worst_error_pct"] < surface["worst_error_pct"] - 0.5
    # (Up to the ramp's curvature term: 1.009 to 1.010 of the volume at radius 5.)
    assert centred["mass_over_volume"][1] == pytest.approx(1.0, abs=2e-3 if radius >= 20 else 0.012)
    assert surface["mass_over_volume"][0] > 1.01


def test_the_zigzag_measure_gives_half_the_difference_of_alternating_advances():
    y = np.cumsum(np.tile([0.28, 0.57], 20))
    assert behaviours.period_two(y) == pytest.approx(0.145, abs=1e-9)
    smooth = 0.01 * np.arange(40.0) ** 2
    assert behaviours.period_two(smooth) == pytest.approx(0.0, abs=1e-9)


def _bend_zigzag(n, disable=(), **params):
    spec = dict(scenarios.bend(n), params=params)
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "bend.vdb")
        scenarios.run_sparse(spec, save=path, remesh=False, disable=disable)
        return behaviours.zigzag(Clay.load(path), n)


def test_the_sharpened_splat_takes_most_of_the_zigzag_off_the_bends_side():
    # docs/design.md: under the paper's splat alone, surface tension's faint-cell rule leaves the
    # widened border of a face tilted to the grid a staircase (none without surface tension); the
    # sharpened splat keeps that border thin. B(128), the report's scene.
    paper = {"large_scale_displacement.sharpen_splat": False}
    sharpened, alone = _bend_zigzag(128), _bend_zigzag(128, **paper)
    untensed = _bend_zigzag(128, disable=("surface_tension",), **paper)
    assert untensed["amplitude"] <= behaviours.ZIGZAG_TARGET and untensed["met"], untensed
    assert alone["amplitude"] > 4 * behaviours.ZIGZAG_TARGET, alone
    assert sharpened["amplitude"] < 0.25 * alone["amplitude"], (sharpened, alone)


def _results(**runs_and_behaviours):
    return dict(plan=dataclasses.asdict(suite.DEFAULT), machine="test", command="test", **runs_and_behaviours)


def test_the_rows_read_the_scenario_runs_figures_and_say_which_missed():
    runs = [dict(scenario="P", n=64, volume_change_pct=-0.3, max_density_worst=1.01, threshold=1.01),
            dict(scenario="B", n=128, volume_change_pct=6.5, max_density_worst=1.01, threshold=1.01,
                 hausdorff_pct=2.3, reference_n=256),
            dict(scenario="P", n=128, volume_change_pct=-0.3, max_density_worst=25.1, threshold=1.01)]
    rows = {row[0]: row for row in behaviours.rows(_results(runs=runs, behaviours=[]))}
    volume = rows["|mesh volume change| <= 1% on P, B and H at n = 64 and 128"]
    assert volume[1] == "P(64) -0.30%, P(128) -0.30%, B(128) +6.50%" and volume[2] == "missed: B(128)"
    assert rows["No cell above 1.05 at the end of any step, on P, B, H at every n run"][2] == "missed: P(128)"
    assert rows["B(128): Hausdorff distance to the reference <= 2% of the diagonal"][1:3] == ("2.300%", "missed")
    assert rows["Rigid push with no support, 32 quarter-voxel steps: >= 97% of the matter inside the iso surface, "
                "the iso extent within 1 voxel of the start, the densest cells >= 0.99"][2] == "not measured"


def test_the_section_is_rewritten_alone_leaving_the_rest_of_the_report_as_it_was(tmp_path):
    results = _results(runs=[], behaviours=[behaviours.rigid_push(radius=12.0, steps=4)])
    section = "\n".join(report._behaviours(results))
    assert report.BEHAVIOURS_HEADING in section and "| met |" not in section  # radius 12: 0.94 inside
    before = "# Benchmarks\n\n## Plots\n\nplots\n\n## Scenarios against n (default)\n\ntable\n"
    out = tmp_path / "benchmarks.md"
    out.write_text(before)
    once = report.splice_behaviours(results, out)
    # Where the whole report puts it, after the plots, each section after a blank line.
    assert once == before.replace("\n\n## Scenarios", "\n" + section + "\n\n## Scenarios")
    assert "plots\n\n" + report.BEHAVIOURS_HEADING in once
    assert report.splice_behaviours(results, out) == once == out.read_text()  # replaced, not added again


def test_the_behaviours_plan_has_no_timed_section_beyond_the_scenario_runs():
    plan = dataclasses.replace(suite.DEFAULT, sizes=(16,), partial={}, bend_n=16)
    p = suite.plan_behaviour_tasks(plan)
    bend = next(key for key in p.sections["runs"] if key.endswith(" B(16)"))
    assert set(p.sections) == {"references/B", "runs", "distance/" + bend, "behaviours"}
    assert len(p.sections["runs"]) == 3  # P, B, H at 16, the bend's run once
    functions = {t.function.split(":")[1] for t in p.tasks if t.key in p.sections["behaviours"]}
    assert functions == {"rigid_push", "press", "folds", "sculpted_all", "zigzag_of_run"}
