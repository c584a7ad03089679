"""vdbclay: virtual clay on a sparse OpenVDB grid (Dewaele & Cani 2003).

Clay holds a density in [0, 1]; Mesh is the iso-surface it extracts; Scene deforms a clay with
rigid Tools through the paper's three layers; IncrementalMesher keeps a clay's Mesh up to date,
re-meshing only what changed. Engine errors arrive as
ValueError (bad argument), OSError (unreadable or unwritable file) and MemoryError (beyond a budget).
"""

from importlib.metadata import version as _installed_version

from ._core import Clay, IncrementalMesher, LayerList, Mesh, Scene, Tool

__all__ = ["Clay", "IncrementalMesher", "LayerList", "Mesh", "Scene", "Tool", "__version__"]
__version__ = _installed_version("vdbclay")
