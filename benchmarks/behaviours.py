"""The clay's behaviours that the issue "Clay that behaves like clay" asks for, each measured on a
scene of its own through the public API and held against its target: a piece carried rigidly, the
rim of a press, folds, the size of sculpted solids, the bend's smooth side. The volume, the densest
cell and the bend's distance to its reference are the scenario runs' own figures (the scenarios
table), read here, not measured again. Nothing here is a timing.

Every measurement returns a dict of figures with `met` (its target held); `rows(results)` makes
them the report's rows."""

from __future__ import annotations

import math
import os
import pathlib
import tempfile

import numpy as np

from vdbclay import Clay, Scene, Tool

from .scenarios import DEFAULT_CAP, DEFAULT_THRESHOLD

# A quarter voxel a step, the pace of every scene of the suite.
PACE = 0.25


def _dense(clay: Clay, pad: int = 2):
    """The clay's densities over its bounds and the index of the array's first cell."""
    h = clay.voxel_size
    lo, hi = clay.bounds()
    lo_i = tuple(int(math.floor(v / h)) - pad for v in lo)
    hi_i = tuple(int(math.ceil(v / h)) + pad for v in hi)
    return np.asarray(clay.to_dense(lo_i, hi_i), dtype=np.float64), np.asarray(lo_i)


# --- A piece carried rigidly ------------------------------------------------------------------

def _ball_figures(clay: Clay) -> dict:
    """The share of the matter in cells at or above iso, the extent (cells) of those cells per
    axis, and the densest cell."""
    values, _ = _dense(clay)
    inside = values >= clay.iso
    cells = np.nonzero(inside)
    extent = [int(c.max() - c.min() + 1) for c in cells]
    return dict(inside=float(values[inside].sum() / values.sum()), extent=extent, densest=float(values.max()))


def rigid_push(radius: float = 20.0, pusher: float = 5.0, steps: int = 32) -> dict:
    """A ball no support or fixed cell holds, pushed along x by a sphere `steps` quarter voxels
    with the default settings: it should move as a whole and keep its shape (>= 97% of its matter
    inside the iso surface, its extent within a voxel of the start's, its densest cells >= 0.99)."""
    clay = Clay()
    clay.add_sphere((0.0, 0.0, 0.0), radius)
    scene = Scene(clay)
    x0 = -(radius + pusher) + 0.5
    tool = scene.add_tool(Tool.sphere(pusher), position=(x0, 0.0, 0.0))
    start = _ball_figures(clay)
    for i in range(1, steps + 1):
        scene.move_tool(tool, position=(x0 + PACE * i, 0.0, 0.0))
    end = _ball_figures(clay)
    grew = [b - a for a, b in zip(start["extent"], end["extent"])]
    met = end["inside"] >= 0.97 and max(map(abs, grew)) <= 1 and end["densest"] >= 0.99
    return dict(behaviour="rigid push", radius=radius, pusher=pusher, steps=steps, inside_start=start["inside"],
                inside_end=end["inside"], extent_change=grew, densest=end["densest"], met=bool(met))


# --- A press into a slab ----------------------------------------------------------------------

def top_heights(values: np.ndarray, iso: float) -> np.ndarray:
    """The height (cells from the array's first z) of each column's uppermost iso crossing,
    interpolated linearly as marching cubes places it; -inf where the column has none."""
    above = values >= iso
    crossing = above[:, :, :-1] & ~above[:, :, 1:]
    k = values.shape[2] - 2 - np.argmax(crossing[:, :, ::-1], axis=2)
    a = np.take_along_axis(values, k[..., None], 2)[..., 0]
    b = np.take_along_axis(values, k[..., None] + 1, 2)[..., 0]
    return np.where(crossing.any(axis=2), k + (a - iso) / np.where(a > b, a - b, 1.0), -np.inf)


