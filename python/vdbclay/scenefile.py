"""Scene files: a clay, its tools and supports, an ordered list of actions and the outputs, in YAML or JSON.

    version: 1
    name: bend                       # the outputs' default file names start with it
    clay:
      voxel_size: 1.0                # or resolution: voxels per world unit; or vdb: start.vdb
      units: world                   # lengths below in world units, or in voxels
      shapes:                        # Clay's sculpting calls, in order, with their keywords
        - add_box: {min_corner: [-0.5, -4.5, -4.5], max_corner: [47.5, 3.5, 3.5]}
    scene:
      fluidity: 0.5                  # any keyword of Scene(): the layers' parameters by name
      fixed_boxes: [{min_corner: [-1, -48, -48], max_corner: [7.2, 48, 48]}]
      tools:
        - {name: finger, sphere: {radius: 4.0}, position: [43.2, -9.5, 0]}
    actions:                         # in order, as OpenVDB's vdb_tool takes its actions
      - move: {tool: finger, by: [0, 12, 0], steps: 48}
      - undo: 2
    outputs:
      vdb: bend.vdb
      meshes: [bend.glb, {path: bend.obj, up_axis: z}]
      pictures: [{path: bend.png, direction: [0.25, -0.45, 1.0]}]

load() validates a file (or a mapping) into a SceneSpec; a bad file raises SceneFileError naming the
file, the line (YAML and JSON, through the parser's marks) and the dotted key, and what is allowed.
SceneSpec.with_overrides({"scene.fluidity": 0.2, "clay.resolution": 2}) gives a new validated spec;
run(spec) builds and runs it (vdbclay._scenerun) and returns a RunResult.
"""

from __future__ import annotations

import copy
import json
import os
import pathlib
import typing
from typing import Annotated, Any, Literal, Optional, Union

import yaml
from pydantic import AfterValidator, BaseModel, ConfigDict, Field, PrivateAttr, ValidationError, model_validator

__all__ = ["SceneFileError", "SceneSpec", "load", "run", "RunResult", "ACTION_KINDS", "SCULPT_KINDS"]

MESH_SUFFIXES = (".obj", ".ply", ".stl", ".glb", ".usda", ".usdc", ".usd")


class SceneFileError(ValueError):
    """A scene file (or mapping, or override) that does not validate: the message gives the file, the
    line where known, the dotted key and what is allowed. `key` and `line` hold the last two."""

    def __init__(self, message: str, *, source: str = "<mapping>", key: str = "", line: int | None = None):
        where = source if line is None else f"{source}:{line}"
        super().__init__(f"{where}: {key + ': ' if key else ''}{message}")
        self.source, self.key, self.line = source, key, line


# ---------------------------------------------------------------------------------------------------
# The schema. Field names are the Python API's keyword names (Clay.add_sphere(center, radius, strength),
# Tool.capsule(a, b, radius), Scene.fix_box(min_corner, max_corner), Mesh.save(path, up_axis, scale, name)).

Vec3 = tuple[float, float, float]
Positive = Annotated[float, Field(gt=0)]
Strength = Annotated[float, Field(gt=0, le=1)]
Count = Annotated[int, Field(ge=1)]
# A rotation as Scene.add_tool takes it: a unit quaternion (w, x, y, z) or a 3x3 matrix, rows first.
Rotation = Union[tuple[float, float, float, float], tuple[Vec3, Vec3, Vec3]]


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


def _ordered_box(model):
    if any(lo > hi for lo, hi in zip(model.min_corner, model.max_corner)):
        raise ValueError(f"min_corner {list(model.min_corner)} must be <= max_corner {list(model.max_corner)} "
                         "on every axis")
    return model


class SphereEdit(Strict):
    kind: Literal["add_sphere", "remove_sphere", "smooth_sphere"]
    center: Vec3
    radius: Positive
    strength: Optional[Strength] = None  # None: the call's default (1, or 0.5 for smooth_sphere)


class BoxEdit(Strict):
    kind: Literal["add_box", "remove_box"]
    min_corner: Vec3
    max_corner: Vec3
    strength: Optional[Strength] = None
    _check = model_validator(mode="after")(_ordered_box)


