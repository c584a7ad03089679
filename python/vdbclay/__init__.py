"""vdbclay: virtual clay on a sparse OpenVDB grid (Dewaele & Cani 2003).

Clay holds a density in [0, 1]; Mesh is the iso-surface it extracts; Scene deforms a clay with
rigid Tools through a pipeline of layers (by default the paper's three; scene.layers[name].params
reads and sets a layer's parameters by name, and layers may be written in Python or loaded from
shared libraries); IncrementalMesher keeps a clay's Mesh up to date,
re-meshing only what changed. HeightfieldView is the fast view of section 4.2 kept up to date
incrementally (4.3); render and turntable make shaded PNG and GIF pictures without a GPU;
RenderPolicy chooses between marching cubes and the heightfield. Engine errors arrive as
ValueError (bad argument), OSError (unreadable or unwritable file), MemoryError (beyond a budget:
set_memory_budget) and RuntimeError (a call the object's state does not allow, such as sculpting a
clay from a layer of the step deforming it).
Mesh.save writes OBJ, PLY, STL and GLB (and USD through the optional usd-core, see vdbclay.usd),
each upright in Blender; a world unit is whatever the clay was built in (see Mesh.save's scale).
"""

from . import _core, _signatures

# Before the names are taken from _core: its builtins become forwarding functions with signatures.
_signatures.sign_module(_core)

from . import usd  # noqa: E402
from ._core import (Camera, Clay, HeightfieldView, IncrementalMesher, Layer, LayerList, LayerParams,  # noqa: E402
                    LayerTraits, Mesh, RenderPolicy, Scene, Tool, builtin_layer_names, memory_budget,
                    set_memory_budget)
from .render import render, turntable
from .viewer import Viewer, view  # viser itself is imported when a viewer starts (the extra vdbclay[viewer])

__all__ = ["Camera", "Clay", "HeightfieldView", "IncrementalMesher", "Layer", "LayerList", "LayerParams",
           "LayerTraits", "Mesh", "RenderPolicy", "Scene", "Tool", "builtin_layer_names", "memory_budget",
           "render", "set_memory_budget", "turntable", "usd", "view", "Viewer", "__version__"]
# The engine's version (the project version in CMakeLists.txt, which is also the package's).
__version__ = _core.__version__