# The slab of the press: 63 x 63 x 16 voxels on a table (a static box), its bottom layer fixed;
# a finger of radius 5 pressed 4 voxels in: the engine's press test (Scene.PressInFluidClay...,
# on a slab 31 wide) with the fixed base the issue asks for, on a slab wide enough that the rim
# stays on it: on one 31 wide the capsule's rim reached its ends and 12% of the matter it moved
# went down the slab's sides (docs/design.md).
SLAB_HALF, SLAB_TOP, FINGER, PRESS_DEPTH = 31.5, 15.5, 5.0, 4.0
_COLUMNS = ((-31, -31, -2), (31, 31, 30))
TABLE_HALF = 40.0


def _finger(kind: str):
    """The pressing tool in its own frame (lowest point at z = -FINGER) and the distance of a
    column (x, y) from the axis of its footprint: a sphere, or a capsule lying along x."""
    if kind == "sphere":
        return Tool.sphere(FINGER), lambda x, y: np.hypot(x, y)
    half = FINGER
    return (Tool.capsule((-half, 0.0, 0.0), (half, 0.0, 0.0), FINGER),
            lambda x, y: np.hypot(np.maximum(np.abs(x) - half, 0.0), y))


def _slab_scene(fluidity: float, tool, pushes_stop: bool = True, fill_first: bool | None = None):
    clay = Clay()
    clay.add_box((-SLAB_HALF, -SLAB_HALF, -0.5), (SLAB_HALF, SLAB_HALF, SLAB_TOP))
    scene = Scene(clay, fluidity=fluidity)
    scene.layers["large_scale_displacement"].params["pushes_stop_at_supports"] = pushes_stop
    if fill_first is not None:
        scene.layers["mass_conservation"].params["fill_first"] = fill_first
    scene.add_tool(Tool.box((-TABLE_HALF, -TABLE_HALF, -4.0), (TABLE_HALF, TABLE_HALF, -0.5)), static=True)
    scene.fix_box((-TABLE_HALF, -TABLE_HALF, -0.5), (TABLE_HALF, TABLE_HALF, 0.5))
    finger = scene.add_tool(tool, position=(0.0, 0.0, SLAB_TOP + FINGER + 0.5))
    return clay, scene, finger


def _heights(clay: Clay) -> np.ndarray:
    return top_heights(_column_densities(clay), clay.iso) + _COLUMNS[0][2]


def _column_densities(clay: Clay) -> np.ndarray:
    return np.asarray(clay.to_dense(*_COLUMNS), dtype=np.float64)


def press(kind: str = "sphere", fluidity: float = 1.0, pushes_stop: bool = True,
          fill_first: bool | None = None) -> dict:
    """The finger pressed PRESS_DEPTH voxels into the slab, a quarter voxel a step, default
    settings but the fluidity (and, with pushes_stop False, the paper's k-rule in layer 1; with
    fill_first, mass conservation's fill_first set, None: its default). The
    surface beside it should rise (> 0.5 voxel within one finger radius of the dent's edge) and
    the rim hold >= 95% of the dent's volume (the iso surface's rise and fall summed over the
    slab's columns). Beside it, by matter: of what left the columns below the slab's old top,
    the share that lies above it in the columns (the rest left through the slab's sides); the
    iso surface does not show the rim's cells below the iso value."""
    tool, footprint = _finger(kind)
    clay, scene, finger = _slab_scene(fluidity, tool, pushes_stop, fill_first)
    before, matter_before = _heights(clay), _column_densities(clay)
    z = SLAB_TOP + FINGER + 0.5
    while z - PACE >= SLAB_TOP + FINGER - PRESS_DEPTH - 1e-9:
        z -= PACE
        scene.move_tool(finger, position=(0.0, 0.0, z))
    change = _heights(clay) - before
    (x0, y0, _), (x1, y1, _) = _COLUMNS
    x, y = np.meshgrid(np.arange(x0, x1 + 1), np.arange(y0, y1 + 1), indexing="ij")
    edge = math.sqrt(FINGER**2 - (FINGER - PRESS_DEPTH) ** 2)  # the dent's radius at the surface
    beside = (footprint(x, y) > edge) & (footprint(x, y) <= edge + FINGER)
    dent, rim = float(-change[change < 0].sum()), float(change[change > 0].sum())
    rise = float(change[beside].max())
    moved = _column_densities(clay) - matter_before
    above = int(math.ceil(SLAB_TOP)) - _COLUMNS[0][2]  # the first layer of cells above the old top
    left, risen = float(-moved[:, :, :above].sum()), float(moved[:, :, above:].sum())
    return dict(behaviour="press", kind=kind, fluidity=fluidity, fill_first=fill_first, rise_beside=rise, dent_volume=dent, rim_volume=rim,
                rim_over_dent=rim / dent if dent > 0 else float("nan"), centre_depth=float(-change[-x0, -y0]),
                matter_left=left, matter_risen=risen, risen_over_left=risen / left if left > 0 else float("nan"),
                rise_met=bool(rise > 0.5), rim_met=bool(dent > 0 and rim >= 0.95 * dent))


