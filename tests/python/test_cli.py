"""The vdbclay command line: each subcommand's result and its exit codes (0 done, 2 bad usage or a bad
input file with the message on stderr and nothing written, 1 a failure while running)."""

from __future__ import annotations

import json
import pathlib
import subprocess
import sys

import numpy as np
import pytest

import vdbclay
from vdbclay import cli

SCENE = """\
name: tiny
clay:
  shapes: [{add_sphere: {center: [0, 0, 0], radius: 6}}]
scene:
  tools: [{name: finger, sphere: {radius: 2}, position: [0, 0, 8]}]
actions:
  - move: {tool: finger, by: [0, 0, -3], steps: 4}
outputs:
  vdb: tiny.vdb
  meshes: [tiny.obj]
  pictures: [{path: tiny.png, width: 64, height: 48}]
"""


@pytest.fixture
def scene_file(tmp_path):
    path = tmp_path / "tiny.yaml"
    path.write_text(SCENE)
    return path


@pytest.fixture
def vdb_file(tmp_path):
    clay = vdbclay.Clay()
    clay.add_box((-4, -4, -4), (4, 4, 4))
    path = tmp_path / "box.vdb"
    clay.save(str(path))
    return path


def test_run_writes_the_outputs_and_exits_0(scene_file, tmp_path, capsys):
    out = tmp_path / "out"
    assert cli.main(["run", str(scene_file), "--out", str(out), "--quiet"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["tiny.obj", "tiny.png", "tiny.vdb"]
    clay = vdbclay.Clay.load(str(out / "tiny.vdb"))
    assert clay.mass() == pytest.approx(4 / 3 * np.pi * 6**3, rel=0.03)
    assert capsys.readouterr().err == ""  # --quiet: no progress, no info


def test_run_logs_a_summary_unless_quiet(scene_file, tmp_path, capsys):
    assert cli.main(["run", str(scene_file), "--out", str(tmp_path / "o")]) == 0
    assert "tiny: 4 steps" in capsys.readouterr().err


def test_set_overrides_a_key(scene_file, tmp_path):
    assert cli.main(["run", str(scene_file), "--out", str(tmp_path / "a"), "-q",
                     "--set", "actions.0.move.steps=1", "--set", "outputs.meshes=[]"]) == 0
    assert sorted(p.name for p in (tmp_path / "a").iterdir()) == ["tiny.png", "tiny.vdb"]


@pytest.mark.parametrize("text,word", [("clay: {voxel_sise: 1}\n", "clay.voxel_sise"),
                                       ("clay: [\n", "not valid YAML"),
                                       ("scene: {fluidity: 7}\n", "scene.fluidity")])
def test_a_bad_scene_file_exits_2_with_the_message_and_writes_nothing(tmp_path, capsys, text, word):
    path = tmp_path / "bad.yaml"
    path.write_text(text + "outputs: {vdb: x.vdb}\n")
    assert cli.main(["run", str(path), "--out", str(tmp_path / "out")]) == 2
    assert word in capsys.readouterr().err
    assert not (tmp_path / "out").exists()
    assert cli.main(["validate", str(path)]) == 2


def test_validate_says_what_the_file_holds(scene_file, capsys):
    assert cli.main(["validate", str(scene_file)]) == 0
    assert "valid: 1 shapes, 1 tools, 1 actions (4 steps)" in capsys.readouterr().out


def test_bad_usage_exits_2(capsys):
    assert cli.main(["frobnicate"]) == 2
    assert cli.main(["mesh", "only-one-argument.vdb"]) == 2
    assert cli.main(["run", "missing.yaml"]) == 2  # a missing scene file is a bad file
    assert "invalid choice" in capsys.readouterr().err


def test_a_missing_or_unreadable_vdb_exits_2(tmp_path, capsys):
    assert cli.main(["info", str(tmp_path / "none.vdb")]) == 2
    (tmp_path / "junk.vdb").write_bytes(b"not a vdb")
    assert cli.main(["mesh", str(tmp_path / "junk.vdb"), str(tmp_path / "out.glb")]) == 2
    assert "junk.vdb" in capsys.readouterr().err
    assert not (tmp_path / "out.glb").exists()


def test_a_failure_while_running_exits_1(scene_file, tmp_path, capsys):
    blocked = tmp_path / "a-file"
    blocked.write_text("")
    assert cli.main(["run", str(scene_file), "--out", str(blocked / "sub")]) == 1  # not a directory
    assert "failed" in capsys.readouterr().err


def test_mesh_render_and_info(vdb_file, tmp_path, capsys):
    assert cli.main(["mesh", str(vdb_file), str(tmp_path / "box.stl"), "-q"]) == 0
    mesh_bytes = (tmp_path / "box.stl").read_bytes()
    assert len(mesh_bytes) > 84
    assert cli.main(["render", str(vdb_file), str(tmp_path / "box.png"), "--width", "80", "--height", "60"]) == 0
    assert (tmp_path / "box.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    capsys.readouterr()
    assert cli.main(["info", str(vdb_file), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["voxel_size"] == 1.0 and info["mass"] == pytest.approx(vdbclay.Clay.load(str(vdb_file)).mass())


def test_a_subcommand_is_one_decorated_function(capsys):
    @cli.command("echo-test", "prints its word", cli.Arg("word"))
    def echo(args):
        print(args.word)
        return 0
    try:
        assert cli.main(["echo-test", "clay"]) == 0
        assert capsys.readouterr().out == "clay\n"
    finally:
        del cli.COMMANDS["echo-test"]


def test_the_console_script_and_python_m_run(vdb_file):
    script = pathlib.Path(sys.executable).with_name("vdbclay")
    for command in ([str(script)], [sys.executable, "-m", "vdbclay"]):
        done = subprocess.run(command + ["info", str(vdb_file)], capture_output=True, text=True, timeout=60)
        assert done.returncode == 0 and "voxel_size: 1.0" in done.stdout
        done = subprocess.run(command + ["info", "missing.vdb"], capture_output=True, text=True, timeout=60)
        assert done.returncode == 2 and "no file 'missing.vdb'" in done.stderr
