"""Real signatures: inspect.signature of every public callable, the stubs' types, mypy on the stubs."""

import ast
import importlib.util
import inspect
import pathlib
import subprocess
import sys
import textwrap
import typing

import numpy as np
import pytest

import vdbclay
from vdbclay import _core

ROOT = pathlib.Path(__file__).resolve().parents[2]
STUBS = pathlib.Path(_core.__file__).with_name("_core.pyi")
# What pybind11 3 calls a C++ double parameter: anything with __float__ or __index__.
REAL = "typing.SupportsFloat | typing.SupportsIndex"


def stub_types():
    """The build's table of the stubs' array types (python/stub_types.py of the source tree)."""
    spec = importlib.util.spec_from_file_location("stub_types", ROOT / "python" / "stub_types.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def public_callables():
    """(qualified name, callable) of the package's public functions and of its classes' public
    methods, static methods and constructors; properties are left out."""
    found = []
    for name in vdbclay.__all__:
        member = getattr(vdbclay, name)
        if inspect.isclass(member):
            for attr, raw in vars(member).items():
                if attr.startswith("_") and attr != "__init__" or isinstance(raw, property):
                    continue
                value = getattr(member, attr)
                if callable(value) and not inspect.isclass(value) and not isinstance(raw, type(_core.Clay.voxel_size)):
                    found.append((f"{name}.{attr}", value))
        elif callable(member):
            found.append((name, member))
    return found


def stub_defs():
    """Qualified name -> the stub's FunctionDef nodes (several for an overload)."""
    tree = ast.parse(STUBS.read_text(encoding="utf-8"))
    defs = {}
    for node in tree.body:
        if isinstance(node, ast.FunctionDef):
            defs.setdefault(node.name, []).append(node)
        elif isinstance(node, ast.ClassDef):
            for item in node.body:
                if isinstance(item, ast.FunctionDef):
                    defs.setdefault(f"{node.name}.{item.name}", []).append(item)
    return defs


def stub_parameter_names(node):
    args = node.args
    names = [a.arg for a in [*args.posonlyargs, *args.args]]
    names += ["*" + args.vararg.arg] if args.vararg else []
    names += [a.arg for a in args.kwonlyargs]
    names += ["**" + args.kwarg.arg] if args.kwarg else []
    return names


def signature_parameter_names(signature):
    prefix = {inspect.Parameter.VAR_POSITIONAL: "*", inspect.Parameter.VAR_KEYWORD: "**"}
    return [prefix.get(p.kind, "") + p.name for p in signature.parameters.values()]


def test_the_walk_finds_the_api():
    names = {name for name, _ in public_callables()}
    assert {"Clay.add_sphere", "Scene.step", "Tool.sphere", "render", "memory_budget", "Clay.__init__",
            "Mesh.from_trimesh", "Viewer.__init__"} <= names
    assert "Mesh.vertices" not in names and "Clay.voxel_size" not in names  # properties
    assert len(names) > 80


def test_every_public_callable_has_a_signature():
    failures = []
    for name, value in public_callables():
        try:
            inspect.signature(value)
        except (ValueError, TypeError) as error:
            failures.append(f"{name}: {error}")
    assert failures == []


def test_parameter_names_match_the_stubs():
    defs = stub_defs()
    compared = 0
    for name, value in public_callables():
        if getattr(value, "__module__", None) != "vdbclay._core":
            continue  # the package's Python functions: mypy reads their source
        assert name in defs, f"{name} has no stub"
        names = signature_parameter_names(inspect.signature(value))
        if len(defs[name]) == 1:
            assert names == stub_parameter_names(defs[name][0]), name
        compared += 1
    assert compared > 70


def pybind11_parameter_names(builtin):
    """The parameter names pybind11's own signature line gives (what C++ accepts by keyword)."""
    line = builtin.__doc__.splitlines()[0]
    inside = line[line.index("(") + 1:line.rindex(") ->")]
    tree = ast.parse(f"def f({inside}): pass", mode="exec")
    return stub_parameter_names(tree.body[0])


@pytest.mark.parametrize("function", [vdbclay.Clay.add_sphere, vdbclay.Scene.add_tool, vdbclay.Mesh.save,
                                      vdbclay.Camera.framing, vdbclay.Tool.capsule, vdbclay.set_memory_budget])
def test_the_signatures_name_what_the_bindings_accept(function):
    assert signature_parameter_names(inspect.signature(function)) == pybind11_parameter_names(function.__wrapped__)


def test_chosen_signatures_have_their_defaults_and_annotations():
    add_sphere = inspect.signature(vdbclay.Clay.add_sphere)
    assert list(add_sphere.parameters) == ["self", "center", "radius", "strength"]
    assert add_sphere.parameters["center"].annotation == "numpy.typing.ArrayLike"
    assert add_sphere.parameters["radius"].annotation == REAL
    assert add_sphere.parameters["strength"].default == 1.0
    assert add_sphere.return_annotation == "None"

    sphere = inspect.signature(vdbclay.Tool.sphere)
    assert list(sphere.parameters) == ["radius"] and sphere.return_annotation == "Tool"

    save = inspect.signature(vdbclay.Mesh.save)
    assert save.parameters["up_axis"].kind is inspect.Parameter.KEYWORD_ONLY
    assert save.parameters["up_axis"].default is None and save.parameters["name"].default == "clay"
    assert save.parameters["scale"].annotation == REAL
    assert save.parameters["path"].annotation == "os.PathLike | str | bytes"

    add_tool = inspect.signature(vdbclay.Scene.add_tool)
    assert add_tool.parameters["position"].annotation == "numpy.typing.ArrayLike | None"
    assert add_tool.parameters["static"].default is False

    framing = inspect.signature(vdbclay.Camera.framing)
    assert framing.parameters["direction"].default == (0.55, -1.0, 0.6)

    render = inspect.signature(vdbclay.render)
    assert render.parameters["width"].default == 640
    assert render.parameters["width"].kind is inspect.Parameter.KEYWORD_ONLY

    assert "numpy.typing.NDArray[numpy.float32]" in str(inspect.signature(vdbclay.Clay.sample).return_annotation)
    assert inspect.signature(vdbclay.Scene.step).return_annotation == "dict"


def test_every_annotation_names_real_types():
    # The stubs' text evaluated as mypy reads it: a misspelt type in stub_types.py fails here.
    import os
    namespace = {"numpy": np, "typing": typing, "os": os, "vdbclay": vdbclay, **vars(_core)}
    wrong = []
    for name, value in public_callables():
        signature = inspect.signature(value)
        annotations = [p.annotation for p in signature.parameters.values()] + [signature.return_annotation]
        for annotation in annotations:
            if isinstance(annotation, str):
                try:
                    # The package's Python functions name types as their own modules import them.
                    eval(annotation, {**namespace, **getattr(value, "__globals__", {})})
                except Exception as error:  # noqa: BLE001 - any failure is the finding
                    wrong.append(f"{name}: {annotation}: {error}")
    assert wrong == []


def test_help_shows_the_types():
    text = inspect.getdoc(vdbclay.Clay.add_sphere)
    shown = str(inspect.signature(vdbclay.Clay.add_sphere))
    assert shown == f"(self, center: numpy.typing.ArrayLike, radius: {REAL}, strength: {REAL} = 1.0) -> None"
    assert text.startswith("center: (3,) float")  # pybind11's signature line is gone: the signature shows it
    import pydoc
    assert "center: numpy.typing.ArrayLike" in pydoc.render_doc(vdbclay.Clay.add_sphere, renderer=pydoc.plaintext)


def test_calls_go_through_unchanged():
    clay = vdbclay.Clay(voxel_size=0.5)
    clay.add_sphere(center=np.zeros(3), radius=2.0, strength=1.0)
    assert clay.mass() > 0
    with pytest.raises(TypeError, match="add_sphere"):
        clay.add_sphere((0, 0, 0), "big")  # still pybind11's message, naming the function
    with pytest.raises(ValueError, match="center"):
        clay.add_sphere((0, 0), 1.0)  # the conversions' message, naming the argument


def test_no_array_parameter_is_left_untyped():
    table = stub_types()
    untyped = []
    for name, nodes in stub_defs().items():
        if name.split(".")[-1].startswith("_") and not name.endswith(".__init__"):
            continue
        for node in nodes:
            args = node.args
            annotated = [(a.arg, a.annotation) for a in [*args.posonlyargs, *args.args, *args.kwonlyargs,
                                                          args.vararg, args.kwarg] if a is not None]
            for key, annotation in annotated + [("return", node.returns)]:
                if annotation is not None and ast.unparse(annotation) in ("typing.Any", "object") \
                        and f"{name}.{key}" not in table.ANY:
                    untyped.append(f"{name}.{key}")
    assert untyped == []


def test_the_installed_stub_has_every_type_of_the_table():
    table = stub_types()
    text = STUBS.read_text(encoding="utf-8")
    _, found = table.retyped(text)
    assert found == set(table.TYPES)
    assert "checked(" not in text and "def __init__(*args, **kwargs)" not in text


def test_retyped_splices_only_the_named_annotations():
    table = stub_types()
    # A non-ASCII default before the annotation: ast's column offsets count bytes, not characters.
    source = "from __future__ import annotations\nimport typing\nclass Clay:\n" \
             "    def add_sphere(self, name: str = 'Æ', center: typing.Any = None, radius: float = 1.0) -> None: ...\n"
    text, found = table.retyped(source, {"Clay.add_sphere.center": "numpy.typing.ArrayLike | None"})
    assert found == {"Clay.add_sphere.center"}
    assert "def add_sphere(self, name: str = 'Æ', center: numpy.typing.ArrayLike | None = None, " \
           "radius: float = 1.0) -> None: ..." in text
    assert "import numpy.typing\n" in text


def test_signatures_read_from_stub_text():
    from vdbclay import _signatures
    found = _signatures.stub_signatures(
        "import typing\n"
        "def f(a: int, /, b: str = 'x', *rest: float, c: bool = True, d: typing.Any = numpy.float32, **more) -> int: ...\n"
        "class Clay:\n"
        "    @typing.overload\n    def g(self, x: int) -> int: ...\n"
        "    @typing.overload\n    def g(self, x: str) -> str: ...\n"
        "    @typing.overload\n    def h(self, x: int) -> None: ...\n"
        "    @typing.overload\n    def h(self, y: int, z: int) -> None: ...\n")
    assert str(_signatures.merged(found["f"])) == \
        "(a: int, /, b: str = 'x', *rest: float, c: bool = True, d: typing.Any = numpy.float32, **more) -> int"
    # Overloads: one signature when they take the same parameters, else the honest (*args, **kwargs).
    assert str(_signatures.merged(found["Clay.g"])) == "(self, x: int | str) -> int | str"
    assert str(_signatures.merged(found["Clay.h"])) == "(*args, **kwargs)"


def test_the_build_step_rewrites_the_stub_and_warns_of_a_stale_entry(tmp_path):
    stub = tmp_path / "_core.pyi"
    stub.write_text("from __future__ import annotations\nimport typing\nclass Clay:\n"
                    "    def sample(self, points: typing.Any) -> None: ...\n")
    result = subprocess.run([sys.executable, str(ROOT / "python" / "stub_types.py"), str(stub)],
                            capture_output=True, text=True)
    assert result.returncode == 0
    assert "def sample(self, points: numpy.typing.ArrayLike) -> None: ..." in stub.read_text()
    assert "warning: no such parameter in the stub: Camera.__init__.position" in result.stderr


def test_unguarded_gives_a_guarded_constructor_its_real_signature():
    table = stub_types()
    source = ('class Clay:\n    @staticmethod\n    def __init__(*args, **kwargs):\n        """\n'
              '        checked(self: object, *args, **kwargs) -> object\n        \n'
              '        __init__(self: vdbclay._core.Clay, voxel_size: float = 1.0) -> None\n        \n'
              '        An empty clay.\n        """\n    def mass(self) -> float: ...\n')
    assert table.unguarded(source) == ('class Clay:\n    def __init__(self, voxel_size: float = 1.0) -> None:\n'
                                       '        """\n        An empty clay.\n        """\n'
                                       '    def mass(self) -> float: ...\n')


def run_mypy(tmp_path, source):
    script = tmp_path / "example.py"
    script.write_text(textwrap.dedent(source))
    return subprocess.run([sys.executable, "-m", "mypy", "--strict", "--no-incremental",
                           "--cache-dir", str(tmp_path / "cache"), str(script)],
                          capture_output=True, text=True, cwd=tmp_path)


def test_mypy_accepts_a_script_using_the_stubs(tmp_path):
    result = run_mypy(tmp_path, """\
        import numpy as np
        import numpy.typing as npt
        import vdbclay

        clay = vdbclay.Clay(voxel_size=0.5)
        clay.add_sphere((0.0, 0.0, 0.0), 4.0)
        clay.add_box(np.zeros(3), [1.0, 2.0, 3.0], strength=0.5)
        densities: npt.NDArray[np.float32] = clay.sample(np.zeros((4, 3)))
        mesh: vdbclay.Mesh = clay.mesh()
        mesh.save("figure.glb", up_axis="y", scale=0.01)
        scene = vdbclay.Scene(clay)
        tool: int = scene.add_tool(vdbclay.Tool.sphere(2.0), position=(0.0, 0.0, 8.0))
        stats = scene.move_tool(tool, (0.0, 0.0, 6.0))
        bounds = clay.bounds()
        if bounds is not None:
            low, high = bounds
            print(high[2] - low[2])
        image: npt.NDArray[np.uint8] = vdbclay.render(clay, width=64, height=48)
        shaded, depth = vdbclay.render(mesh, width=64, height=48, return_depth=True)
        print(float(depth.min()), shaded.shape)
        budget: int = vdbclay.memory_budget()
        print(densities.shape, stats, image.shape, budget)
        """)
    assert result.returncode == 0, result.stdout + result.stderr


def test_mypy_flags_a_wrongly_typed_call(tmp_path):
    result = run_mypy(tmp_path, """\
        import vdbclay

        clay = vdbclay.Clay(voxel_size=0.5)
        clay.add_sphere((0.0, 0.0, 0.0), radius="big")
        clay.add_sphere_at((0.0, 0.0, 0.0), 1.0)
        vdbclay.Tool.sphere(2.0).radius
        vdbclay.render(clay).shape[0] + vdbclay.render(clay, return_depth=True).shape[0]
        """)
    assert result.returncode == 1
    assert 'example.py:4: error: Argument "radius" to "add_sphere" of "Clay" has incompatible type "str"' \
        in result.stdout
    assert 'example.py:5: error: "Clay" has no attribute "add_sphere_at"' in result.stdout
    assert 'example.py:6: error: "Tool" has no attribute "radius"' in result.stdout
    # render's overloads: the image alone, or (image, depth) with return_depth=True.
    assert result.stdout.count("example.py:7: error:") == 1
    assert 'example.py:7: error: "tuple[' in result.stdout

