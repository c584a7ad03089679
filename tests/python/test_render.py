"""Headless pictures from Python: a rendered sphere's silhouette matches its projection, pictures are
shaded, the PNG and GIF files decode, and bad cameras, sizes or paths raise and change nothing."""

import struct
import zlib

import numpy as np
import pytest
from conftest import assert_unchanged, cube_mesh, snapshot

import vdbclay


def read_png(path):
    """(width, height, colour type, rows as uint8 array) of an unfiltered PNG as the engine writes it."""
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    at, chunks = 8, {}
    while at < len(data):
        (length,) = struct.unpack(">I", data[at:at + 4])
        kind = data[at + 4:at + 8]
        body = data[at + 8:at + 8 + length]
        assert struct.unpack(">I", data[at + 8 + length:at + 12 + length])[0] == zlib.crc32(kind + body)
        chunks[kind] = chunks.get(kind, b"") + body
        at += 12 + length
    width, height, depth, colour = struct.unpack(">IIBB", chunks[b"IHDR"][:10])
    assert depth == 8 and b"IEND" in chunks
    channels = {2: 3, 6: 4}[colour]
    raw = np.frombuffer(zlib.decompress(chunks[b"IDAT"]), dtype=np.uint8).reshape(height, width * channels + 1)
    assert np.all(raw[:, 0] == 0)  # filter "none" on every row
    return width, height, colour, raw[:, 1:].reshape(height, width, channels)


def gif_structure(path):
    """(width, height, frame count, loops) from walking a GIF's blocks."""
    data = path.read_bytes()
    assert data[:6] == b"GIF89a"
    width, height, packed = struct.unpack("<HHB", data[6:11])
    at = 13 + (3 << ((packed & 7) + 1) if packed & 0x80 else 0)
    frames, loops = 0, False

    def skip_blocks(at):
        while data[at] != 0:
            at += data[at] + 1
        return at + 1

    while data[at] != 0x3B:
        if data[at] == 0x21:
            loops |= data[at + 1] == 0xFF and data[at + 3:at + 14] == b"NETSCAPE2.0"
            at = skip_blocks(at + 2)
        elif data[at] == 0x2C:
            frames += 1
            local = data[at + 9]
            at += 10 + (3 << ((local & 7) + 1) if local & 0x80 else 0)
            at = skip_blocks(at + 1)  # after the LZW minimum code size
        else:
            raise AssertionError(f"unknown GIF block {data[at]:#x} at {at}")
    return width, height, frames, loops


def test_sphere_silhouette_matches_its_projection(tmp_path):
    r, centre = 10.0, np.array([0.3, -0.2, 0.1])
    clay = vdbclay.Clay()
    clay.add_sphere(tuple(centre), r)
    camera = vdbclay.Camera(position=tuple(centre + [0, -60, 0]), target=tuple(centre), orthographic=True,
                            ortho_height=28.0)
    image = vdbclay.render(clay, tmp_path / "sphere.png", camera, width=112, height=112, alpha=True)
    assert image.shape == (112, 112, 4) and image.dtype == np.uint8
    y, x = np.mgrid[0:112, 0:112] + 0.5
    disc = (x - 56) ** 2 + (y - 56) ** 2 <= ((r - 0.15) / (28.0 / 112)) ** 2
    mask = image[..., 3] >= 128
    assert (mask & disc).sum() / (mask | disc).sum() > 0.97
    # Shaded: many tones inside, the background outside.
    assert len(np.unique(image[mask][:, 0])) > 50
    width, height, colour, pixels = read_png(tmp_path / "sphere.png")
    assert (width, height, colour) == (112, 112, 6)
    np.testing.assert_array_equal(pixels, image)


def test_default_camera_frames_a_clay_and_a_mesh_renders(tmp_path):
    clay = vdbclay.Clay()
    clay.add_sphere((0, 0, 0), 8.0)
    clay.add_capsule((6, 0, 2), (14, 3, 8), 2.5)
    image, depth = vdbclay.render(clay, width=96, height=72, alpha=True, return_depth=True)
    covered = image[..., 3] > 0
    assert covered.sum() > 96 * 72 / 12  # framed by the bounding sphere: room on every side
    assert not covered[0].any() and not covered[-1].any() and not covered[:, 0].any() and not covered[:, -1].any()
    assert np.all(np.isinf(depth[~covered])) and np.all(depth[image[..., 3] == 255] > 0)
    vertices, faces = cube_mesh((-1, -1, -1), 2.0)
    cube = vdbclay.render(vdbclay.Mesh(vertices, faces), tmp_path / "cube.png", width=64, height=64)
    assert cube.shape == (64, 64, 3)
    assert len(np.unique(cube.reshape(-1, 3), axis=0)) >= 4
    assert read_png(tmp_path / "cube.png")[2] == 2


