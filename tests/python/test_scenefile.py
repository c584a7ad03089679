"""Scene files (vdbclay.scenefile): a bad file of each kind gets a SceneFileError naming the file, the
line and the key and what is allowed, and nothing is written; overrides by dotted keys; the example
scenes validate; a scene file's run equals the same calls through the Python API, bit for bit."""

from __future__ import annotations

import hashlib
import pathlib

import numpy as np
import pytest

import vdbclay
from vdbclay import scenefile
from vdbclay.scenefile import SceneFileError

EXAMPLES = sorted((pathlib.Path(__file__).parents[2] / "examples" / "scenes").glob("*.yaml"))

SMALL = """\
version: 1
name: small
clay:
  voxel_size: 0.5
  shapes:
    - add_box: {min_corner: [-6, -6, -2], max_corner: [6, 6, 2]}
    - remove_sphere: {center: [3, 3, 2], radius: 2, strength: 0.5}
scene:
  fluidity: 0.4
  fixed_boxes: [{min_corner: [-7, -7, -3], max_corner: [-4, 7, 3]}]
  tools:
    - {name: finger, sphere: {radius: 2.0}, position: [1, 0, 4.5]}
actions:
  - move: {tool: finger, by: [0, 0, -2], steps: 6}
  - undo: 2
  - move: {tool: finger, to: [2, 0, 2.0], steps: 3}
  - add_sphere: {center: [-2, -2, 2], radius: 1.5}
  - step: 2
outputs:
  vdb: small.vdb
  meshes: [small.glb]
"""


def density_hash(clay) -> str:
    lo, hi = clay.bounds()
    h = clay.voxel_size
    lo_i = tuple(int(np.floor(v / h)) - 1 for v in lo)
    hi_i = tuple(int(np.ceil(v / h)) + 1 for v in hi)
    return hashlib.sha256(np.ascontiguousarray(clay.to_dense(lo_i, hi_i)).tobytes()).hexdigest()


def write(tmp_path, text, name="scene.yaml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def error_of(source) -> SceneFileError:
    with pytest.raises(SceneFileError) as caught:
        scenefile.load(source)
    return caught.value


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.stem)
def test_each_example_scene_validates(path):
    spec = scenefile.load(path)
    assert spec.name == path.stem
    assert any(a.kind == "move" for a in spec.actions)


def test_there_is_a_scene_file_for_each_of_the_papers_results():
    assert {p.stem for p in EXAMPLES} >= {"bend", "hole_plate", "hole_block", "folds", "prints"}


BAD_FILES = [
    # (what is wrong, the file, the key, the line, a word of the message)
    ("unknown key", "clay:\n  voxel_sise: 1.0\n", "clay.voxel_sise", 2, "allowed: voxel_size, resolution"),
    ("wrong type", "clay:\n  voxel_size: 1.0\n  iso: dense\n", "clay.iso", 3, "valid number"),
    ("out of range", "clay:\n  shapes:\n    - add_sphere: {center: [0, 0, 0], radius: -2}\n",
     "clay.shapes.0.add_sphere.radius", 3, "greater than 0"),
    ("a layer parameter out of its range", "scene:\n  tools: []\n  fluidity: 1.5\n", "scene.fluidity", 3, "[0, 1]"),
    ("an unknown layer parameter", "scene:\n  fludity: 0.5\n", "scene.fludity", 2, "fluidity"),
    ("an unknown action", "actions:\n  - step: 1\n  - mvoe: {tool: a}\n", "actions.1", 3, "one of: move"),
    ("a tool that is not there", "scene:\n  tools: [{name: a, sphere: {radius: 1}}]\nactions:\n"
     "  - remove_tool: a\n  - move: {tool: a, by: [1, 0, 0]}\n", "actions.1.move.tool", 5, "no tool named 'a'"),
    ("a point of two numbers", "scene:\n  fixed_boxes:\n    - {min_corner: [0, 0], max_corner: [1, 1, 1]}\n",
     "scene.fixed_boxes.0.min_corner.2", 3, "3 numbers"),
    ("a missing mesh file", "clay:\n  shapes:\n    - add_mesh: {path: nowhere.obj}\n",
     "clay.shapes.0.add_mesh.path", 3, "no file"),
    ("an output of no known format", "outputs:\n  meshes: [a.glb, b.xyz]\n", "outputs.meshes.1", 2, ".obj"),
]


