"""vdbclay with the Python tools around it: trimesh, USD (pxr), notebooks (_repr_png_), the
colour keyword of matplotlib and Open3D, and the shipped type stubs."""

import ast
import pathlib
import zlib

import numpy as np
import pytest

import vdbclay
from conftest import make_sphere_clay


@pytest.fixture(scope="module")
def clay():
    return make_sphere_clay(10.0)


@pytest.fixture(scope="module")
def mesh(clay):
    return clay.mesh()


# --- trimesh -------------------------------------------------------------------------------------

def test_to_trimesh_and_back_keeps_the_mesh(mesh):
    trimesh = pytest.importorskip("trimesh", reason="trimesh is not installed (pip install trimesh)")
    converted = mesh.to_trimesh()
    assert isinstance(converted, trimesh.Trimesh)
    assert np.array_equal(converted.vertices, mesh.vertices.astype(np.float64))
    assert np.array_equal(converted.faces, mesh.faces)
    assert converted.is_watertight and converted.is_winding_consistent
    assert converted.volume == pytest.approx(mesh.volume(), rel=1e-9)
    assert converted.area == pytest.approx(mesh.area(), rel=1e-9)
    np.testing.assert_allclose(converted.vertex_normals, mesh.normals, atol=1e-6)

    back = vdbclay.Mesh.from_trimesh(converted)
    assert np.array_equal(back.vertices, mesh.vertices) and np.array_equal(back.faces, mesh.faces)
    box = vdbclay.Mesh.from_trimesh(trimesh.creation.box(extents=(2.0, 3.0, 4.0)))
    assert box.is_closed() and box.volume() == pytest.approx(24.0)


def test_from_trimesh_refuses_what_is_not_a_mesh():
    with pytest.raises(TypeError, match="from_trimesh takes a trimesh.Trimesh"):
        vdbclay.Mesh.from_trimesh(42)


def test_arrays_go_into_libraries_that_need_writable_arrays(mesh):
    faces = mesh.faces
    faces += 0  # in place: refused on a read-only view (Open3D's Vector3iVector refuses those too)
    assert np.array_equal(faces, mesh.faces)


# --- USD -----------------------------------------------------------------------------------------

def usd_points(stage, path):
    from pxr import UsdGeom

    prim = UsdGeom.Mesh(stage.GetPrimAtPath(path))
    return np.array(prim.GetPointsAttr().Get(), dtype=np.float64), prim


@pytest.mark.parametrize("extension", [".usda", ".usdc", ".usd"])
def test_mesh_saves_as_usd_and_reads_back(mesh, tmp_path, extension):
    pytest.importorskip("pxr", reason="usd-core is not installed (pip install vdbclay[usd])")
    from pxr import Usd, UsdGeom

    path = tmp_path / f"sphere{extension}"
    mesh.save(path, name="sphere")
    stage = Usd.Stage.Open(str(path))
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z
    assert UsdGeom.GetStageMetersPerUnit(stage) == 1.0
    assert stage.GetDefaultPrim().GetPath() == "/sphere"
    points, prim = usd_points(stage, "/sphere/mesh")
    assert np.array_equal(points, mesh.vertices.astype(np.float64))
    assert np.array_equal(np.array(prim.GetFaceVertexIndicesAttr().Get()).reshape(-1, 3), mesh.faces)
    assert set(prim.GetFaceVertexCountsAttr().Get()) == {3}
    np.testing.assert_allclose(np.array(prim.GetNormalsAttr().Get()), mesh.normals, atol=1e-7)
    assert prim.GetSubdivisionSchemeAttr().Get() == UsdGeom.Tokens.none
    # The world bound that USD computes is the mesh's box.
    box = UsdGeom.Imageable(prim).ComputeWorldBound(Usd.TimeCode.Default(), UsdGeom.Tokens.default_).ComputeAlignedRange()
    np.testing.assert_allclose([list(box.GetMin()), list(box.GetMax())],
                               [mesh.vertices.min(axis=0), mesh.vertices.max(axis=0)], rtol=1e-6)


def test_usd_stage_with_mesh_and_volume_turned_and_scaled(clay, mesh, tmp_path):
    pytest.importorskip("pxr", reason="usd-core is not installed (pip install vdbclay[usd])")
    from pxr import Usd, UsdGeom, UsdVol

    clay.save(tmp_path / "sphere.vdb")
    path = tmp_path / "scene.usda"
    vdbclay.usd.save_stage(path, mesh=mesh, vdb=tmp_path / "sphere.vdb", up_axis="y", scale=0.01)
    stage = Usd.Stage.Open(str(path))
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.y
    volume = UsdVol.Volume(stage.GetPrimAtPath("/clay/volume"))
    field_path = volume.GetFieldPath("density")
    field = UsdVol.OpenVDBAsset(stage.GetPrimAtPath(field_path))
    assert field.GetFieldNameAttr().Get() == "density"
    asset = field.GetFilePathAttr().Get()
    assert asset.path == "./sphere.vdb"
    assert pathlib.Path(asset.resolvedPath).samefile(tmp_path / "sphere.vdb")
    # The root turns the engine's (x, y, z) into (x, z, -y) and scales to metres.
    points, prim = usd_points(stage, "/clay/mesh")
    to_world = np.array(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(Usd.TimeCode.Default()))
    world = np.c_[points, np.ones(len(points))] @ to_world
    v = mesh.vertices.astype(np.float64) * 0.01
    np.testing.assert_allclose(world[:, :3], np.stack([v[:, 0], v[:, 2], -v[:, 1]], axis=1), atol=1e-6)


