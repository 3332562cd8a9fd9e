"""The meshcat scene of a world, its margins, grid, routes and a flown drone.

A :class:`Scene` is the ordered list of meshcat commands (msgpack blobs, exactly what meshcat's
``Visualizer`` sends its server), so the same scene goes to a live server
(:mod:`.server`) or to a self-contained HTML file (:mod:`.html`) without re-building it.

Scene tree (paths at the root of meshcat's tree)::

    /ground                      grey slab at z = 0
    /buildings/<name>            one mesh per building, coloured by height or kind
    /buildings/merged_<k>        large worlds: buildings merged per colour bin
    /margins/<name>|merged       translucent inflated volumes (per-building margin)
    /geofences/<i>               translucent red volumes (when the world has geofences)
    /constraints/<id>/<k>        airspace constraint volumes, coloured by restriction
    /levels/<i>_<alt>m           faint planes at the flight-level altitudes
    /grid/<i>_<alt>m             occupied cells as merged boxes, one mesh per level
    /routes/<planner>/tube|line  each route in its own colour
    /markers/start, /markers/goal
    /flight/trail                the flown path
    /drone                       quadrotor, animated along the trajectory (meshcat animation)
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import InputError
from ._names import node_name
from .inputs import Flight, as_flight, as_routes, check_in_frame

if TYPE_CHECKING:  # pragma: no cover
    from ..geometry.grid import OccupancyGrid
    from ..geometry.world import World
    from ..planners.base import PlanResult

#: Default triangle budget for buildings (+ margins) before meshes are replaced by boxes.
MAX_FACES = 400_000
#: Default number of merged boxes drawn for an occupancy grid before it is block-reduced.
MAX_GRID_BOXES = 20_000
#: Buildings drawn as separate tree nodes up to this count; above, merged per colour bin.
MAX_NODES = 300
#: Animation frames at most (the trajectory is resampled to stay below).
MAX_FRAMES = 3000

#: Distinct route colours (matplotlib tab10 without the grey), RGB in [0, 1].
ROUTE_COLORS = (
    (0.839, 0.153, 0.157), (0.122, 0.467, 0.706), (0.173, 0.627, 0.173), (0.580, 0.404, 0.741),
    (1.000, 0.498, 0.055), (0.549, 0.337, 0.294), (0.890, 0.467, 0.761), (0.737, 0.741, 0.133),
    (0.090, 0.745, 0.812),
)
#: Colours of element kinds other than plain buildings (``color_by="kind"``).
KIND_COLORS = {
    "building": (0.55, 0.60, 0.70), "helipad": (0.95, 0.80, 0.20), "airport": (0.85, 0.30, 0.85),
    "crowd": (0.95, 0.55, 0.15), "hospital": (0.95, 0.95, 0.95), "school": (0.40, 0.80, 0.40),
}
MARGIN_COLOR = (0.95, 0.40, 0.30)
GROUND_COLOR = (0.78, 0.78, 0.76)
LEVEL_COLOR = (0.35, 0.55, 0.95)
GRID_COLOR = (0.50, 0.50, 0.50)
DRONE_COLOR = (0.10, 0.10, 0.12)

RGB = tuple[float, float, float]


@dataclass(frozen=True, eq=False)
class Scene:
    """A built scene: meshcat commands plus what a caller may want to know about them.

    Attributes
    ----------
    commands
        msgpack-encoded meshcat commands in the order they must be applied.
    paths
        Scene-tree paths that received an object (e.g. ``/routes/astar2d/tube``).
    notes
        Human-readable messages: merging, decimation, skipped routes. Print them.
    bounds
        ``(xmin, ymin, zmin, xmax, ymax, zmax)`` (m) of what is drawn.
    building_colors
        Path -> RGB of each building mesh (for legends and the browser test).
    route_colors
        Route node name -> RGB.
    """

    commands: tuple[bytes, ...]
    paths: tuple[str, ...]
    notes: tuple[str, ...] = ()
    bounds: tuple[float, float, float, float, float, float] = (0, 0, 0, 1, 1, 1)
    building_colors: Mapping[str, RGB] = field(default_factory=dict)
    route_colors: Mapping[str, RGB] = field(default_factory=dict)
    n_faces: int = 0


# ----------------------------------------------------------------------------- helpers
def _hex(rgb: Sequence[float]) -> int:
    r, g, b = (int(round(255 * min(max(c, 0.0), 1.0))) for c in rgb[:3])
    return (r << 16) | (g << 8) | b


def _unique(name: str, used: set[str]) -> str:
    base, k = name, 2
    while name in used:
        name = f"{base}_{k}"
        k += 1
    used.add(name)
    return name


def height_color(h: float, hmin: float, hmax: float) -> RGB:
    """Colour (RGB in [0, 1]) of a building of height ``h`` (m) on the viridis scale."""
    from matplotlib import colormaps

    u = 0.5 if hmax - hmin < 1e-9 else (h - hmin) / (hmax - hmin)
    # 0.1..0.95 avoids viridis' near-black bottom, which reads as a shadow.
    c = colormaps["viridis"](0.1 + 0.85 * float(u))
    return (float(c[0]), float(c[1]), float(c[2]))


def offset_mesh(vertices: np.ndarray, faces: np.ndarray, margin: float) -> np.ndarray:
    """Vertices of a closed mesh pushed outward so that every face plane moves by ``margin``
    (m): a mitred offset (sharp corners), exact for boxes and vertical extrusions.

    Each vertex solves ``n_i . d = margin`` in the least-squares sense for the normals of its
    adjacent faces (pseudo-inverse, so a vertex inside a flat face moves along that normal).
    Vertices below the ground are clamped to z = 0 (a margin does not go underground).
    """
    v = np.asarray(vertices, dtype=float)
    f = np.asarray(faces, dtype=np.int64)
    if len(f) == 0 or margin <= 0:
        return v.copy()
    n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    nn = np.linalg.norm(n, axis=1)
    ok = nn > 1e-12
    n = n[ok] / nn[ok, None]
    fo = f[ok]
    A = np.zeros((len(v), 3, 3))
    b = np.zeros((len(v), 3))
    outer = n[:, :, None] * n[:, None, :]
    for k in range(3):
        np.add.at(A, fo[:, k], outer)
        np.add.at(b, fo[:, k], n * margin)
    d = np.einsum("nij,nj->ni", np.linalg.pinv(A, rcond=1e-6, hermitian=True), b)
    # Very acute corners would shoot far out; cap the offset at a few margins.
    norm = np.linalg.norm(d, axis=1)
    cap = 3.0 * margin
    d[norm > cap] *= (cap / norm[norm > cap])[:, None]
    out = v + d
    out[:, 2] = np.maximum(out[:, 2], min(0.0, float(v[:, 2].min())))
    return out


def greedy_rects(mask: np.ndarray) -> list[tuple[int, int, int, int]]:
    """Cover the True cells of a 2D mask ``[iy, ix]`` with rectangles
    ``(iy0, iy1, ix0, ix1)`` (half-open): runs along x, merged with identical runs in the
    rows above. Exact cover, no overlap."""
    rects: list[tuple[int, int, int, int]] = []
    open_runs: dict[tuple[int, int], int] = {}
    m = np.asarray(mask, dtype=bool)
    for iy in range(m.shape[0] + 1):
        runs: set[tuple[int, int]] = set()
        if iy < m.shape[0]:
            row = np.concatenate(([False], m[iy], [False])).astype(np.int8)
            edges = np.flatnonzero(np.diff(row))
            runs = {(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2], strict=True)}
        for run in list(open_runs):
            if run not in runs:
                rects.append((open_runs.pop(run), iy, run[0], run[1]))
        for run in runs:
            open_runs.setdefault(run, iy)
    return rects


def _boxes_mesh(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One triangle mesh of axis-aligned boxes with corners ``lo``, ``hi`` (K, 3)."""
    corners = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0],
                        [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]], dtype=float)
    tri = np.array([[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7], [0, 1, 5], [0, 5, 4],
                    [1, 2, 6], [1, 6, 5], [2, 3, 7], [2, 7, 6], [3, 0, 4], [3, 4, 7]])
    lo = np.asarray(lo, dtype=float).reshape(-1, 3)
    hi = np.asarray(hi, dtype=float).reshape(-1, 3)
    v = lo[:, None, :] + corners[None] * (hi - lo)[:, None, :]
    f = tri[None] + 8 * np.arange(len(lo))[:, None, None]
    return v.reshape(-1, 3), f.reshape(-1, 3)