# --- Folds -----------------------------------------------------------------------------------

# The folds example (examples/paper_folds_prints.py, after §5.3): a sphere of radius 12 fixed at
# its centre, a finger of radius 4 moved along it and into it, 80 steps of a quarter voxel in x.
FOLD_SPHERE, FOLD_FINGER, FOLD_PATH, FOLD_STEPS = 12.0, 4.0, ((-18.0, 0.0, 8.0), (2.0, 0.0, 5.6)), 80
# A crease: a region of at least CREASE_VERTICES mesh vertices each lying CREASE_DEPTH voxel or
# more below the mean of its neighbours (after CREASE_SMOOTHING passes of averaging, which take
# marching cubes' facets away: an undeformed sphere of radius 12 then lies 0.03 voxel above).
CREASE_DEPTH, CREASE_VERTICES, CREASE_SMOOTHING = 0.05, 10, 2


def _edges(faces: np.ndarray) -> np.ndarray:
    pairs = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    return np.unique(np.sort(pairs, axis=1), axis=0)


def _neighbour_mean(values: np.ndarray, edges: np.ndarray, with_self: bool = False) -> np.ndarray:
    total = values.copy() if with_self else np.zeros_like(values)
    count = np.full(len(values), 1.0 if with_self else 0.0)
    np.add.at(total, edges[:, 0], values[edges[:, 1]])
    np.add.at(total, edges[:, 1], values[edges[:, 0]])
    np.add.at(count, edges.ravel(), 1.0)
    return total / np.maximum(count, 1.0).reshape((-1,) + (1,) * (values.ndim - 1))


def _concavity(vertices: np.ndarray, faces: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """How far (voxels) each vertex lies below the mean of its neighbours along its outward
    normal: > 0 in a hollow or a crease, < 0 on a convex surface."""
    normals = np.zeros_like(vertices)
    corners = vertices[faces]
    face_normals = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])  # area-weighted
    for k in range(3):
        np.add.at(normals, faces[:, k], face_normals)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True) + 1e-30
    concavity = ((_neighbour_mean(vertices, edges) - vertices) * normals).sum(axis=1)
    for _ in range(CREASE_SMOOTHING):
        concavity = _neighbour_mean(concavity, edges, with_self=True)
    return concavity


