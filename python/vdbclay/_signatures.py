"""Real signatures for the functions and methods of the C++ module: inspect.signature, help(), IDEs.

pybind11's functions are builtins that inspect cannot read: pybind11 writes its own signature line
into the docstring instead of a __text_signature__, a builtin refuses a __signature__ attribute,
and CPython's text-signature format has no annotations anyway (inspect drops them). So each public
function, method, static method and __init__ of vdbclay._core is replaced, in its module or class,
by a thin Python function that forwards every call to it unchanged and carries the signature of
the type stubs shipped beside the module (_core.pyi, generated at build time by pybind11-stubgen,
array parameters typed by python/stub_types.py): what inspect, help() and mypy see is one text.

The cost is one Python call in front of each call into C++ (about 0.3 us; test_signatures.py
measures it), one more frame in a traceback, and the stub's parsing at import (about 17 ms). Overloaded functions get the first
overload's signature when all overloads take the same parameters, else (*args, **kwargs) with
every overload in the docstring, as pybind11 writes it.
"""

from __future__ import annotations

import ast
import inspect
import pathlib
import re
import types
from typing import Any, Callable, Dict, Iterator, List, Optional, Tuple

_STUBS = pathlib.Path(__file__).with_name("_core.pyi")
# A signature line pybind11 writes at the top of a docstring: "add_sphere(self: ..., ...) -> None".
_PYBIND11_SIGNATURE = re.compile(r"^\w+\(.*\) -> .+$")
_Parameter = inspect.Parameter


class _Expression:
    """A default the stubs print as an expression literal_eval cannot read: shown as written."""

    def __init__(self, text: str):
        self.text = text

    def __repr__(self) -> str:
        return self.text


def _default(node: Optional[ast.expr]) -> Any:
    if node is None:
        return _Parameter.empty
    try:
        return ast.literal_eval(node)
    except ValueError:
        return _Expression(ast.unparse(node))


class Annotation(str):
    """An annotation as the stub writes it, "numpy.typing.ArrayLike": a string, as under `from
    __future__ import annotations` (the package's Python modules use it too), shown unquoted in
    help() and inspect.signature. Evaluating the real objects would show typing's expansions,
    such as numpy.typing.ArrayLike's union of eight types."""

    __slots__ = ()

    def __repr__(self) -> str:
        return str(self)


def _annotation(node: Optional[ast.expr]) -> Any:
    return _Parameter.empty if node is None else Annotation(ast.unparse(node))


def signature_of(node: ast.FunctionDef) -> inspect.Signature:
    """The inspect.Signature of a stub's def."""
    args = node.args
    positional = args.posonlyargs + args.args
    defaults: List[Optional[ast.expr]] = [None] * (len(positional) - len(args.defaults)) + list(args.defaults)
    parameters = []
    for index, (arg, default) in enumerate(zip(positional, defaults)):
        kind = _Parameter.POSITIONAL_ONLY if index < len(args.posonlyargs) else _Parameter.POSITIONAL_OR_KEYWORD
        parameters.append(_Parameter(arg.arg, kind, default=_default(default), annotation=_annotation(arg.annotation)))
    if args.vararg:
        parameters.append(_Parameter(args.vararg.arg, _Parameter.VAR_POSITIONAL,
                                     annotation=_annotation(args.vararg.annotation)))
    for arg, default in zip(args.kwonlyargs, args.kw_defaults):
        parameters.append(_Parameter(arg.arg, _Parameter.KEYWORD_ONLY, default=_default(default),
                                     annotation=_annotation(arg.annotation)))
    if args.kwarg:
        parameters.append(_Parameter(args.kwarg.arg, _Parameter.VAR_KEYWORD, annotation=_annotation(args.kwarg.annotation)))
    return inspect.Signature(parameters, return_annotation=_annotation(node.returns))


def _defs(body: List[ast.stmt]) -> Iterator[ast.FunctionDef]:
    return (node for node in body if isinstance(node, ast.FunctionDef))


def stub_signatures(source: str) -> Dict[str, List[inspect.Signature]]:
    """Signatures by qualified name ("render", "Clay.add_sphere"), one per overload, of a stub file."""
    tree = ast.parse(source)
    found: Dict[str, List[inspect.Signature]] = {}
    for node in tree.body:
        if isinstance(node, ast.FunctionDef):
            found.setdefault(node.name, []).append(signature_of(node))
        elif isinstance(node, ast.ClassDef):
            for method in _defs(node.body):
                found.setdefault(f"{node.name}.{method.name}", []).append(signature_of(method))
    return found