@pytest.mark.parametrize("case", BAD_FILES, ids=[c[0] for c in BAD_FILES])
def test_a_bad_file_names_the_file_line_key_and_what_is_allowed(tmp_path, case):
    _, text, key, line, word = case
    path = write(tmp_path, text)
    error = error_of(path)
    assert (error.key, error.line) == (key, line)
    assert str(error).startswith(f"{path}:{line}: {key}: ")
    assert word in str(error)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["scene.yaml"]  # nothing written


def test_bad_yaml_syntax_gives_its_line(tmp_path):
    path = write(tmp_path, "version: 1\nclay:\n  shapes: [\n    - add_box\nactions: []\n")
    error = error_of(path)
    assert error.line == 4 and "not valid YAML" in str(error)


def test_bad_json_syntax_gives_its_line_and_json_keys_their_lines(tmp_path):
    error = error_of(write(tmp_path, '{"clay": {"voxel_size": 1,\n  "iso": }}', "s.json"))
    assert error.line == 2 and "not valid JSON" in str(error)
    error = error_of(write(tmp_path, '{"clay": {"voxel_size": 1,\n  "iso": 2.5}}', "s.json"))
    assert (error.key, error.line) == ("clay.iso", 2)


def test_a_duplicate_key_is_refused_with_its_line(tmp_path):
    error = error_of(write(tmp_path, "clay:\n  iso: 0.5\n  iso: 0.6\n"))
    assert (error.key, error.line) == ("clay.iso", 3)


def test_a_mapping_validates_as_a_file_does():
    spec = scenefile.load({"clay": {"shapes": [{"add_sphere": {"center": [0, 0, 0], "radius": 3}}]}})
    assert spec.clay.shapes[0].radius == 3.0
    error = error_of({"clay": {"shapes": [{"add_sphere": {"center": [0, 0, 0], "radius": 0}}]}})
    assert error.key == "clay.shapes.0.add_sphere.radius" and error.line is None


def test_overrides_replace_dotted_keys_and_revalidate(tmp_path):
    spec = scenefile.load(write(tmp_path, SMALL))
    other = spec.with_overrides({"scene.fluidity": 0.2, "clay.resolution": 4, "actions.0.move.steps": 2,
                                 "scene.tension_threshold": 0.25})
    assert other.scene.settings() == {"fluidity": 0.2, "tension_threshold": 0.25}
    assert other.clay.size == 0.25 and other.clay.voxel_size is None  # resolution replaces voxel_size
    assert other.actions[0].steps == 2
    assert spec.scene.settings() == {"fluidity": 0.4} and spec.actions[0].steps == 6  # the original stays
    assert other.base_dir == spec.base_dir
    assert scenefile.load(spec.to_data()).to_data() == spec.to_data()


@pytest.mark.parametrize("key,allowed", [("scene.fluidty", "fluidity"), ("clay.size", "voxel_size"),
                                         ("actions.7.move.steps", "indices 0 to 4"), ("outputz.vdb", "outputs")])
def test_an_unknown_override_key_names_it_and_the_allowed_keys(tmp_path, key, allowed):
    spec = scenefile.load(write(tmp_path, SMALL))
    with pytest.raises(SceneFileError) as caught:
        spec.with_overrides({key: 1})
    assert caught.value.key == key and allowed in str(caught.value)


def test_an_override_out_of_range_is_refused():
    spec = scenefile.load({})
    with pytest.raises(SceneFileError, match=r"scene\.fluidity.*\[0, 1\]"):
        spec.with_overrides({"scene.fluidity": -0.1})


def by_the_python_api():
    """The SMALL scene's calls, written out through the Python API."""
    clay = vdbclay.Clay(voxel_size=0.5)
    clay.add_box((-6, -6, -2), (6, 6, 2))
    clay.remove_sphere((3, 3, 2), 2, strength=0.5)
    scene = vdbclay.Scene(clay, fluidity=0.4)
    scene.fix_box((-7, -7, -3), (-4, 7, 3))
    finger = scene.add_tool(vdbclay.Tool.sphere(2.0), position=(1, 0, 4.5))
    stats = []
    for i in range(1, 7):
        stats.append(scene.move_tool(finger, position=(1, 0, 4.5 - 2 * i / 6)))
    scene.undo()
    scene.undo()
    start = np.asarray(scene.pose(finger)[0])
    for i in range(1, 4):
        stats.append(scene.move_tool(finger, position=tuple(start + (np.array([2, 0, 2.0]) - start) * i / 3)))
    clay.add_sphere((-2, -2, 2), 1.5)
    stats += [scene.step(), scene.step()]
    return clay, stats