def _region_sizes(mask: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """The vertex counts of the connected regions of the masked vertices (labels spread along
    the edges until they settle)."""
    label = np.where(mask, np.arange(len(mask)), -1)
    inner = edges[mask[edges[:, 0]] & mask[edges[:, 1]]]
    while len(inner):
        lowest = np.minimum(label[inner[:, 0]], label[inner[:, 1]])
        new = label.copy()
        np.minimum.at(new, inner[:, 0], lowest)
        np.minimum.at(new, inner[:, 1], lowest)
        if (new == label).all():
            break
        label = new
    return np.unique(label[mask], return_counts=True)[1]


def _segment_distance(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    t = np.clip((points - a) @ (b - a) / float((b - a) @ (b - a)), 0.0, 1.0)
    return np.linalg.norm(points - (a + t[:, None] * (b - a)), axis=1)


def creases(clay: Clay, exclude=None) -> int:
    """The concave creases of the clay's mesh (regions as defined above), leaving out the
    vertices within `exclude` = (a, b, radius) of the segment a-b: where a tool passed, its own
    print."""
    mesh = clay.mesh()
    vertices, faces = np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int64)
    edges = _edges(faces)
    mask = _concavity(vertices, faces, edges) >= CREASE_DEPTH
    if exclude is not None:
        a, b, radius = exclude
        mask &= _segment_distance(vertices, np.asarray(a, float), np.asarray(b, float)) > radius
    sizes = _region_sizes(mask, edges)
    return int((sizes >= CREASE_VERTICES).sum())


def folds() -> dict:
    """The folds example's scene: the creases of the pressed sphere beyond the finger's own print
    (within its radius + 1.5 voxels of its path), against those of the undeformed sphere."""
    clay = Clay()
    clay.add_sphere((0.0, 0.0, 0.0), FOLD_SPHERE)
    undeformed = creases(clay)
    scene = Scene(clay)
    scene.fix_box((-3.0, -3.0, -3.0), (3.0, 3.0, 3.0))
    start, end = (np.asarray(p) for p in FOLD_PATH)
    finger = scene.add_tool(Tool.sphere(FOLD_FINGER), position=tuple(start))
    for i in range(1, FOLD_STEPS + 1):
        scene.move_tool(finger, position=tuple(start + (end - start) * i / FOLD_STEPS))
    # The finger's own print: the creases along the floor of the groove it leaves lie up to 1.2
    # voxels beyond its radius from its path (measured on this scene), so 1.5 leaves them out.
    found = creases(clay, exclude=(start, end, FOLD_FINGER + 1.5))
    return dict(behaviour="folds", creases=found, creases_undeformed=undeformed,
                met=bool(found >= 2 and undeformed == 0))


# --- Sculpted solids --------------------------------------------------------------------------

# name -> (sculpt it at offset o with size r, its exact volume): a box of 2r x 1.5r x r and a
# capsule whose axis is 2.09r long, as the engine's tests of the surface edge.
SOLIDS = {
    "sphere": (lambda clay, o, r: clay.add_sphere(tuple(o), r), lambda r: 4.0 / 3.0 * math.pi * r**3),
    "box": (lambda clay, o, r: clay.add_box(tuple(o - (r, 0.75 * r, 0.5 * r)), tuple(o + (r, 0.75 * r, 0.5 * r))),
            lambda r: 3.0 * r**3),
    "capsule": (lambda clay, o, r: clay.add_capsule(tuple(o - (r, 0.3 * r, 0.0)), tuple(o + (r, 0.3 * r, 0.0)), r),
                lambda r: 4.0 / 3.0 * math.pi * r**3 + math.pi * r**2 * 2.0 * r * math.sqrt(1.09)),
}
RADII = (5.0, 10.0, 20.0, 40.0)
EDGES = ("centred", "surface")


def _exact_distance(solid: str, o: np.ndarray, r: float, points: np.ndarray) -> np.ndarray:
    """The solid's signed (Euclidean) distance at `points` (..., 3), as SOLIDS places it."""
    if solid == "sphere":
        return np.linalg.norm(points - o, axis=-1) - r
    if solid == "box":
        q = np.abs(points - o) - np.array([r, 0.75 * r, 0.5 * r])
        return np.linalg.norm(np.maximum(q, 0.0), axis=-1) + np.minimum(q.max(axis=-1), 0.0)
    a, b = o - (r, 0.3 * r, 0.0), o + (r, 0.3 * r, 0.0)
    t = np.clip((points - a) @ (b - a) / np.dot(b - a, b - a), 0.0, 1.0)
    return np.linalg.norm(points - (a + t[..., None] * (b - a)), axis=-1) - r


def exact_distance_error(solid: str, o: np.ndarray, r: float) -> float:
    """Marching cubes' own error on the solid (its floor for any soft edge): the mesh volume of
    densities linear in the exact distance over a band far wider than a voxel, so that the
    interpolation along every edge of the grid is exact, against the exact solid's volume."""
    half = {"sphere": (1.0, 1.0, 1.0), "box": (1.0, 0.75, 0.5), "capsule": (2.0, 1.3, 1.0)}[solid]
    reach = [int(math.ceil(f * r)) + 6 for f in half]  # the solid's half extents and a margin
    axes = [np.arange(-n, n + 1) for n in reach]
    points = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).astype(float)
    values = np.clip(0.6 - 0.1 * _exact_distance(solid, o, r, points), 0.0, 8.0).astype(np.float32)
    clay = Clay.from_dense(values, 1.0, tuple(-n for n in reach), 0.6)
    return clay.mesh().volume() / SOLIDS[solid][1](r) - 1.0