class CapsuleEdit(Strict):
    kind: Literal["add_capsule", "remove_capsule"]
    a: Vec3
    b: Vec3
    radius: Positive
    strength: Optional[Strength] = None


class MeshEdit(Strict):
    kind: Literal["add_mesh", "remove_mesh"]
    path: str = Field(description="a closed triangle mesh file (.obj read here; other formats through trimesh)")
    strength: Optional[Strength] = None


SculptEdit = Annotated[Union[SphereEdit, BoxEdit, CapsuleEdit, MeshEdit], Field(discriminator="kind")]
SCULPT_KINDS = ("add_sphere", "remove_sphere", "smooth_sphere", "add_box", "remove_box", "add_capsule",
                "remove_capsule", "add_mesh", "remove_mesh")


class ClaySpec(Strict):
    voxel_size: Optional[Positive] = None   # world units per voxel (1 when neither this nor resolution is given)
    resolution: Optional[Positive] = None   # voxels per world unit: the same as voxel_size = 1 / resolution
    iso: Annotated[float, Field(gt=0, lt=1)] = 0.6
    units: Literal["world", "voxels"] = "world"  # of every length in the file (positions, radii, moves)
    vdb: Optional[str] = None               # start from a .vdb written by Clay.save (its voxel size and iso)
    origin: Optional[Vec3] = None           # the world position of cell (0, 0, 0)'s centre (default 0, 0, 0)
    shapes: list[SculptEdit] = []

    @model_validator(mode="after")
    def _one_size(self):
        if self.voxel_size is not None and self.resolution is not None:
            raise ValueError("give voxel_size or resolution (= 1 / voxel_size), not both")
        if self.vdb is not None and (self.voxel_size is not None or self.resolution is not None):
            raise ValueError("a clay read from a .vdb keeps the file's voxel size: leave voxel_size and "
                             "resolution out")
        if self.vdb is not None and self.origin is not None:
            raise ValueError("a clay read from a .vdb keeps the file's translation as its origin: leave origin out")
        return self

    @property
    def size(self) -> float:
        """The voxel size this spec asks for (a .vdb's own is read when the clay is built)."""
        if self.resolution is not None:
            return 1.0 / self.resolution
        return 1.0 if self.voxel_size is None else self.voxel_size


class Radius(Strict):
    radius: Positive


class Corners(Strict):
    min_corner: Vec3
    max_corner: Vec3
    _check = model_validator(mode="after")(_ordered_box)


class Segment(Strict):
    a: Vec3
    b: Vec3
    radius: Positive


class FileRef(Strict):
    path: str


TOOL_SHAPES = ("sphere", "box", "capsule", "cylinder", "mesh", "clay")


class ToolSpec(Strict):
    """A tool as Scene.add_tool(Tool.<shape>(...), position, rotation, static) adds it; exactly one shape."""
    name: Annotated[str, Field(min_length=1)]
    sphere: Optional[Radius] = None
    box: Optional[Corners] = None
    capsule: Optional[Segment] = None
    cylinder: Optional[Segment] = None
    mesh: Optional[FileRef] = None   # Tool.from_mesh of a closed mesh file
    clay: Optional[FileRef] = None   # Tool.from_clay of a .vdb
    position: Vec3 = (0.0, 0.0, 0.0)
    rotation: Optional[Rotation] = None
    static: bool = False             # a support

    @model_validator(mode="after")
    def _one_shape(self):
        given = [s for s in TOOL_SHAPES if getattr(self, s) is not None]
        if len(given) != 1:
            raise ValueError(f"a tool has exactly one shape, one of {', '.join(TOOL_SHAPES)}; got "
                             f"{', '.join(given) if given else 'none'}")
        return self

    @property
    def shape(self) -> str:
        return next(s for s in TOOL_SHAPES if getattr(self, s) is not None)


Setting = Union[bool, int, float, str]


