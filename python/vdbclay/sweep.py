"""Sweeps of a scene: every combination of the parameters to vary as a Dask task, one table and
the plots (speed against error, the Pareto front).

A sweep file (YAML)::

    scene: press.yaml                 # a scene file (relative to the sweep file) or a scene inline
    vary:                             # the scene file's dotted keys -> the values to try
      scene.fluidity: [0.1, 0.5, 1.0]
      clay.resolution: {from: 16, to: 32, step: 8}     # or {from: a, to: b, count: k}
    collect: [steps_per_s, ms_per_layer, mass_drift, max_density, volume_change, distance, peak_memory]
    reference:                        # overrides that make a combination's reference run (for
      clay.resolution: 64             # `distance`), on top of the combination's own
    output:
      table: out/sweeps/press.csv     # .csv, or .parquet (with pyarrow); under the current folder
      plots: out/sweeps/press         # a folder of PNGs (matplotlib)
    cache: out/sweeps/cache           # finished runs by scene and parameter hash (default: beside the table)

The whole file, and every combination's scene, is validated before any task runs: a bad file
raises SweepFileError (a ValueError) naming the key, its line and what is allowed.

    vdbclay sweep sweep.yaml [--scheduler ADDRESS] [--workers N] [--quiet]
    vdbclay.sweep.run_sweep("sweep.yaml", scheduler=None, workers=None)
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import itertools
import math
import os
import pathlib
import statistics
from typing import Any, Callable, Literal, Mapping, Union

import numpy as np

from . import taskgraph

FIGURES = ("steps_per_s", "ms_per_layer", "mass_drift", "max_density", "volume_change", "distance", "peak_memory")
# Rows slice along x (to_dense's slowest axis), so that a large clay's densities are hashed and
# scanned without a dense copy of the whole box; the digest is that of the whole box's bytes.
_SLAB = 32


class SweepFileError(ValueError):
    """A sweep file that cannot run: the message names the key, its line and what is allowed."""


# ---------------------------------------------------------------------------------------------
# The sweep file's schema


def _schema():
    """The pydantic models of a sweep file (built on first use: pydantic is the sweep extra's)."""
    from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

    class Range(BaseModel):
        model_config = ConfigDict(extra="forbid", populate_by_name=True)
        start: float = Field(alias="from")
        to: float
        step: float | None = Field(default=None, gt=0)
        count: int | None = Field(default=None, ge=1)

        @model_validator(mode="after")
        def one_spacing(self):
            if (self.step is None) == (self.count is None):
                raise ValueError("a range takes one of step (> 0) or count (>= 1), not both or neither")
            if self.to < self.start:
                raise ValueError(f"an empty range: to ({self.to:g}) is below from ({self.start:g})")
            return self

        def values(self) -> list:
            if self.count is not None:
                values = np.linspace(self.start, self.to, self.count).tolist() if self.count > 1 else [self.start]
            else:
                steps = int(math.floor((self.to - self.start) / self.step + 1e-9))
                values = [self.start + i * self.step for i in range(steps + 1)]
            integral = all(float(v).is_integer() for v in (self.start, self.to, self.step or 0))
            return [int(round(v)) for v in values] if integral and self.count is None else values

    class Output(BaseModel):
        model_config = ConfigDict(extra="forbid")
        table: str
        plots: str | None = None

        @field_validator("table")
        @classmethod
        def table_format(cls, table: str):
            if not table.endswith((".csv", ".parquet")):
                raise ValueError(f"the table must be a .csv or .parquet file, got {table!r}")
            return table

    class SweepFile(BaseModel):
        model_config = ConfigDict(extra="forbid")
        scene: Union[str, dict]
        vary: dict[str, Union[list[Any], Range]]
        collect: list[Literal[FIGURES]] = Field(default_factory=lambda: list(FIGURES))  # type: ignore[valid-type]
        reference: dict[str, Any] = Field(default_factory=dict)
        output: Output
        cache: str | None = None

        @field_validator("vary")
        @classmethod
        def something_to_vary(cls, vary):
            if not vary:
                raise ValueError("vary needs at least one key (a dotted key of the scene file -> values)")
            for key, values in vary.items():
                if isinstance(values, list) and not values:
                    raise ValueError(f"{key}: an empty list of values; give at least one")
            return vary

    return SweepFile


def _line_of(text: str, location: tuple) -> int | None:
    """The line (1-based) of a key path in YAML text, or None when it cannot be found."""
    import yaml
    try:
        node = yaml.compose(text)
    except yaml.YAMLError:
        return None
    line = None
    for part in location:
        if isinstance(node, yaml.MappingNode):
            match = next(((k, v) for k, v in node.value if k.value == str(part)), None)
            if match is None:
                break
            line, node = match[0].start_mark.line + 1, match[1]
        elif isinstance(node, yaml.SequenceNode) and isinstance(part, int) and part < len(node.value):
            node = node.value[part]
            line = node.start_mark.line + 1
        else:
            break
    return line


def _describe_errors(error, text: str | None, source: str) -> str:
    """A pydantic ValidationError as lines 'source:line: key: what is wrong (what is allowed)'."""
    lines = []
    for item in _without_other_branches(error.errors()):
        # A union's branches add their type names to the location: they are no keys of the file.
        location = tuple(p for p in item["loc"] if not (isinstance(p, str) and ("[" in p or p in
                                                                                ("list", "Range", "str", "dict"))))
        key = ".".join(str(p) for p in location) or "(the file)"
        line = _line_of(text, location) if text else None
        where = f"{source}:{line}" if line else source
        message = item["msg"].removeprefix("Value error, ")
        if item["type"] == "extra_forbidden":
            message = "unknown key (allowed here: " + _allowed_keys(location) + ")"
        elif item["type"] == "literal_error":
            message += f", got {item.get('input')!r}"
        lines.append(f"{where}: {key}: {message}")
    return "\n".join(dict.fromkeys(lines))


def _without_other_branches(errors: list) -> list:
    """A value of vary is a list or a range: the error of the branch the value was not meant for
    (a list's for a mapping, a range's for a list) is noise; a value that is neither gets one."""
    out, seen = [], set()
    for item in errors:
        location, value = tuple(item["loc"][:2]), item.get("input")
        if location[:1] == ("vary",) and len(item["loc"]) > 2:
            ranged = "Range" in str(item["loc"][2])  # the branch's tag names the model
            if isinstance(value, dict) and not ranged or isinstance(value, list) and ranged:
                continue
            if not isinstance(value, (dict, list)):
                if location in seen:
                    continue
                seen.add(location)
                item = dict(item, loc=location, type="value_error",
                            msg=f"a list of values or a range {{from, to, step or count}}, got {value!r}")
        out.append(item)
    return out


def _allowed_keys(location: tuple) -> str:
    SweepFile = _schema()
    if location[:1] == ("output",):
        return "table, plots"
    if location[:1] == ("vary",):
        return "from, to, step, count"
    return ", ".join(SweepFile.model_fields)


# ---------------------------------------------------------------------------------------------
# Reading a sweep file into a plan


@dataclasses.dataclass
class SweepPlan:
    """A validated sweep: the scene (a mapping), the combinations (overrides), the reference's
    overrides, the figures to collect and where the table, plots and cache go."""

    scene: dict
    base_dir: pathlib.Path   # where the scene's input paths start: the scene file's folder
    scene_source: str        # the scene file, or "scene" for a scene inline
    keys: list
    combinations: list
    reference: dict | None
    collect: list
    table: pathlib.Path
    plots: pathlib.Path | None
    cache: pathlib.Path | None
    source: str
    text: str | None = None   # the sweep file's text (for the lines of messages), None for a mapping


def _read_yaml(path_or_mapping, what: str):
    """(mapping, its text or None, a name for messages, the folder relative paths start from)."""
    import yaml
    if isinstance(path_or_mapping, Mapping):
        return dict(path_or_mapping), None, what, pathlib.Path.cwd()
    path = pathlib.Path(path_or_mapping)
    try:
        text = path.read_text()
    except OSError as error:
        raise SweepFileError(f"{what} {str(path)!r} cannot be read: {error.strerror}") from error
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        where = f"{path}:{mark.line + 1}" if mark else str(path)
        raise SweepFileError(f"{where}: not valid YAML: {getattr(error, 'problem', error)}") from error
    if not isinstance(data, dict):
        raise SweepFileError(f"{path}: a {what} is a mapping of keys (scene, vary, collect, reference, output, "
                             f"cache), got {type(data).__name__}")
    return data, text, str(path), path.parent


def _scene_mapping(scene, base: pathlib.Path) -> tuple[dict, pathlib.Path, str]:
    """(the scene as a mapping, the folder its input paths start from, its name for messages): a
    sweep's tasks carry its content (hashed with the parameters), not a path to read."""
    if isinstance(scene, dict):
        return scene, base, "scene"
    data, _, source, folder = _read_yaml(base / scene, "scene file")
    return data, folder.resolve(), source


def _validated_specs(plan: SweepPlan) -> None:
    """Builds every combination's scene (and the reference's) through the scene file's schema,
    so that a bad key or value is refused before any task runs."""
    from . import scenefile
    try:
        base = scenefile.load(plan.scene_source) if plan.scene_source != "scene" else \
            _scene_spec(plan.scene, str(plan.base_dir), {}, f"{plan.source}: scene")
    except scenefile.SceneFileError as error:
        raise SweepFileError(f"{plan.source}: scene: {error}") from error
    checks = [("vary", overrides) for overrides in plan.combinations]
    if plan.reference is not None:
        checks += [("reference", _reference_of(plan, overrides)) for overrides in plan.combinations]
    for label, overrides in checks:
        try:
            base.with_overrides(overrides)
        except scenefile.SceneFileError as error:
            raise SweepFileError(_override_error(plan, label, overrides, error)) from error


def _override_error(plan: SweepPlan, label: str, overrides: Mapping, error) -> str:
    """'sweep.yaml:LINE: vary.KEY = VALUE: what the scene file's schema says', for an override
    the scene refuses (its line: the key's under vary, or under reference)."""
    where = error.source if error.line is None else f"{error.source}:{error.line}"
    said = str(error)[len(where) + 2:] if str(error).startswith(where + ": ") else str(error)
    if said.startswith(error.key + ": "):
        said = said[len(error.key) + 2:]
    section = label if error.key in (plan.reference or {}) and label == "reference" else "vary"
    line = _line_of(plan.text, (section, error.key)) if plan.text and error.key else None
    value = f" = {overrides[error.key]!r}" if error.key in overrides else ""
    return f"{plan.source}{f':{line}' if line else ''}: {section}.{error.key or '?'}{value}: {said}"


def load(path_or_mapping) -> SweepPlan:
    """Reads and validates a sweep file (a path or a mapping); SweepFileError when it is bad."""
    from pydantic import ValidationError
    data, text, source, base = _read_yaml(path_or_mapping, "sweep file")
    try:
        spec = _schema().model_validate(data)
    except ValidationError as error:
        raise SweepFileError(_describe_errors(error, text, source)) from error
    keys = list(spec.vary)
    values = [v if isinstance(v, list) else v.values() for v in spec.vary.values()]
    combinations = [dict(zip(keys, combo)) for combo in itertools.product(*values)]
    if "distance" in spec.collect and not spec.reference:
        raise SweepFileError(f"{source}: reference: collecting distance needs a reference run: give the overrides "
                             "that make it (for example clay.resolution: 128), or leave distance out of collect")
    # Inputs (the scene file) are found beside the sweep file; outputs go under the current folder,
    # as `vdbclay run` writes a scene's.
    table = pathlib.Path(spec.output.table)
    if table.suffix == ".parquet":
        _require("pyarrow", "a .parquet table needs pyarrow: pip install pyarrow (or write a .csv)")
    scene, scene_base, scene_source = _scene_mapping(spec.scene, base)
    plan = SweepPlan(scene=scene, base_dir=scene_base, scene_source=scene_source, keys=keys, combinations=combinations,
                     reference=dict(spec.reference) if "distance" in spec.collect else None, collect=spec.collect,
                     table=table, plots=pathlib.Path(spec.output.plots) if spec.output.plots else None,
                     cache=pathlib.Path(spec.cache) if spec.cache else table.parent / "cache", source=source,
                     text=text)
    _validated_specs(plan)
    return plan


def _require(module: str, how: str):
    import importlib
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as error:
        raise SweepFileError(how) from error


# ---------------------------------------------------------------------------------------------
# Figures of one run (on a worker)


def _slabs(clay):
    """(lo, hi, the densities of successive x-slabs of the active box as float32 arrays)."""
    bounds = clay.bounds()
    if bounds is None:
        return None, None, iter(())
    h = clay.voxel_size
    lo = tuple(int(round(v / h)) for v in bounds[0])
    hi = tuple(int(round(v / h)) for v in bounds[1])

    def slabs():
        for x in range(lo[0], hi[0] + 1, _SLAB):
            top = min(hi[0], x + _SLAB - 1)
            yield np.ascontiguousarray(clay.to_dense((x, lo[1], lo[2]), (top, hi[1], hi[2])), dtype=np.float32)

    return lo, hi, slabs()


def density_hash(clay) -> str:
    """sha256 of the index box of the active cells and the float32 densities over it: equal
    hashes, bit-identical clays."""
    lo, hi, slabs = _slabs(clay)
    if lo is None:
        return hashlib.sha256(b"empty").hexdigest()
    digest = hashlib.sha256(np.asarray(lo + hi, dtype=np.int64).tobytes())
    for slab in slabs:
        digest.update(slab.tobytes())
    return digest.hexdigest()


def max_density(clay) -> float:
    """The densest cell of the clay (over 1: matter the relaxation has not spread yet)."""
    _, _, slabs = _slabs(clay)
    return max((float(slab.max()) for slab in slabs), default=0.0)


def _mesh_volume(clay) -> float:
    mesh = clay.mesh()
    return mesh.volume() if len(mesh.faces) else 0.0


def _step_figures(steps: list, collect) -> dict:
    """Speed and per-layer times: medians over the steps in contact (all steps when none is)."""
    timed = [s for s in steps if s.get("contact")] or list(steps)
    out = dict(steps=len(steps), contact_steps=sum(1 for s in steps if s.get("contact")))
    if not timed:
        return out
    ms = statistics.median(s["wall_ms"] for s in timed)
    if "steps_per_s" in collect:
        out.update(steps_per_s=1e3 / ms if ms > 0 else math.inf, step_ms=ms)
    if "ms_per_layer" in collect:
        for layer in timed[0].get("layer_ms", {}):
            out[f"ms_{layer}"] = statistics.median(s["layer_ms"].get(layer, math.nan) for s in timed)
    return out


def _scene_spec(scene: dict, base_dir: str, overrides: Mapping, source: str = "<sweep's scene>"):
    """The scene file's spec with the overrides, its input files (meshes, a .vdb) relative to the
    folder of the sweep's scene file (which workers read at the same path)."""
    from . import scenefile
    # scenefile.load(mapping) would take the current folder for the inputs: the mapping of a file
    # is validated as load(path) validates it, with the file's folder.
    spec = scenefile._validate(copy.deepcopy(scene), source=source, marks={}, base_dir=pathlib.Path(base_dir))
    return spec.with_overrides(dict(overrides)) if overrides else spec


def run_case(scene: dict, base_dir: str, overrides: dict, collect: list, keep_clay: bool = False,
             inputs: dict | None = None) -> dict:
    """A task: the scene with the overrides, run (no outputs written) on the worker; its figures,
    the densities' hash, and with keep_clay the final clay (a Clay: it pickles as .vdb bytes).
    `inputs` (the input files' hashes) is not read: it is part of the task's hash."""
    from . import scenefile
    spec = _scene_spec(scene, base_dir, overrides)
    volume0 = math.nan
    if "volume_change" in collect:  # the clay as built, before any action
        volume0 = _mesh_volume(scenefile.run(spec.with_overrides({"actions": []}), write_outputs=False).clay)
    result = scenefile.run(spec, progress=False, write_outputs=False)
    clay, summary = result.clay, result.summary()
    figures = dict(_step_figures(result.steps, collect), density_sha256=density_hash(clay), mass=summary["mass"],
                   run_s=summary["seconds"])
    if "mass_drift" in collect:
        figures["mass_drift"] = summary["worst_mass_drift"]
    if "max_density" in collect:
        figures["max_density"] = max_density(clay)
    if "volume_change" in collect:
        figures["volume_change_pct"] = 100.0 * (_mesh_volume(clay) / volume0 - 1.0) if volume0 > 0 else math.nan
    if keep_clay:
        figures["clay"] = clay  # pickles as its .vdb bytes: it travels to the distance tasks
    return figures


def distance_case(run: dict, reference: dict, samples: int = 100_000) -> dict:
    """A task: the run's final surface against the reference run's, in percent of the
    reference's bounding-box diagonal: the mean of the two one-sided means, and the Hausdorff
    distance (the larger of the two maxima)."""
    a, b = run["clay"].mesh(), reference["clay"].mesh()
    if not len(a.faces) or not len(b.faces):
        raise ValueError("a run or the reference ended with no surface: no distance between them")
    vertices = b.vertices
    diagonal = float(np.linalg.norm(vertices.max(axis=0) - vertices.min(axis=0)))
    mean_ab, max_ab = a.distance_to(b, samples=samples)
    mean_ba, max_ba = b.distance_to(a, samples=samples)
    return dict(distance_mean_pct=100.0 * 0.5 * (mean_ab + mean_ba) / diagonal,
                distance_hausdorff_pct=100.0 * max(max_ab, max_ba) / diagonal)


# ---------------------------------------------------------------------------------------------
# The sweep as tasks, its table and its plots


_INPUT_SUFFIXES = (".obj", ".ply", ".stl", ".glb", ".usda", ".usdc", ".usd", ".vdb")


def _sha256(path: pathlib.Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def input_files(scene: Mapping, base_dir: pathlib.Path, overrides: Mapping = ()) -> dict:
    """name -> sha256 of each input file the scene (or an override's value) names: the meshes
    and .vdb it starts from or uses as tools, not its outputs. A task's hash includes them, so
    that a changed input file runs its tasks again."""
    found = {}

    def add(name):
        if isinstance(name, str) and name.lower().endswith(_INPUT_SUFFIXES):
            path = pathlib.Path(os.path.expanduser(name))
            path = path if path.is_absolute() else base_dir / path
            if path.is_file():
                found[name] = _sha256(path)

    def walk(node):
        if isinstance(node, Mapping):
            for key, value in node.items():
                if key in ("outputs", "picture"):
                    continue  # files the run writes
                if key in ("path", "vdb"):
                    add(value)
                else:
                    walk(value)
        elif isinstance(node, list):
            for item in node:
                walk(item)

    walk(scene)
    for value in dict(overrides).values():
        add(value)
    return dict(sorted(found.items()))


def _label(overrides: Mapping) -> str:
    return ", ".join(f"{k}={v}" for k, v in overrides.items())


def _reference_of(plan: SweepPlan, overrides: Mapping) -> dict:
    """A combination's reference: its overrides with the reference's on top, so that runs which
    differ only in keys the reference sets (the resolution, a threshold) share one reference,
    and the others (a fluidity) each get theirs."""
    return {**overrides, **plan.reference}


def plan_tasks(plan: SweepPlan) -> tuple[list, dict]:
    """(the tasks, case -> (its run's key, its distance's key, its reference's key)): a run per
    combination, a reference run per distinct reference, a distance task per run after both."""
    keep = plan.reference is not None
    tasks, keys, references = [], {}, {}
    for case, overrides in enumerate(plan.combinations):
        reference = None
        if keep:
            ref_overrides = _reference_of(plan, overrides)
            reference = f"reference ({_label(ref_overrides)})"
            if reference not in references:
                references[reference] = ref_overrides
                tasks.append(taskgraph.Task(key=reference, function="vdbclay.sweep:run_case",
                                            params=dict(scene=plan.scene, base_dir=str(plan.base_dir),
                                                        overrides=ref_overrides, collect=plan.collect,
                                                        keep_clay=True,
                                                        inputs=input_files(plan.scene, plan.base_dir,
                                                                           ref_overrides))))
        run = taskgraph.Task(key=f"run {case} ({_label(overrides)})", function="vdbclay.sweep:run_case",
                             params=dict(scene=plan.scene, base_dir=str(plan.base_dir), overrides=overrides,
                                         collect=plan.collect, keep_clay=keep,
                                         inputs=input_files(plan.scene, plan.base_dir, overrides)))
        tasks.append(run)
        distance = None
        if keep:
            distance = f"distance {case}"
            tasks.append(taskgraph.Task(key=distance, function="vdbclay.sweep:distance_case",
                                        depends=dict(run=run.key, reference=reference)))
        keys[case] = (run.key, distance, reference)
    keys["references"] = references
    return tasks, keys


_RAN = ("wall_s", "host", "worker", "others_on_host", "load_start", "load_end")


def _row(case, overrides: Mapping, outcome: dict | None, distance: dict | None) -> dict:
    """One line of the table: the case, its parameters, its figures or its error, where it ran."""
    row = dict(case=case, **overrides)
    if outcome is None:
        return dict(row, status="not run (the sweep was stopped)")
    row["status"] = "failed" if outcome["error"] else ("cached" if outcome.get("cached") else "computed")
    row["error"] = outcome["error"] or ""
    for key, value in (outcome["value"] or {}).items():
        if key != "clay":
            row[key] = value
    if distance is not None:
        if distance["error"]:
            row["error"] = row["error"] or f"distance: {distance['error']}"
        row.update({k: v for k, v in (distance["value"] or {}).items()})
    row["peak_memory_bytes"] = outcome.get("peak_rss_bytes")
    row.update({k: outcome.get(k) for k in _RAN})
    # Timings taken while other runs shared the machine are slower than a run alone would be.
    others = row.get("others_on_host") or 0
    row["timing_note"] = f"shared {row['host']} with up to {others} other run{'s' * (others > 1)}" if others else ""
    return row


def rows_of(plan: SweepPlan, keys: dict, graph) -> list:
    """The references' rows (case "reference i"), then a row per combination naming its reference."""
    rows, case_of = [], {}
    for i, (key, overrides) in enumerate(keys["references"].items()):
        case_of[key] = f"reference {i}"
        rows.append(_row(case_of[key], overrides, graph.outcomes.get(key), None))
    for case, overrides in enumerate(plan.combinations):
        run, distance, reference = keys[case]
        row = _row(case, overrides, graph.outcomes.get(run), graph.outcomes.get(distance) if distance else None)
        if reference:
            row["reference"] = case_of[reference]
        rows.append(row)
    return rows


def write_table(rows: list, path: pathlib.Path) -> None:
    """The rows as a CSV (or Parquet) file, written atomically; columns in first-seen order."""
    import csv
    columns = list(dict.fromkeys(k for row in rows for k in row))
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name("." + path.name + ".tmp")
    if path.suffix == ".parquet":
        import pyarrow
        import pyarrow.parquet
        pyarrow.parquet.write_table(pyarrow.Table.from_pylist([{c: r.get(c) for c in columns} for r in rows]), tmp)
    else:
        with open(tmp, "w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=columns, restval="")
            writer.writeheader()
            writer.writerows(rows)
    os.replace(tmp, path)


def _error_axis(rows: list) -> tuple[str, str] | None:
    """The error figure the plots use: the distance to the reference when collected, else the
    mass drift, else the volume change; None when the table has none of them."""
    for column, label in (("distance_mean_pct", "mean distance to the reference (% of its diagonal)"),
                          ("mass_drift", "worst relative mass drift"),
                          ("volume_change_pct", "volume change (%)")):
        if any(isinstance(r.get(column), (int, float)) and math.isfinite(r[column]) for r in rows):
            return column, label
    return None


def pareto_front(points: list) -> list:
    """The (error, speed, label) points no other point beats on both (lower error, higher
    speed), by increasing error."""
    front, best = [], -math.inf
    for error, speed, label in sorted(points, key=lambda p: (p[0], -p[1])):
        if speed > best:
            front.append((error, speed, label))
            best = speed
    return front


def write_plots(rows: list, folder: pathlib.Path, keys: list) -> list:
    """speed_vs_error.png (every run) and pareto.png (the front, labelled); the paths written."""
    axis = _error_axis(rows)
    runs = [r for r in rows if not str(r["case"]).startswith("reference") and r.get("status") in ("computed", "cached")]
    if axis is None or not runs or not any("steps_per_s" in r for r in runs):
        return []
    plt = _pyplot()
    column, label = axis
    # Labels by the keys' last parts ("resolution=12"): the dotted paths would not fit a plot.
    points = [(abs(r[column]), r["steps_per_s"], "\n".join(f"{k.rsplit('.', 1)[-1]}={r[k]}" for k in keys))
              for r in runs if math.isfinite(r.get(column, math.nan)) and math.isfinite(r.get("steps_per_s", math.nan))]
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    front = pareto_front(points)
    for name, shown, labelled in (("speed_vs_error.png", points, []), ("pareto.png", points, front)):
        fig, ax = plt.subplots(figsize=(6.4, 4.4), dpi=110)
        ax.scatter([p[0] for p in shown], [p[1] for p in shown], s=18, color="0.55", label="runs")
        if labelled:
            ax.plot([p[0] for p in front], [p[1] for p in front], "o-", color="C3", label="Pareto front")
            for error, speed, text in front:
                ax.annotate(text, (error, speed), fontsize=5.5, xytext=(4, -2), textcoords="offset points",
                            va="top")
        if labelled:  # room on the right for the labels of the front's points
            lo, hi = ax.get_xlim()
            ax.set_xlim(lo, hi + 0.3 * (hi - lo))
        ax.set_xlabel(label)
        ax.set_ylabel("steps per second (median over the steps in contact)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(folder / name)
        plt.close(fig)
        written.append(folder / name)
    return written


def _pyplot():
    """matplotlib.pyplot on the Agg backend (files, no display)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


@dataclasses.dataclass
class SweepResult:
    """The table's rows, the files written, and how the graph ran (computed and cached keys,
    interrupted, the cluster and its dashboard)."""

    rows: list
    table: pathlib.Path
    plots: list
    graph: Any


def run_sweep(sweep, *, scheduler=None, workers: int | None = None, progress: bool = True, cache: bool = True,
              log: Callable[[str], None] | None = print, on_outcome=None) -> SweepResult:
    """Runs a sweep file (a path or a mapping): validated first (SweepFileError before any task),
    then every combination as a Dask task on the embedded LocalCluster (one worker process per
    core, or `workers`), on the cluster at `scheduler` (or DASK_SCHEDULER_ADDRESS), or "serial";
    writes the table and the plots. Ctrl-C stops it and writes what finished. cache=False
    neither reads nor writes the cache; on_outcome(task, outcome) is called as each task ends."""
    plan = load(sweep)
    tasks, keys = plan_tasks(plan)
    log = log or (lambda text: None)
    log(f"{plan.source}: {len(plan.combinations)} combinations of {', '.join(plan.keys)}"
        + (f", against {len(keys['references'])} reference runs" if plan.reference is not None else ""))
    graph = taskgraph.run_graph(tasks, scheduler=scheduler, workers=workers, cache_dir=plan.cache if cache else None,
                                progress=progress, log=log, on_outcome=on_outcome, description="sweep")
    rows = rows_of(plan, keys, graph)
    write_table(rows, plan.table)
    plots = write_plots(rows, plan.plots, plan.keys) if plan.plots else []
    failed = sum(1 for r in rows if r.get("status") == "failed")
    log(f"{len(graph.computed)} tasks computed, {len(graph.cached)} from the cache, {failed} runs failed"
        + (", stopped before the end" if graph.interrupted else "") + f"; wrote {plan.table}"
        + (f" and {len(plots)} plots in {plan.plots}" if plots else ""))
    return SweepResult(rows=rows, table=plan.table, plots=plots, graph=graph)


def main(args) -> int:
    """`vdbclay sweep` (see vdbclay.cli): runs the sweep file; 0 when it ran to the end (failed
    runs are in the table), 1 when Ctrl-C stopped it (what finished is written)."""
    import logging
    log = logging.getLogger("vdbclay.sweep")
    result = run_sweep(args.sweep, scheduler=args.scheduler, workers=args.workers, progress=not args.quiet,
                       cache=not args.no_cache, log=log.info)
    if result.graph.interrupted:
        log.warning("stopped: the table holds the runs that finished; a rerun computes the others")
        return 1
    return 0