def sculpted(solid: str, edge: str, radius: float, placements: int = 3, seed: int = 11,
             with_floor: bool = False) -> dict:
    """The solid sculpted at `placements` random sub-voxel offsets: the worst mesh volume error
    against the exact solid (target: within 1%) and the mass over the solid's volume (its range);
    with_floor: also the worst error of its exact distance meshed at the same placements."""
    add, volume = SOLIDS[solid]
    exact = volume(radius)
    # Its own placements for each solid and radius, the same at every run.
    rng = np.random.default_rng([seed, int(radius), list(SOLIDS).index(solid)])
    errors, floors, masses = [], [], []
    for _ in range(placements):
        clay = Clay()
        clay.sculpt_edge = edge
        o = rng.uniform(0.0, 1.0, 3)
        add(clay, o, radius)
        errors.append(clay.mesh().volume() / exact - 1.0)
        masses.append(clay.mass() / exact)
        if with_floor:
            floors.append(exact_distance_error(solid, o, radius))
    worst = max(errors, key=abs)
    floor = 100.0 * max(floors, key=abs) if floors else None
    return dict(solid=solid, edge=edge, radius=radius, placements=placements, worst_error_pct=100.0 * worst,
                exact_distance_error_pct=floor, mass_over_volume=[min(masses), max(masses)],
                met=bool(abs(worst) <= 0.01))


def sculpted_all(radii=RADII, placements: int = 3) -> dict:
    """A task: sculpted() for every solid, sculpt edge and radius."""
    return dict(behaviour="sculpted",
                solids=[sculpted(solid, edge, r, placements, with_floor=edge == "surface")
                        for solid in SOLIDS for edge in EDGES for r in radii])


# --- The bend's side --------------------------------------------------------------------------

# Columns over which a period-2 component is looked for: over 8, the noise of a smooth face (its
# crossings advancing by 0.2 to 0.45 voxel at random) already reached the target.
ZIGZAG_WINDOW = 16
ZIGZAG_TARGET = 0.05  # voxels


def side_crossings(values: np.ndarray, iso: float, z: int, sign: int) -> np.ndarray:
    """Column by column along x, the y (cells from the array's first y) of the iso crossing of the
    side face at height z: the +y face (sign 1) or the -y face (sign -1)."""
    plane = values[:, :, z][:, :, None].transpose(0, 2, 1)  # (x, 1, y): a column per x
    if sign > 0:
        return top_heights(plane, iso)[:, 0]
    return values.shape[1] - 1 - top_heights(plane[:, :, ::-1], iso)[:, 0]


def period_two(y: np.ndarray, window: int = ZIGZAG_WINDOW) -> float:
    """The largest amplitude (voxels) of a period-2 zigzag over `window` consecutive columns: the
    alternating mean of each column's offset from the midpoint of its neighbours. A smooth profile
    gives about 0 (its offsets change slowly and cancel); crossings advancing alternately by a and
    b voxels give |a - b| / 2."""
    offsets = y[1:-1] - 0.5 * (y[:-2] + y[2:])
    alternating = offsets * (-1.0) ** np.arange(len(offsets))
    sums = np.convolve(alternating, np.ones(window) / window, mode="valid")
    return float(np.abs(sums).max()) if len(sums) else float("nan")


