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


def test_a_finger_pressed_down_to_its_table_squeezes_the_clay_out_sideways():
    # A finger of radius 3 pressed through a block 8 voxels thick down to the table under it, and
    # 2 voxels into it. The clay under the finger's bottom can only go outwards from the finger,
    # down, and the table's full cells there take none: those directions are walled off, and it
    # leaves along the contact. Measured before that: from a finger's bottom 0.75 voxel above the
    # table on, every step's relaxation ran to its cap of 1e7 pops (250-280 ms a step) and the
    # densest cell reached 2.42 with 13.3 cells of excess left; now 1.01, none left, 4-10 ms.
    clay = vdbclay.Clay()
    clay.add_box((-8.5, -8.5, -0.5), (8.5, 8.5, 7.5))
    scene = vdbclay.Scene(clay)
    scene.add_tool(vdbclay.Tool.box((-12, -12, -4), (12, 12, -0.5)), static=True)
    finger = scene.add_tool(vdbclay.Tool.sphere(3.0), position=(0, 0, 11.0))
    mass = clay.mass()
    for i in range(1, 41):
        stats = scene.move_tool(finger, position=(0, 0, 11.0 - 0.25 * i))
        layer2 = stats["layers"]["mass_conservation"]
        densest = float(clay.to_dense((-12, -12, -2), (12, 12, 12)).max())
        assert layer2["excess_left"] == 0.0 and layer2["relax_iterations"] < 100_000, (i, layer2)
        assert densest <= scenarios.DEFAULT_THRESHOLD + 0.01, (i, densest)
    assert clay.mass() == pytest.approx(mass, rel=1e-6)
    # The cells on the table under the finger's bottom (within 2 of its axis) were squeezed out
    # (measured: 0.0 left in the 13 of them).
    bottom = clay.to_dense((-2, -2, 0), (2, 2, 0))[:, :, 0]
    under = [(x, y) for x in range(-2, 3) for y in range(-2, 3) if x * x + y * y <= 4]
    assert len(under) == 13 and sum(float(bottom[x + 2, y + 2]) for x, y in under) < 0.01, bottom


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
