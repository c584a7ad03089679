"""USD export through Pixar's usd-core (`pip install vdbclay[usd]`, imported as `pxr`), which is optional.

A stage holds, under one root prim, the clay's mesh (a UsdGeom.Mesh with vertex normals) and its
volume (a UsdVol.Volume whose `density` field is an OpenVDBAsset referencing a .vdb that
Clay.save wrote). The stage is Z-up like the engine unless asked otherwise, and its units are
metres: `scale` is metres per world unit (metersPerUnit is 1), the convention of Mesh.save for
glTF. The root prim carries the scale and the turn to a Y-up stage, so the mesh and the volume
stay in world units inside it and line up in Houdini Solaris, Omniverse and Blender.
"""

from __future__ import annotations

import os

import numpy as np

__all__ = ["save_stage"]

USD_EXTENSIONS = (".usd", ".usda", ".usdc")


def _pxr():
    try:
        from pxr import Gf, Sdf, Usd, UsdGeom, UsdVol, Vt
    except ImportError as error:
        raise ImportError("USD export needs usd-core, which is not installed: pip install usd-core "
                          "(or vdbclay[usd])") from error
    return Gf, Sdf, Usd, UsdGeom, UsdVol, Vt


def _check(path, up_axis, scale, name):
    path = os.fspath(path)
    if os.path.splitext(path)[1].lower() not in USD_EXTENSIONS:
        raise ValueError(f"cannot save a USD stage to '{path}': use .usd, .usda or .usdc")
    up = "z" if up_axis is None else str(up_axis).lower()
    if up not in ("z", "y"):
        raise ValueError(f'up_axis must be "z", "y" or None (Z, the engine\'s), got "{up_axis}"')
    if not (np.isfinite(scale) and scale > 0):
        raise ValueError(f"scale must be finite and > 0, got {scale}")
    if not name or not (name[0].isalpha() or name[0] == "_") or not all(c.isalnum() or c == "_" for c in name):
        raise ValueError(f"a USD prim name is letters, digits and _, not starting with a digit; got '{name}'")
    return path, up


def _define_mesh(stage, prim_path, mesh, UsdGeom, Vt):
    vertices, faces = mesh.vertices, mesh.faces
    geom = UsdGeom.Mesh.Define(stage, prim_path)
    geom.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(vertices))
    geom.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(len(faces), 3, dtype=np.int32)))
    geom.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(faces.reshape(-1)))
    geom.CreateNormalsAttr(Vt.Vec3fArray.FromNumpy(mesh.normals))
    geom.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
    # The faces are counter-clockwise seen from outside, USD's right-handed default; no
    # subdivision: renderers would otherwise smooth the marching-cubes surface as Catmull-Clark.
    geom.CreateOrientationAttr(UsdGeom.Tokens.rightHanded)
    geom.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    if len(vertices):
        geom.CreateExtentAttr(Vt.Vec3fArray.FromNumpy(np.stack([vertices.min(axis=0), vertices.max(axis=0)])))


def _define_volume(stage, prim_path, vdb, stage_path, grid, Sdf, UsdVol):
    vdb = os.fspath(vdb)
    if not os.path.isfile(vdb):
        raise OSError(f"cannot reference the volume '{vdb}': no such file (write it with Clay.save first)")
    # Relative to the stage when both share a drive, so that the two files move together.
    try:
        asset = os.path.relpath(os.path.abspath(vdb), os.path.dirname(os.path.abspath(stage_path)))
        asset = asset if asset.startswith("..") else "./" + asset
    except ValueError:
        asset = os.path.abspath(vdb)
    volume = UsdVol.Volume.Define(stage, prim_path)
    field = UsdVol.OpenVDBAsset.Define(stage, prim_path + "/" + grid)
    field.CreateFilePathAttr(Sdf.AssetPath(asset.replace(os.sep, "/")))
    field.CreateFieldNameAttr(grid)
    volume.CreateFieldRelationship(grid, field.GetPath())


def save_stage(path, *, mesh=None, vdb=None, name: str = "clay", up_axis: str | None = None, scale: float = 1.0,
               grid: str = "density") -> None:
    """Writes a USD stage (.usda text, .usdc or .usd binary) holding `mesh` (a vdbclay.Mesh) as
    /<name>/mesh and the .vdb file `vdb` (written by Clay.save) as the volume /<name>/volume,
    either or both, atomically.

    up_axis: "z" (default, the engine's) or "y" (the stage turns its content to Y-up);
    scale: metres per world unit (the stage's metersPerUnit is 1); grid: the .vdb grid to reference.
    """
    Gf, Sdf, Usd, UsdGeom, UsdVol, Vt = _pxr()
    path, up = _check(path, up_axis, scale, name)
    stage = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y if up == "y" else UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    root = UsdGeom.Xform.Define(stage, "/" + name)
    stage.SetDefaultPrim(root.GetPrim())
    if up == "y":
        root.AddRotateXOp().Set(-90.0)  # the engine's (x, y, z) becomes (x, z, -y)
    if scale != 1.0:
        root.AddScaleOp().Set(Gf.Vec3f(float(scale)))
    if mesh is not None:
        _define_mesh(stage, f"/{name}/mesh", mesh, UsdGeom, Vt)
    if vdb is not None:
        _define_volume(stage, f"/{name}/volume", vdb, path, grid, Sdf, UsdVol)

    directory, base = os.path.split(os.path.abspath(path))
    temporary = os.path.join(directory, f".{base}.{os.getpid()}.tmp{os.path.splitext(path)[1]}")
    try:
        if not stage.GetRootLayer().Export(temporary):
            raise OSError(f"cannot write the USD stage '{path}'")
        os.replace(temporary, path)
    finally:
        if os.path.exists(temporary):
            os.remove(temporary)


def save_mesh(mesh, path, up_axis, scale, name):
    """Mesh.save for .usd, .usda and .usdc."""
    save_stage(path, mesh=mesh, name=name, up_axis=up_axis, scale=scale)
