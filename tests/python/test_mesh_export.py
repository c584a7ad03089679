"""The clay's iso-surface mesh: its measures against the clay, its arrays, and the files it exports."""

import json
import math
import os
import pathlib
import shutil
import struct
import subprocess

import numpy as np
import pytest

import vdbclay
from conftest import make_sphere_clay, sphere_volume

RADIUS = 16.0


@pytest.fixture(scope="module")
def sphere_clay():
    return make_sphere_clay(RADIUS)


@pytest.fixture(scope="module")
def sphere_mesh(sphere_clay):
    return sphere_clay.mesh()


def test_sphere_mesh_is_closed_outward_and_encloses_the_mass(sphere_clay, sphere_mesh):
    assert sphere_mesh.is_closed()
    volume = sphere_mesh.volume()
    assert volume > 0
    assert volume == pytest.approx(sphere_clay.mass(), rel=0.03)
    # The density is 0.5 - d / h on the ramp, so the surface at iso 0.6 lies 0.1 voxel inside the
    # sphere; what remains is the marching-cubes error (-0.7 % at this resolution).
    assert volume == pytest.approx(sphere_volume(RADIUS - 0.1), rel=0.01)
    assert sphere_mesh.area() == pytest.approx(4.0 * math.pi * (RADIUS - 0.1) ** 2, rel=0.01)


def test_mesh_arrays_have_the_documented_shapes(sphere_mesh):
    vertices, faces = sphere_mesh.vertices, sphere_mesh.faces
    assert vertices.dtype == np.float32 and vertices.ndim == 2 and vertices.shape[1] == 3
    assert faces.dtype == np.int32 and faces.ndim == 2 and faces.shape[1] == 3
    assert len(faces) > 1000
    assert faces.min() >= 0 and faces.max() < len(vertices)
    # Vertices lie on the sphere (iso 0.6 sits slightly inside the radius) ...
    distances = np.linalg.norm(vertices - np.float32((0.3, -0.2, 0.1)), axis=1)
    assert np.all(np.abs(distances - RADIUS) < 1.0)
    # ... and each face's normal points away from the centre.
    corners = vertices[faces].astype(np.float64)
    normals = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    outward = corners.mean(axis=1) - (0.3, -0.2, 0.1)
    assert np.all(np.einsum("ij,ij->i", normals, outward) > 0)


def test_mesh_arrays_are_writable_copies(sphere_clay):
    mesh = sphere_clay.mesh()
    vertices, faces = mesh.vertices, mesh.faces
    assert vertices.flags.writeable and faces.flags.writeable and vertices.flags.c_contiguous
    copies = vertices.copy(), faces.copy()
    vertices[0, 0] = 1e6
    faces[0, 0] = 7
    # The mesh keeps its own arrays.
    assert np.array_equal(mesh.vertices, copies[0]) and np.array_equal(mesh.faces, copies[1])
    assert mesh.is_closed()


def test_normals_are_unit_and_point_outward(sphere_mesh):
    normals, vertices = sphere_mesh.normals, sphere_mesh.vertices
    assert normals.shape == vertices.shape and normals.dtype == np.float32
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-6)
    radial = vertices - np.float32((0.3, -0.2, 0.1))
    radial /= np.linalg.norm(radial, axis=1)[:, None]
    # Within a few degrees of the sphere's radial direction at every vertex.
    assert np.einsum("ij,ij->i", normals, radial).min() > 0.98


def test_iso_and_adaptivity(sphere_clay, sphere_mesh):
    at_default = sphere_clay.mesh(iso=sphere_clay.iso)
    assert np.array_equal(at_default.vertices, sphere_mesh.vertices)
    assert np.array_equal(at_default.faces, sphere_mesh.faces)
    # A lower iso-value is a surface further out.
    assert sphere_clay.mesh(iso=0.3).volume() > sphere_mesh.volume() > sphere_clay.mesh(iso=0.9).volume()

    adaptive = sphere_clay.mesh(adaptivity=0.1)
    assert len(adaptive.faces) < 0.8 * len(sphere_mesh.faces)
    assert adaptive.is_closed()
    assert adaptive.volume() == pytest.approx(sphere_mesh.volume(), rel=0.01)
    coarser = sphere_clay.mesh(adaptivity=0.5)
    assert len(coarser.faces) < len(adaptive.faces) and coarser.is_closed()


