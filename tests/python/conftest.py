"""Builders and checkers shared by the Python tests."""

import math

import numpy as np
import pytest

import vdbclay


def sphere_volume(radius):
    return 4.0 / 3.0 * math.pi * radius**3


def make_sphere_clay(radius=16.0, center=(0.3, -0.2, 0.1), voxel_size=1.0):
    """A clay holding one solid sphere (world units); the centre is off the grid on purpose."""
    clay = vdbclay.Clay(voxel_size=voxel_size)
    clay.add_sphere(center, radius)
    return clay


def cube_mesh(min_corner, size):
    """(vertices (8,3), faces (12,3)) of an axis-aligned cube, faces counter-clockwise from outside."""
    x0, y0, z0 = min_corner
    corners = [(x0 + size * (i & 1), y0 + size * (i >> 1 & 1), z0 + size * (i >> 2 & 1)) for i in range(8)]
    # Corner i has x from bit 0, y from bit 1, z from bit 2; each quad is listed counter-clockwise seen from outside.
    quads = [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)]
    faces = [tri for a, b, c, d in quads for tri in ((a, b, c), (a, c, d))]
    return np.array(corners, dtype=np.float64), np.array(faces, dtype=np.int64)


def index_box(clay, pad=2):
    """Inclusive index box (lo, hi) covering the clay's matter with `pad` cells around, or None when empty."""
    bounds = clay.bounds()
    if bounds is None:
        return None
    lo = np.floor(np.asarray(bounds[0]) / clay.voxel_size).astype(int) - pad
    hi = np.ceil(np.asarray(bounds[1]) / clay.voxel_size).astype(int) + pad
    return tuple(lo), tuple(hi)


def snapshot(clay):
    """What a failed call must leave exactly as it was: the densities, the mass and the edit history."""
    box = index_box(clay)
    return {
        "bounds": clay.bounds(),
        "dense": None if box is None else clay.to_dense(*box),
        "mass": clay.mass(),
        "active_voxels": clay.active_voxel_count(),
        "undo_depth": clay.undo_depth,
        "redo_depth": clay.redo_depth,
    }


def assert_same_density(expected, actual):
    """Two snapshots hold bit-identical densities over the same box (history not compared)."""
    assert expected["bounds"] == actual["bounds"]
    if expected["dense"] is None:
        assert actual["dense"] is None
    else:
        assert np.array_equal(expected["dense"], actual["dense"])
    # mass() may sum in parallel, so its last bits can depend on the order of the sum.
    assert actual["mass"] == pytest.approx(expected["mass"], rel=1e-12, abs=1e-12)
    assert expected["active_voxels"] == actual["active_voxels"]


def assert_unchanged(expected, actual):
    assert_same_density(expected, actual)
    assert (expected["undo_depth"], expected["redo_depth"]) == (actual["undo_depth"], actual["redo_depth"])


def random_edit(clay, rng):
    """Applies one random edit centred in [-20, 20]^3, reaching at most 9.5 further (inside EDIT_REGION)."""
    kind = rng.choice(["add_sphere", "remove_sphere", "add_box", "remove_box", "add_capsule", "smooth_sphere"])
    center = rng.uniform(-20, 20, 3)
    radius = rng.uniform(2, 8)
    strength = rng.uniform(0.2, 1.0)
    if kind in ("add_box", "remove_box"):
        half = rng.uniform(1, 8, 3)
        getattr(clay, kind)(center - half, center + half, strength)
    elif kind == "add_capsule":
        clay.add_capsule(center, center + rng.uniform(-5, 5, 3), radius * 0.5, strength)
    else:
        getattr(clay, kind)(center, radius, strength)


# Index box holding every random_edit at voxel size 1.
EDIT_REGION = ((-30, -30, -30), (30, 30, 30))


@pytest.fixture
def sculpted_clay():
    """A clay with matter and a history in both directions: undo_depth 2, redo_depth 1."""
    clay = vdbclay.Clay(voxel_size=0.5)
    clay.add_sphere((1.0, 2.0, -1.0), 4.0)
    clay.add_box((-3.0, -1.0, -2.0), (2.0, 1.5, 3.0), 0.7)
    clay.add_capsule((-4.0, 0.0, 0.0), (4.0, 3.0, 1.0), 1.5)
    clay.undo()
    assert (clay.undo_depth, clay.redo_depth) == (2, 1)
    return clay


@pytest.fixture(scope="session")
def dask_client():
    """A LocalCluster of two worker processes (one thread each), shared by the tests of the sweeps,
    the task graph and the benchmark suite: it starts once."""
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, memory_limit=0,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        yield client