def test_turntable_gif_has_its_frames_and_they_differ(tmp_path):
    clay = vdbclay.Clay()
    clay.add_sphere((0, 0, 0), 8.0)
    clay.add_capsule((6, 0, 2), (14, 3, 8), 2.5)
    frames = vdbclay.turntable(clay, tmp_path / "turn.gif", frames=8, width=64, height=48)
    assert frames.shape == (8, 48, 64, 3)
    for f in range(1, 8):
        assert (frames[f] != frames[0]).any(axis=-1).mean() > 0.02
    assert gif_structure(tmp_path / "turn.gif") == (64, 48, 8, True)


def test_heightfield_mesh_renders():
    clay = vdbclay.Clay()
    clay.add_sphere((0, 0, 0), 8.0)
    view = vdbclay.HeightfieldView(clay, axis="-y")
    view.update()
    image = vdbclay.render(view.mesh(), width=64, height=48, alpha=True)
    assert (image[..., 3] > 0).sum() > 300


def test_bad_input_raises_and_changes_nothing(tmp_path, sculpted_clay):
    before = snapshot(sculpted_clay)
    with pytest.raises(ValueError, match="finite"):
        vdbclay.Camera(position=(float("nan"), 0, 0))
    with pytest.raises(ValueError, match="differ"):
        vdbclay.Camera(position=(0, 0, 0), target=(0, 0, 0))
    with pytest.raises(ValueError, match="parallel"):
        vdbclay.Camera(position=(0, 0, 5), target=(0, 0, 0), up=(0, 0, 1))
    with pytest.raises(ValueError, match="field of view"):
        vdbclay.Camera(position=(0, -5, 0), fov=0.0)
    with pytest.raises(ValueError, match="picture size"):
        vdbclay.render(sculpted_clay, width=0)
    with pytest.raises(ValueError, match="supersample"):
        vdbclay.render(sculpted_clay, supersample=9)
    with pytest.raises(ValueError, match="frames"):
        vdbclay.turntable(sculpted_clay, frames=0)
    with pytest.raises(TypeError):
        vdbclay.render("not a clay")
    with pytest.raises(TypeError):
        vdbclay.render(sculpted_clay, camera="front")
    with pytest.raises(OSError):
        vdbclay.render(sculpted_clay, tmp_path / "missing" / "x.png", width=16, height=16)
    assert not (tmp_path / "missing").exists()
    assert_unchanged(before, snapshot(sculpted_clay))


def _roughness(image, depth):
    """The 99th percentile of the luminance's Laplacian inside the silhouette (3 pixels in)."""
    luminance = image.astype(np.float64).mean(axis=2)
    inside = np.isfinite(depth)
    for _ in range(3):
        inside &= np.roll(inside, 1, 0) & np.roll(inside, -1, 0) & np.roll(inside, 1, 1) & np.roll(inside, -1, 1)
    laplacian = (np.roll(luminance, 1, 0) + np.roll(luminance, -1, 0) + np.roll(luminance, 1, 1)
                 + np.roll(luminance, -1, 1) - 4 * luminance)
    return np.percentile(np.abs(laplacian[inside]), 99)


def test_clay_pictures_shade_smoothly_without_rings():
    # A sphere off the grid: its mesh's own normals change with the marching-cubes pattern (rings);
    # the clay is shaded with the normals of its density. Measured: 2.0 against 4.7.
    centre = (0.3, -0.2, 0.1)
    clay = vdbclay.Clay()
    clay.add_sphere(centre, 20.0)
    camera = vdbclay.Camera((60, -100, 50), target=centre, fov=30)
    smooth = _roughness(*vdbclay.render(clay, camera=camera, width=320, height=240, crease=0.0, return_depth=True))
    ringed = _roughness(*vdbclay.render(clay.mesh(), camera=camera, width=320, height=240, crease=0.0,
                                        return_depth=True))
    assert smooth <= 2.5 and smooth < 0.6 * ringed, (smooth, ringed)
