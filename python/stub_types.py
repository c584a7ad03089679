"""Types the C++ signatures cannot say, written into the generated stubs vdbclay/_core.pyi.

The bindings take arrays, points and paths as py::handle, so that Conversions.h checks their shape
and kind with messages naming the argument; pybind11 can only call such a parameter `object`, and
pybind11-stubgen writes typing.Any. TYPES says what each accepts (numpy.typing.ArrayLike, the shape
being in the docstring); ANY lists the parameters that take any object on purpose and why. Run by
the build after pybind11-stubgen (python stub_types.py <_core.pyi>), it rewrites the stub in place,
so the stub, help() and inspect.signature (vdbclay._signatures reads the stub) say the same;
tests/python/test_signatures.py fails on a public parameter typed Any that neither table names,
and on an entry of TYPES that names no parameter of the stub.
"""

from __future__ import annotations

import ast
import pathlib
import re
import sys

ARRAY = "numpy.typing.ArrayLike"
OPTIONAL_ARRAY = "numpy.typing.ArrayLike | None"
PATH = "os.PathLike | str | bytes"  # as pybind11 writes std::filesystem::path (Conversions.h's toPath)
WHOLE = "typing.SupportsIndex"  # Conversions.h's toIndex and toByteCount: any integer but a bool

WORLD_BOX = "tuple[tuple[float, float, float], tuple[float, float, float]] | None"
INDEX_BOX = "tuple[tuple[int, int, int], tuple[int, int, int]] | None"

# "Class.method.parameter" (or "function.parameter", or ".return" for the result; a property's
# getter and setter are methods of its name) -> its annotation in the stub.
TYPES = {
    **{f"Clay.{edit}.center": ARRAY for edit in ("add_sphere", "remove_sphere", "smooth_sphere")},
    **{f"{owner}.{corner}": ARRAY for owner in ("Clay.add_box", "Clay.remove_box", "Tool.box", "Scene.fix_box",
                                                 "Camera.framing") for corner in ("min_corner", "max_corner")},
    **{f"{owner}.{end}": ARRAY for owner in ("Clay.add_capsule", "Clay.remove_capsule", "Tool.capsule",
                                              "Tool.cylinder") for end in ("a", "b")},
    **{f"{owner}.{part}": ARRAY for owner in ("Clay.add_mesh", "Clay.remove_mesh", "Mesh.__init__",
                                               "Tool.from_mesh") for part in ("vertices", "faces")},
    "Clay.sample.points": ARRAY,
    "Clay.to_dense.min_index": ARRAY,
    "Clay.to_dense.max_index": ARRAY,
    "Clay.from_dense.array": ARRAY,
    "Clay.from_dense.origin_index": ARRAY,
    "Clay.__init__.origin": ARRAY,
    "Clay.origin.return": "tuple[float, float, float]",
    "Clay.save.path": PATH,
    "Clay.load.path": PATH,
    "Clay.bounds.return": WORLD_BOX,
    "Clay.dense_budget_bytes.arg1": WHOLE,
    "Clay.undo_budget_bytes.arg1": WHOLE,
    "Clay.sculpt_edge.arg1": "str",  # 'centred' or 'surface'
    "Mesh.from_trimesh.return": "Mesh",
    **{f"Scene.{call}.{pose}": OPTIONAL_ARRAY for call in ("add_tool", "move_tool") for pose in ("position", "rotation")},
    **{f"Scene.{call}.tool": WHOLE for call in ("remove_tool", "move_tool", "pose")},
    "Scene.pose.return": "tuple[tuple[float, float, float], numpy.typing.NDArray[numpy.float64]]",
    "Scene.move_tools.moves": f"typing.Iterable[tuple[{WHOLE}, {OPTIONAL_ARRAY}, {OPTIONAL_ARRAY}]]",
    "Scene.__init__.clay": "Clay",
    "Scene.clay.return": "Clay",
    "Scene.layers.return": "LayerList",
    "IncrementalMesher.__init__.clay": "Clay",
    "IncrementalMesher.clay.return": "Clay",
    "HeightfieldView.__init__.clay": "Clay",
    "HeightfieldView.clay.return": "Clay",
    "HeightfieldView.domain.return": INDEX_BOX,
    "Camera.__init__.position": ARRAY,
    "Camera.__init__.target": ARRAY,
    "Camera.__init__.up": ARRAY,
    "Camera.framing.direction": ARRAY,
    "set_memory_budget.bytes": WHOLE,
}

