"""The checks of a scene file that its schema cannot make alone: the layers' parameters against the
engine's own (names and ranges, so that the file and Scene() never disagree), the tools each action
names, and the input files. Each failure is a SceneFileError with the dotted key and the line."""

from __future__ import annotations

import functools
from typing import Callable

from .scenefile import SceneFileError, SceneSpec


@functools.lru_cache(maxsize=1)
def scene_parameter_names() -> tuple[str, ...]:
    """The parameters Scene() takes as keywords: those of the default pipeline's layers."""
    from ._core import Clay, Scene
    scene = Scene(Clay())
    names: list[str] = []
    for layer in scene.layers.names():
        for name in scene.layers[layer].params.keys():
            if name not in names:
                names.append(name)
    return tuple(names)


def _check_settings(settings: dict, path: tuple, line_of, source: str):
    """Each setting alone through a throwaway Scene: the engine's message says what is allowed."""
    from ._core import Clay, Scene
    for name, value in settings.items():
        key = ".".join(str(p) for p in path + (name,))
        if name not in scene_parameter_names():
            raise SceneFileError(f"unknown key {name!r}; allowed: the scene's tools, fixed_boxes, undoable, "
                                 f"count_components and the layers' parameters {', '.join(scene_parameter_names())}",
                                 source=source, key=key, line=line_of(path + (name,)))
        try:
            Scene(Clay(), **{name: value})
        except (TypeError, ValueError) as error:
            raise SceneFileError(str(error), source=source, key=key, line=line_of(path + (name,))) from None


def _check_tools(spec: SceneSpec, line_of, source: str):
    """Tool names are unique among the tools present, and every action names a tool present then."""
    present: set[str] = set()
    for i, tool in enumerate(spec.scene.tools):
        if tool.name in present:
            raise SceneFileError(f"a second tool named {tool.name!r}", source=source, key=f"scene.tools.{i}.name",
                                 line=line_of(("scene", "tools", i, "name")))
        present.add(tool.name)
    for i, action in enumerate(spec.actions):
        path = ("actions", i, action.kind)
        if action.kind == "add_tool":
            if action.name in present:
                raise SceneFileError(f"a tool named {action.name!r} is already there", source=source,
                                     key=f"actions.{i}.add_tool.name", line=line_of(path + ("name",)))
            present.add(action.name)
        elif action.kind in ("move", "remove_tool"):
            if action.tool not in present:
                raise SceneFileError(f"no tool named {action.tool!r} at this action; the tools then: "
                                     f"{', '.join(sorted(present)) or 'none'}", source=source,
                                     key=f"actions.{i}.{action.kind}.tool", line=line_of(path + ("tool",)))
            if action.kind == "remove_tool":
                present.discard(action.tool)
        elif action.kind == "configure":
            _check_settings(dict(action.model_extra or {}), path, line_of, source)


def _input_files(spec: SceneSpec):
    """(dotted path, file) of every file the run reads."""
    if spec.clay.vdb is not None:
        yield ("clay", "vdb"), spec.clay.vdb
    for i, shape in enumerate(spec.clay.shapes):
        if shape.kind in ("add_mesh", "remove_mesh"):
            yield ("clay", "shapes", i, shape.kind, "path"), shape.path
    tools = [(("scene", "tools", i), t) for i, t in enumerate(spec.scene.tools)]
    tools += [(("actions", i, "add_tool"), a) for i, a in enumerate(spec.actions) if a.kind == "add_tool"]
    for path, tool in tools:
        for shape in ("mesh", "clay"):
            if getattr(tool, shape) is not None:
                yield path + (shape, "path"), getattr(tool, shape).path
    for i, action in enumerate(spec.actions):
        if action.kind in ("add_mesh", "remove_mesh"):
            yield ("actions", i, action.kind, "path"), action.path


def _check_files(spec: SceneSpec, line_of, source: str):
    for path, name in _input_files(spec):
        file = spec.resolve(name)
        key = ".".join(str(p) for p in path)
        if not file.is_file():
            raise SceneFileError(f"no file {name!r} (looked for {file})", source=source, key=key, line=line_of(path))
        expected = (".vdb",) if path[-2] in ("vdb", "clay") or path[-1] == "vdb" else None
        if expected and file.suffix.lower() not in expected:
            raise SceneFileError(f"{name!r} must be a .vdb", source=source, key=key, line=line_of(path))


def check_semantics(spec: SceneSpec, line_of: Callable[[tuple], int | None], source: str):
    _check_settings(spec.scene.settings(), ("scene",), line_of, source)
    _check_tools(spec, line_of, source)
    _check_files(spec, line_of, source)