def test_a_run_equals_the_same_calls_through_the_python_api(tmp_path):
    result = scenefile.run(scenefile.load(write(tmp_path, SMALL)), out_dir=tmp_path / "out")
    clay, stats = by_the_python_api()
    assert density_hash(result.clay) == density_hash(clay)
    assert result.clay.mass() == pytest.approx(clay.mass(), rel=1e-12)
    assert len(result.steps) == len(stats) == 11
    assert [s["mass_after"] for s in result.steps] == [s["mass_after"] for s in stats]
    assert all(s["wall_ms"] > 0 for s in result.steps)
    assert [s["action"] for s in result.steps] == [0] * 6 + [2] * 3 + [4] * 2
    assert sorted(p.name for p in result.outputs) == ["small.glb", "small.vdb"]
    assert density_hash(vdbclay.Clay.load(str(tmp_path / "out" / "small.vdb"))) == density_hash(clay)


def test_lengths_in_voxels_are_scaled_by_the_voxel_size(tmp_path):
    in_voxels = scenefile.load({"clay": {"voxel_size": 0.5, "units": "voxels",
                                         "shapes": [{"add_sphere": {"center": [0, 0, 0], "radius": 8}}]}})
    in_world = scenefile.load({"clay": {"voxel_size": 0.5,
                                        "shapes": [{"add_sphere": {"center": [0, 0, 0], "radius": 4}}]}})
    a = scenefile.run(in_voxels, write_outputs=False).clay
    b = scenefile.run(in_world, write_outputs=False).clay
    assert density_hash(a) == density_hash(b)
    assert a.mass() == pytest.approx(4 / 3 * np.pi * 4**3, rel=0.02)  # a radius of 4 world units


def test_a_mesh_file_tool_and_a_vdb_clay_run(tmp_path):
    vertices, faces = (np.array([[0, 0, 0], [4, 0, 0], [0, 4, 0], [0, 0, 4]], float),
                       np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]))
    (tmp_path / "tet.obj").write_text("".join(f"v {x} {y} {z}\n" for x, y, z in vertices)
                                      + "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in faces))
    start = vdbclay.Clay()
    start.add_box((-8, -8, -3), (8, 8, 0))
    start.save(str(tmp_path / "start.vdb"))
    path = write(tmp_path, "clay: {vdb: start.vdb}\nscene:\n  tools: [{name: t, mesh: {path: tet.obj}, "
                           "position: [0, 0, 1]}]\nactions:\n  - move: {tool: t, by: [0, 0, -2], steps: 4}\n")
    result = scenefile.run(scenefile.load(path), write_outputs=False)
    assert result.steps and any(s["contact"] for s in result.steps)
    assert density_hash(result.clay) != density_hash(start)
    assert result.clay.mass() == pytest.approx(start.mass(), rel=1e-5)


def test_a_clay_origin_in_voxels_is_scaled_and_refused_beside_a_vdb(tmp_path):
    shapes = [{"add_sphere": {"center": [2, 0, 0], "radius": 6}}]
    in_voxels = scenefile.load({"clay": {"voxel_size": 0.5, "units": "voxels", "origin": [1, 0, 0.5],
                                         "shapes": shapes}})
    clay = scenefile.run(in_voxels, write_outputs=False).clay
    assert clay.origin == (0.5, 0.0, 0.25)
    # The sphere is sculpted at its world centre (1, 0, 0): the origin only places the cells.
    assert clay.mesh().vertices.mean(axis=0) == pytest.approx((1.0, 0.0, 0.0), abs=0.02)
    with pytest.raises(scenefile.SceneFileError, match="origin"):
        scenefile.load({"clay": {"vdb": "x.vdb", "origin": [0, 0, 0]}})