def _parameter_key(signature: inspect.Signature) -> List[Tuple[str, Any, Any]]:
    return [(p.name, p.kind, p.default is _Parameter.empty) for p in signature.parameters.values()]


def merged(signatures: List[inspect.Signature]) -> inspect.Signature:
    """One signature for inspect: the overloads' own when they take the same parameters (their
    annotations joined with |), else the honest (*args, **kwargs)."""
    if len(signatures) == 1:
        return signatures[0]
    if any(_parameter_key(s) != _parameter_key(signatures[0]) for s in signatures):
        return inspect.Signature([_Parameter("args", _Parameter.VAR_POSITIONAL),
                                  _Parameter("kwargs", _Parameter.VAR_KEYWORD)])

    def joined(annotations: List[Any]) -> Any:
        unique = list(dict.fromkeys(a for a in annotations if a is not _Parameter.empty))
        return Annotation(" | ".join(unique)) if unique else _Parameter.empty

    first = signatures[0]
    parameters = [p.replace(annotation=joined([s.parameters[name].annotation for s in signatures]))
                  for name, p in first.parameters.items()]
    return first.replace(parameters=parameters, return_annotation=joined([s.return_annotation for s in signatures]))


def _documentation(builtin: Callable, overloaded: bool) -> Optional[str]:
    """The builtin's docstring without pybind11's signature lines, which the signature now shows
    (two for a constructor that Constructed.h guards: the guard's, then the original's)."""
    doc = builtin.__doc__
    if doc is None or overloaded:
        return doc
    lines = doc.split("\n")
    while lines and (_PYBIND11_SIGNATURE.match(lines[0]) or not lines[0].strip()):
        lines.pop(0)
    return "\n".join(lines)


def forwarding(builtin: Callable, qualname: str, signatures: List[inspect.Signature]) -> Callable:
    """A Python function that calls `builtin` with its arguments as given, with a real signature."""

    def forward(*args, **kwargs):
        return builtin(*args, **kwargs)

    name = qualname.rpartition(".")[2]
    signature = merged(signatures)
    forward.__name__, forward.__qualname__ = name, qualname
    forward.__module__ = getattr(builtin, "__module__", None) or "vdbclay._core"
    forward.__doc__ = _documentation(builtin, len(signatures) > 1)
    forward.__signature__ = signature  # type: ignore[attr-defined]
    forward.__annotations__ = {p.name: p.annotation for p in signature.parameters.values()
                               if p.annotation is not _Parameter.empty}
    if signature.return_annotation is not inspect.Signature.empty:
        forward.__annotations__["return"] = signature.return_annotation
    forward.__wrapped__ = builtin  # type: ignore[attr-defined]
    return forward


def _is_public(name: str) -> bool:
    return not name.startswith("_") or name == "__init__"


def _sign_class(cls: type, signatures: Dict[str, List[inspect.Signature]]) -> int:
    count = 0
    for name, member in list(vars(cls).items()):
        key = f"{cls.__name__}.{name}"
        if not _is_public(name) or key not in signatures:
            continue
        if isinstance(member, staticmethod) and isinstance(member.__func__, types.BuiltinFunctionType):
            setattr(cls, name, staticmethod(forwarding(member.__func__, key, signatures[key])))
        elif isinstance(getattr(member, "__func__", None), types.BuiltinFunctionType):
            # An instance method: pybind11 keeps the builtin in an instancemethod.
            setattr(cls, name, forwarding(member.__func__, key, signatures[key]))
        else:
            continue
        count += 1
    return count


def sign_module(module: types.ModuleType, stubs: pathlib.Path = _STUBS) -> int:
    """Gives the public builtins of `module` and of its classes the signatures of `stubs`; returns
    how many it signed (0 when the stubs are absent: a build without pybind11-stubgen)."""
    if not stubs.is_file():
        return 0
    signatures = stub_signatures(stubs.read_text(encoding="utf-8"))
    count = 0
    for name, member in list(vars(module).items()):
        if isinstance(member, type) and member.__module__ == module.__name__:
            count += _sign_class(member, signatures)
        elif isinstance(member, types.BuiltinFunctionType) and _is_public(name) and name in signatures:
            setattr(module, name, forwarding(member, name, signatures[name]))
            count += 1
    return count

