"""Every bad input raises a typed exception with a message naming what was wrong, and a failed call
leaves the clay exactly as it was (same densities, same undo history). Array arguments of any
layout or numeric dtype are read in their logical order."""

import re

import numpy as np
import pytest

import vdbclay
from conftest import assert_unchanged, make_sphere_clay, snapshot

NAN = float("nan")
INF = float("inf")

# A tetrahedron with outward faces, and the same with one face missing.
TETRA_VERTICES = np.array([(0, 0, 0), (4, 0, 0), (0, 4, 0), (0, 0, 4)], dtype=np.float64)
TETRA_FACES = np.array([(0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)], dtype=np.int64)
OPEN_FACES = TETRA_FACES[:3]


def to_dense_with_budget(clay, budget, lo, hi):
    previous = clay.dense_budget_bytes
    clay.dense_budget_bytes = budget
    try:
        return clay.to_dense(lo, hi)
    finally:
        clay.dense_budget_bytes = previous


# (id, call on a clay, exception, regular expression the message must match)
BAD_CLAY_CALLS = [
    ("sphere center NaN", lambda c: c.add_sphere((NAN, 0, 0), 2.0), ValueError, "center"),
    ("sphere center inf", lambda c: c.add_sphere((0, -INF, 0), 2.0), ValueError, "center"),
    ("sphere center of 2", lambda c: c.add_sphere((0, 0), 2.0), ValueError, re.escape("center must have shape (3,), got (2,)")),
    ("sphere center of 4", lambda c: c.add_sphere([0, 0, 0, 0], 2.0), ValueError, re.escape("(3,)")),
    ("sphere center string", lambda c: c.add_sphere("abc", 2.0), ValueError, "center"),
    ("sphere center None", lambda c: c.add_sphere(None, 2.0), ValueError, "center"),
    ("sphere center nested", lambda c: c.add_sphere([[0, 0, 0]], 2.0), ValueError, re.escape("got (1, 3)")),
    ("sphere center complex", lambda c: c.add_sphere((1j, 0, 0), 2.0), ValueError, "real numbers"),
    ("sphere radius 0", lambda c: c.add_sphere((0, 0, 0), 0.0), ValueError, "radius"),
    ("sphere radius negative", lambda c: c.add_sphere((0, 0, 0), -1.0), ValueError, "radius"),
    ("sphere radius inf", lambda c: c.add_sphere((0, 0, 0), INF), ValueError, "radius"),
    ("sphere radius NaN", lambda c: c.add_sphere((0, 0, 0), NAN), ValueError, "radius"),
    ("sphere radius string", lambda c: c.add_sphere((0, 0, 0), "2"), TypeError, "add_sphere"),
    ("sphere strength 0", lambda c: c.add_sphere((0, 0, 0), 2.0, 0.0), ValueError, "strength"),
    ("sphere strength above 1", lambda c: c.add_sphere((0, 0, 0), 2.0, 1.5), ValueError, "strength"),
    ("sphere strength negative", lambda c: c.add_sphere((0, 0, 0), 2.0, -0.1), ValueError, "strength"),
    ("sphere strength NaN", lambda c: c.add_sphere((0, 0, 0), 2.0, NAN), ValueError, "strength"),
    ("remove sphere center NaN", lambda c: c.remove_sphere((0, NAN, 0), 2.0), ValueError, "center"),
    ("remove sphere radius 0", lambda c: c.remove_sphere((0, 0, 0), 0.0), ValueError, "radius"),
    ("remove sphere strength 0", lambda c: c.remove_sphere((0, 0, 0), 2.0, 0.0), ValueError, "strength"),
    ("box min above max", lambda c: c.add_box((0, 2, 0), (1, 1, 1)), ValueError, "min"),
    ("box corner NaN", lambda c: c.add_box((0, 0, 0), (1, NAN, 1)), ValueError, "corner"),
    ("box corner inf", lambda c: c.add_box((-INF, 0, 0), (1, 1, 1)), ValueError, "corner"),
    ("box corner of 2", lambda c: c.add_box((0, 0), (1, 1, 1)), ValueError, re.escape("min_corner must have shape (3,)")),
    ("box strength 2", lambda c: c.add_box((0, 0, 0), (1, 1, 1), 2.0), ValueError, "strength"),
    ("remove box min above max", lambda c: c.remove_box((3, 0, 0), (1, 1, 1)), ValueError, "min"),
    ("capsule radius 0", lambda c: c.add_capsule((0, 0, 0), (1, 0, 0), 0.0), ValueError, "radius"),
    ("capsule end inf", lambda c: c.add_capsule((0, 0, INF), (1, 0, 0), 1.0), ValueError, "finite"),
    ("capsule end of 4", lambda c: c.add_capsule((0, 0, 0), (1, 0, 0, 0), 1.0), ValueError, re.escape("b must have shape (3,)")),
    ("capsule strength 0", lambda c: c.add_capsule((0, 0, 0), (1, 0, 0), 1.0, 0.0), ValueError, "strength"),
    ("remove capsule radius negative", lambda c: c.remove_capsule((0, 0, 0), (1, 0, 0), -1.0), ValueError, "radius"),
    ("mesh face index out of range", lambda c: c.add_mesh(TETRA_VERTICES, np.where(TETRA_FACES == 3, 4, TETRA_FACES)), ValueError, "triangle"),
    ("mesh face index negative", lambda c: c.add_mesh(TETRA_VERTICES, -TETRA_FACES), ValueError, "faces"),
    ("mesh face index beyond int32", lambda c: c.add_mesh(TETRA_VERTICES, TETRA_FACES + 2**40), ValueError, "faces"),
    ("mesh faces float", lambda c: c.add_mesh(TETRA_VERTICES, TETRA_FACES.astype(float)), ValueError, "faces must hold integers"),
    ("mesh faces of 2 columns", lambda c: c.add_mesh(TETRA_VERTICES, TETRA_FACES[:, :2]), ValueError, re.escape("faces must have shape (#F, 3), got (4, 2)")),
    ("mesh vertices of 2 columns", lambda c: c.add_mesh(TETRA_VERTICES[:, :2], TETRA_FACES), ValueError, re.escape("vertices must have shape (#V, 3), got (4, 2)")),
    ("mesh vertices NaN", lambda c: c.add_mesh(np.where(TETRA_VERTICES == 4, NAN, TETRA_VERTICES), TETRA_FACES), ValueError, "finite"),
    ("mesh vertices strings", lambda c: c.add_mesh(TETRA_VERTICES.astype(str), TETRA_FACES), ValueError, "vertices must hold real numbers"),
    ("mesh open", lambda c: c.add_mesh(TETRA_VERTICES, OPEN_FACES), ValueError, "closed"),
    ("mesh strength above 1", lambda c: c.add_mesh(TETRA_VERTICES, TETRA_FACES, 1.01), ValueError, "strength"),
    ("remove mesh face index out of range", lambda c: c.remove_mesh(TETRA_VERTICES, TETRA_FACES + 1), ValueError, "triangle"),
    ("smooth radius 0", lambda c: c.smooth_sphere((0, 0, 0), 0.0), ValueError, "radius"),
    ("smooth center NaN", lambda c: c.smooth_sphere((NAN, 0, 0), 2.0), ValueError, "center"),
    ("smooth strength 0", lambda c: c.smooth_sphere((0, 0, 0), 2.0, 0.0), ValueError, "strength"),
    ("smooth strength above 1", lambda c: c.smooth_sphere((0, 0, 0), 2.0, 1.5), ValueError, "strength"),
    ("sample points of 2 columns", lambda c: c.sample(np.zeros((5, 2))), ValueError, re.escape("points must have shape (N, 3), got (5, 2)")),
    ("sample one point flat", lambda c: c.sample(np.zeros(3)), ValueError, re.escape("points must have shape (N, 3), got (3,)")),
    ("sample points 3-D", lambda c: c.sample(np.zeros((2, 3, 1))), ValueError, re.escape("(N, 3)")),
    ("sample points strings", lambda c: c.sample(np.array([["a", "b", "c"]])), ValueError, "points must hold real numbers"),
    ("sample points ragged", lambda c: c.sample([[0, 0, 0], [1, 1]]), ValueError, "points"),
    ("sample point NaN", lambda c: c.sample([(0, 0, 0), (0, NAN, 0)]), ValueError, "finite"),
    ("sample point inf", lambda c: c.sample([(INF, 0, 0)]), ValueError, "finite"),
    ("to_dense min above max", lambda c: c.to_dense((0, 0, 5), (4, 4, 4)), ValueError, "min"),
    ("to_dense float index", lambda c: c.to_dense((0.5, 0, 0), (4, 4, 4)), ValueError, "min_index must hold integers"),
    ("to_dense index of 2", lambda c: c.to_dense((0, 0), (4, 4, 4)), ValueError, re.escape("min_index must have shape (3,)")),
    ("to_dense index beyond int32", lambda c: c.to_dense((0, 0, 0), (2**31, 4, 4)), ValueError, "max_index"),
    ("to_dense beyond the default budget", lambda c: c.to_dense((0, 0, 0), (1999, 1999, 1999)), MemoryError, "budget"),
    ("to_dense of the whole index range", lambda c: c.to_dense((-(2**31), 0, 0), (2**31 - 1, 0, 0)), ValueError, "within"),
    ("sphere beyond the index range", lambda c: c.add_sphere((3e9, 0, 0), 2.0), ValueError, "index range"),
    ("box beyond the index range", lambda c: c.add_box((-1e12, 0, 0), (1e12, 1, 1)), ValueError, "index range"),
    ("to_dense beyond a set budget", lambda c: to_dense_with_budget(c, 3999, (0, 0, 0), (9, 9, 9)), MemoryError, "budget"),
    ("mesh iso NaN", lambda c: c.mesh(iso=NAN), ValueError, "iso"),
    ("mesh iso 0", lambda c: c.mesh(iso=0.0), ValueError, "iso"),
    ("mesh iso above 1", lambda c: c.mesh(iso=1.5), ValueError, "iso"),
    ("mesh adaptivity negative", lambda c: c.mesh(adaptivity=-0.1), ValueError, "adaptivity"),
    ("mesh adaptivity above 1", lambda c: c.mesh(adaptivity=1.5), ValueError, "adaptivity"),
    ("save into a missing folder", lambda c: c.save("/nonexistent-vdbclay-dir/clay.vdb"), OSError, "nonexistent-vdbclay-dir"),
    ("undo budget negative", lambda c: setattr(c, "undo_budget_bytes", -1), ValueError, re.escape("undo_budget_bytes must be in [0, 2^64 - 1] bytes, got -1")),
]