# Public parameters and results that are any object on purpose: "Class.method.parameter" -> why.
ANY = {
    "Mesh.from_trimesh.mesh": "a trimesh.Trimesh: trimesh is an optional extra the stub cannot import",
    "Mesh.to_trimesh.return": "a trimesh.Trimesh: trimesh is an optional extra the stub cannot import",
    "Scene.add_layer.layer": "any callable layer(clay, info), optionally with reports_every_change",
}


def _qualified_defs(tree: ast.Module):
    for node in tree.body:
        if isinstance(node, ast.FunctionDef):
            yield node.name, node
        elif isinstance(node, ast.ClassDef):
            for item in node.body:
                if isinstance(item, ast.FunctionDef):
                    yield f"{node.name}.{item.name}", item


def _arguments(node: ast.FunctionDef):
    args = node.args
    return [*args.posonlyargs, *args.args, *([args.vararg] if args.vararg else []), *args.kwonlyargs,
            *([args.kwarg] if args.kwarg else [])]


def retyped(source: str, types: dict[str, str] = TYPES) -> tuple[str, set[str]]:
    """The stub with the annotations of `types` in place of the generated ones (text spliced at
    the annotations' positions, so the rest stays as pybind11-stubgen wrote it), and the keys of
    `types` it found."""
    tree = ast.parse(source)
    # ast's column offsets count UTF-8 bytes: the splicing is done on the encoded text.
    encoded = source.encode("utf-8")
    offsets = _offsets(encoded.splitlines(keepends=True))
    edits, found = [], set()
    for qualname, node in _qualified_defs(tree):
        annotated = [(f"{qualname}.{arg.arg}", arg.annotation) for arg in _arguments(node)]
        for key, annotation in annotated + [(f"{qualname}.return", node.returns)]:
            if key in types and annotation is not None:
                start = offsets[annotation.lineno - 1] + annotation.col_offset
                end = offsets[annotation.end_lineno - 1] + annotation.end_col_offset
                edits.append((start, end, types[key]))
                found.add(key)
    for start, end, annotation in sorted(edits, reverse=True):
        encoded = encoded[:start] + annotation.encode("utf-8") + encoded[end:]
    text = encoded.decode("utf-8")
    missing = [m for m in ("numpy", "numpy.typing", "os", "typing") if f"\nimport {m}\n" not in text]
    header = "from __future__ import annotations\n"
    text = text.replace(header, header + "".join(f"import {m}\n" for m in missing), 1)
    return text, found


def _offsets(lines: list[bytes]) -> list[int]:
    offsets = [0]
    for line in lines:
        offsets.append(offsets[-1] + len(line))
    return offsets


def _guarded_signature(node: ast.FunctionDef) -> str | None:
    """The real signature line of a constructor that Constructed.h's refuseOnLiveObjects wraps in a
    `checked(self, *args, **kwargs)` function: the second line of its docstring (pybind11 keeps the
    original's docstring), or None for any other def."""
    doc = ast.get_docstring(node) or ""
    lines = [line for line in doc.splitlines() if line.strip()]
    if len(lines) < 2 or not lines[0].startswith("checked(") or not lines[1].startswith(node.name + "("):
        return None
    return lines[1]


def unguarded(source: str) -> str:
    """The stub with each guarded constructor's def (pybind11-stubgen writes `@staticmethod def
    __init__(*args, **kwargs)`) made its real one, and the two signature lines out of its docstring."""
    lines = source.splitlines(keepends=True)
    for _, node in sorted(_qualified_defs(ast.parse(source)), key=lambda item: -item[1].lineno):
        line = _guarded_signature(node)
        if line is None:
            continue
        real = re.sub(r"^(\w+)\(self: [\w.]+", r"\1(self", line)  # self: vdbclay._core.Clay
        indent = lines[node.lineno - 1][:lines[node.lineno - 1].index("def ")]
        first = node.decorator_list[0].lineno if node.decorator_list else node.lineno
        body, dropped = [], False
        for text in lines[node.lineno:node.end_lineno]:
            # A signature line goes with the blank line pybind11 puts after it.
            dropped = text.strip().startswith(("checked(", node.name + "(")) or (dropped and not text.strip())
            if not dropped:
                body.append(text)
        lines[first - 1:node.end_lineno] = [f"{indent}def {real}:\n", *body]
    return "".join(lines)


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        print("usage: python stub_types.py <path of _core.pyi>", file=sys.stderr)
        return 2
    path = pathlib.Path(argv[1])
    text, found = retyped(unguarded(path.read_text(encoding="utf-8")))
    path.write_text(text, encoding="utf-8")
    missing = sorted(set(TYPES) - found)
    if missing:
        # A renamed binding or parameter, whose type falls back to Any. A warning, not a failed
        # build: test_signatures.py fails on it.
        print("stub_types.py: warning: no such parameter in the stub: " + ", ".join(missing), file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