def test_usd_refuses_bad_names_and_missing_volumes(mesh, tmp_path):
    pytest.importorskip("pxr", reason="usd-core is not installed (pip install vdbclay[usd])")
    with pytest.raises(ValueError, match="USD prim name"):
        mesh.save(tmp_path / "a.usda", name="1 bad")
    with pytest.raises(OSError, match="no such file"):
        vdbclay.usd.save_stage(tmp_path / "b.usda", vdb=tmp_path / "missing.vdb")
    assert list(tmp_path.iterdir()) == []


# --- Notebooks and keywords ----------------------------------------------------------------------

def png_size_and_pixels(data):
    """(width, height, RGB rows) of an 8-bit RGB, non-interlaced PNG."""
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    at, idat, header = 8, b"", None
    while at < len(data):
        length = int.from_bytes(data[at:at + 4], "big")
        kind, body = data[at + 4:at + 8], data[at + 8:at + 8 + length]
        if kind == b"IHDR":
            header = body
        elif kind == b"IDAT":
            idat += body
        at += 12 + length
    width, height = int.from_bytes(header[:4], "big"), int.from_bytes(header[4:8], "big")
    assert header[8:10] == bytes([8, 2])
    raw = np.frombuffer(zlib.decompress(idat), dtype=np.uint8).reshape(height, 1 + 3 * width)
    assert np.all(raw[:, 0] == 0)  # filter none, as the engine writes
    return width, height, raw[:, 1:].reshape(height, width, 3)


@pytest.mark.parametrize("subject", ["clay", "mesh"])
def test_repr_png_shows_the_subject(subject, request):
    obj = request.getfixturevalue(subject)
    width, height, pixels = png_size_and_pixels(obj._repr_png_())
    assert (width, height) == (480, 360)
    # The same picture as render() at that size: the clay in the middle, background at the corners.
    assert np.array_equal(pixels, vdbclay.render(obj, width=480, height=360))
    assert not np.array_equal(pixels[180, 240], pixels[0, 0])


def test_color_keyword_and_its_alias_colour(mesh):
    red = vdbclay.render(mesh, width=64, height=48, color=(1.0, 0.0, 0.0))
    assert np.array_equal(red, vdbclay.render(mesh, width=64, height=48, colour=(1.0, 0.0, 0.0)))
    centre = red[24, 32].astype(int)
    assert centre[0] > 0 and centre[1] == centre[2] and centre[0] > centre[1] + 50
    with pytest.raises(TypeError, match="not both"):
        vdbclay.render(mesh, color=(1, 0, 0), colour=(1, 0, 0))


# --- Type stubs ----------------------------------------------------------------------------------

def stub_tree():
    stub = pathlib.Path(vdbclay._core.__file__).with_name("_core.pyi")
    assert stub.is_file(), f"no type stubs beside the module: {stub}"
    assert stub.with_name("py.typed").is_file()
    return ast.parse(stub.read_text())


def public_names(obj):
    return {name for name in vars(obj) if not name.startswith("__")} - {"_pybind11_conduit_v1_"}


def test_stubs_name_every_class_function_and_method_of_the_module():
    tree = stub_tree()
    classes = {node.name: node for node in tree.body if isinstance(node, ast.ClassDef)}
    functions = {node.name for node in tree.body if isinstance(node, ast.FunctionDef)}
    module = vdbclay._core
    module_classes = {name for name, value in vars(module).items() if isinstance(value, type)}
    module_functions = {name for name, value in vars(module).items()
                        if callable(value) and not isinstance(value, type) and not name.startswith("__")}
    assert set(classes) == module_classes
    assert functions == module_functions
    for name, node in classes.items():
        # Methods and properties are functions in a stub, constants and enum values annotations.
        stubbed = {item.name for item in node.body if isinstance(item, ast.FunctionDef)}
        stubbed |= {item.target.id for item in node.body if isinstance(item, ast.AnnAssign)}
        expected = {n for n in public_names(getattr(module, name)) if not n.startswith("_") or n == "_repr_png_"}
        assert expected and expected <= stubbed, (name, expected - stubbed)


def test_stubs_give_the_save_keywords():
    tree = stub_tree()
    mesh = next(node for node in tree.body if isinstance(node, ast.ClassDef) and node.name == "Mesh")
    save = next(item for item in mesh.body if isinstance(item, ast.FunctionDef) and item.name == "save")
    assert [a.arg for a in save.args.kwonlyargs] == ["up_axis", "scale", "name"]