def _concat(parts: Sequence[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
    vs, fs, off = [], [], 0
    for v, f in parts:
        vs.append(np.asarray(v, dtype=float))
        fs.append(np.asarray(f, dtype=np.int64) + off)
        off += len(v)
    if not vs:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    return np.concatenate(vs), np.concatenate(fs)


def quadrotor_mesh(arm_m: float = 0.25) -> tuple[np.ndarray, np.ndarray]:
    """A simple quadrotor (body box, two crossed arms, four rotor discs), x forward, in m."""
    import trimesh

    parts = [trimesh.creation.box((0.5 * arm_m, 0.5 * arm_m, 0.2 * arm_m))]
    for ang in (math.pi / 4, -math.pi / 4):
        arm = trimesh.creation.box((2.2 * arm_m, 0.08 * arm_m, 0.06 * arm_m))
        arm.apply_transform(trimesh.transformations.rotation_matrix(ang, (0, 0, 1)))
        parts.append(arm)
    for k in range(4):
        a = math.pi / 4 + k * math.pi / 2
        rotor = trimesh.creation.cylinder(radius=0.45 * arm_m, height=0.03 * arm_m, sections=16)
        rotor.apply_translation((arm_m * math.cos(a), arm_m * math.sin(a), 0.08 * arm_m))
        parts.append(rotor)
    mesh: Any = trimesh.util.concatenate(parts)
    return np.asarray(mesh.vertices), np.asarray(mesh.faces)


#: Most corners of a route drawn as a tube (the route's line always has them all).
MAX_TUBE_POINTS = 2000


def _tube(points: np.ndarray, radius: float, sections: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """Cylinders along a polyline (one per segment), merged, as a thick visible line."""
    import trimesh

    parts = []
    for a, b in zip(points[:-1], points[1:], strict=True):
        if np.linalg.norm(b - a) < 1e-9:
            continue
        c = trimesh.creation.cylinder(radius=radius, segment=np.array([a, b]), sections=sections)
        parts.append((c.vertices, c.faces))
    for p in points:  # joints, so corners do not show gaps
        s = trimesh.creation.icosphere(subdivisions=1, radius=radius)
        parts.append((s.vertices + p, s.faces))
    return _concat(parts)


def simplify_polyline(points: np.ndarray, tol: float = 1e-6) -> np.ndarray:
    """Drop interior points that lie on the straight line of their neighbours (grid routes
    have thousands); keeps the shape exactly."""
    p = np.asarray(points, dtype=float)
    if len(p) < 3:
        return p
    if len(p) > 1000:
        # Vectorised first pass for long routes: drop the points lying on the segment
        # between their own neighbours (the interiors of straight runs), then the exact
        # pass below on what is left.
        a, b, c = p[:-2], p[1:-1], p[2:]
        ab, ac = b - a, c - a
        L = np.linalg.norm(ac, axis=1)
        along = np.einsum("ij,ij->i", ab, ac)
        with np.errstate(divide="ignore", invalid="ignore"):
            off = np.linalg.norm(np.cross(ab, ac), axis=1) / L
        inner = (L >= 1e-12) & (off <= tol) & (along >= 0) & (along <= L * L)
        p = p[np.concatenate([[True], ~inner, [True]])]
    keep = [0]
    for i in range(1, len(p) - 1):
        a, b, c = p[keep[-1]], p[i], p[i + 1]
        ab, ac = b - a, c - a
        L = np.linalg.norm(ac)
        # b is dropped only when it lies on the segment a-c (a reversal is a real corner).
        along = float(np.dot(ab, ac))
        if L < 1e-12 or np.linalg.norm(np.cross(ab, ac)) / L > tol or not 0 <= along <= L * L:
            keep.append(i)
    keep.append(len(p) - 1)
    return p[keep]


# ----------------------------------------------------------------------------- builder
class _Builder:
    def __init__(self) -> None:
        self.commands: list[bytes] = []
        self.paths: list[str] = []
        self.n_faces = 0

    @staticmethod
    def _path(path: str) -> Any:
        from meshcat.path import Path

        return Path(tuple(e for e in path.split("/") if e))

    def _send(self, cmd: Any) -> None:
        import umsgpack

        self.commands.append(umsgpack.packb(cmd.lower()))

    def mesh(self, path: str, v: np.ndarray, f: np.ndarray, rgb: Sequence[float],
             opacity: float = 1.0, material: str = "lambert", **mat: Any) -> None:
        import meshcat.geometry as g
        from meshcat.commands import SetObject

        if len(f) == 0:
            return
        cls = {"lambert": g.MeshLambertMaterial, "phong": g.MeshPhongMaterial,
               "basic": g.MeshBasicMaterial}[material]
        if opacity < 1:
            mat.setdefault("depthWrite", False)  # translucent volumes must not hide what's inside
        m = cls(color=_hex(rgb), opacity=opacity, **mat)
        geom = g.TriangularMeshGeometry(np.asarray(v, np.float32), np.asarray(f, np.uint32))
        self._send(SetObject(geom, m, self._path(path)))
        self.paths.append(path)
        self.n_faces += len(f)

    def line(self, path: str, points: np.ndarray, rgb: Sequence[float]) -> None:
        import meshcat.geometry as g
        from meshcat.commands import SetObject

        pts = np.asarray(points, dtype=np.float32).T
        obj = g.Line(g.PointsGeometry(pts), g.LineBasicMaterial(color=_hex(rgb)))
        self._send(SetObject(obj, path=self._path(path)))
        self.paths.append(path)

    def segments(self, path: str, segs: np.ndarray, rgb: Sequence[float]) -> None:
        """Line segments ``segs`` (n, 2, 3) m as one object."""
        import meshcat.geometry as g
        from meshcat.commands import SetObject

        pts = np.asarray(segs, dtype=np.float32).reshape(-1, 3).T
        obj = g.LineSegments(g.PointsGeometry(pts), g.LineBasicMaterial(color=_hex(rgb)))
        self._send(SetObject(obj, path=self._path(path)))
        self.paths.append(path)

    def sphere(self, path: str, center: Sequence[float], radius: float, rgb: RGB) -> None:
        import meshcat.geometry as g
        from meshcat.commands import SetObject, SetTransform

        self._send(SetObject(g.Sphere(radius), g.MeshLambertMaterial(color=_hex(rgb)),
                             self._path(path)))
        T = np.eye(4)
        T[:3, 3] = center
        self._send(SetTransform(T, self._path(path)))
        self.paths.append(path)

    def transform(self, path: str, T: np.ndarray) -> None:
        from meshcat.commands import SetTransform

        self._send(SetTransform(np.asarray(T, dtype=float), self._path(path)))

    def prop(self, path: str, key: str, value: Any) -> None:
        from meshcat.commands import SetProperty

        self._send(SetProperty(key, value, self._path(path)))

    def camera(self, target: np.ndarray, offset: np.ndarray, far: float) -> None:
        import meshcat.geometry as g
        from meshcat.commands import SetObject

        # meshcat's orbit controls turn around the world origin (they cannot be retargeted
        # through commands), so every top-level node is shifted by -target: the scene is
        # centred on the origin and each node's transform records the shift.
        shift = np.eye(4)
        shift[:3, 3] = -np.asarray(target, dtype=float)
        for top in sorted({p.split("/")[1] for p in self.paths} - {"drone"}):
            self.transform(f"/{top}", shift)
        cam = g.PerspectiveCamera(fov=50, near=max(0.05, far * 1e-5), far=far)
        self._send(SetObject(cam, path=self._path("/Cameras/default/rotated")))
        # "rotated" is meshcat's y-up frame: local (a, b, c) is world (a, -c, b).
        dx, dy, dz = (float(c) for c in offset)
        self.prop("/Cameras/default/rotated/<object>", "position", [dx, dz, -dy])


def scene_inputs(world: World | None, grid: OccupancyGrid | None, routes: Any, flight: Any
                 ) -> tuple[list[PlanResult], Flight | None,
                            tuple[float, float, float, float, float, float]]:
    """Routes and flight normalised, the scene's bounds, and both checked to lie in the
    world's (or grid's) frame: what the browser scene and the PNG figures share."""
    results: list[PlanResult] = as_routes(routes)
    fl: Flight | None = as_flight(flight)
    paths_in = [r.path for r in results if r.solved and len(r.waypoints)]
    if fl is not None:
        paths_in.append(fl.position)
    bounds = _world_bounds(world, grid, paths_in)
    if world is not None or grid is not None:
        for r in results:
            if r.solved:
                check_in_frame(r.path, bounds, f"route {r.planner!r}")
        if fl is not None:
            check_in_frame(fl.position, bounds, fl.source or "flight")
    return results, fl, bounds


def _world_bounds(world: World | None, grid: OccupancyGrid | None,
                  extra: Sequence[np.ndarray]) -> tuple[float, float, float, float, float, float]:
    if world is not None:
        return tuple(float(b) for b in world.bounds)  # type: ignore[return-value]
    if grid is not None:
        x0, y0, x1, y1 = grid.extent
        return (x0, y0, 0.0, x1, y1, float(max(grid.levels)) if grid.levels else 1.0)
    pts = np.concatenate([p for p in extra if len(p)] or [np.zeros((1, 3))])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    pad = max(5.0, 0.1 * float(np.max(hi - lo)))
    return (lo[0] - pad, lo[1] - pad, 0.0, hi[0] + pad, hi[1] + pad, hi[2] + pad)


def _margins(world: World, margin_m: float | None, regulation: str | None) -> np.ndarray | None:
    """Per-building margins (m) to draw, from the world's clearance model (None: none)."""
    if margin_m is None and regulation is None:
        return None
    from ..geometry.clearance import ClearanceModel

    return np.asarray(ClearanceModel.for_world(world, margin_m or 0.0, regulation).margins)


def build_scene(
    world: World | None = None,
    grid: OccupancyGrid | None = None,
    routes: Any = (),
    flight: Any = None,
    margin_m: float | None = None,
    regulation: str | None = None,
    start: Sequence[float] | None = None,
    goal: Sequence[float] | None = None,
    color_by: str = "height",
    show_levels: bool = True,
    drone_scale: float | None = None,
    max_faces: int = MAX_FACES,
    max_grid_boxes: int = MAX_GRID_BOXES,
    constraints: Any = None,
    constraints_at: float | None = None,
    network: Any = None,
) -> Scene:
    """Build the meshcat scene (see the module docstring for the tree).

    Parameters
    ----------
    world
        Buildings, bounds and flight levels.
    grid
        Occupancy grid drawn as voxels, one merged mesh per level.
    routes
        PlanResults, route dicts, route files/directories or ``(name, waypoints)`` pairs;
        unsolved routes are skipped with a note.
    flight
        A trajectory (CSV path, :class:`~.inputs.Flight`, array or columns t,x,y,z[,qw..qz]).
    margin_m
        Regulatory margin (m) drawn as inflated volumes; per building from the world's
        :class:`~utm_toolkit.geometry.clearance.ClearanceModel` with ``regulation``.
    regulation
        Regulation profile name for per-building margins.
    start, goal
        Marker positions (m); default: ends of the first solved route.
    color_by
        ``"height"`` (viridis by building height) or ``"kind"`` (element kind).
    show_levels
        Draw the flight levels as faint planes.
    drone_scale
        Drone arm length (m). Default: exaggerated to 1 % of the world's size (>= 0.25 m),
        because a real 0.25 m drone is invisible over a city.
    max_faces
        Triangle budget of the buildings; above it buildings are drawn as bounding boxes.
    max_grid_boxes
        Box budget of the grid; above it the grid is block-reduced (any occupied).
    constraints
        A placed :class:`~utm_toolkit.geometry.constraints.ConstraintSet`: its volumes drawn
        as semi-transparent prisms and cylinders (:mod:`utm_toolkit.viz.constraints`).
    constraints_at
        Draw only the constraints active at this time (s from their epoch).
    network
        An air-route :class:`~utm_toolkit.geometry.network.Network`: its edges drawn as
        lines, one object per cruise layer (``/network/cruise_<z>m``), the transition
        columns and the vertiport links (``/network/transition``, ``/network/vertiport``).

    Raises
    ------
    InputError
        Bad ``color_by``; routes or flight outside the world's frame; malformed files.
    """
    if color_by not in ("height", "kind"):
        raise InputError(f"color_by {color_by!r}; expected 'height' or 'kind'")
    results, fl, bounds = scene_inputs(world, grid, routes, flight)
    if constraints is not None and world is None and grid is None and len(constraints):
        bounds = _with_constraints(bounds, constraints, bool(results) or fl is not None)
    notes: list[str] = []
    b = _Builder()
    x0, y0, _, x1, y1, z1 = bounds
    size = max(x1 - x0, y1 - y0, 1.0)

    # Hide meshcat's 1 m helper grid: it is meaningless at city scale, we draw a ground.
    b.prop("/Grid", "visible", False)
    pad = 0.03 * size
    gv, gf = _boxes_mesh(np.array([[x0 - pad, y0 - pad, -0.002 * size]]),
                         np.array([[x1 + pad, y1 + pad, 0.0]]))
    b.mesh("/ground", gv, gf, GROUND_COLOR)

    building_colors: dict[str, RGB] = {}
    if world is not None and world.buildings:
        _add_buildings(b, world, color_by, max_faces, notes, building_colors)
        margins = _margins(world, margin_m, regulation)
        if margins is not None and np.any(margins > 0):
            _add_margins(b, world, margins, max_faces, notes)
    for i, gf_ in enumerate(getattr(world, "geofences", None) or ()):
        mesh = getattr(gf_, "mesh", gf_)
        if hasattr(mesh, "vertices") and hasattr(mesh, "faces"):
            b.mesh(f"/geofences/{i}", mesh.vertices, mesh.faces, (0.9, 0.1, 0.1), opacity=0.2)

    if constraints is not None:
        _add_constraints(b, constraints, constraints_at, z1, notes)

    levels = tuple(world.levels) if world is not None and world.levels else (
        tuple(grid.levels) if grid is not None else ())
    if show_levels and levels:
        for i, h in enumerate(levels):
            lv, lf = _boxes_mesh(np.array([[x0, y0, h]]), np.array([[x1, y1, h + 1e-3 * size]]))
            b.mesh(f"/levels/{i}_{h:g}m", lv, lf, LEVEL_COLOR, opacity=0.04, material="basic")
    if grid is not None:
        _add_grid(b, grid, max_grid_boxes, notes)

    if network is not None:
        _add_network(b, network)
    route_colors = _add_routes(b, results, size, notes)
    first = next((r for r in results if r.solved and len(r.waypoints)), None)
    if start is None and first is not None:
        start = first.waypoints[0]
    if goal is None and first is not None:
        goal = first.waypoints[-1]
    if start is not None:
        b.sphere("/markers/start", start, 0.008 * size, (0.1, 0.8, 0.2))
    if goal is not None:
        b.sphere("/markers/goal", goal, 0.008 * size, (0.9, 0.1, 0.1))
    top = max(z1, 1.0)
    target = np.array([(x0 + x1) / 2, (y0 + y1) / 2, 0.15 * top])
    if fl is not None:
        _add_flight(b, fl, drone_scale if drone_scale else max(0.25, 0.01 * size), target)
    b.camera(target, np.array([-0.75 * size, -1.05 * size, 0.8 * size + 0.6 * top]),
             far=20 * (size + top))
    return Scene(commands=tuple(b.commands), paths=tuple(b.paths), notes=tuple(notes),
                 bounds=bounds, building_colors=building_colors, route_colors=route_colors,
                 n_faces=b.n_faces)


def _building_arrays(world: World, max_faces: int, notes: list[str]
                     ) -> tuple[list[tuple[np.ndarray, np.ndarray]], bool]:
    total = sum(len(bl.mesh.faces) for bl in world.buildings)
    if total <= max_faces:
        return [(np.asarray(bl.mesh.vertices), np.asarray(bl.mesh.faces))
                for bl in world.buildings], False
    notes.append(f"world has {total} building triangles (> {max_faces}); buildings drawn as "
                 "their bounding boxes")
    out = []
    for bl in world.buildings:
        lo, hi = np.asarray(bl.mesh.bounds)
        out.append(_boxes_mesh(lo[None], hi[None]))
    return out, True


def _add_buildings(b: _Builder, world: World, color_by: str, max_faces: int, notes: list[str],
                   colors_out: dict[str, RGB]) -> None:
    blds = world.buildings
    tops = np.array([bl.top_m for bl in blds])
    arrays, _ = _building_arrays(world, max_faces, notes)
    keep = np.arange(len(blds))
    if 12 * len(blds) > max_faces and sum(len(f) for _, f in arrays) > max_faces:
        n_keep = max(1, max_faces // 12)
        keep = np.sort(np.argsort(-tops, kind="stable")[:n_keep])
        notes.append(f"world has {len(blds)} buildings; only the {n_keep} tallest are drawn")
    hmin, hmax = float(tops.min()), float(tops.max())

    def color(i: int) -> RGB:
        if color_by == "kind":
            return KIND_COLORS.get(blds[i].kind, (0.6, 0.6, 0.6))
        return height_color(tops[i], hmin, hmax)

    if len(keep) <= MAX_NODES:
        used: set[str] = set()
        for i in keep:
            name = _unique(node_name(blds[i].name or f"building_{i}"), used)
            path = f"/buildings/{name}"
            c = color(int(i))
            b.mesh(path, *arrays[i], c)
            colors_out[path] = c
        return
    # Many buildings: one mesh per colour bin keeps the draw calls (and the browser) sane.
    n_bins = 12
    if color_by == "height":
        u = np.zeros(len(blds)) if hmax - hmin < 1e-9 else (tops - hmin) / (hmax - hmin)
        bins = np.minimum((u * n_bins).astype(int), n_bins - 1)
        bin_color = {k: height_color(hmin + (k + 0.5) / n_bins * (hmax - hmin), hmin, hmax)
                     for k in range(n_bins)}
    else:
        kinds = sorted({bl.kind for bl in blds})
        bins = np.array([kinds.index(bl.kind) for bl in blds])
        bin_color = {k: KIND_COLORS.get(kd, (0.6, 0.6, 0.6)) for k, kd in enumerate(kinds)}
    for k in sorted(set(bins[keep].tolist())):
        members = [i for i in keep if bins[i] == k]
        v, f = _concat([arrays[i] for i in members])
        path = f"/buildings/merged_{k}"
        b.mesh(path, v, f, bin_color[k])
        colors_out[path] = bin_color[k]
    notes.append(f"{len(keep)} buildings merged into {len(set(bins[keep].tolist()))} meshes "
                 f"(one per colour) to keep the browser interactive")


def _add_margins(b: _Builder, world: World, margins: np.ndarray, max_faces: int,
                 notes: list[str]) -> None:
    arrays, boxes = _building_arrays(world, max_faces, [])
    parts = []
    for (v, f), m in zip(arrays, margins, strict=True):
        if m > 0:
            parts.append((offset_mesh(v, f, float(m)), f))
    if not parts:
        return
    if len(parts) <= MAX_NODES and not boxes:
        used: set[str] = set()
        for bl, (v, f) in zip([bl for bl, m in zip(world.buildings, margins, strict=True)
                               if m > 0], parts, strict=True):
            name = _unique(node_name(bl.name), used)
            b.mesh(f"/margins/{name}", v, f, MARGIN_COLOR, opacity=0.18)
    else:
        v, f = _concat(parts)
        b.mesh("/margins/merged", v, f, MARGIN_COLOR, opacity=0.18)


def _with_constraints(bounds: tuple[float, float, float, float, float, float],
                      constraints: Any, keep: bool
                      ) -> tuple[float, float, float, float, float, float]:
    """Bounds covering the constraints' footprints too (``keep``: and ``bounds``)."""
    bb = np.array([v.bounds_xy for c in constraints for v in c.volumes])
    tops = [v.upper_m for c in constraints for v in c.volumes if math.isfinite(v.upper_m)]
    x0, y0 = bb[:, 0].min(), bb[:, 1].min()
    x1, y1 = bb[:, 2].max(), bb[:, 3].max()
    z1 = max(tops) if tops else 120.0
    if keep:
        x0, y0, x1, y1 = (min(x0, bounds[0]), min(y0, bounds[1]), max(x1, bounds[3]),
                          max(y1, bounds[4]))
        z1 = max(z1, bounds[5])
    return (float(x0), float(y0), 0.0, float(x1), float(y1), float(z1))


def _add_constraints(b: _Builder, constraints: Any, at: float | None, ceiling_m: float,
                     notes: list[str]) -> None:
    from .constraints import constraint_meshes

    cs = constraints if at is None else constraints.at(at)
    meshes = constraint_meshes(cs, ceiling_m=ceiling_m)
    for m in meshes:
        b.mesh(m.path, m.vertices, m.faces, m.rgb, opacity=m.opacity)
    when = "" if at is None else f" active at {at:g} s"
    notes.append(f"{len(meshes)} constraint volume(s){when} of {len(constraints)} "
                 "constraint(s) drawn")


def _add_grid(b: _Builder, grid: OccupancyGrid, max_boxes: int, notes: list[str]) -> None:
    data = np.asarray(grid.data, dtype=bool)
    res = grid.resolution
    k = 1
    rects = [greedy_rects(layer) for layer in data]
    while sum(len(r) for r in rects) > max_boxes and k < max(data.shape[1:]):
        k *= 2
        ny, nx = -(-data.shape[1] // k), -(-data.shape[2] // k)
        pad = np.zeros((data.shape[0], ny * k, nx * k), dtype=bool)
        pad[:, : data.shape[1], : data.shape[2]] = data
        red = np.asarray(pad.reshape(data.shape[0], ny, k, nx, k).any(axis=(2, 4)))
        rects = [greedy_rects(red[i]) for i in range(red.shape[0])]
    if k > 1:
        notes.append(f"occupancy grid {data.shape} drawn block-reduced by {k}x{k} "
                     f"(any occupied) to stay under {max_boxes} boxes")
    levels = list(grid.levels)
    spacing = float(np.min(np.diff(levels))) if len(levels) > 1 else 10.0
    thick = 0.3 * spacing
    ox, oy = grid.origin
    cell = res * k
    for i, (h, rs) in enumerate(zip(levels, rects, strict=True)):
        if not rs:
            continue
        r = np.array(rs, dtype=float)
        lo = np.column_stack([ox + r[:, 2] * cell, oy + r[:, 0] * cell, np.full(len(r), h)])
        hi = np.column_stack([ox + r[:, 3] * cell, oy + r[:, 1] * cell, np.full(len(r), h)])
        # Clip block-reduced cells to the grid's true extent.
        x_end, y_end = grid.extent[2], grid.extent[3]
        hi[:, 0] = np.minimum(hi[:, 0], x_end)
        hi[:, 1] = np.minimum(hi[:, 1], y_end)
        lo[:, 2] -= thick / 2
        hi[:, 2] += thick / 2
        v, f = _boxes_mesh(lo, hi)
        b.mesh(f"/grid/{i}_{h:g}m", v, f, GRID_COLOR, opacity=0.55)


def network_segments(net: Any) -> list[tuple[str, str, np.ndarray]]:
    """The edges of a network as ``(label, kind, segments (n, 2, 3) m)``: one entry per
    cruise layer (lowest first), then the transition and the vertiport edges."""
    from ..geometry.network.model import CRUISE, KINDS

    out = []
    for k, name in enumerate(KINDS):
        idx = np.flatnonzero(net.kinds == k)
        if not len(idx):
            continue
        zs = net.nodes[net.src[idx], 2] if k == CRUISE else np.zeros(len(idx))
        for z in np.unique(zs):
            segs = np.concatenate([np.stack([net.geometry[e][:-1], net.geometry[e][1:]], 1)
                                   for e in idx[zs == z]])
            out.append((f"cruise {z:g} m" if k == CRUISE else name, name, segs))
    return out


def _add_network(b: _Builder, net: Any) -> None:
    from matplotlib import colormaps

    layers = network_segments(net)
    cmap = colormaps["plasma"]
    for i, (label, kind, segs) in enumerate(layers):
        rgb = tuple(cmap(0.1 + 0.75 * i / max(len(layers) - 1, 1))[:3]) if kind == "cruise" \
            else (0.45, 0.45, 0.45)
        name = label.replace(" ", "_") if kind == "cruise" else kind
        b.segments(f"/network/{name}", segs, rgb)


def _add_routes(b: _Builder, results: Sequence[PlanResult], size: float,
                notes: list[str]) -> dict[str, RGB]:
    colors: dict[str, RGB] = {}
    used: set[str] = set()
    k = 0
    for r in results:
        if not r.solved or len(r.waypoints) < 2:
            notes.append(f"route {r.planner!r} has status {r.status!r} and "
                         f"{len(r.waypoints)} waypoint(s); not drawn")
            continue
        name = _unique(node_name(r.planner), used)
        c = ROUTE_COLORS[k % len(ROUTE_COLORS)]
        k += 1
        pts = simplify_polyline(r.path)
        if len(pts) > MAX_TUBE_POINTS:
            # The tube is one mesh per segment: beyond a few thousand it would take minutes.
            # The exact polyline is drawn as a line below; the tube follows a subsample.
            idx = np.unique(np.linspace(0, len(pts) - 1, MAX_TUBE_POINTS).round().astype(int))
            notes.append(f"route {r.planner!r}: {len(pts)} corners; its tube is drawn through "
                         f"{len(idx)} of them (the line through all)")
            pts = pts[idx]
        v, f = _tube(pts, radius=0.003 * size)
        b.mesh(f"/routes/{name}/tube", v, f, c, material="basic")
        b.line(f"/routes/{name}/line", r.path, c)
        colors[name] = c
    return colors


def _add_flight(b: _Builder, fl: Flight, arm_m: float, shift: np.ndarray) -> None:
    from meshcat.animation import Animation, AnimationFrameVisualizer
    from meshcat.commands import SetAnimation
    from meshcat.transformations import quaternion_matrix

    b.line("/flight/trail", fl.position, (0.05, 0.05, 0.05))
    v, f = quadrotor_mesh(arm_m)
    b.mesh("/drone/body", v, f, DRONE_COLOR, material="phong")
    t = fl.t - fl.t[0]
    duration = float(t[-1])
    fps = 30.0
    n = int(min(MAX_FRAMES, max(2, math.floor(duration * fps) + 1)))
    ts = np.linspace(0.0, duration, n)
    # /drone is animated, so it cannot carry the scene shift as a transform: shift its keys.
    pos = np.column_stack([np.interp(ts, t, fl.position[:, k]) - shift[k] for k in range(3)])
    if fl.quaternion is not None:
        # Nearest sample's attitude; the component-wise interpolation of quaternions is not one.
        idx = np.clip(np.searchsorted(t, ts), 0, len(t) - 1)
        quats = fl.quaternion[idx]
    else:
        quats = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    T0 = quaternion_matrix(quats[0])
    T0[:3, 3] = pos[0]
    b.transform("/drone", T0)
    anim = Animation(default_framerate=fps)
    path = b._path("/drone")
    for i in range(n):
        T = quaternion_matrix(quats[i])
        T[:3, 3] = pos[i]
        # Frames are in units of 1/fps s; fractional frames keep the true times.
        AnimationFrameVisualizer(anim, path, float(ts[i] * fps)).set_transform(T)
    b._send(SetAnimation(anim, play=True, repetitions=1000))
    b.paths.append("/drone")