def test_mesh_of_empty_clay_is_empty():
    mesh = vdbclay.Clay().mesh()
    assert mesh.vertices.shape == (0, 3) and mesh.faces.shape == (0, 3)


def test_two_bodies_mesh_as_the_union_of_their_meshes():
    def body(clay, which):
        if which == "sphere":
            clay.add_sphere((-20.0, 0.3, 0.0), 8.0)
        else:
            clay.add_box((10.2, -5.4, -5.1), (22.3, 5.3, 7.2))

    meshes = {}
    for which in ("sphere", "box"):
        alone = vdbclay.Clay()
        body(alone, which)
        meshes[which] = alone.mesh()
    both = vdbclay.Clay()
    body(both, "sphere")
    body(both, "box")
    mesh = both.mesh()
    assert mesh.is_closed()
    assert len(mesh.faces) == len(meshes["sphere"].faces) + len(meshes["box"].faces)
    assert mesh.volume() == pytest.approx(meshes["sphere"].volume() + meshes["box"].volume(), rel=1e-9)


def test_mesh_of_the_clay_is_a_tool_for_another_clay(sphere_clay, sphere_mesh):
    copy = vdbclay.Clay()
    copy.add_mesh(sphere_mesh.vertices, sphere_mesh.faces)
    assert copy.mass() == pytest.approx(sphere_mesh.volume(), rel=0.03)


TETRA_VERTICES = np.array([(0, 0, 0), (4, 0, 0), (0, 4, 0), (0, 0, 4)], dtype=np.float32)
TETRA_FACES = np.array([(0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)], dtype=np.int32)


def test_mesh_constructor_and_measures():
    mesh = vdbclay.Mesh(TETRA_VERTICES, TETRA_FACES)
    assert np.array_equal(mesh.vertices, TETRA_VERTICES) and np.array_equal(mesh.faces, TETRA_FACES)
    assert mesh.is_closed()
    assert mesh.volume() == pytest.approx(64.0 / 6.0)
    assert mesh.area() == pytest.approx(3 * 8.0 + math.sqrt(3.0) / 4.0 * 32.0)
    assert vdbclay.Mesh(TETRA_VERTICES, TETRA_FACES[:, ::-1]).volume() == pytest.approx(-64.0 / 6.0)
    assert not vdbclay.Mesh(TETRA_VERTICES, TETRA_FACES[:3]).is_closed()
    assert "4 vertices, 4 faces" in repr(mesh)


# --- Export --------------------------------------------------------------------------------------

PLY_TYPE_SIZES = {"char": 1, "uchar": 1, "int8": 1, "uint8": 1, "short": 2, "ushort": 2, "int16": 2, "uint16": 2,
                  "int": 4, "uint": 4, "int32": 4, "uint32": 4, "float": 4, "float32": 4, "double": 8, "float64": 8}


def read_obj(data):
    """(vertices, normals, faces, object name) of an OBJ file; faces "a//a" give vertex and normal a."""
    lines = data.decode("utf-8").splitlines()
    v_rows = [line.split()[1:4] for line in lines if line.startswith("v ")]
    vn_rows = [line.split()[1:4] for line in lines if line.startswith("vn ")]
    corners = [[item.split("/") for item in line.split()[1:]] for line in lines if line.startswith("f ")]
    assert all(len(c) == 3 and c[1] == "" and c[0] == c[2] for face in corners for c in face)
    names = [line[2:] for line in lines if line.startswith("o ")]
    faces = np.array([[int(c[0]) for c in face] for face in corners], dtype=np.int64).reshape(-1, 3) - 1
    return (np.array(v_rows, dtype=np.float64).reshape(-1, 3), np.array(vn_rows, dtype=np.float64).reshape(-1, 3),
            faces, names[0] if names else None)


