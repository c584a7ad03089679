"""Headless pictures of the clay: shaded PNG pictures from any camera and turntable GIFs.

The engine rasterises the clay's marching-cubes surface (or any Mesh) with a z-buffer, lit by
two lights fixed to the camera, ambient light and a crease term; PNG and GIF are written by the
engine too, atomically. No GPU, display or imaging library is involved.
"""

from __future__ import annotations

import os
from typing import Literal, overload

import numpy as np
import numpy.typing as npt

from . import _core
from ._core import Camera, Clay, Mesh

__all__ = ["Camera", "render", "turntable"]


def _path(path):
    return None if path is None else os.fspath(path)


@overload
def render(subject: Clay | Mesh, path: str | os.PathLike | None = None, camera: Camera | None = None, *,
           width: int = 640, height: int = 480, supersample: int = 2, crease: float = 0.5,
           color: npt.ArrayLike | None = None, background: npt.ArrayLike | None = None, alpha: bool = False,
           return_depth: Literal[False] = False, colour: npt.ArrayLike | None = None) -> npt.NDArray[np.uint8]: ...


@overload
def render(subject: Clay | Mesh, path: str | os.PathLike | None = None, camera: Camera | None = None, *,
           width: int = 640, height: int = 480, supersample: int = 2, crease: float = 0.5,
           color: npt.ArrayLike | None = None, background: npt.ArrayLike | None = None, alpha: bool = False,
           return_depth: Literal[True], colour: npt.ArrayLike | None = None
           ) -> tuple[npt.NDArray[np.uint8], npt.NDArray[np.float32]]: ...


def render(subject: Clay | Mesh, path: str | os.PathLike | None = None, camera: Camera | None = None, *,
           width: int = 640, height: int = 480, supersample: int = 2, crease: float = 0.5,
           color: npt.ArrayLike | None = None, background: npt.ArrayLike | None = None, alpha: bool = False,
           return_depth: bool = False, colour: npt.ArrayLike | None = None
           ) -> npt.NDArray[np.uint8] | tuple[npt.NDArray[np.uint8], npt.NDArray[np.float32]]:
    """A shaded picture of a Clay or a Mesh; written as PNG when `path` is given.

    camera: a vdbclay.Camera; None frames the subject from the front right, above (z up).
    supersample: samples per pixel side in [1, 4]; crease in [0, 1] darkens folds and prints;
    color (or its alias colour), background: RGB in [0, 1]. Returns a uint8 (height, width, 3) array, (height, width, 4)
    with the coverage as alpha when `alpha`; with return_depth, also a float32 (height, width)
    array of distances along the view axis (inf where no surface).
    """
    if color is not None and colour is not None:
        raise TypeError("render takes color or its alias colour, not both")
    image, depth = _core._render(subject, _path(path), camera, width, height, supersample, crease,
                                 colour if color is None else color, background, alpha)
    return (image, depth) if return_depth else image


def turntable(subject: Clay | Mesh, path: str | os.PathLike | None = None, frames: int = 36, camera: Camera | None = None, *,
              width: int = 320, height: int = 240, supersample: int = 2, delay: int = 8) -> np.ndarray:
    """`frames` pictures of a Clay or a Mesh, the camera turning a full circle about its up axis
    through its target; written as a looping GIF (`delay` centiseconds a frame) when `path` is
    given. Returns the frames, uint8 (frames, height, width, 3)."""
    return _core._turntable(subject, _path(path), frames, camera, width, height, supersample, delay)
