"""A float argument of the wrong type (a str, None, a list) gets a short TypeError naming the argument
and what it accepts, for every public function, method, constructor and property setter of the
module: the test reads each one's signatures from its docstring and calls it with a wrong value in
each float parameter in turn."""

import re

import numpy as np
import pytest

import vdbclay
from vdbclay import _core
from conftest import make_sphere_clay, snapshot, assert_unchanged

SIGNATURE = re.compile(r"^(?:\d+\.\s*)?(\w+)\((.*)\)(?:\s*->.*)?$", re.MULTILINE)


from vdbclay._argument_errors import _kind, _parameters as parameters


def instances():
    """One live object of each class, to call its methods on."""
    clay = make_sphere_clay(5.0)
    scene = vdbclay.Scene(make_sphere_clay(5.0))
    layer = scene.layers["surface_tension"]
    return {
        "Clay": clay, "Scene": scene, "Tool": vdbclay.Tool.sphere(2.0), "Mesh": clay.mesh(),
        "IncrementalMesher": vdbclay.IncrementalMesher(clay), "HeightfieldView": vdbclay.HeightfieldView(clay),
        "Camera": vdbclay.Camera((0, -30, 5), (0, 0, 0)), "RenderPolicy": vdbclay.RenderPolicy(),
        "LayerList": scene.layers, "Layer": layer, "LayerParams": layer.params, "LayerTraits": layer.traits,
    }


def placeholder(name, annotation, objects):
    """A value pybind11 accepts for the annotation (the call fails on the wrong float first); an
    object-typed argument named after a class (clay) gets an instance, its binding checks it."""
    kind = _kind(annotation)
    by_name = {cls.lower(): obj for cls, obj in objects.items()}
    if kind == "object" and name in by_name:
        return by_name[name]
    simple = {"real": 1.0, "whole": 1, "bool": True, "str": "x", "bytes": b"x"}
    if kind in simple:
        return simple[kind]
    return objects.get(kind.rsplit(".", 1)[-1], 0)


def pybind_doc(function) -> str:
    """The docstring pybind11 wrote, with its signature lines: vdbclay._signatures puts a forwarding
    function in front of each builtin, which keeps the builtin as __wrapped__."""
    return getattr(function, "__wrapped__", function).__doc__ or ""


def float_cases():
    """(label, call(value)) for each float parameter of each public callable of the module."""
    objects = instances()
    cases = []

    def add(label, function_name, doc, call):
        for name, text in SIGNATURE.findall(doc or ""):
            if name != function_name:
                continue
            params = [p for p in parameters(text) if p[0] != "self"]
            for target, annotation, _ in params:
                if _kind(annotation) != "real":
                    continue
                required = {n: placeholder(n, a, objects) for n, a, has_default in params if not has_default}

                def run(value, required=required, target=target):
                    return call(**{**required, target: value})
                cases.append((f"{label}({target})", target, run, "None" in annotation))

    for cls_name in sorted(objects):
        cls = getattr(_core, cls_name)
        for member, raw in sorted(vars(cls).items()):
            if member.startswith("_") and member != "__init__":
                continue
            if isinstance(raw, property):
                setter = SIGNATURE.findall(raw.fset.__doc__ or "") if raw.fset is not None else []
                if any(_kind(a) == "real" for _, text in setter for n, a, _ in parameters(text) if n != "self"):
                    obj = objects[cls_name]
                    cases.append((f"{cls_name}.{member}=", member,
                                  lambda value, obj=obj, member=member: setattr(obj, member, value), False))
                continue
            if member == "__init__":
                add(f"{cls_name}.__init__", "__init__", pybind_doc(raw), lambda cls=cls, **kw: cls(**kw))
            elif isinstance(raw, staticmethod):
                add(f"{cls_name}.{member}", member, pybind_doc(raw.__func__), getattr(cls, member))
            else:
                add(f"{cls_name}.{member}", member, pybind_doc(raw), getattr(objects[cls_name], member))
    for name in dir(_core):
        value = getattr(_core, name)
        if callable(value) and not isinstance(value, type) and not name.startswith("__"):
            add(name, name, pybind_doc(value), value)
    return cases


CASES = float_cases()


def test_every_class_with_float_arguments_is_covered():
    labels = {label.split(".")[0].split("(")[0] for label, _, _, _ in CASES}
    # The classes whose methods take floats, and the renderer's functions, are all reached (Scene
    # takes its floats as keywords of the layers' parameters, checked by name by the engine).
    assert {"Clay", "Tool", "Camera", "HeightfieldView", "RenderPolicy", "Mesh", "IncrementalMesher",
            "_render"} <= labels, labels
    assert len(CASES) >= 34, len(CASES)


WRONG = [("str", "2"), ("None", None), ("list", [1.0, 2.0])]


@pytest.mark.parametrize("label, argument, call, wrong", [
    (label, argument, call, wrong) for label, argument, call, optional in CASES for kind, wrong in WRONG
    if not (optional and wrong is None)  # None is allowed for an optional float
], ids=[f"{c[0]}-{kind}" for c in CASES for kind, _ in WRONG if not (c[3] and kind == "None")])
def test_a_wrong_type_for_a_float_names_the_argument(label, argument, call, wrong):
    with pytest.raises(TypeError) as raised:
        call(wrong)
    message = str(raised.value)
    assert "Invoked with" not in message and "argument types are supported" not in message, message
    name = "the value" if label.endswith("=") else argument
    assert f"{name} must be a real number (a float or an int)" in message, message
    assert ("got None" if wrong is None else f"got {type(wrong).__name__}") in message, message
    assert len(message) < 200, message


def test_the_messages_read_as_the_engine_s_own():
    clay = make_sphere_clay(4.0)
    before = snapshot(clay)
    with pytest.raises(TypeError) as raised:
        clay.add_sphere((0, 0, 0), "2")
    assert str(raised.value) == "Clay.add_sphere(): radius must be a real number (a float or an int), got str '2'"
    with pytest.raises(TypeError, match=r"^Clay.__init__\(\): voxel_size must be a real number \(a float or an int\), "
                                        r"got None$"):
        vdbclay.Clay(voxel_size=None)
    with pytest.raises(TypeError, match=r"^Clay.mesh\(\): iso must be a real number \(a float or an int\) or None, "
                                        r"got str 'high'$"):
        clay.mesh(iso="high")
    with pytest.raises(TypeError, match=r"^Clay.add_sphere\(\): has no argument 'radios'; its arguments are center, "
                                        r"radius, strength"):
        clay.add_sphere((0, 0, 0), radios=2.0)
    with pytest.raises(TypeError, match="dense_budget_bytes must be a whole number"):
        clay.dense_budget_bytes = "many"
    assert_unchanged(before, snapshot(clay))


def test_wrapped_functions_keep_their_names_docstrings_and_errors():
    assert vdbclay.Clay.add_sphere.__name__ == "add_sphere"
    assert pybind_doc(vdbclay.Clay.add_sphere).startswith("add_sphere(self: vdbclay._core.Clay, center")
    assert pybind_doc(vdbclay.Tool.sphere).startswith("sphere(")
    # What help() shows: the signature from the stub, then the binding's description.
    assert "radius > 0" in vdbclay.Clay.add_sphere.__doc__
    # The engine's own errors pass through unchanged.
    with pytest.raises(ValueError, match="radius must be a finite number > 0"):
        make_sphere_clay(4.0).add_sphere((0, 0, 0), -1.0)
    assert np.isclose(make_sphere_clay(4.0).mass(), make_sphere_clay(4.0).mass())