def check_obj(data, vertices, faces, normals):
    read_vertices, read_normals, read_faces, name = read_obj(data)
    np.testing.assert_allclose(read_vertices, vertices, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(read_normals, normals, rtol=1e-6, atol=1e-6)
    assert np.array_equal(read_faces, faces)  # OBJ counts from 1
    assert name == "clay"


def read_ply(data):
    """(header lines, vertex records as a structured array, faces) of a binary little-endian PLY."""
    header, _, body = data.partition(b"end_header\n")
    lines = header.decode("ascii").splitlines()
    assert "format binary_little_endian 1.0" in lines
    fields, counts, element = [], {}, None
    for line in lines:
        words = line.split()
        if words[0] == "element":
            element, counts[words[1]] = words[1], int(words[2])
        elif words[0] == "property" and element == "vertex":
            fields.append((words[2], "<f4" if words[1] in ("float", "float32") else "<f8"))
    records = np.frombuffer(body, dtype=fields, count=counts["vertex"])
    face_records = np.frombuffer(body, offset=records.nbytes, count=counts["face"],
                                 dtype=[("n", "u1"), ("indices", "<i4", 3)])
    assert np.all(face_records["n"] == 3)
    return lines, records, face_records["indices"]


def check_ply(data, vertices, faces, normals):
    _, records, read_faces = read_ply(data)
    assert np.array_equal(np.stack([records["x"], records["y"], records["z"]], axis=1), vertices)
    assert np.array_equal(np.stack([records["nx"], records["ny"], records["nz"]], axis=1), normals)
    assert np.array_equal(read_faces, faces)

    assert data.startswith(b"ply\n")
    header, _, body = data.partition(b"end_header\n")
    lines = header.decode("ascii").splitlines()
    assert "format binary_little_endian 1.0" in lines
    assert f"element vertex {len(vertices)}" in lines and f"element face {len(faces)}" in lines
    # The body's size follows from the declared properties: a vertex record, then a list per face.
    vertex_bytes, face_bytes, element = 0, 0, None
    for line in lines:
        words = line.split()
        if words[0] == "element":
            element = words[1]
        elif words[0] == "property" and element == "vertex":
            vertex_bytes += PLY_TYPE_SIZES[words[1]]
        elif words[0] == "property" and element == "face":
            assert words[1] == "list"
            face_bytes += PLY_TYPE_SIZES[words[2]] + 3 * PLY_TYPE_SIZES[words[3]]
    assert len(body) == len(vertices) * vertex_bytes + len(faces) * face_bytes


def check_stl(data, vertices, faces, normals):
    assert not data.startswith(b"solid")  # readers would take the binary file for an ASCII one
    (count,) = struct.unpack_from("<I", data, 80)
    assert count == len(faces)
    assert len(data) == 84 + 50 * count
    records = np.frombuffer(data, offset=84, dtype=[("normal", "<f4", 3), ("corners", "<f4", (3, 3)), ("attribute", "<u2")])
    assert np.array_equal(records["corners"], vertices[faces])
    corners = records["corners"].astype(np.float64)
    geometric = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    assert np.all(np.einsum("ij,ij->i", records["normal"], geometric) > 0)  # normals agree with the winding


GLB_COMPONENTS = {5126: "<f4", 5125: "<u4", 5123: "<u2", 5121: "u1"}


def read_glb(data):
    """(JSON document, accessor reader) of a GLB file; the reader gives (accessor, values as rows)."""
    magic, version, length = struct.unpack_from("<4sII", data, 0)
    assert (magic, version, length) == (b"glTF", 2, len(data))
    json_length, json_type = struct.unpack_from("<II", data, 12)
    assert json_type == 0x4E4F534A  # "JSON"
    document = json.loads(data[20 : 20 + json_length])
    bin_length, bin_type = struct.unpack_from("<II", data, 20 + json_length)
    assert bin_type == 0x004E4942  # "BIN\0"
    binary = data[28 + json_length : 28 + json_length + bin_length]
    assert document["buffers"][0]["byteLength"] <= bin_length

    def read_accessor(index):
        accessor = document["accessors"][index]
        view = document["bufferViews"][accessor["bufferView"]]
        width = {"SCALAR": 1, "VEC3": 3}[accessor["type"]]
        start = view.get("byteOffset", 0) + accessor.get("byteOffset", 0)
        values = np.frombuffer(binary, dtype=GLB_COMPONENTS[accessor["componentType"]],
                               count=accessor["count"] * width, offset=start)
        return accessor, values.reshape(-1, width)

    return document, read_accessor


def check_glb(data, vertices, faces, normals):
    document, read_accessor = read_glb(data)
    primitive = document["meshes"][0]["primitives"][0]
    positions_accessor, positions = read_accessor(primitive["attributes"]["POSITION"])
    np.testing.assert_allclose(positions_accessor["min"], vertices.min(axis=0), rtol=1e-6)  # required by glTF
    np.testing.assert_allclose(positions_accessor["max"], vertices.max(axis=0), rtol=1e-6)
    assert np.array_equal(positions, vertices)
    assert np.array_equal(read_accessor(primitive["attributes"]["NORMAL"])[1], normals)
    _, indices = read_accessor(primitive["indices"])
    assert np.array_equal(indices.reshape(-1, 3), faces)


CHECKS = {".obj": check_obj, ".ply": check_ply, ".stl": check_stl, ".glb": check_glb}


@pytest.mark.parametrize("extension", CHECKS)
def test_export_writes_the_mesh(sphere_mesh, tmp_path, extension):
    path = tmp_path / f"sphere{extension}"
    sphere_mesh.save(path, up_axis="z")
    data = path.read_bytes()
    assert len(data) > 0
    CHECKS[extension](data, sphere_mesh.vertices, sphere_mesh.faces, sphere_mesh.normals)
    sphere_mesh.save(str(path), up_axis="Z")  # overwriting, given a str
    assert path.read_bytes() == data


def positions_in(path):
    data = path.read_bytes()
    if path.suffix == ".obj":
        return read_obj(data)[0]
    if path.suffix == ".ply":
        records = read_ply(data)[1]
        return np.stack([records["x"], records["y"], records["z"]], axis=1).astype(np.float64)
    if path.suffix == ".stl":
        records = np.frombuffer(data, offset=84, dtype=[("normal", "<f4", 3), ("corners", "<f4", (3, 3)), ("a", "<u2")])
        return records["corners"].reshape(-1, 3).astype(np.float64)
    document, read_accessor = read_glb(data)
    return read_accessor(document["meshes"][0]["primitives"][0]["attributes"]["POSITION"])[1].astype(np.float64)


def y_up(points):
    """The engine's Z-up (x, y, z) as a Y-up file holds it: (x, z, -y)."""
    return np.stack([points[:, 0], points[:, 2], -points[:, 1]], axis=1)


# The default up axis of each format: the one its importers (Blender's first) read upright.
DEFAULT_Y_UP = {".glb": True, ".obj": True, ".ply": False, ".stl": False}


@pytest.mark.parametrize("extension", CHECKS)
@pytest.mark.parametrize("up_axis", [None, "z", "y"])
def test_each_format_gets_its_up_axis_and_the_scale(sphere_mesh, tmp_path, extension, up_axis):
    path = tmp_path / f"sphere{extension}"
    sphere_mesh.save(path, up_axis=up_axis, scale=0.01)
    world = sphere_mesh.vertices.astype(np.float64)
    if extension == ".stl":
        world = world[sphere_mesh.faces].reshape(-1, 3)
    expected = (world * 0.01).astype(np.float32).astype(np.float64)
    turned = DEFAULT_Y_UP[extension] if up_axis is None else up_axis == "y"
    np.testing.assert_allclose(positions_in(path), y_up(expected) if turned else expected, rtol=1e-6, atol=1e-7)


def test_y_up_normals_turn_with_the_positions(sphere_mesh, tmp_path):
    sphere_mesh.save(tmp_path / "sphere.obj")
    vertices, normals, _, _ = read_obj((tmp_path / "sphere.obj").read_bytes())
    np.testing.assert_allclose(normals, y_up(sphere_mesh.normals.astype(np.float64)), atol=1e-6)
    radial = vertices - y_up(np.array([[0.3, -0.2, 0.1]]))
    assert np.einsum("ij,ij->i", normals, radial / np.linalg.norm(radial, axis=1)[:, None]).min() > 0.98


def test_glb_and_obj_carry_the_name_and_the_version(sphere_mesh, tmp_path):
    sphere_mesh.save(tmp_path / "figure.glb", name="figure")
    sphere_mesh.save(tmp_path / "figure.obj", name="figure")
    document, _ = read_glb((tmp_path / "figure.glb").read_bytes())
    assert document["asset"]["generator"] == f"vdbclay {vdbclay.__version__}"
    assert document["nodes"] == [{"name": "figure", "mesh": 0}]
    assert document["meshes"][0]["name"] == "figure"
    text = (tmp_path / "figure.obj").read_text()
    assert text.startswith(f"# vdbclay {vdbclay.__version__}\n# up axis y, 1 file units per world unit\n")
    assert read_obj(text.encode())[3] == "figure"
    sphere_mesh.save(tmp_path / "figure.ply")
    assert f"comment vdbclay {vdbclay.__version__}" in read_ply((tmp_path / "figure.ply").read_bytes())[0]


def test_version_is_the_package_version():
    from importlib.metadata import version

    assert vdbclay.__version__ == version("vdbclay")
    assert vdbclay.__version__.count(".") == 2


@pytest.mark.parametrize("options, message", [
    ({"up_axis": "x"}, "up_axis must be"),
    ({"scale": 0.0}, "scale must be finite and > 0"),
    ({"scale": float("nan")}, "scale must be finite and > 0"),
    ({"name": ""}, "name must not be empty"),
    ({"name": "a\nb"}, "control characters"),
])
def test_save_refuses_bad_options_and_writes_nothing(sphere_mesh, tmp_path, options, message):
    with pytest.raises(ValueError, match=message):
        sphere_mesh.save(tmp_path / "sphere.glb", **options)
    assert list(tmp_path.iterdir()) == []


VALIDATOR = pathlib.Path(__file__).resolve().parents[2] / ".venv" / "node" / "node_modules" / "gltf-validator"


@pytest.mark.skipif(shutil.which("node") is None or not VALIDATOR.is_dir(),
                    reason="the Khronos glTF validator needs node and the npm package gltf-validator "
                           "(./run.sh test installs it into .venv/node when npm is present)")
def test_glb_passes_the_khronos_validator(sphere_mesh, tmp_path):
    path = tmp_path / "sphere.glb"
    sphere_mesh.save(path, name="sphere")
    script = pathlib.Path(__file__).with_name("gltf_validate.js")
    result = subprocess.run(["node", str(script), str(path)], capture_output=True, text=True, timeout=120,
                            env={**os.environ, "NODE_PATH": str(VALIDATOR.parent)})
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    assert report["issues"]["numErrors"] == 0, report["issues"]["messages"]
    assert report["issues"]["numWarnings"] == 0, report["issues"]["messages"]
    assert report["info"]["totalVertexCount"] == len(sphere_mesh.vertices)
    assert report["info"]["totalTriangleCount"] == len(sphere_mesh.faces)
