"""The installed distribution: the Python package only, with its license, metadata and stubs."""

from importlib import metadata


def test_the_wheel_installs_only_the_python_package():
    files = [str(f) for f in metadata.files("vdbclay")]
    # The console script goes to the environment's bin/ (a path out of site-packages in RECORD).
    outside = [f for f in files if not (f.startswith("vdbclay/") or f.startswith("vdbclay-") or f.endswith("bin/vdbclay"))]
    assert outside == []  # no include/, lib/ or lib/cmake/ at the top of site-packages
    assert [f for f in files if f.endswith("bin/vdbclay")]
    assert [e.value for e in metadata.entry_points(group="console_scripts") if e.name == "vdbclay"] == ["vdbclay.cli:main"]
    assert {"vdbclay/_core.pyi", "vdbclay/py.typed", "vdbclay/__init__.py"} <= set(files)
    assert not any(f.endswith(".a") or f.endswith(".h") or f.endswith(".cmake") for f in files)


def test_the_metadata_names_the_license_and_the_extras():
    meta = metadata.metadata("vdbclay")
    assert meta["License-Expression"] == "GPL-3.0-or-later"
    assert any(f.name == "LICENSE" for f in metadata.files("vdbclay"))
    assert {"usd", "trimesh", "test", "sweep", "bench"} <= set(meta.get_all("Provides-Extra"))
    assert "Typing :: Typed" in meta.get_all("Classifier")
    assert meta["Author"]