class SceneSettings(BaseModel):
    """Scene(clay, **settings): the layers' parameters by name (checked against the engine's own
    layers, with their ranges), plus the tools, supports and fixed boxes."""
    model_config = ConfigDict(extra="allow", frozen=True)
    tools: list[ToolSpec] = []
    fixed_boxes: list[Corners] = []
    undoable: bool = True            # Scene.undoable: steps enter the clay's undo history
    count_components: bool = True    # Scene.set_count_components

    def settings(self) -> dict[str, Setting]:
        """The layer parameters given (the keywords of Scene())."""
        return dict(self.model_extra or {})


class Move(Strict):
    """Moves a tool in `steps` equal steps (one scene step each) to a position or by an offset."""
    kind: Literal["move"]
    tool: str
    to: Optional[Vec3] = None
    by: Optional[Vec3] = None
    steps: Count = 1
    rotation: Optional[Rotation] = None  # held during the move; None keeps the tool's own

    @model_validator(mode="after")
    def _one_target(self):
        if (self.to is None) == (self.by is None):
            raise ValueError("a move gives exactly one of to (a position) or by (an offset)")
        return self


class Steps(Strict):
    kind: Literal["step", "undo", "redo"]
    count: Count = 1


class AddTool(ToolSpec):
    kind: Literal["add_tool"]


class RemoveTool(Strict):
    kind: Literal["remove_tool"]
    tool: str


class Configure(BaseModel):
    """Scene.configure(**settings) from this action on."""
    model_config = ConfigDict(extra="allow", frozen=True)
    kind: Literal["configure"]


def _suffix(*suffixes: str):
    def check(path: str) -> str:
        if not path.lower().endswith(suffixes):
            raise ValueError(f"{path!r} must end in {' or '.join(suffixes)}")
        return path
    return AfterValidator(check)


PngPath = Annotated[str, _suffix(".png")]
GifPath = Annotated[str, _suffix(".gif")]
VdbPath = Annotated[str, _suffix(".vdb")]
MeshPath = Annotated[str, _suffix(*MESH_SUFFIXES)]


class Picture(Strict):
    """A shaded PNG (vdbclay.render); the camera of a direction is framed at its first picture and kept."""
    kind: Literal["picture"] = "picture"
    path: PngPath  # may name {name} (the scene's) and {step} (the steps run so far)
    direction: Vec3 = (0.3, -1.0, 0.25)
    width: Annotated[int, Field(ge=8, le=8192)] = 640
    height: Annotated[int, Field(ge=8, le=8192)] = 480


Action = Annotated[Union[Move, Steps, AddTool, RemoveTool, Configure, Picture, SphereEdit, BoxEdit, CapsuleEdit,
                         MeshEdit], Field(discriminator="kind")]
ACTION_KINDS = ("move", "step", "undo", "redo", "add_tool", "remove_tool", "configure", "picture") + SCULPT_KINDS
# The field a scalar action body fills: `- undo: 2`, `- remove_tool: finger`, `- picture: a.png`.
SHORTHAND = {"step": "count", "undo": "count", "redo": "count", "remove_tool": "tool", "picture": "path"}


class MeshOutput(Strict):
    path: MeshPath
    up_axis: Optional[Literal["z", "y"]] = None  # None: each format's default (upright in Blender)
    scale: Positive = 1.0
    name: str = "clay"


class Turntable(Strict):
    path: GifPath
    frames: Annotated[int, Field(ge=1, le=720)] = 36
    direction: Vec3 = (0.3, -1.0, 0.25)
    width: Annotated[int, Field(ge=8, le=4096)] = 320
    height: Annotated[int, Field(ge=8, le=4096)] = 240


class Outputs(Strict):
    """Files written after the last action, relative to the output directory (run's out_dir, else this)."""
    directory: str = "out"
    vdb: Optional[VdbPath] = None
    meshes: list[Union[MeshPath, MeshOutput]] = []
    pictures: list[Picture] = []
    turntable: Optional[Turntable] = None


