"""Short messages for arguments of the wrong type.

pybind11 answers a call whose arguments it cannot convert with a TypeError listing every signature
of the function and the whole call. The extension wraps each of its functions (python/src/
ArgumentErrors.cpp) and, on that error, asks `explain` which argument is wrong: the message then
names the function, the argument, what it accepts and what it got, as the engine's own errors do.
"""

from __future__ import annotations

import re

_SIGNATURES = re.compile(r"^\s*\d+\.\s*(?:[\w.]+)?\((.*)\)(?:\s*->.*)?$", re.MULTILINE)


def _split_top_level(text: str) -> list[str]:
    """Splits a parameter list at the commas that are not inside brackets or quotes."""
    parts, depth, quote, start = [], 0, "", 0
    for i, ch in enumerate(text):
        if quote:
            quote = "" if ch == quote else quote
        elif ch in "'\"":
            quote = ch
        elif ch in "([{":
            depth += 1
        elif ch in ")]}":
            depth -= 1
        elif ch == "," and depth == 0:
            parts.append(text[start:i].strip())
            start = i + 1
    if text[start:].strip():
        parts.append(text[start:].strip())
    return parts


def _parameters(signature: str) -> list[tuple[str, str, bool]]:
    """(name, annotation, has_default) of each parameter of a pybind11 signature."""
    out = []
    for part in _split_top_level(signature):
        if part.startswith("*"):
            continue
        head, _, default = part.partition(" = ")
        name, _, annotation = head.partition(":")
        out.append((name.strip(), annotation.strip(), bool(default)))
    return out


_REAL = {"float", "typing.SupportsFloat"}
_WHOLE = {"int", "typing.SupportsInt", "typing.SupportsIndex"}


def _kind(annotation: str) -> str:
    """What a pybind11 annotation asks for: "real", "whole", "bool", "str", "bytes", a class name,
    or "any"; "X | None" and typing.Optional[X] are X (None is handled by the caller)."""
    parts = {p.strip() for p in _split_top_level(annotation.replace("|", ","))} - {"None"}
    match = re.fullmatch(r"(?:typing\.)?Optional\[(.*)\]", annotation)
    if match:
        return _kind(match.group(1))
    if parts & _REAL:
        return "real"
    if parts and parts <= _WHOLE:
        return "whole"
    if len(parts) == 1:
        return next(iter(parts))
    return "any"


def _accepts_none(annotation: str) -> bool:
    return annotation.endswith("| None") or "Optional[" in annotation


def _allowed(annotation: str, value: object, classes: dict) -> str | None:
    """What `annotation` accepts, when `value` is not of it; None when it is (or may be)."""
    if value is None and _accepts_none(annotation):
        return None
    kind, cls = _kind(annotation), None
    if kind == "real":
        ok = not isinstance(value, (str, bytes)) and (hasattr(type(value), "__float__") or hasattr(type(value), "__index__"))
        allowed = None if ok else "a real number (a float or an int)"
    elif kind == "whole":
        allowed = None if hasattr(type(value), "__index__") else "a whole number (an int)"
    elif kind == "bool":
        allowed = None if isinstance(value, bool) or type(value).__name__ == "bool_" else "True or False"
    elif kind == "str":
        allowed = None if isinstance(value, (str, bytes)) else "a str"
    elif kind == "bytes":
        allowed = None if isinstance(value, bytes) else "bytes"
    else:
        cls = classes.get(kind)
        # object, arrays, paths, callables: converted and checked by the binding itself
        allowed = None if cls is None or isinstance(value, cls) else "a vdbclay." + cls.__name__
    if allowed is not None and _accepts_none(annotation):
        allowed += " or None"
    return allowed


def _short_repr(value: object) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _problems(params, args, kwargs, classes) -> list[str]:
    """What is wrong with the call for one signature: the wrong types first, then the rest."""
    wrong, other = [], []
    if len(args) > len(params):
        other.append(f"takes at most {len(params)} positional arguments, got {len(args)}")
    names = [p[0] for p in params]
    given = dict(zip(names, args))
    for key, value in kwargs.items():
        if key not in names:
            other.append(f"has no argument {key!r}; its arguments are {', '.join(n for n in names if n != 'self')}")
        elif key in given:
            other.append(f"got {key!r} twice (by position and by keyword)")
        else:
            given[key] = value
    for name, annotation, has_default in params:
        if name not in given:
            if not has_default and name != "self":
                other.append(f"needs the argument {name!r}")
            continue
        allowed = _allowed(annotation, given[name], classes)
        if allowed is not None:
            value = given[name]
            got = "None" if value is None else f"{type(value).__name__} {_short_repr(value)}"
            wrong.append(f"{name} must be {allowed}, got {got}")
    return wrong + other


def explain(function: str, message: str, args: tuple, kwargs: dict, classes: dict) -> str | None:
    """A short message for pybind11's `message` about the call function(*args, **kwargs), or None."""
    signatures = _SIGNATURES.findall(message.split("Invoked with:")[0])
    if not signatures:
        return None
    best = None
    for signature in signatures:
        params = _parameters(signature)
        if params and params[0][0] != "self" and len(args) > 0 and function.endswith("__init__"):
            args_here = args[1:]  # a constructor's signature leaves out self
        else:
            args_here = args
        problems = _problems(params, args_here, kwargs, classes)
        if problems and (best is None or len(problems) < len(best)):
            best = problems
    if not best:
        return None
    forms = "" if len(signatures) == 1 else f" (closest of its {len(signatures)} forms)"
    if function.endswith("="):  # a property's setter: its one argument is the value
        return function[:-1] + forms + ": " + "; ".join(re.sub(r"^arg\d+ must", "the value must", p) for p in best[:3])
    return f"{function}(){forms}: " + "; ".join(best[:3])
