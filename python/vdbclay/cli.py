"""The vdbclay command line: `vdbclay SUBCOMMAND ...` (or `python -m vdbclay`).

    vdbclay run scene.yaml [--out DIR] [--quiet]   runs a scene file and writes its outputs
    vdbclay validate scene.yaml                    checks a scene file, writes nothing
    vdbclay view scene.yaml [--host H] [--port P]  serves a live viewer of the scene in the browser
    vdbclay mesh in.vdb out.glb                    the iso-surface of a .vdb as a mesh file
    vdbclay render in.vdb out.png                  a shaded picture of a .vdb
    vdbclay info in.vdb                            what a .vdb holds
    vdbclay sweep sweep.yaml [--scheduler ADDRESS] [--workers N]   a scene's parameter sweep on Dask

Exit codes: 0 done; 2 bad usage or a bad input file (the message on stderr); 1 a failure while running.

argparse, not click or typer: it is in the standard library (the command line adds no dependency to
the package), and its sub-parsers give each subcommand its own --help. A subcommand is one function
with the @command decorator (its registration line), which names its arguments:

    @command("sweep", "runs a scene over a grid of overrides", Arg("scene"), Arg("--workers", type=int))
    def sweep(args) -> int: ...
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import pathlib
import sys
from typing import Any, Callable, Optional, Sequence

log = logging.getLogger("vdbclay")

EXIT_OK, EXIT_FAILURE, EXIT_USAGE = 0, 1, 2


class UsageError(Exception):
    """Bad usage or a bad input file: exit code 2, the message on stderr."""


@dataclasses.dataclass
class Arg:
    """One argparse argument: Arg("--out", help=...) is parser.add_argument("--out", help=...)."""
    names: tuple
    options: dict

    def __init__(self, *names: str, **options: Any):
        self.names, self.options = names, options


@dataclasses.dataclass
class Command:
    name: str
    help: str
    arguments: tuple
    function: Callable[[argparse.Namespace], int]


COMMANDS: dict[str, Command] = {}


def command(name: str, help: str, *arguments: Arg):
    """Registers the decorated function(args) -> exit code as the subcommand `name`."""
    def register(function):
        COMMANDS[name] = Command(name, help, arguments, function)
        return function
    return register


def _vdb(path: str):
    """The Clay of a .vdb named on the command line; UsageError when it cannot be read."""
    from . import Clay
    if not pathlib.Path(path).is_file():
        raise UsageError(f"no file {path!r}")
    try:
        return Clay.load(path)
    except (OSError, ValueError) as error:
        raise UsageError(f"cannot read {path!r} as a clay: {error}") from None


def _scene(path: str):
    from . import scenefile
    return scenefile.load(path)  # SceneFileError is a ValueError: main turns it into exit code 2


@command("run", "runs a scene file: builds the clay and the scene, applies the actions, writes the outputs",
         Arg("scene", help="a scene file (.yaml, .yml or .json)"),
         Arg("--out", metavar="DIR", help="output directory (default: the file's outputs.directory, else ./out)"),
         Arg("--set", metavar="KEY=VALUE", action="append", default=[],
             help="overrides a dotted key of the file (a YAML value), e.g. --set scene.fluidity=0.2; repeatable"))
def run_command(args) -> int:
    from . import scenefile
    spec = _scene(args.scene)
    if args.set:
        spec = spec.with_overrides(_overrides(args.set))
    result = scenefile.run(spec, progress=not args.quiet, out_dir=args.out)
    s = result.summary()
    log.info("%s: %d steps in %.2f s, %.1f steps/s in contact, worst mass drift %.2e; wrote %d files",
             spec.name, s["steps"], s["seconds"], s["steps_per_second_in_contact"], s["worst_mass_drift"],
             len(result.outputs))
    return EXIT_OK


def _overrides(pairs: Sequence[str]) -> dict[str, Any]:
    import yaml
    overrides = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or not key:
            raise UsageError(f"--set takes KEY=VALUE, got {pair!r}")
        overrides[key] = yaml.safe_load(value)
    return overrides


@command("validate", "checks a scene file against its schema and the engine; writes nothing",
         Arg("scene", help="a scene file (.yaml, .yml or .json)"))
def validate_command(args) -> int:
    from ._scenerun import total_steps
    spec = _scene(args.scene)
    print(f"{args.scene}: valid: {len(spec.clay.shapes)} shapes, {len(spec.scene.tools)} tools, "
          f"{len(spec.actions)} actions ({total_steps(spec)} steps)")
    return EXIT_OK


@command("view", "serves a live viewer of a scene file in the browser (viser)",
         Arg("scene", help="a scene file (.yaml, .yml or .json)"),
         Arg("--host", default="127.0.0.1", help="address to listen on (default 127.0.0.1: this machine only)"),
         Arg("--port", type=int, default=8080, help="port (default 8080)"),
         Arg("--no-play", action="store_true", help="do not play the file's actions on start"))
def view_command(args) -> int:
    from .viewer import view
    viewer = view(_scene(args.scene), host=args.host, port=args.port, play=not args.no_play)
    log.info("viewer at http://%s:%d (Ctrl-C stops it)", args.host, viewer.port)
    viewer.serve_forever()
    return EXIT_OK


@command("mesh", "writes the iso-surface of a .vdb as a mesh file (.obj, .ply, .stl, .glb, .usda, .usdc, .usd)",
         Arg("input", help="a .vdb written by Clay.save"), Arg("output", help="the mesh file"),
         Arg("--iso", type=float, help="iso value (default: the clay's)"),
         Arg("--adaptivity", type=float, default=0.0, help="in [0, 1]: merges flat regions"),
         Arg("--up-axis", choices=("z", "y"), help="default: each format's (upright in Blender)"),
         Arg("--scale", type=float, default=1.0, help="world units to the file's units"))
def mesh_command(args) -> int:
    clay = _vdb(args.input)
    mesh = clay.mesh(iso=args.iso, adaptivity=args.adaptivity)
    mesh.save(args.output, up_axis=args.up_axis, scale=args.scale)
    log.info("wrote %s: %d vertices, %d triangles", args.output, len(mesh.vertices), len(mesh.faces))
    return EXIT_OK


@command("render", "writes a shaded PNG picture of a .vdb",
         Arg("input", help="a .vdb written by Clay.save"), Arg("output", help="the .png"),
         Arg("--width", type=int, default=640), Arg("--height", type=int, default=480),
         Arg("--direction", type=float, nargs=3, default=(0.3, -1.0, 0.25), metavar=("X", "Y", "Z"),
             help="where the camera looks from, towards the clay's centre"))
def render_command(args) -> int:
    from . import Camera, render
    clay = _vdb(args.input)
    bounds = clay.bounds()
    if bounds is None:
        raise UsageError(f"{args.input!r} holds no matter: nothing to draw")
    camera = Camera.framing(*bounds, width=args.width, height=args.height, direction=tuple(args.direction))
    render(clay, args.output, camera, width=args.width, height=args.height)
    log.info("wrote %s", args.output)
    return EXIT_OK


@command("info", "prints what a .vdb holds: voxel size, iso, bounds, mass, voxels and memory",
         Arg("input", help="a .vdb written by Clay.save"), Arg("--json", action="store_true", help="as JSON"))
def info_command(args) -> int:
    clay = _vdb(args.input)
    bounds = clay.bounds()
    info = {"file": args.input, "voxel_size": clay.voxel_size, "iso": clay.iso, "mass": clay.mass(),
            "bounds": None if bounds is None else [list(bounds[0]), list(bounds[1])], **clay.statistics()}
    if args.json:
        print(json.dumps(info, indent=1))
    else:
        for key, value in info.items():
            print(f"{key}: {value}")
    return EXIT_OK


@command("sweep", "runs a scene over every combination of a sweep file's values as Dask tasks; writes a table "
         "and plots (speed against error, the Pareto front)",
         Arg("sweep", help="a sweep file (.yaml): scene, vary, collect, reference, output, cache"),
         Arg("--scheduler", metavar="ADDRESS", default=None,
             help="an existing Dask scheduler (default: DASK_SCHEDULER_ADDRESS, else an embedded LocalCluster)"),
         Arg("--workers", type=int, default=None, help="the embedded LocalCluster's worker processes (default: "
             "one per core)"),
         Arg("--no-cache", action="store_true", help="neither read nor write the cache of finished runs"))
def sweep_command(args) -> int:
    from .sweep import main
    if args.workers is not None and args.workers < 1:
        raise UsageError(f"--workers must be at least 1, got {args.workers}")
    return main(args)


def parser() -> argparse.ArgumentParser:
    """The parser of every registered subcommand, each with --quiet and --verbose."""
    from . import __version__
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("-q", "--quiet", action="store_true", help="no progress bar, warnings and errors only")
    common.add_argument("-v", "--verbose", action="store_true", help="log every step")
    top = argparse.ArgumentParser(prog="vdbclay", description="Virtual clay on a sparse OpenVDB grid.",
                                  epilog="Exit codes: 0 done, 2 bad usage or bad input file, 1 failure.")
    top.add_argument("--version", action="version", version=f"vdbclay {__version__}")
    subparsers = top.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for cmd in COMMANDS.values():
        sub = subparsers.add_parser(cmd.name, help=cmd.help, description=cmd.help, parents=[common])
        for arg in cmd.arguments:
            sub.add_argument(*arg.names, **arg.options)
        sub.set_defaults(function=cmd.function)
    return top


def _configure_logging(args):
    level = logging.WARNING if args.quiet else logging.DEBUG if args.verbose else logging.INFO
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("vdbclay: %(message)s"))
    root = logging.getLogger("vdbclay")
    root.handlers[:] = [handler]
    root.setLevel(level)
    root.propagate = False


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Runs the command line; returns its exit code (the console script exits with it)."""
    try:
        args = parser().parse_args(argv)
    except SystemExit as done:  # bad usage (argparse printed why: 2), or --help / --version (0)
        return int(done.code or 0)
    _configure_logging(args)
    try:
        return args.function(args)
    except (UsageError, ValueError, FileNotFoundError) as error:
        # A SceneFileError is a ValueError; so is the engine's word on a bad argument.
        print(f"vdbclay {args.command}: {error}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print(f"vdbclay {args.command}: interrupted", file=sys.stderr)
        return EXIT_FAILURE
    except Exception as error:  # noqa: BLE001 (any other failure of a run is exit code 1, with its type)
        log.debug("failure", exc_info=True)
        print(f"vdbclay {args.command}: failed: {type(error).__name__}: {error}", file=sys.stderr)
        return EXIT_FAILURE


if __name__ == "__main__":
    sys.exit(main())