class SceneSpec(Strict):
    version: Literal[1] = 1
    name: Annotated[str, Field(pattern=r"^[A-Za-z0-9_.-]+$")] = "scene"
    description: str = ""
    clay: ClaySpec = ClaySpec()
    scene: SceneSettings = SceneSettings()
    actions: list[Action] = []
    outputs: Outputs = Outputs()
    # Where relative input paths (meshes, .vdb) are found: the scene file's folder.
    _base_dir: pathlib.Path = PrivateAttr(default_factory=pathlib.Path.cwd)
    _source: str = PrivateAttr(default="<mapping>")

    @property
    def base_dir(self) -> pathlib.Path:
        return self._base_dir

    @property
    def source(self) -> str:
        return self._source

    def resolve(self, path: str) -> pathlib.Path:
        """An input path of the file, relative to the scene file's folder."""
        p = pathlib.Path(os.path.expanduser(path))
        return p if p.is_absolute() else self._base_dir / p

    def to_data(self) -> dict:
        """The spec as a file would hold it (actions and shapes as one-key mappings): load(to_data())
        gives the same spec; with_overrides' dotted keys address it."""
        data = self.model_dump(mode="json", exclude_none=True)
        data["clay"]["shapes"] = [_to_file_form(a) for a in data["clay"]["shapes"]]
        data["actions"] = [_to_file_form(a) for a in data["actions"]]
        return data

    def with_overrides(self, overrides: dict[str, Any]) -> "SceneSpec":
        """A new validated spec with the dotted keys replaced ("scene.fluidity", "clay.resolution",
        "actions.0.move.steps"); an unknown key raises SceneFileError naming it and the allowed keys."""
        data = self.to_data()
        for key, value in overrides.items():
            _set_dotted(data, key, value, self._source)
        # voxel_size and resolution are two spellings of one figure: the one overridden wins.
        for given, other in (("clay.resolution", "voxel_size"), ("clay.voxel_size", "resolution")):
            if given in overrides and f"clay.{other}" not in overrides:
                data["clay"].pop(other, None)
        source = f"{self._source} (with overrides {', '.join(overrides)})"
        return _validate(data, source=source, marks={}, base_dir=self._base_dir)


def _to_file_form(item: dict) -> dict:
    body = dict(item)
    return {body.pop("kind"): body}


# ---------------------------------------------------------------------------------------------------
# Loading with positions: YAML nodes carry marks; a dict from key paths to lines maps errors to lines.

Marks = dict[tuple, int]


def _marks(node, path=(), marks=None) -> Marks:
    """Line (1-based) of every key path of a composed YAML node; duplicate keys are refused."""
    marks = {} if marks is None else marks
    marks[path] = node.start_mark.line + 1
    if isinstance(node, yaml.MappingNode):
        seen = set()
        for key_node, value_node in node.value:
            key = key_node.value
            if key in seen:
                raise SceneFileError(f"duplicate key {key!r}", key=_dotted(path + (key,)),
                                     line=key_node.start_mark.line + 1)
            seen.add(key)
            marks[path + (key,)] = key_node.start_mark.line + 1
            _marks(value_node, path + (key,), marks)
            marks[path + (key,)] = key_node.start_mark.line + 1
    elif isinstance(node, yaml.SequenceNode):
        for i, item in enumerate(node.value):
            _marks(item, path + (i,), marks)
    return marks


