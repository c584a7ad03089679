"""The clay's iso-surface mesh: its measures against the clay, its arrays, and the files it exports."""

import gc
import json
import math
import struct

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


def test_mesh_arrays_are_read_only_views_that_outlive_the_mesh(sphere_clay):
    mesh = sphere_clay.mesh()
    vertices, faces = mesh.vertices, mesh.faces
    copies = vertices.copy(), faces.copy()
    with pytest.raises(ValueError):
        vertices[0, 0] = 1.0
    with pytest.raises(ValueError):
        faces[0, 0] = 7
    del mesh
    gc.collect()
    assert np.array_equal(vertices, copies[0]) and np.array_equal(faces, copies[1])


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


def check_obj(data, vertices, faces):
    lines = data.decode("ascii").splitlines()
    v_rows = [line.split()[1:4] for line in lines if line.startswith("v ")]
    f_rows = [[int(item.split("/")[0]) for item in line.split()[1:]] for line in lines if line.startswith("f ")]
    assert len(v_rows) == len(vertices) and len(f_rows) == len(faces)
    np.testing.assert_allclose(np.array(v_rows, dtype=np.float64), vertices, rtol=1e-5, atol=1e-5)
    assert np.array_equal(np.array(f_rows) - 1, faces)  # OBJ counts from 1


def check_ply(data, vertices, faces):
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


def check_stl(data, vertices, faces):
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


def check_glb(data, vertices, faces):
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
        values = np.frombuffer(binary, dtype=GLB_COMPONENTS[accessor["componentType"]], count=accessor["count"] * width, offset=start)
        return accessor, values.reshape(-1, width)

    primitive = document["meshes"][0]["primitives"][0]
    positions_accessor, positions = read_accessor(primitive["attributes"]["POSITION"])
    np.testing.assert_allclose(positions_accessor["min"], vertices.min(axis=0), rtol=1e-6)  # required by glTF
    np.testing.assert_allclose(positions_accessor["max"], vertices.max(axis=0), rtol=1e-6)
    assert np.array_equal(positions, vertices)
    _, indices = read_accessor(primitive["indices"])
    assert np.array_equal(indices.reshape(-1, 3), faces)


@pytest.mark.parametrize("extension, check", [(".obj", check_obj), (".ply", check_ply), (".stl", check_stl), (".glb", check_glb)])
def test_export_writes_the_mesh(sphere_mesh, tmp_path, extension, check):
    path = tmp_path / f"sphere{extension}"
    sphere_mesh.save(path)
    data = path.read_bytes()
    assert len(data) > 0
    check(data, sphere_mesh.vertices, sphere_mesh.faces)
    sphere_mesh.save(str(path))  # overwriting, given a str
    assert path.read_bytes() == data
