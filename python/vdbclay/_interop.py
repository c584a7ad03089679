"""Conversions between vdbclay.Mesh and other libraries' meshes (trimesh), which are optional."""

from __future__ import annotations

import numpy as np


def _trimesh():
    try:
        import trimesh
    except ImportError as error:
        raise ImportError("this conversion needs trimesh, which is not installed: pip install trimesh") from error
    return trimesh


def to_trimesh(mesh):
    """A trimesh.Trimesh holding the mesh's vertices (float64), faces and vertex normals, unprocessed
    (no vertex merged or face dropped), so that indices stay those of the Mesh."""
    trimesh = _trimesh()
    return trimesh.Trimesh(vertices=mesh.vertices.astype(np.float64), faces=mesh.faces,
                           vertex_normals=mesh.normals, process=False)


def from_trimesh(mesh):
    """A vdbclay.Mesh of a trimesh.Trimesh's vertices and faces (or any object that has both)."""
    from ._core import Mesh

    if not (hasattr(mesh, "vertices") and hasattr(mesh, "faces")):
        raise TypeError(f"from_trimesh takes a trimesh.Trimesh, got {type(mesh).__name__}")
    return Mesh(np.asarray(mesh.vertices), np.asarray(mesh.faces))