def _read(path: pathlib.Path) -> tuple[Any, Marks]:
    source = str(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as error:
        raise SceneFileError(f"cannot read the scene file: {error.strerror or error}", source=source) from None
    if path.suffix.lower() == ".json":
        try:
            data = json.loads(text)
        except json.JSONDecodeError as error:
            raise SceneFileError(f"not valid JSON: {error.msg} (column {error.colno})", source=source,
                                 line=error.lineno) from None
    try:  # JSON is YAML too: its marks come from the same parser
        node = yaml.compose(text, Loader=yaml.SafeLoader)
        if path.suffix.lower() != ".json":
            data = yaml.SafeLoader(text).get_single_data()
    except yaml.MarkedYAMLError as error:
        mark = error.problem_mark or error.context_mark
        raise SceneFileError(f"not valid YAML: {error.problem or error.context}", source=source,
                             line=None if mark is None else mark.line + 1) from None
    try:
        marks = {} if node is None else _marks(node)
    except SceneFileError as error:
        raise SceneFileError(str(error).split(": ", 1)[1].split(": ", 1)[-1], source=source, key=error.key,
                             line=error.line) from None
    return data, marks


def load(path_or_mapping: str | os.PathLike | dict) -> SceneSpec:
    """Validates a scene file (.yaml, .yml or .json) or a mapping into a SceneSpec; SceneFileError
    when it does not validate. Input paths in a file are relative to the file's folder."""
    if isinstance(path_or_mapping, dict):
        return _validate(copy.deepcopy(path_or_mapping), source="<mapping>", marks={}, base_dir=pathlib.Path.cwd())
    path = pathlib.Path(path_or_mapping)
    data, marks = _read(path)
    return _validate(data, source=str(path), marks=marks, base_dir=path.resolve().parent)


def _validate(data, *, source: str, marks: Marks, base_dir: pathlib.Path) -> SceneSpec:
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise SceneFileError(f"a scene file holds a mapping at its top level, not a {type(data).__name__}",
                             source=source, line=marks.get(()))
    data = dict(data)
    for key, kinds in (("actions", ACTION_KINDS), (("clay", "shapes"), SCULPT_KINDS)):
        _normalise_list(data, key if isinstance(key, tuple) else (key,), kinds, source, marks)
    try:
        spec = SceneSpec.model_validate(data)
    except ValidationError as error:
        raise _first_error(error, source, marks) from None
    spec._base_dir, spec._source = base_dir, source
    from ._scenecheck import check_semantics  # the checks that need the engine or the file system
    check_semantics(spec, lambda path: _line(marks, path), source)
    return spec


def _normalise_list(data: dict, path: tuple, kinds: tuple, source: str, marks: Marks):
    """Turns each one-key mapping {kind: body} of the list at `path` into {"kind": kind, **body}
    (copying the mappings on the way: the caller's data stays as it was)."""
    parent = data
    for part in path[:-1]:
        child = parent.get(part)
        if not isinstance(child, dict):
            return
        parent[part] = child = dict(child)
        parent = child
    items = parent.get(path[-1])
    if not isinstance(items, list):
        return  # pydantic says what a list should be
    normalised = []
    for i, item in enumerate(items):
        if not (isinstance(item, dict) and len(item) == 1) or next(iter(item)) not in kinds:
            shown = next(iter(item)) if isinstance(item, dict) and len(item) == 1 else item
            raise SceneFileError(f"each item is a mapping with one key, one of: {', '.join(kinds)}; got {shown!r}",
                                 source=source, key=_dotted(path + (i,)), line=_line(marks, path + (i,)))
        kind, body = next(iter(item.items()))
        if isinstance(body, dict):
            normalised.append({"kind": kind, **body})
        elif body is None:
            normalised.append({"kind": kind})
        elif kind in SHORTHAND:
            normalised.append({"kind": kind, SHORTHAND[kind]: body})
        else:
            raise SceneFileError(f"{kind} takes a mapping of its keywords, not {body!r}", source=source,
                                 key=_dotted(path + (i, kind)), line=_line(marks, path + (i, kind)))
    parent[path[-1]] = normalised


def _dotted(path) -> str:
    return ".".join(str(p) for p in path)


def _line(marks: Marks, path: tuple) -> int | None:
    """The line of the longest prefix of `path` the file holds."""
    for end in range(len(path), -1, -1):
        if tuple(path[:end]) in marks:
            return marks[tuple(path[:end])]
    return None


def _first_error(error: ValidationError, source: str, marks: Marks) -> SceneFileError:
    """The first of pydantic's errors as a SceneFileError with the key, the line and what is allowed."""
    detail = error.errors(include_url=False)[0]
    loc = tuple(p for p in detail["loc"] if not (isinstance(p, str) and p.startswith(("function-", "tuple["))))
    message = detail["msg"]
    if message.startswith("Value error, "):
        message = message[len("Value error, "):]
    if detail["type"] == "extra_forbidden":
        allowed = allowed_keys(loc[:-1])
        message = f"unknown key {loc[-1]!r}; allowed: {', '.join(allowed) if allowed else 'none'}"
    elif detail["type"] == "missing" and isinstance(loc[-1], int):
        message = "too few numbers: a point or a vector is a list of 3 numbers [x, y, z]"
    elif detail["type"] == "missing":
        message = f"missing; the keys there: {', '.join(allowed_keys(loc[:-1]))}"
    elif "input" in detail and not isinstance(detail["input"], (dict, list)):
        message += f" (got {detail['input']!r})"
    return SceneFileError(message, source=source, key=_dotted(loc), line=_line(marks, loc))


def _model_at(path: tuple):
    """The schema type at a key path of the file form (None when the path leaves the schema)."""
    current: Any = SceneSpec
    for part in path:
        current = _unwrap(current, part)
        if isinstance(current, type) and issubclass(current, BaseModel):
            if isinstance(part, str) and (part in current.model_fields or _tag_of(current) == part):
                current = current if _tag_of(current) == part else current.model_fields[part].annotation
                continue
            return None
        if typing.get_origin(current) is list and isinstance(part, int):
            current = typing.get_args(current)[0]
            continue
        return None
    return _unwrap(current, None)


def _tag_of(model) -> str | None:
    field = model.model_fields.get("kind")
    return None if field is None else "|".join(typing.get_args(field.annotation))


def _unwrap(annotation, part):
    """Strips Annotated and Optional; picks a tagged union's member by the tag `part`."""
    while True:
        origin = typing.get_origin(annotation)
        if origin is Annotated:
            annotation = typing.get_args(annotation)[0]
        elif origin is Union:
            members = [a for a in typing.get_args(annotation) if a is not type(None)]
            models = [m for m in members if isinstance(m, type) and issubclass(m, BaseModel)]
            tagged = [m for m in models if "kind" in m.model_fields
                      and part in typing.get_args(m.model_fields["kind"].annotation)]
            if tagged:
                return tagged[0]
            if len(members) == 1 or len(models) == 1:
                annotation = models[0] if models else members[0]
            else:
                return annotation
        else:
            return annotation


def allowed_keys(path: tuple) -> list[str]:
    """The keys a mapping at a key path may hold (for messages and for with_overrides)."""
    model = _model_at(path)
    if path and isinstance(path[-1], str) and path[-1] in ACTION_KINDS:
        model = _unwrap(_model_at(path[:-1]), path[-1])
    if not (isinstance(model, type) and issubclass(model, BaseModel)):
        return []
    keys = [name for name in model.model_fields if name != "kind"]
    if model is SceneSettings or model is Configure:
        from ._scenecheck import scene_parameter_names
        keys += scene_parameter_names()
    return keys


def _set_dotted(data: dict, key: str, value, source: str):
    """data[a][b]... = value for the key "a.b...", through lists by index; the key must exist in the
    spec or be allowed by the schema at its place."""
    parts = [int(p) if p.isdigit() else p for p in key.split(".")]
    node: Any = data
    for depth, part in enumerate(parts):
        last = depth == len(parts) - 1
        here = tuple(parts[:depth])
        if isinstance(node, list) and isinstance(part, int) and part < len(node):
            pass
        elif isinstance(node, dict) and (part in node or part in allowed_keys(here)):
            if not last and part not in node:
                node[part] = {}
        else:
            allowed = (f"indices 0 to {len(node) - 1}" if isinstance(node, list)
                       else ", ".join(allowed_keys(here)) or "none")
            raise SceneFileError(f"unknown key {key!r}: {_dotted(here) or 'the top level'} has no {part!r}; "
                                 f"allowed there: {allowed}", source=source, key=key)
        if last:
            node[part] = value
        else:
            node = node[part]


def run(spec: SceneSpec, *, progress: bool = False, write_outputs: bool = True, out_dir=None):
    """Builds the clay and the scene of a spec, applies its actions in order and writes its outputs
    (see vdbclay._scenerun.run)."""
    from ._scenerun import run as _run
    return _run(spec, progress=progress, write_outputs=write_outputs, out_dir=out_dir)


def __getattr__(name):  # RunResult lives with run; imported lazily so that load needs no engine call
    if name == "RunResult":
        from ._scenerun import RunResult
        return RunResult
    raise AttributeError(name)