def zigzag(clay: Clay, n: int) -> dict:
    """B(n)'s final shape (voxel size 1/n): the period-2 amplitude of the iso crossing along the
    bar's two side faces at mid-height, over the columns between the fixed end and the tool (two
    voxels clear of each), and the crossings' mean advance on even and odd columns."""
    values, lo = _dense(clay)
    x = np.arange(values.shape[0]) + lo[0]
    # bend(n): the first n/8 columns are fixed; the tool (radius n/16) starts n/16 + 1 voxels
    # from the free end, so it reaches down to column n/2 - n/8 - 1.
    span = (x > -n / 2 + n / 8 + 2) & (x < n / 2 - n / 8 - 3)
    faces = {}
    for name, sign in (("+y", 1), ("-y", -1)):
        y = side_crossings(values, clay.iso, -lo[2], sign)[span]
        advance = np.diff(y)
        faces[name] = dict(amplitude=period_two(y), advance_even=float(advance[::2].mean()),
                           advance_odd=float(advance[1::2].mean()))
    worst = max(f["amplitude"] for f in faces.values())
    return dict(n=n, columns=int(span.sum()), faces=faces, amplitude=worst, met=bool(worst <= ZIGZAG_TARGET))


def zigzag_of_run(run: dict | None) -> dict:
    """A task: zigzag() of a B run's final shape, which comes as .vdb bytes."""
    if run is None:
        raise ValueError("the bend's run failed: it has no final shape to measure")
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "bend.vdb")
        pathlib.Path(path).write_bytes(run["vdb"])
        return dict(zigzag(Clay.load(path), run["n"]), behaviour="zigzag", scenario=run["scenario"])


# --- The report's rows ------------------------------------------------------------------------

def _status(met, missed=()) -> str:
    if met is None:
        return "not measured"
    return "met" if met else "missed" + (": " + ", ".join(missed) if missed else "")


def _measured(results, behaviour: str, **match) -> list:
    """The behaviours' figures of one kind (and parameters), those that did not fail."""
    return [b for b in results.get("behaviours", []) if b and "error" not in b and b.get("behaviour") == behaviour
            and all(b.get(k) == v for k, v in match.items())]


def _scenario_runs(results, names=("P", "B", "H"), sizes=None, whole=False) -> list:
    runs = [r for r in results.get("runs", []) if r and "error" not in r and r["scenario"] in names
            and (sizes is None or r["n"] in sizes) and not (whole and r.get("partial"))]
    return sorted(runs, key=lambda r: ("PBH".index(r["scenario"]), r["n"]))


def _label(r) -> str:
    return f"{r['scenario']}({r['n']})" + (" partial" if r.get("partial") else "")


def _rigid_rows(results) -> list:
    target = ("Rigid push with no support, 32 quarter-voxel steps: >= 97% of the matter inside the iso surface, the "
              "iso extent within 1 voxel of the start, the densest cells >= 0.99")
    b = next(iter(_measured(results, "rigid push")), None)
    if b is None:
        return [(target, "-", _status(None), "")]
    figures = (f"inside {b['inside_end']:.4f} (start {b['inside_start']:.4f}); extent change x / y / z "
               + " / ".join(str(g) for g in b["extent_change"]) + f" voxels; densest {b['densest']:.3f}")
    scene = (f"a ball of radius {b['radius']:g} voxels, no support or fixed cell, pushed along x by a sphere of radius "
             f"{b['pusher']:g}, {b['steps']} steps of {PACE} voxel; default settings (rigid_whole_voxels on)")
    return [(target, figures, _status(b["met"]), scene)]


_SLAB = (f"a slab {2 * SLAB_HALF:g} x {2 * SLAB_HALF:g} x {SLAB_TOP + 0.5:g} voxels on a table (a static box), its "
         f"bottom layer fixed; a sphere of radius {FINGER:g}, or a capsule of radius {FINGER:g} lying along x (axis "
         f"{2 * FINGER:g} long), pressed {PRESS_DEPTH:g} voxels in, {PACE} a step; default settings but the fluidity")


def _press_figures(presses, figure) -> str:
    return "; ".join(f"{b['kind']} {figure(b)}" for b in presses)


