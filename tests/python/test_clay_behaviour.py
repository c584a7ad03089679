"""Behaviours of the clay on the benchmark scenes, measured: over-full cells after a step, and the
surface edge's sculpted size."""

import math

import numpy as np
import pytest

import vdbclay
from benchmarks import scenarios


def _densest_over_the_run(name: str, n: int, settle: bool) -> float:
    spec = scenarios.BUILDERS[name](n)
    clay, scene, tool = scenarios.build_scene(spec, scenarios.DEFAULT_THRESHOLD, scenarios.DEFAULT_CAP)
    scene.layers["mass_conservation"].params["settle_later_changes"] = settle
    densest = 0.0
    for position in scenarios.positions(spec):
        scene.move_tool(tool, position=position)
        densest = max(densest, scenarios._native.density_summary(clay, scenarios.DEFAULT_THRESHOLD)["max"])
    return densest


@pytest.mark.parametrize("name", ["B", "H", "P"])
def test_no_cell_ends_a_step_above_the_threshold(name):
    densest = _densest_over_the_run(name, 32, settle=True)
    assert densest <= scenarios.DEFAULT_THRESHOLD + 0.01, f"{name}(32): densest cell {densest:.4f}"


def test_under_the_papers_single_run_surface_tension_leaves_over_full_cells():
    # The same bend with mass conservation run once a step, as the paper: what surface tension
    # gives after it stays over-full (1.066 measured), which is what the settling run removes.
    densest = _densest_over_the_run("B", 32, settle=False)
    assert densest > 1.05, f"B(32) without settling: densest cell {densest:.4f}"


@pytest.mark.parametrize("radius", [5.0, 10.0, 20.0, 40.0])
def test_a_sphere_sculpted_with_the_surface_edge_meshes_at_its_size(radius):
    rng = np.random.default_rng(int(radius))
    exact = 4.0 / 3.0 * math.pi * radius**3
    for _ in range(2):
        clay = vdbclay.Clay()
        clay.sculpt_edge = "surface"
        clay.add_sphere(rng.uniform(0.0, 1.0, 3), radius)
        error = clay.mesh().volume() / exact - 1.0
        assert abs(error) < 0.005, f"r {radius}: mesh volume {100 * error:+.3f}% from the sphere's"
    centred = vdbclay.Clay()
    centred.add_sphere((0.3, 0.1, 0.7), radius)
    centred_error = centred.mesh().volume() / exact - 1.0
    # The centred edge's iso-surface lies inside the solid: a percent and more at these radii.
    assert centred_error < error - 0.005, f"centred edge {100 * centred_error:+.3f}%, surface {100 * error:+.3f}%"


def test_the_sculpt_edge_is_checked_and_kept_by_copies():
    clay = vdbclay.Clay()
    assert clay.sculpt_edge == "centred"
    clay.sculpt_edge = "surface"
    assert clay.copy().sculpt_edge == "surface"
    with pytest.raises(ValueError, match="'surface' or 'centred'"):
        clay.sculpt_edge = "sharp"
    assert clay.sculpt_edge == "surface"
