"""Headless pictures of the clay: a depth image along a grid axis, shaded, written as PNG.

No GPU, display or imaging library is needed: the image comes from the density itself (the
first cell above iso along each row, refined by linear interpolation, as the paper's fast
raycast of section 4.2 does) and PNG is written with zlib.

Shaded pictures from any camera come from vdbclay.render and the engine's HeightfieldView keeps
the section 4.2 depth up to date incrementally; this module stays as a NumPy reference of that
depth and a PNG writer for any array.
"""

from __future__ import annotations

import os
import struct
import tempfile
import zlib

import numpy as np

_AXES = {"x": 0, "y": 1, "z": 2}


def _parse_view(view: str) -> tuple[int, bool]:
    if len(view) != 2 or view[0] not in "+-" or view[1] not in _AXES:
        raise ValueError(f"view must be a sign and an axis such as '+z' or '-y', got {view!r}")
    return _AXES[view[1]], view[0] == "+"


def depth_image(clay, view: str = "+z", iso: float | None = None) -> np.ndarray:
    """Nearness of the surface to a camera on the `view` side ('+z': above, looking down -z).

    Returns a float32 array over the clay's index box on the two other axes (in x, y, z
    order), in world units growing towards the camera, NaN where a row holds no clay.
    """
    a, positive = _parse_view(view)
    iso = clay.iso if iso is None else float(iso)
    bounds = clay.bounds()
    if bounds is None:
        return np.full((1, 1), np.nan, dtype=np.float32)
    h = clay.voxel_size
    lo = np.floor(np.asarray(bounds[0]) / h).astype(int) - 1
    hi = np.ceil(np.asarray(bounds[1]) / h).astype(int) + 1
    dense = clay.to_dense(tuple(int(v) for v in lo), tuple(int(v) for v in hi))
    # The viewing axis last, ordered from the camera: index r of a row is the cell hi[a] - r
    # seen from +axis, lo[a] + r seen from -axis.
    rows = np.moveaxis(dense, a, -1)
    if positive:
        rows = rows[..., ::-1]
    inside = rows >= iso
    hit = inside.any(axis=-1)
    first = np.argmax(inside, axis=-1)
    # Linear interpolation between the first node above iso and the one before it.
    prev_idx = np.clip(first - 1, 0, rows.shape[-1] - 1)
    v1 = np.take_along_axis(rows, first[..., None], -1)[..., 0]
    v0 = np.take_along_axis(rows, prev_idx[..., None], -1)[..., 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        frac = np.where(first > 0, (iso - v0) / (v1 - v0), 0.0)
    crossing = first - 1 + np.clip(frac, 0.0, 1.0)
    nearness = (hi[a] - crossing) * h if positive else -(lo[a] + crossing) * h
    return np.where(hit, nearness, np.nan).astype(np.float32)


def shade(depth: np.ndarray, voxel_size: float = 1.0) -> np.ndarray:
    """A grey image (uint8, same shape) lit from the viewer's upper left; the background is white."""
    filled = np.where(np.isnan(depth), np.nanmin(depth) if np.isfinite(depth).any() else 0.0, depth)
    d0, d1 = np.gradient(filled.astype(np.float64), voxel_size)
    normal = np.stack([-d0, -d1, np.ones_like(d0)], axis=-1)
    normal /= np.linalg.norm(normal, axis=-1, keepdims=True)
    light = np.array([-0.4, -0.5, 0.77])
    light /= np.linalg.norm(light)
    lambert = np.clip(normal @ light, 0.0, 1.0)
    grey = 40.0 + 200.0 * lambert
    image = np.where(np.isnan(depth), 255.0, grey)
    return image.astype(np.uint8)


def write_png(path: str | os.PathLike, image: np.ndarray) -> None:
    """Writes a uint8 grey (H, W) or RGB (H, W, 3) image as PNG, atomically."""
    image = np.ascontiguousarray(image)
    if image.dtype != np.uint8 or image.ndim not in (2, 3) or (image.ndim == 3 and image.shape[2] != 3):
        raise ValueError(f"image must be uint8 of shape (H, W) or (H, W, 3), got {image.dtype} {image.shape}")
    height, width = image.shape[:2]
    colour_type = 0 if image.ndim == 2 else 2
    raw = b"".join(b"\x00" + image[row].tobytes() for row in range(height))

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    png = (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, colour_type, 0, 0, 0))
           + chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b""))
    path = os.fspath(path)
    directory = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix="." + os.path.basename(path) + ".", dir=directory)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(png)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def save_depth_picture(clay, path: str | os.PathLike, view: str = "+z", size: int = 384) -> np.ndarray:
    """Shaded depth picture of the clay seen from `view` ('+z', '-y', ...), written as PNG.

    The later of the two other axes points up in the picture; the earlier one points right
    (or left, where a right-handed camera sees it so). Each voxel becomes a square of pixels so
    that the longer side is about `size` pixels. Returns the depth image.
    """
    a, positive = _parse_view(view)
    depth = depth_image(clay, view)
    image = shade(depth, clay.voxel_size).T[::-1]  # picture rows go down: the up axis reversed
    if positive == (a == 1):
        image = image[:, ::-1]
    scale = max(1, size // max(image.shape))
    image = np.repeat(np.repeat(image, scale, axis=0), scale, axis=1)
    write_png(path, np.ascontiguousarray(image))
    return depth