def _press_rows(results) -> list:
    dry, fluid = (_measured(results, "press", fluidity=f, fill_first=None) for f in (1.0, 0.1))
    paper = {f: _measured(results, "press", fluidity=f, fill_first=False) for f in (1.0, 0.1)}
    rows = []
    rise = lambda b: f"{b['rise_beside']:+.2f} voxel (centre {b['centre_depth']:.2f} down)"  # noqa: E731
    rows.append(("Dry press (fluidity 1): the surface beside the tool rises > 0.5 voxel within one tool radius of "
                 "the dent's edge", _press_figures(dry, rise) + (f" (fluid 0.1: {_press_figures(fluid, rise)})"
                                                                   if fluid else ""),
                 _status(all(b["rise_met"] for b in dry) if dry else None,
                         [b["kind"] for b in dry if not b["rise_met"]]), _SLAB))
    share = lambda b: (f"rim / dent {b['rim_over_dent']:.2f} ({b['rim_volume']:.0f} / "  # noqa: E731
                       f"{b['dent_volume']:.0f} voxels; by matter {b['risen_over_left']:.2f} above the old top)"
                       if "risen_over_left" in b else f"rim / dent {b['rim_over_dent']:.2f} ({b['rim_volume']:.0f} / "
                       f"{b['dent_volume']:.0f} voxels)")
    for label, presses, f in (("dry (fluidity 1)", dry, 1.0), ("fluid (fluidity 0.1)", fluid, 0.1)):
        figures = _press_figures(presses, share)
        if paper[f]:
            figures += (f"; with fill_first off (the paper's rule for excess with no route): "
                        f"{_press_figures(paper[f], share)}")
        rows.append((f"Press, {label}: the rim holds >= 95% of the dent's volume", figures,
                     _status(all(b["rim_met"] for b in presses) if presses else None,
                             [b["kind"] for b in presses if not b["rim_met"]]), _SLAB))
    return rows


def _folds_rows(results) -> list:
    target = "Folds: a fixed sphere pressed by a tool shows folds (concave creases beyond the tool's own print)"
    b = next(iter(_measured(results, "folds")), None)
    if b is None:
        return [(target, "-", _status(None), "")]
    return [(target, f"{b['creases']} creases (the undeformed sphere: {b['creases_undeformed']})", _status(b["met"]),
             f"the folds example: a sphere of radius {FOLD_SPHERE:g} voxels fixed at its centre (a 6-voxel cube), a "
             f"finger of radius {FOLD_FINGER:g} moved from {FOLD_PATH[0]} to {FOLD_PATH[1]} in {FOLD_STEPS} steps, "
             f"default settings (dry); a crease: >= {CREASE_VERTICES} connected mesh vertices each >= {CREASE_DEPTH} "
             f"voxel below its neighbours' mean ({CREASE_SMOOTHING} smoothing passes), farther than the finger's "
             f"radius + 1.5 from its path; target: >= 2 where the undeformed sphere has none")]


def _range(values, digits=3) -> str:
    lo, hi = (f"{v:.{digits}f}" for v in values)
    return lo if lo == hi else f"{lo}-{hi}"


def _sculpt_rows(results) -> list:
    b = next(iter(_measured(results, "sculpted")), None)
    if b is None:
        return [("Sculpted sphere, box and capsule: mesh volume within 1% of the exact solid", "-", _status(None), "")]
    rows = []
    for solid in SOLIDS:
        for edge in EDGES:
            cells = [c for c in b["solids"] if c["solid"] == solid and c["edge"] == edge]
            radii = ", ".join(f"{c['radius']:g}" for c in cells)
            figures = ("volume error " + ", ".join(f"r {c['radius']:g}: {c['worst_error_pct']:+.2f}%{_floor(c)}"
                                                    for c in cells)
                       + "; mass / volume " + ", ".join(_range(c["mass_over_volume"]) for c in cells))
            rows.append((f'Sculpted {solid}, sculpt edge "{edge}": mesh volume within 1% of the exact solid at any '
                         f"sub-voxel placement, radius {radii} voxels", figures,
                         _status(all(c["met"] for c in cells), [f"r {c['radius']:g}" for c in cells if not c["met"]]),
                         _sculpt_scene(solid, cells)))
    return rows


def _floor(cell) -> str:
    floor = cell.get("exact_distance_error_pct")
    return "" if floor is None else f" (exact distance {floor:+.2f}%)"