@pytest.mark.parametrize(
    "call, error, message", [pytest.param(call, error, message, id=name) for name, call, error, message in BAD_CLAY_CALLS]
)
def test_bad_call_raises_and_leaves_the_clay_unchanged(sculpted_clay, call, error, message):
    before = snapshot(sculpted_clay)
    with pytest.raises(error, match=message):
        call(sculpted_clay)
    assert_unchanged(before, snapshot(sculpted_clay))
    # The history still works after the failure: redo, then undo back.
    assert sculpted_clay.redo() and sculpted_clay.undo()
    assert_unchanged(before, snapshot(sculpted_clay))


def write_file(folder, name, content):
    path = folder / name
    path.write_bytes(content)
    return path


def vdb_without_tail(cut):
    """A valid .vdb but for its last `cut` bytes."""
    return make_sphere_clay(4.0).to_bytes()[:-cut]


def vdb_cut_in_half():
    data = make_sphere_clay(4.0).to_bytes()
    return data[: len(data) // 2]


# (id, call given a temporary folder, exception, regular expression the message must match)
BAD_STATIC_CALLS = [
    ("voxel_size 0", lambda tmp: vdbclay.Clay(voxel_size=0.0), ValueError, "voxel"),
    ("voxel_size negative", lambda tmp: vdbclay.Clay(voxel_size=-1.0), ValueError, "voxel"),
    ("voxel_size NaN", lambda tmp: vdbclay.Clay(voxel_size=NAN), ValueError, "voxel"),
    ("voxel_size inf", lambda tmp: vdbclay.Clay(voxel_size=INF), ValueError, "voxel"),
    ("iso 0", lambda tmp: vdbclay.Clay(iso=0.0), ValueError, "iso"),
    ("iso 1", lambda tmp: vdbclay.Clay(iso=1.0), ValueError, "iso"),
    ("iso NaN", lambda tmp: vdbclay.Clay(iso=NAN), ValueError, "iso"),
    ("load a missing file", lambda tmp: vdbclay.Clay.load(tmp / "missing.vdb"), OSError, "missing.vdb"),
    ("load a folder", lambda tmp: vdbclay.Clay.load(tmp), OSError, None),
    ("load a garbage file", lambda tmp: vdbclay.Clay.load(write_file(tmp, "garbage.vdb", b"not a vdb file" * 50)), OSError, "garbage.vdb"),
    ("load an empty file", lambda tmp: vdbclay.Clay.load(write_file(tmp, "empty.vdb", b"")), OSError, "empty.vdb"),
    ("load a file cut in half", lambda tmp: vdbclay.Clay.load(write_file(tmp, "cut.vdb", vdb_cut_in_half())), OSError, "cut.vdb"),
    ("load a file missing its last byte", lambda tmp: vdbclay.Clay.load(write_file(tmp, "cut.vdb", vdb_without_tail(1))), OSError, "cut.vdb"),
    ("from_bytes empty", lambda tmp: vdbclay.Clay.from_bytes(b""), OSError, "vdb"),
    ("from_bytes garbage", lambda tmp: vdbclay.Clay.from_bytes(b"\x00garbage" * 64), OSError, "vdb"),
    ("from_bytes cut in half", lambda tmp: vdbclay.Clay.from_bytes(vdb_cut_in_half()), OSError, "vdb"),
    ("from_bytes missing the last byte", lambda tmp: vdbclay.Clay.from_bytes(vdb_without_tail(1)), OSError, "vdb"),
    ("from_bytes missing the last 100 bytes", lambda tmp: vdbclay.Clay.from_bytes(vdb_without_tail(100)), OSError, "vdb"),
    ("from_bytes of a str", lambda tmp: vdbclay.Clay.from_bytes("text"), TypeError, None),
    ("from_dense 2-D", lambda tmp: vdbclay.Clay.from_dense(np.zeros((4, 4))), ValueError, re.escape("array must have shape (nx, ny, nz), got (4, 4)")),
    ("from_dense NaN", lambda tmp: vdbclay.Clay.from_dense(np.full((2, 2, 2), NAN)), ValueError, "finite"),
    ("from_dense inf", lambda tmp: vdbclay.Clay.from_dense(np.full((2, 2, 2), INF)), ValueError, "finite"),
    ("from_dense negative", lambda tmp: vdbclay.Clay.from_dense(-np.ones((2, 2, 2))), ValueError, re.escape("finite and in [0, 16]")),
    ("from_dense strings", lambda tmp: vdbclay.Clay.from_dense(np.full((2, 2, 2), "x")), ValueError, "array must hold real numbers"),
    ("from_dense complex", lambda tmp: vdbclay.Clay.from_dense(np.zeros((2, 2, 2), complex)), ValueError, "array must hold real numbers"),
    ("from_dense voxel_size 0", lambda tmp: vdbclay.Clay.from_dense(np.ones((2, 2, 2)), voxel_size=0.0), ValueError, "voxel"),
    ("from_dense origin of 2", lambda tmp: vdbclay.Clay.from_dense(np.ones((2, 2, 2)), origin_index=(0, 0)), ValueError, re.escape("origin_index must have shape (3,)")),
    ("from_dense beyond the index range", lambda tmp: vdbclay.Clay.from_dense(np.ones((2, 2, 2)), origin_index=(2**31 - 1, 0, 0)), ValueError, "origin_index"),
    ("from_dense iso above 1", lambda tmp: vdbclay.Clay.from_dense(np.ones((2, 2, 2)), iso=1.5), ValueError, "iso"),
    ("Mesh face index out of range", lambda tmp: vdbclay.Mesh(TETRA_VERTICES, TETRA_FACES * 2), ValueError, "triangle"),
    ("Mesh vertices of 2 columns", lambda tmp: vdbclay.Mesh(TETRA_VERTICES[:, :2], TETRA_FACES), ValueError, re.escape("(#V, 3)")),
    ("Mesh vertex NaN", lambda tmp: vdbclay.Mesh(TETRA_VERTICES * NAN, TETRA_FACES), ValueError, "finite"),
    ("Mesh volume of an open mesh", lambda tmp: vdbclay.Mesh(TETRA_VERTICES, OPEN_FACES).volume(), ValueError, "closed"),
    ("Mesh save unknown format", lambda tmp: vdbclay.Mesh(TETRA_VERTICES, TETRA_FACES).save(tmp / "m.xyz"), ValueError, "xyz"),
    ("Mesh save into a missing folder", lambda tmp: vdbclay.Mesh(TETRA_VERTICES, TETRA_FACES).save(tmp / "no" / "m.obj"), OSError, "m.obj"),
]


@pytest.mark.parametrize(
    "call, error, message", [pytest.param(call, error, message, id=name) for name, call, error, message in BAD_STATIC_CALLS]
)
def test_bad_construction_or_file_raises(tmp_path, call, error, message):
    with pytest.raises(error, match=message):
        call(tmp_path)


def test_failed_saves_keep_the_clay_and_the_previous_file(sculpted_clay, tmp_path):
    path = tmp_path / "clay.vdb"
    sculpted_clay.save(path)
    content = path.read_bytes()
    before = snapshot(sculpted_clay)
    with pytest.raises(OSError):
        sculpted_clay.save(tmp_path)  # a folder is in the way
    with pytest.raises(OSError):
        sculpted_clay.save(tmp_path / "missing" / "clay.vdb")
    assert_unchanged(before, snapshot(sculpted_clay))

    mesh = vdbclay.Mesh(TETRA_VERTICES, TETRA_FACES)
    mesh.save(tmp_path / "mesh.obj")
    mesh_content = (tmp_path / "mesh.obj").read_bytes()
    with pytest.raises(ValueError):
        mesh.save(tmp_path / "mesh.unknown")
    assert path.read_bytes() == content
    assert (tmp_path / "mesh.obj").read_bytes() == mesh_content
    assert sorted(p.name for p in tmp_path.iterdir()) == ["clay.vdb", "mesh.obj"]  # no temporary file left


# --- Array layouts: any layout and numeric dtype gives the result of the C-contiguous array --------


def layouts(array):
    """The same logical array as C order, Fortran order, a strided view, big-endian and (for whole
    numbers) an integer dtype, plus nested lists."""
    strided_base = np.zeros((array.shape[0] * 2,) + array.shape[1:-1] + (array.shape[-1] * 3,), dtype=array.dtype)
    strided_base[::2, ..., 1::3] = array
    variants = {
        "fortran": np.asfortranarray(array),
        "strided": strided_base[::2, ..., 1::3],
        "big-endian": array.astype(array.dtype.newbyteorder(">")),
        "list": array.tolist(),
    }
    if np.all(array == np.round(array)):
        variants["int32"] = array.astype(np.int32)
    assert not variants["fortran"].flags.c_contiguous or array.ndim < 2
    assert not variants["strided"].flags.c_contiguous
    return variants


POINTS = np.array([(0.2, 0.1, 0.3), (3.0, 1.5, 2.2), (1.7, 4.0, 0.4), (4.5, 0.5, 1.5), (2.0, 3.3, 3.9)])


@pytest.mark.parametrize("layout", ["fortran", "strided", "big-endian", "list"])
def test_sample_reads_points_in_logical_order(layout):
    clay = vdbclay.Clay.from_dense(np.random.default_rng(3).uniform(0.1, 1.0, size=(6, 6, 6)))
    expected = clay.sample(POINTS)
    assert len(set(expected.tolist())) == len(POINTS)  # distinct values: a reordering would show
    assert np.array_equal(clay.sample(layouts(POINTS)[layout]), expected)


@pytest.mark.parametrize("layout", ["fortran", "strided", "big-endian", "list"])
def test_from_dense_reads_the_array_in_logical_order(layout):
    rng = np.random.default_rng(5)
    dense = rng.uniform(0.0, 1.0, size=(5, 6, 7)).astype(np.float32)
    clay = vdbclay.Clay.from_dense(layouts(dense)[layout], origin_index=(-2, 3, 1))
    assert np.array_equal(clay.to_dense((-2, 3, 1), (2, 8, 7)), dense)


def test_from_dense_of_a_transposed_view_is_the_transposed_array():
    dense = np.arange(2 * 3 * 4, dtype=np.float32).reshape(2, 3, 4) / 24.0
    clay = vdbclay.Clay.from_dense(dense.T)  # shape (4, 3, 2), not C-contiguous
    assert np.array_equal(clay.to_dense((0, 0, 0), (3, 2, 1)), dense.T)


def test_from_dense_accepts_integer_and_float64_arrays():
    occupancy = np.zeros((3, 3, 3), dtype=np.uint8)
    occupancy[1, 2, 0] = 1
    for array in (occupancy, occupancy.astype(np.float64), occupancy.astype(bool).astype(np.int64)):
        clay = vdbclay.Clay.from_dense(array)
        assert np.array_equal(clay.to_dense((0, 0, 0), (2, 2, 2)), occupancy.astype(np.float32))


@pytest.mark.parametrize("layout", ["fortran", "strided", "big-endian", "list", "int32"])
def test_add_mesh_reads_vertices_and_faces_in_logical_order(layout):
    vertices = TETRA_VERTICES * 3.0 + (1.0, -2.0, 0.0)
    reference = vdbclay.Clay()
    reference.add_mesh(vertices, TETRA_FACES)
    clay = vdbclay.Clay()
    clay.add_mesh(layouts(vertices)[layout], layouts(TETRA_FACES)[layout])
    # About the tetrahedron's volume; the soft edge adds some at its sharp edges and corners.
    assert reference.mass() == pytest.approx(12.0**3 / 6.0, rel=0.1)
    assert np.array_equal(clay.to_dense((-2, -5, -3), (15, 12, 14)), reference.to_dense((-2, -5, -3), (15, 12, 14)))


@pytest.mark.parametrize(
    "center",
    [(1.0, 2.0, 3.0), [1, 2, 3], np.array([1.0, 2.0, 3.0]), np.array([1, 9, 2, 9, 3, 9])[::2], np.array([1, 2, 3], np.int8), np.float32([1, 2, 3])],
    ids=["tuple", "list", "array", "strided", "int8", "float32"],
)
def test_three_vectors_accept_any_sequence_of_numbers(center):
    reference = vdbclay.Clay()
    reference.add_sphere((1.0, 2.0, 3.0), 3.0)
    clay = vdbclay.Clay()
    clay.add_sphere(center, 3.0)
    assert np.array_equal(clay.to_dense((-3, -2, -1), (5, 6, 7)), reference.to_dense((-3, -2, -1), (5, 6, 7)))


@pytest.mark.parametrize(
    "index",
    [(-3, -2, -1), [-3, -2, -1], np.array([-3, -2, -1]), np.array([-3, -2, -1], np.int16), (np.int64(-3), np.int32(-2), -1)],
    ids=["tuple", "list", "int64", "int16", "numpy-scalars"],
)
def test_indices_accept_any_sequence_of_integers(index):
    clay = make_sphere_clay(3.0, center=(1.0, 2.0, 3.0))
    assert np.array_equal(clay.to_dense(index, (5, 6, 7)), clay.to_dense((-3, -2, -1), (5, 6, 7)))