def _sculpt_scene(solid, cells) -> str:
    shape = {"sphere": "a sphere of radius r", "box": "a box 2r x 1.5r x r",
             "capsule": "a capsule of radius r, its axis 2.09r long"}[solid]
    return (f"{shape} sculpted into an empty clay (voxel size 1) at {cells[0]['placements']} random sub-voxel "
            "offsets; worst error of the placements against the exact solid's volume; the mass's range over them; "
            "exact distance: marching cubes' own error at those placements (densities linear in the exact "
            "distance, the floor of any soft edge that follows the distance)")


_RUNS = (f"the scenario runs of the scenarios table (default settings: threshold {DEFAULT_THRESHOLD}, "
         f"cap {DEFAULT_CAP:.0e}".replace("+0", "") + ")")


def _volume_rows(results) -> list:
    runs = _scenario_runs(results, sizes=(64, 128), whole=True)
    target = "|mesh volume change| <= 1% on P, B and H at n = 64 and 128"
    figures = ", ".join(f"{_label(r)} {r['volume_change_pct']:+.2f}%" for r in runs) or "-"
    missed = [_label(r) for r in runs if abs(r["volume_change_pct"]) > 1.0]
    return [(target, figures, _status(not missed if runs else None, missed),
             _RUNS + ", pressed to the end; final mesh against the initial mesh")]


def _density_rows(results) -> list:
    runs = _scenario_runs(results)
    figures = ", ".join(f"{_label(r)} {r['max_density_worst']:.3f}" for r in runs) or "-"
    rows = []
    for target, bound in (("No cell above 1.05 at the end of any step, on P, B, H at every n run", lambda r: 1.05),
                          ("No cell above the threshold + 0.01 once the step's layers settled, on P, B, H at every "
                           "n run", lambda r: r["threshold"] + 0.01)):
        missed = [_label(r) for r in runs if r["max_density_worst"] > bound(r) + 1e-9]
        rows.append((target, "densest cell at the end of any step: " + figures,
                     _status(not missed if runs else None, missed),
                     _RUNS + "; a step ends after its layers settled (settle_later_changes on, the default), so both "
                     "targets read the same figure"))
    return rows


def _bend_rows(results) -> list:
    bend_n = results.get("plan", {}).get("bend_n", 128)
    r = next(iter(_scenario_runs(results, ("B",), (bend_n,), whole=True)), None)
    r = r if r and "hausdorff_pct" in r else None
    rows = [(f"B({bend_n}): Hausdorff distance to the reference <= 2% of the diagonal",
             f"{r['hausdorff_pct']:.3f}%" if r else "-", _status(r["hausdorff_pct"] <= 2.0 if r else None),
             f"the scenarios table's B({bend_n}) against its reference at n = {r['reference_n']}" if r else "")]
    z = next(iter(_measured(results, "zigzag")), None)
    sides = {"+y": "+y face (away from the tool)", "-y": "-y face (the tool's side)"}
    figures = "-" if z is None else "; ".join(
        f"{sides[face]} amplitude {f['amplitude']:.3f} voxel (advances {f['advance_even']:.2f} / "
        f"{f['advance_odd']:.2f} on even / odd columns)" for face, f in z["faces"].items())
    rows.append((f"B({bend_n}): no period-2 zigzag on the bent side (iso crossing column by column)", figures,
                 _status(z["met"] if z else None),
                 "" if z is None else
                 f"the scenarios table's B({z['n']}) final shape: the iso crossing of each side face at mid-height, "
                 f"over the {z['columns']} columns between the fixed end and the tool; amplitude: the largest "
                 f"alternating mean, over {ZIGZAG_WINDOW} columns, of a column's offset from its neighbours' "
                 f"midpoint (advances alternating by a and b give |a - b| / 2); target <= {ZIGZAG_TARGET} voxel"))
    return rows


def rows(results) -> list:
    """(target, figures, status, scene) rows of the report's behaviours section."""
    out = []
    for part in (_rigid_rows, _press_rows, _folds_rows, _volume_rows, _density_rows, _sculpt_rows, _bend_rows):
        out += part(results)
    return out
