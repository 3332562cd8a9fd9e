"""OMPL's geometric planners behind the planner protocol (lazy import of ``ompl``).

Every geometric planner the installed ``ompl`` package binds among :data:`OMPL_PLANNERS` is
exposed as a planner class named after the OMPL class in lower case (``rrtconnect``,
``bitstar``, ...). :func:`available_planners` is the registry's entry point: it returns
``[]`` when ``ompl`` does not import, and :func:`ompl_unavailable_reason` says why.

How a query is posed
--------------------
* Airspace (the problem's): ``band:MIN,MAX`` is a ``RealVectorStateSpace(3)`` bounded by
  ``world.bounds`` in x and y and by the band in z; ``levels`` is one
  ``RealVectorStateSpace(2)`` per flight level at that level's altitude (the route cruises
  on a level, as the grid planners' do): the levels are tried from the lowest, a level is
  skipped once a route found is shorter than any route at it can be, and the shortest route
  wins.
* Start or goal on the ground (z = zmin): OMPL plans between the points straight above them
  at the cruise altitude (a level; in a band ``takeoff_altitude_m``, default the lowest
  flight level inside the band, else its minimum), and the vertical take-off and landing
  columns are prepended/appended (and checked exactly). An airborne start or goal climbs
  or descends vertically to the level.
* Validity (option ``validity``): ``field`` (below) or ``lattice``; ``auto`` (default) picks
  the lattice in the ``levels`` airspace when the field's vertex spacing for the world
  exceeds both the smallest margin and :data:`AUTO_LATTICE_CELLS` lattice cells (a 5 km
  city: 18 m, where most states would fall back to the exact distance), else the field;
  a band always uses the field (``validity='lattice'`` there is refused).
* Field validity: with per-building margins ``m_i`` (the problem's
  :class:`~utm_toolkit.geometry.clearance.ClearanceModel`; no-fly elements of a regulation
  are columns up to the ceiling) the *excess* ``e(p) = min_i d_i(p) - m_i`` is what
  matters. A state is valid when ``e(p) >= pad``, with ``pad = s / 2`` and ``s`` the
  motion-check spacing (``resolution_m``). Because ``e`` is 1-Lipschitz, two valid states
  at most ``s`` apart bound every point between them to ``e >= 0``: motions OMPL accepts are
  then provably at least the margin from every building.
* Hot loop: ``e`` is precomputed on a vertex grid (``world.distance``, vectorised) and a
  query uses the nearest vertex ``v``: ``e(v) - |p - v| <= e(p) <= e(v) + |p - v|`` decides
  most states in a few Python operations; only states in the uncertain band call the exact
  ``world.distance``.
* Lattice validity (``levels`` only): the grid planners' 2D lattice of the flight levels
  (``blocked[L, iy, ix]`` at ``lattice_resolution_m``, default 1 m; astar2d's preparation,
  reused from memory or from its disk cache, ``cache_dir``), where a free cell's closed
  square keeps every margin at the level's altitude. A custom ``MotionValidator`` accepts a
  motion iff every cell the segment passes through is free, both end cells included (a
  compiled cell traversal, one call per motion, :mod:`._lattice_motion`; an end outside the
  grid is refused), so an accepted motion keeps the margin at every point. A path a planner
  returns is made of such motions (each state of it ends one, or is the attached start or
  goal), so states need no check of their own: the state validity checker is OMPL's C++
  all-valid one (no Python call per state, about 40 % of the calls), and the exact final
  certification below stays. OMPL's
  3-argument ``checkMotion`` (with ``lastValid``) is forwarded by the bindings to the
  2-argument one and leaves ``lastValid`` untouched, so planners that keep partial motions
  (the KPIECE family) discard them instead. The work budget counts motion checks. Hover
  points in a blocked cell (the lattice is conservative) are attached to the
  nearest free cell centre whose straight leg from them keeps the margins exactly (within a
  few margins; none: that level is unreachable, and a PlanningError names the point when no
  level is), OMPL plans between the attached points, and the legs are spliced in. Start and
  goal in different 4-connected components of the level's free cells give ``failed`` (not
  ``no_path``: the lattice is conservative; ``validity='field'`` or a finer lattice may
  connect them). With ``simplify`` the route is then string-pulled and its corners relaxed
  on the lattice too. No field is built; ``prepare`` is the lattice and the components of
  each level (``info['lattice_ms']``).
* Final route: every segment is checked exactly (``segments_clearance``); a segment below
  its margin (a planner that skipped a motion check) is replanned locally with RRTConnect and
  spliced in, or the run is reported ``failed``. A route below its margin is never solved.
* The field is built once per (World, margin/regulation, bounds, field size) by
  :meth:`OMPLPlanner.prepare` and cached on the World (:mod:`utm_toolkit.geometry.derived`);
  ``info['field_ms']`` is its build time (0-ish when reused) and is not part of ``time_ms``,
  which counts the connectivity proof, OMPL's solve, simplification and the exact
  certification/repair.
* Seeding: ``ompl.util.RNG.setSeed(seed + 1)`` (OMPL ignores 0) before any OMPL object of
  the run is made; OMPL then logs "random number generation already started" on reseeding,
  which concerns RNGs made earlier only. Optimising planners stop on a work budget
  (``max_checks`` validity checks) by default, so a run that ends on it is reproducible;
  PRM and PRMstar grow their roadmap in a thread and are not reproducible
  (``specs.deterministic`` is False).
* ``no_path`` is reported when it is proven (field validity): the start and goal cells of
  the distance field are not 26-connected through cells that could contain a point with
  ``e >= 0``.
* Levels in parallel (``level_workers``; auto under lattice validity: one process per core
  in a single-threaded, non-daemonic process): forked processes take the flight levels in
  turn, each solve seeded on its own, and the results are taken in level order with the
  same skipping rule, so the route is the serial run's; a process that dies (a crash inside
  OMPL) fails its level only.
* ``info['validity']`` is ``"field"`` or ``"lattice"`` (with ``lattice_resolution_m``);
  ``info['levels']`` has each level's checks and solve, simplification and certification
  times.
"""

from __future__ import annotations

import array
import contextlib
import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from ..errors import InputError, PlanningError
from .base import (
    FAILED,
    NO_PATH,
    SOLVED,
    TIMEOUT,
    BasePlanner,
    Option,
    PlannerSpecs,
    PlanResult,
    Problem,
    route_length,
)

if TYPE_CHECKING:  # pragma: no cover
    from ..geometry.clearance import ClearanceModel
    from .grid import Lattice

#: The OMPL geometric planners we wrap: class name -> optimising (uses the objective).
OMPL_PLANNERS: dict[str, bool] = {
    "RRT": False, "RRTConnect": False, "RRTstar": True, "InformedRRTstar": True,
    "SORRTstar": True, "BITstar": True, "PRM": False, "PRMstar": True, "FMT": True,
    "BFMT": True, "AORRTC": True, "KPIECE1": False, "BKPIECE1": False, "LBKPIECE1": False,
}
#: Planners that grow their roadmap in a second thread: a Python termination condition
#: deadlocked them here, and their result depends on thread timing (not reproducible).
_THREADED = frozenset({"PRM", "PRMstar"})
#: PlannerData of BITstar leaves nanobind instances alive at exit; we skip it there.
_NO_PLANNER_DATA = frozenset({"BITstar"})
#: Planners whose solve can crash the process (see OMPLPlanner._solve_isolated).
_CRASH_PRONE = frozenset({"AORRTC"})

INSTALL_HINT = "install it with `pip install ompl` (or `pip install utm-toolkit[ompl]`)"


def ompl_unavailable_reason() -> str | None:
    """Why the OMPL planners are not registered, or ``None`` when ``ompl`` imports."""
    try:
        import ompl.base  # noqa: F401
        import ompl.geometric  # noqa: F401
        import ompl.util  # noqa: F401
    except Exception as exc:  # any import failure (missing, ABI mismatch) disables them
        return f"ompl is not available ({type(exc).__name__}: {exc}); {INSTALL_HINT}"
    return None


def available_planners() -> list[type[OMPLPlanner]]:
    """The planner classes for every wrapped planner the installed ``ompl`` binds ([] when
    ``ompl`` is missing; see :func:`ompl_unavailable_reason`)."""
    if ompl_unavailable_reason() is not None:
        return []
    import ompl.geometric as og

    return [cls for cls in _CLASSES if hasattr(og, cls.ompl_class)]


# ============================================================================ excess field
@dataclass
class _Field:
    """Excess ``e`` sampled on a vertex grid (origin ``lo``, spacing ``h`` m, ``shape``
    ``(nz, ny, nx)``), flattened into a Python array for the validity callback."""

    lo: tuple[float, float, float]
    h: float
    shape: tuple[int, int, int]
    values: np.ndarray  # (nz, ny, nx) float64: exact e, or a lower bound >= tau (see build)
    labels: np.ndarray | None = None  # connected components of the may-be-free cells

    @property
    def cell_half_diagonal(self) -> float:
        return self.h * math.sqrt(3.0) / 2.0

    def index(self, p: np.ndarray) -> tuple[int, int, int]:
        ijk = np.rint((np.asarray(p, float) - np.asarray(self.lo)) / self.h).astype(int)
        nz, ny, nx = self.shape
        return (int(np.clip(ijk[2], 0, nz - 1)), int(np.clip(ijk[1], 0, ny - 1)),
                int(np.clip(ijk[0], 0, nx - 1)))


def _field_spacing(lo: np.ndarray, hi: np.ndarray, max_points: int, h_min: float
                   ) -> tuple[float, np.ndarray]:
    """Vertex spacing (m) and vertex counts (x, y, z) of the field :func:`_build_field`
    samples on the box ``lo``-``hi`` with about ``max_points`` vertices."""
    vol = float(np.prod(hi - lo))
    h = max((vol / max_points) ** (1 / 3), h_min)
    n = np.maximum(np.ceil((hi - lo) / h).astype(int) + 1, 2)
    while int(np.prod(n)) > max_points * 1.5:  # ceil() may overshoot on thin boxes
        h *= 1.1
        n = np.maximum(np.ceil((hi - lo) / h).astype(int) + 1, 2)
    return float(h), n


def _build_field(ex: ClearanceModel, lo: np.ndarray, hi: np.ndarray, max_points: int,
                 h_min: float, tau: float, coarse: int = 4) -> _Field:
    """Sample the excess on a vertex grid of about ``max_points`` vertices.

    Coarse to fine: ``e`` is computed exactly every ``coarse`` vertices first; a fine vertex
    whose Lipschitz lower bound ``e(c) - |v - c|`` from its nearest coarse vertex ``c`` is
    already ``>= tau`` stores that lower bound (far from every building, where only the
    "certainly valid" test ``e(v) - r >= pad`` is used, and ``tau >= pad`` keeps the
    "certainly invalid" test from firing on a bound); every other vertex is exact.
    """
    h, n = _field_spacing(lo, hi, max_points, h_min)
    axes = [lo[i] + h * np.arange(n[i]) for i in range(3)]  # x, y, z
    # Coarse pass: vertices 0, k, 2k, ... (and the last one) of each axis.
    cidx = [np.unique(np.r_[np.arange(0, n[i], coarse), n[i] - 1]) for i in range(3)]
    cax = [axes[i][cidx[i]] for i in range(3)]
    Zc, Yc, Xc = np.meshgrid(cax[2], cax[1], cax[0], indexing="ij")
    Ec = ex.excess_points(np.column_stack([Xc.ravel(), Yc.ravel(), Zc.ravel()])).reshape(Zc.shape)
    # Nearest coarse vertex of every fine vertex, per axis, and the offset to it (m).
    near = [np.abs(axes[i][:, None] - cax[i][None, :]).argmin(axis=1) for i in range(3)]
    off = [axes[i] - cax[i][near[i]] for i in range(3)]
    dist = np.sqrt(off[2][:, None, None] ** 2 + off[1][None, :, None] ** 2
                   + off[0][None, None, :] ** 2)
    vals = Ec[np.ix_(near[2], near[1], near[0])] - dist
    exact = vals < tau
    Z, Y, X = np.meshgrid(axes[2], axes[1], axes[0], indexing="ij")
    vals[exact] = ex.excess_points(np.column_stack([X[exact], Y[exact], Z[exact]]))
    return _Field((float(lo[0]), float(lo[1]), float(lo[2])), float(h),
                  (len(axes[2]), len(axes[1]), len(axes[0])), vals)


def _make_checker(fld: _Field, ex: ClearanceModel, pad: float, stats: dict[str, int],
                  z_fixed: float | None = None) -> Callable[[Any], bool]:
    """The OMPL validity callback: a plain closure (no OMPL object inside it, so no
    reference cycle through C++ that Python's GC cannot see). With ``z_fixed`` the states
    are 2D (x, y) at that altitude."""
    x0, y0, z0 = fld.lo
    h = fld.h
    inv = 1.0 / h
    nz, ny, nx = fld.shape
    vals = array.array("d", fld.values.ravel().tolist())
    sqrt = math.sqrt
    exact_points = ex.excess_points
    counts = [0, 0]  # [checks, exact fallbacks]

    zf = 0.0 if z_fixed is None else float(z_fixed)
    flat = z_fixed is not None

    def valid(s: Any) -> bool:
        x = s[0]
        y = s[1]
        z = zf if flat else s[2]
        counts[0] += 1
        i = int((x - x0) * inv + 0.5)
        j = int((y - y0) * inv + 0.5)
        k = int((z - z0) * inv + 0.5)
        if i < 0 or j < 0 or k < 0 or i >= nx or j >= ny or k >= nz:
            return False
        dx = x - (x0 + i * h)
        dy = y - (y0 + j * h)
        dz = z - (z0 + k * h)
        r = sqrt(dx * dx + dy * dy + dz * dz)
        e = vals[(k * ny + j) * nx + i]
        if e - r >= pad:  # 1-Lipschitz lower bound: certainly valid
            return True
        if e + r < pad:  # upper bound: certainly invalid
            return False
        counts[1] += 1
        return bool(exact_points(np.array([[x, y, z]]))[0] >= pad)

    stats["_counts"] = counts  # type: ignore[assignment]
    return valid


def _connected(fld: _Field, a: np.ndarray, b: np.ndarray, flat: bool = False) -> bool:
    """Whether field cells that may hold a point with ``e >= 0`` connect ``a`` to ``b``.
    ``False`` proves that no route within the bounds keeps the margins: every point lies in
    the Voronoi cell of its nearest vertex ``v``, ``e(p) <= e(v) + half-diagonal``, and a
    continuous route crosses only between neighbouring cells (26-neighbourhood in 3D; with
    ``flat`` the route stays at one altitude, so the xy slice of the vertex layer nearest it,
    8-neighbourhood, which holds every nearest vertex of that altitude)."""
    from scipy import ndimage

    maybe_all = fld.values >= -fld.cell_half_diagonal
    if not flat:
        if fld.labels is None:
            fld.labels = ndimage.label(maybe_all, structure=np.ones((3, 3, 3), bool))[0]
        la, lb = fld.labels[fld.index(a)], fld.labels[fld.index(b)]
        return bool(la != 0 and la == lb)
    ka, ia, ja = fld.index(a)
    _, ib, jb = fld.index(b)
    labels = ndimage.label(maybe_all[ka], structure=np.ones((3, 3), bool))[0]
    la, lb = labels[ia, ja], labels[ib, jb]
    return bool(la != 0 and la == lb)


# ============================================================================ lattice
#: Namespace of the connected components cached on a grid planner's lattice.
_LABELS_NS = "planner:ompl-lattice-labels"


def _lattice_labels(lat: Lattice, L: int) -> tuple[int, np.ndarray | None]:
    """Connected components of the free cells of level ``L`` of ``lat``: their number and
    the label array (0 = blocked), or None for the array when the level has one component.
    Cached on ``lat``.

    4-connectivity, which is what the motion validator can cross: consecutive cells of a
    traversal share a side, and where a segment passes (near) a corner both cells beside it
    must be free too, so every accepted motion stays in one 4-connected component (two free
    cells touching at a corner only are not joined by any motion)."""

    def build() -> tuple[int, np.ndarray | None]:
        from scipy import ndimage

        labels, n = ndimage.label(lat.blocked[L] == 0)  # 4-connectivity
        if n <= 1:
            return int(n), None
        dtype = np.uint8 if n < 2**8 else np.uint16 if n < 2**16 else np.int32
        return int(n), labels.astype(dtype, copy=False)

    from ..geometry.derived import derived

    return derived(lat, _LABELS_NS, L, build)


def _lattice_component(lat: Lattice, L: int, iy: int, ix: int) -> int:
    """The component label of free cell (iy, ix) of level ``L`` (see :func:`_lattice_labels`)."""
    n, labels = _lattice_labels(lat, L)
    return 1 if labels is None else int(labels[iy, ix])


def _lattice_attach(lat: Lattice, L: int, model: ClearanceModel, p: np.ndarray
                    ) -> tuple[np.ndarray, float, int, int] | None:
    """Where hover point ``p`` (at level ``L``'s altitude) joins the free cells of level
    ``L``: ``p`` itself when its cell is free, else the nearest free cell centre whose
    straight segment from ``p`` keeps every margin exactly (``excess_segments >= 0``),
    searched within a few margins like the grid planners' terminals. Returns (attach point,
    distance, iy, ix) or None."""
    g = lat.grid
    res = g.resolution
    _, ny, nx = lat.shape
    iy, ix = g.cell_of(float(p[0]), float(p[1]))
    inside = 0 <= iy < ny and 0 <= ix < nx
    if inside and not lat.blocked[L, iy, ix]:
        return np.asarray(p, float).copy(), 0.0, iy, ix
    radius = min(max(4.0 * res, 3.0 * model.max_margin_m + 2.0 * res), 100.0 * res)
    r = int(math.ceil(radius / res))
    y0, y1 = max(iy - r, 0), min(iy + r + 1, ny)
    x0, x1 = max(ix - r, 0), min(ix + r + 1, nx)
    if y0 >= y1 or x0 >= x1:
        return None
    fy, fx = np.nonzero(lat.blocked[L, y0:y1, x0:x1] == 0)
    fy, fx = fy + y0, fx + x0
    cx, cy = g.cell_center(fy, fx)
    cx, cy = np.atleast_1d(cx), np.atleast_1d(cy)
    d = np.hypot(cx - p[0], cy - p[1])
    order = np.flatnonzero(d <= radius)
    order = order[np.argsort(d[order], kind="stable")]
    z = float(p[2])
    for k0 in range(0, len(order), 32):  # exact checks in batches, nearest first
        idx = order[k0:k0 + 32]
        B = np.column_stack([cx[idx], cy[idx], np.full(len(idx), z)])
        ok = model.excess_segments(np.repeat(np.asarray(p, float)[None], len(B), 0), B) >= 0
        hit = np.flatnonzero(ok)
        if len(hit):
            j = int(idx[hit[0]])
            return B[hit[0]].copy(), float(d[j]), int(fy[j]), int(fx[j])
    return None


_MOTION_VALIDATOR: list[type] = []


def _lattice_motion_validator(ob: Any, si: Any, mask: np.ndarray, ox: float, oy: float,
                              res: float, counts: list[int]) -> Any:
    """An ``ompl.base.MotionValidator`` whose ``checkMotion(s1, s2)`` accepts a motion iff
    every cell of ``mask`` the segment passes through is free (:mod:`._lattice_motion`):
    one compiled call per motion. OMPL's 3-argument overload (with ``lastValid``) is
    forwarded by the bindings to this one and leaves ``lastValid`` untouched, so planners
    that keep partial motions (the KPIECE family) discard them instead."""
    from ._lattice_motion import compiled_segment_free

    if not _MOTION_VALIDATOR:
        class LatticeMotionValidator(ob.MotionValidator):  # type: ignore[misc, name-defined]
            def __init__(self, si: Any, mask: np.ndarray, ox: float, oy: float, res: float,
                         counts: list[int]) -> None:
                super().__init__(si)
                m = np.ascontiguousarray(mask, dtype=np.uint8)
                free = compiled_segment_free(m)  # compiled entry: no type dispatch per call
                x0, y0, h = float(ox), float(oy), float(res)
                c = counts

                # the hot path: a closure (no attribute lookups), one compiled call
                def check(s1: Any, s2: Any) -> bool:
                    c[0] += 1
                    return free(m, x0, y0, h, s1[0], s1[1], s2[0], s2[1])  # type: ignore[no-any-return]

                self._check = check
                # the bindings look the override up on the instance: the closure is called
                # directly, one Python frame per motion
                setattr(self, "checkMotion", check)  # noqa: B010 - an instance override

            def checkMotion(self, s1: Any, s2: Any) -> bool:  # noqa: N802 - OMPL's name
                return self._check(s1, s2)  # type: ignore[no-any-return]

        _MOTION_VALIDATOR.append(LatticeMotionValidator)
    return _MOTION_VALIDATOR[0](si, mask, ox, oy, res, counts)


# ============================================================================ planners
_COMMON_OPTIONS: tuple[Option, ...] = (
    Option("simplify", bool, True, "shorten the route with OMPL's PathSimplifier (simplifyMax; "
           "lattice validity: then string pulling and corner relaxation on the lattice)"),
    Option("range_m", float, 0.0, "planner step range (m); 0 = OMPL's default", min=0.0),
    Option("resolution_m", float, 0.0,
           "motion-check spacing s (m); states keep margin + s/2; 0 = derived from margin and "
           "world size", min=0.0),
    Option("takeoff_altitude_m", float, 0.0,
           "band airspace: altitude (m) of the hover points above a ground start/goal; 0 = "
           "the lowest flight level in the band, else the band's minimum", min=0.0),
    Option("field_points", int, 500_000,
           "distance-field vertices (memory/precompute vs exact fallbacks)", min=1000,
           max=50_000_000),
    Option("verbose", bool, False, "let OMPL print its log messages"),
    Option("validity", str, "auto",
           "how states and motions are checked: 'field' (the excess field, exact fallback), "
           "'lattice' (the grid planners' lattice of each flight level; levels airspace "
           "only) or 'auto' (lattice where the field would be coarser than the margin)",
           choices=("auto", "field", "lattice")),
    Option("lattice_resolution_m", float, 0.0,
           "lattice validity: cell size (m) of the lattice (0 = the grid planners' default, "
           "1 m)", min=0.0, max=1000.0),
    Option("level_workers", int, 0,
           "processes solving the flight levels at once (levels airspace): 0 = auto (one "
           "per core under lattice validity, in a single-threaded process; else 1); the "
           "route is the same whatever the number", min=0, max=64),
    Option("cache_dir", str, "",
           "lattice validity: directory of the disk cache of large prepared lattices, shared "
           "with the grid planners ('' = $UTM_CACHE_DIR or ~/.cache/utm-toolkit; 'off' = no "
           "cache)"),
)
#: ``validity='auto'`` keeps the field while its vertex spacing is at most this many lattice
#: cells (and at most the smallest margin): small worlds (the paper's 200 m city: about
#: 2.1 m) keep the field, whose free space is not shrunk by a cell slack.
AUTO_LATTICE_CELLS = 4.0
#: Per-solve counters copied into each entry of ``info['levels']``.
_LEVEL_INFO = ("validity_checks", "motion_checks", "solve_ms", "simplify_ms",
               "lattice_shorten_ms", "certify_ms")
#: Default work budget of the optimising planners (validity checks): they would otherwise
#: improve until the time budget, and a time-limited run is not reproducible.
OPTIMIZING_MAX_CHECKS = 200_000
#: Planners that check lazily and spend most time in their graph (measured: BITstar ~15k,
#: AORRTC ~50k checks/s against ~150k for RRT*) get a budget lasting about as long.
_MAX_CHECKS = {"BITstar": 20_000, "AORRTC": 60_000}


def _max_checks_option(default: int, threaded: bool) -> Option:
    doc = ("work budget in validity checks (0 = time budget only); a run that ends on it "
           "before the time budget is reproducible")
    if threaded:
        doc += " (ignored: this planner's roadmap thread only honours the time budget)"
    return Option("max_checks", int, default, doc, min=0)
_OPT_OPTIONS: tuple[Option, ...] = (
    Option("objective", str, "length", "optimisation objective", choices=("length",)),
    Option("cost_threshold_factor", float, 0.0,
           "stop optimising once length <= factor x straight-line distance (0 = never)",
           min=0.0),
)


@dataclass
class _Query:
    """One OMPL solve, posed: the space (2D at ``z_fixed`` or 3D), hover points, columns."""

    problem: Problem
    dim: int  # 2: (x, y) at z_fixed; 3: (x, y, z)
    z_fixed: float
    lo: np.ndarray  # state-space bounds (m), length dim
    hi: np.ndarray
    s0: np.ndarray  # hover points above ground endpoints (3D, m)
    g0: np.ndarray
    pre: list[np.ndarray]  # take-off column points (empty for a start at the cruise altitude)
    post: list[np.ndarray]  # landing column points
    s_res: float  # motion-check spacing (m)
    pad: float  # states keep excess >= pad
    model: ClearanceModel
    fld: _Field | None  # field validity (None in lattice mode)
    deadline: float  # time.perf_counter() value at which the query's budget runs out
    t0: float  # time.perf_counter() when this solve started
    info: dict[str, Any] = field(default_factory=dict)
    lat: Lattice | None = None  # lattice validity: the lattice and the level's index
    level: int = -1
    s_att: np.ndarray | None = None  # lattice validity: where OMPL starts/ends (free cells)
    g_att: np.ndarray | None = None
    cells: tuple[int, int, int, int] = (0, 0, 0, 0)  # (iy, ix) of s_att, then of g_att

    def point(self, st: Any) -> list[float]:
        """A state as a 3D world point."""
        return [st[0], st[1], self.z_fixed] if self.dim == 2 else [st[0], st[1], st[2]]


@dataclass(frozen=True)
class _Prepared:
    """What :meth:`OMPLPlanner.prepare` makes: the world box and its excess field (field
    validity) or the grid planners' lattice of the flight levels (lattice validity)."""

    lo: np.ndarray
    hi: np.ndarray
    s_res: float
    fld: _Field | None
    field_ms: float  # build time of the field, or of the lattice and its components
    lat: Lattice | None = None  # lattice validity (else the field's)


class OMPLPlanner(BasePlanner):
    """Base of the OMPL planner classes; subclasses set ``name`` and ``ompl_class``."""

    ompl_class: ClassVar[str] = ""
    optimizing: ClassVar[bool] = False
    #: Whether the last :meth:`prepare` found its field already built (``info['field_reused']``).
    last_prepare_reused: bool = False

    # ------------------------------------------------------------------ preparation
    def _resolution(self, model: ClearanceModel, extent: float) -> float:
        s = float(self.config["resolution_m"])
        if s > 0:
            return s
        # Fine enough not to close passages a margin-wide gap apart, coarse enough to be fast.
        return float(np.clip(0.5 * model.min_margin_m, 0.002 * extent, 0.02 * extent))

    @property
    def lattice_resolution_m(self) -> float:
        """Cell size (m) of the lattice of lattice validity (the option, default 1 m)."""
        from .grid import DEFAULT_RESOLUTION_M

        return float(self.config["lattice_resolution_m"]) or DEFAULT_RESOLUTION_M

    def validity(self, problem: Problem) -> str:
        """``"lattice"`` or ``"field"``: the ``validity`` option, resolved for ``problem``.
        ``auto`` picks the lattice in the ``levels`` airspace when the excess field's vertex
        spacing for this world exceeds both the smallest margin and
        :data:`AUTO_LATTICE_CELLS` lattice cells (the field is then too coarse to decide most
        states near buildings: they fall back to the exact distance) and the lattice fits the
        memory budget; the field otherwise (always in a band)."""
        v = str(self.config["validity"])
        kind = problem.space.kind
        if v == "lattice" and kind != "levels":
            raise InputError(
                f"option 'validity' of planner {self.name!r}: 'lattice' plans on the flight "
                f"levels only (the lattice knows their altitudes, not a band's), airspace "
                f"{problem.space} is a band; use validity='field' or 'auto' there")
        if v != "auto":
            return v
        world, model = problem.world, problem.clearance
        if kind != "levels" or world is None or model is None:
            return "field"
        b = world.bounds
        lo, hi = np.array(b[:3], float), np.array(b[3:], float)
        s_res = self._resolution(model, float(np.linalg.norm(hi - lo)))
        h, _ = _field_spacing(lo, hi, int(self.config["field_points"]), 0.5 * s_res)
        res = self.lattice_resolution_m
        if h <= max(model.min_margin_m, AUTO_LATTICE_CELLS * res):
            return "field"
        from .grid import memory_limit_bytes, planning_bytes

        groups = 1 if model.uniform else 1 + len(model.groups)
        n_levels = len(problem.space.levels_within(world.levels))
        if planning_bytes(world, res, n_levels, three_d=False, groups=groups) > \
                memory_limit_bytes():
            return "field"
        return "lattice"

    def _grid_planner(self) -> Any:
        """The astar2d instance whose prepared lattice lattice validity uses (its cache,
        in memory and on disk, is the astar2d planner's)."""
        gp = self.__dict__.get("_lattice_planner")
        if gp is None:
            from .registry import make_planner

            gp = make_planner("astar2d", resolution_m=float(self.config["lattice_resolution_m"]),
                              cache_dir=str(self.config["cache_dir"]))
            self.__dict__["_lattice_planner"] = gp
        return gp

    def _prepare_lattice(self, problem: Problem) -> _Prepared:
        """Lattice validity: the grid planners' 2D lattice of the problem's flight levels
        (astar2d's preparation) and the connected components of each level's free cells."""
        from ..geometry.derived import peek

        world = problem.world
        assert world is not None
        b = world.bounds
        lo, hi = np.array(b[:3], float), np.array(b[3:], float)
        t = time.perf_counter()
        # the lattice of the World (a grid given with the problem has its own semantics)
        lat = self._grid_planner().prepare(
            dataclasses.replace(problem, grid=None) if problem.grid is not None else problem)
        levels = range(lat.shape[0])
        self.last_prepare_reused = all(peek(lat, _LABELS_NS, L) is not None for L in levels)
        for L in levels:
            _lattice_labels(lat, L)
        from ._lattice_motion import warm_up

        warm_up()  # load the compiled kernels now, not in the first query
        ms = (time.perf_counter() - t) * 1e3
        return _Prepared(lo, hi, float(lat.grid.resolution), None, ms, lat)

    def prepare(self, problem: Problem) -> _Prepared:
        """Field validity: the excess field over the world's box (ground to ceiling), built
        once per world and settings (the expensive part: one exact ``world.distance`` per
        vertex), cached on the World and shared by every OMPL planner and airspace. Lattice
        validity: the grid planners' lattice (see :meth:`_prepare_lattice`); no field."""
        if problem.world is None:
            raise InputError(f"planner {self.name!r} needs a Problem with a world (buildings)")
        model = problem.clearance
        assert model is not None
        if self.validity(problem) == "lattice":
            return self._prepare_lattice(problem)
        b = problem.world.bounds
        lo, hi = np.array(b[:3], float), np.array(b[3:], float)
        s_res = self._resolution(model, float(np.linalg.norm(hi - lo)))
        points = int(self.config["field_points"])
        key = (problem.margin_m, model.regulation, tuple(lo.tolist()), tuple(hi.tolist()),
               points, round(s_res, 9))

        def build() -> _Prepared:
            t = time.perf_counter()
            # h_min and tau (>= pad) depend on the spacing only, not on the endpoints.
            fld = _build_field(model, lo, hi, points, h_min=0.5 * s_res, tau=s_res)
            return _Prepared(lo, hi, s_res, fld, (time.perf_counter() - t) * 1e3)

        # One namespace for every OMPL planner: they share the field of a world.
        from ..geometry.derived import derived, peek

        self._prepared_on.add(problem.world)
        self.last_prepare_reused = peek(problem.world, "planner:ompl-field", key) is not None
        return derived(problem.world, "planner:ompl-field", key, build)

    def clear(self) -> None:
        from ..geometry.derived import clear

        for obj in list(self._prepared_on):
            clear(obj, "planner:ompl-field")
        gp = self.__dict__.get("_lattice_planner")
        if gp is not None:
            gp.clear()
        super().clear()

    # ------------------------------------------------------------------ layers
    def _layers(self, problem: Problem) -> list[tuple[float, float, float]]:
        """The (cruise altitude, z low, z high) of each solve: one per flight level in
        ``levels`` (2D), one 3D band in ``band`` (cruise = its hover altitude)."""
        world = problem.world
        assert world is not None
        air = problem.space
        if air.kind == "levels":
            return [(h, h, h) for h in air.levels_within(world.levels)]
        inside = [h for h in world.levels if air.min_m <= h <= air.max_m]
        cruise = float(self.config["takeoff_altitude_m"]) or (inside[0] if inside else air.min_m)
        if not (air.min_m <= cruise <= air.max_m):
            raise InputError(
                f"option 'takeoff_altitude_m' of planner {self.name!r}: {cruise:g} m is outside "
                f"the airspace {air}")
        return [(cruise, air.min_m, air.max_m)]

    def _endpoints(self, problem: Problem, cruise: float, zlo: float, zhi: float
                   ) -> tuple[np.ndarray, np.ndarray, list[np.ndarray], list[np.ndarray]]:
        """Hover points and the vertical legs between them and the start/goal."""
        world = problem.world
        assert world is not None
        pre: list[np.ndarray] = []
        post: list[np.ndarray] = []
        out = []
        for what, pt, cols in (("start", problem.start, pre), ("goal", problem.goal, post)):
            p = np.asarray(pt, float)
            b = world.bounds
            if not (b[0] <= p[0] <= b[3] and b[1] <= p[1] <= b[4] and b[2] <= p[2] <= b[5]):
                raise PlanningError(
                    f"{what} ({p[0]:g}, {p[1]:g}, {p[2]:g}) is outside the world bounds {b}")
            ground = p[2] <= b[2] + 1e-9
            if zlo - 1e-9 <= p[2] <= zhi + 1e-9 and zlo < zhi and not ground:
                out.append(p)  # airborne in the band: plan from the point itself
                continue
            q = np.array([p[0], p[1], cruise])
            if np.linalg.norm(q - p) > 1e-9:
                cols.extend([p, q])
            out.append(q)
        post.reverse()  # landing column goes down: cruise point first
        return out[0], out[1], pre, post

    # ------------------------------------------------------------------ plan
    def plan(self, problem: Problem) -> PlanResult:
        """Plan ``problem`` (needs ``problem.world``); see the module docstring."""
        import ompl.util as ou

        self.check_airspace(problem)
        prep = self.prepare(problem)
        ou.setLogLevel(ou.LOG_INFO if self.config["verbose"] else ou.LOG_NONE)
        world, model = problem.world, problem.clearance
        assert world is not None and model is not None
        for what, p in (("start", problem.start), ("goal", problem.goal)):
            e_p = float(model.excess_points(np.asarray([p], float))[0])
            if e_p < 0:
                d_p = float(world.distance(np.asarray([p], float))[0])
                raise PlanningError(
                    f"{what} ({p[0]:g}, {p[1]:g}, {p[2]:g}) is inside the safety margin: "
                    f"clearance {d_p:.3f} m is {-e_p:.3f} m short of its margin")
        t_start = time.perf_counter()
        deadline = t_start + problem.time_budget_s
        layers = self._layers(problem)
        flat = problem.space.kind == "levels"
        best: PlanResult | None = None
        tried: list[dict[str, Any]] = []
        column_errors: list[str] = []
        outcomes: list[PlanResult] = []
        straight = math.dist(problem.start[:2], problem.goal[:2])
        workers = self._level_workers(prep, layers)
        done = self._layers_parallel(problem, prep, model, layers, flat, deadline, workers) \
            if workers > 1 else None
        for i, (cruise, zlo, zhi) in enumerate(layers):
            if flat and best is not None:
                bound = straight + abs(problem.start[2] - cruise) + abs(problem.goal[2] - cruise)
                if bound >= best.length_m - 1e-9:
                    continue  # no route at this level can be shorter than the one found
            if done is None:
                if time.perf_counter() >= deadline:
                    break
                res, why = self._layer(problem, prep, model, (cruise, zlo, zhi), flat, deadline)
            else:  # solved in parallel: taken in the same order, with the same rule
                item = done[i]
                if isinstance(item, BaseException):
                    raise item
                res, why = item
            if res is None:
                column_errors.append(why)
                continue
            outcomes.append(res)
            tried.append({"altitude_m": cruise if flat else None, "status": res.status.value,
                          "length_m": res.length_m if res.solved else None,
                          "time_ms": res.time_ms,
                          **{k: res.info[k] for k in _LEVEL_INFO if k in res.info}})
            if res.solved and (best is None or res.length_m < best.length_m - 1e-9):
                best = res
        ms = (time.perf_counter() - t_start) * 1e3
        if not outcomes and column_errors:
            raise PlanningError(column_errors[0] if len(layers) == 1 else
                                f"no flight level is reachable: {column_errors[0]}")
        expansions = sum(r.expansions or 0 for r in outcomes) or None
        if best is not None:
            info = dict(best.info, airspace=str(problem.space))
            if flat:
                info["levels"] = tried
            return dataclasses.replace(best, time_ms=ms, expansions=expansions, info=info)
        statuses = {r.status for r in outcomes}
        status = (FAILED if FAILED in statuses else TIMEOUT if TIMEOUT in statuses or not
                  outcomes else NO_PATH)
        info = dict(outcomes[-1].info if outcomes else {}, airspace=str(problem.space))
        if flat:
            info["levels"] = tried
        msg = outcomes[-1].message if outcomes else "the time budget ran out"
        if flat and len(outcomes) > 1:
            msg = f"no route on any of {len(outcomes)} flight levels: {msg}"
        return self.result(problem, status, time_ms=ms, expansions=expansions, info=info,
                           message=msg)

    def _layer(self, problem: Problem, prep: _Prepared, model: ClearanceModel,
               layer: tuple[float, float, float], flat: bool, deadline: float,
               isolated: bool = False) -> tuple[PlanResult | None, str]:
        """Pose and solve one layer (a flight level, or the band): its result, or None and
        why the level cannot be entered (a column inside the margin). ``isolated``: already
        in a child process (no second fork for crash-prone planners)."""
        cruise, zlo, zhi = layer
        q, why = self._pose(problem, prep, model, cruise, zlo, zhi, flat, deadline)
        if q is None:
            return None, why
        crash_prone = self.ompl_class in _CRASH_PRONE and not isolated
        if q.lat is not None:
            res = self._lattice_disconnected(q)
            if res is None:
                res = self._solve_isolated(q) if crash_prone else self._solve(q)
        elif q.fld is not None and not _connected(q.fld, q.s0, q.g0, flat):
            q.info["proof"] = ("distance-field connectivity: start and goal regions are "
                               "disjoint")
            res = self.result(problem, NO_PATH, time_ms=(time.perf_counter() - q.t0) * 1e3,
                              info=q.info, message="no route keeps the margin: the goal is "
                              "not reachable from the start" + (f" at {cruise:g} m" if flat
                                                                else " in the band"))
        else:
            res = self._solve_isolated(q) if crash_prone else self._solve(q)
        return res, ""

    def _level_workers(self, prep: _Prepared, layers: list[tuple[float, float, float]]) -> int:
        """How many processes solve the flight levels: the ``level_workers`` option, or
        (0, auto) one per core up to the levels' count under lattice validity (each level
        a city-scale solve), in a process that may fork safely (one thread, not a daemon);
        else 1 (in this process)."""
        import multiprocessing as mp
        import os
        import threading

        n = int(self.config["level_workers"])
        if len(layers) < 2 or self.ompl_class in _THREADED:
            return 1
        if n == 0:
            # a worker of a study (daemonic, threaded) already has its cores' work
            if prep.lat is None or threading.active_count() > 1 or mp.current_process().daemon:
                return 1
            n = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else \
                (os.cpu_count() or 1)
        return max(1, min(n, len(layers)))

    def _layers_parallel(self, problem: Problem, prep: _Prepared, model: ClearanceModel,
                         layers: list[tuple[float, float, float]], flat: bool, deadline: float,
                         workers: int) -> dict[int, Any]:
        """Every layer's :meth:`_layer` outcome, solved by ``workers`` forked processes that
        take the next unsolved layer in turn (each solve is seeded on its own, so its result
        is the one this process would get). A layer whose process died without an answer
        (a crash inside OMPL) is a failed run; an exception is returned in its place."""
        import multiprocessing as mp
        from multiprocessing.connection import wait

        nxt = mp.get_context("fork").Value("i", 0)
        kids = [_Forked(_layers_child, (self, problem, prep, model, layers, flat, deadline,
                                        nxt)) for _ in range(workers)]
        out: dict[int, Any] = {}
        t0 = time.perf_counter()
        try:
            live: list[Any] = [k.conn for k in kids]
            while live and len(out) < len(layers):
                ready: list[Any] = wait(live, timeout=max(deadline - time.perf_counter(), 0.0)
                                        + 60.0)
                if not ready:
                    break
                for c in ready:
                    try:
                        i, item = c.recv()
                    except (EOFError, OSError):
                        live.remove(c)  # its process ended
                        continue
                    out[i] = item
        except BaseException:  # interrupted: end the children now
            for k in kids:
                k.kill()
            raise
        finally:
            for k in kids:
                k.close()
        for i in range(len(layers)):
            if i not in out:
                out[i] = (self.result(
                    problem, FAILED, time_ms=(time.perf_counter() - t0) * 1e3,
                    info={"level_workers": workers},
                    message=f"the process solving the level at {layers[i][0]:g} m ended "
                    f"without a result (a crash inside OMPL's {self.ompl_class})"), "")
        return out

    def _pose(self, problem: Problem, prep: _Prepared, model: ClearanceModel, cruise: float,
              zlo: float, zhi: float, flat: bool, deadline: float
              ) -> tuple[_Query | None, str]:
        """The query of one layer, or None and why (a column inside the margin)."""
        s0, g0, pre, post = self._endpoints(problem, cruise, zlo, zhi)
        for what, p, col in (("start", problem.start, pre), ("goal", problem.goal, post)):
            if col:
                e_c = float(model.excess_segments(np.asarray([col[0]]), np.asarray([col[1]]))[0])
                if e_c < 0:
                    return None, (
                        f"{what}'s vertical column at ({p[0]:g}, {p[1]:g}) up to "
                        f"{max(col[0][2], col[1][2]):g} m comes {-e_c:.3f} m inside the margin")
        if prep.lat is not None:
            return self._pose_lattice(problem, prep, model, cruise, s0, g0, pre, post, deadline)
        e_ends = model.excess_points(np.vstack([s0, g0]))
        s_res = prep.s_res
        # The hover points must pass the padded check; shrink the spacing if they are close.
        pad = min(0.5 * s_res, 0.5 * float(e_ends.min())) if e_ends.min() < s_res else 0.5 * s_res
        if pad <= 1e-6:
            return None, (f"the hover point at {cruise:g} m is at its margin (excess "
                          f"{float(e_ends.min()):.3g} m)")
        b = prep.lo, prep.hi
        if flat:
            lo, hi = b[0][:2].copy(), b[1][:2].copy()
        else:
            lo = np.array([b[0][0], b[0][1], zlo])
            hi = np.array([b[1][0], b[1][1], zhi])
        fld = prep.fld
        assert fld is not None
        q = _Query(problem, 2 if flat else 3, cruise, lo, hi, s0, g0, pre, post, 2.0 * pad,
                   pad, model, fld, deadline, time.perf_counter())
        q.info.update({
            "ompl_planner": self.ompl_class, "validity": "field", "resolution_m": q.s_res,
            "pad_m": pad,
            "cruise_altitude_m": cruise, "field_spacing_m": fld.h,
            "field_shape": list(fld.shape), "field_ms": prep.field_ms,
            "field_reused": self.last_prepare_reused,
        })
        return q, ""

    def _pose_lattice(self, problem: Problem, prep: _Prepared, model: ClearanceModel,
                      cruise: float, s0: np.ndarray, g0: np.ndarray, pre: list[np.ndarray],
                      post: list[np.ndarray], deadline: float) -> tuple[_Query | None, str]:
        """The query of one flight level under lattice validity: the hover points attached
        to free cells of the level (see :func:`_lattice_attach`), or None and why."""
        lat = prep.lat
        assert lat is not None
        near = [k for k, h in enumerate(lat.levels) if abs(h - cruise) <= 1e-6]
        if not near:  # cannot happen: the lattice is rasterised at the airspace's levels
            return None, f"the lattice has no level at {cruise:g} m"
        L = near[0]
        att = []
        for what, p, hover in (("start", problem.start, s0), ("goal", problem.goal, g0)):
            a = _lattice_attach(lat, L, model, hover)
            if a is None:
                return None, (
                    f"{what} ({p[0]:g}, {p[1]:g}, {p[2]:g}): no free cell of the "
                    f"{lat.grid.resolution:g} m lattice at {cruise:g} m is joined to the point "
                    f"above it by a straight leg that keeps the margin (within a few margins); "
                    f"validity='field' or a finer lattice_resolution_m may join it")
            att.append(a)
        s_res = float(lat.grid.resolution)
        lo, hi = prep.lo[:2].copy(), prep.hi[:2].copy()
        q = _Query(problem, 2, cruise, lo, hi, s0, g0, pre, post, s_res, 0.0, model, None,
                   deadline, time.perf_counter(), lat=lat, level=L, s_att=att[0][0],
                   g_att=att[1][0], cells=(att[0][2], att[0][3], att[1][2], att[1][3]))
        q.info.update({
            "ompl_planner": self.ompl_class, "validity": "lattice", "resolution_m": s_res,
            "lattice_resolution_m": s_res, "cruise_altitude_m": cruise,
            "lattice_shape": list(lat.shape), "lattice_ms": prep.field_ms,
            "lattice_reused": self.last_prepare_reused,
            "attach_m": [att[0][1], att[1][1]],
        })
        return q, ""

    def _lattice_disconnected(self, q: _Query) -> PlanResult | None:
        """A failed result when the attached start and goal lie in different components of
        the level's free cells (not a proof that no route exists: the lattice is
        conservative), else None."""
        lat = q.lat
        assert lat is not None
        siy, six, giy, gix = q.cells
        if _lattice_component(lat, q.level, siy, six) == \
                _lattice_component(lat, q.level, giy, gix):
            return None
        res = lat.grid.resolution
        return self.result(
            q.problem, FAILED, time_ms=(time.perf_counter() - q.t0) * 1e3, info=q.info,
            message=f"the {res:g} m lattice at {q.z_fixed:g} m does not connect the start and "
            f"the goal (its free cells are a conservative subset of the airspace keeping the "
            f"margin); validity='field' or a finer lattice_resolution_m may")

    def _solve_isolated(self, q: _Query) -> PlanResult:
        """Run :meth:`_solve` in a forked child so a crash inside OMPL becomes a failed run
        instead of killing the caller (AORRTC in ompl 2.0.1 can segfault in
        AOXRRTConnect::findNeighbour when no tree node lies within its neighbourhood radius,
        an upstream bug). The child inherits the distance field; only the result comes back.
        """
        problem, t0 = q.problem, q.t0
        child = _Forked(_child_solve, (self, q))
        result: PlanResult | None = None
        try:
            if child.conn.poll(max(q.deadline - time.perf_counter(), 0.0) + 60.0):
                result = child.conn.recv()
        except (EOFError, OSError):
            result = None
        except BaseException:  # interrupted (SIGINT/SIGTERM): end the child now, not later
            child.kill()
            raise
        finally:
            child.close()
        if result is not None:
            return result
        code = child.exitcode
        why = (f"signal {-code}" if code is not None and code < 0 else f"exit status {code}")
        return self.result(problem, FAILED, time_ms=(time.perf_counter() - t0) * 1e3,
                           info=dict(q.info, crashed=why),
                           message=f"OMPL's {self.ompl_class} crashed ({why}); a known "
                           "upstream bug in ompl 2.0.1, the run is recorded as failed")

    def _solve(self, q: _Query) -> PlanResult:
        """Set up OMPL on the distance field and solve; certify and repair the route."""
        import ompl.base as ob
        import ompl.geometric as og
        import ompl.util as ou

        problem, s0, g0, ex, info, t0 = q.problem, q.s0, q.g0, q.model, q.info, q.t0
        dim = q.dim
        stats: dict[str, Any] = {}
        lat = q.lat
        if lat is not None:  # its kernels were loaded by prepare()
            mask = lat.blocked[q.level]
            ox, oy = lat.grid.origin
            # [checks (motions only: states are not checked), exact fallbacks (none)]
            stats["_counts"] = [0, 0]
            checker = None
        else:
            assert q.fld is not None
            checker = _make_checker(q.fld, ex, q.pad, stats, q.z_fixed if dim == 2 else None)
        counts = stats["_counts"]
        # Seed before any OMPL object exists: the space's default projection (KPIECE) is
        # random too. OMPL ignores seed 0.
        ou.RNG.setSeed(int(problem.seed) % 2_147_483_646 + 1)
        space = ob.RealVectorStateSpace(dim)
        bounds = ob.RealVectorBounds(dim)
        for i in range(dim):
            bounds.setLow(i, float(q.lo[i]))
            bounds.setHigh(i, float(q.hi[i]))
        space.setBounds(bounds)
        space.setLongestValidSegmentFraction(q.s_res / space.getMaximumExtent())
        si = ob.SpaceInformation(space)
        if lat is not None:
            # a returned path is made of motions the lattice motion validator checked (both
            # end cells included), so states need no check of their own: OMPL's C++
            # all-valid checker spares a Python call per state (about 40 % of the calls)
            si.setStateValidityChecker(ob.AllValidStateValidityChecker(si))
        else:
            si.setStateValidityChecker(checker)
        mv = None  # kept alive (a Python object OMPL calls) until the solve is over
        if lat is not None:
            mv = _lattice_motion_validator(ob, si, mask, ox, oy, lat.grid.resolution, counts)
            si.setMotionValidator(mv)
        si.setup()

        def state(p: np.ndarray) -> Any:
            st = space.allocState()
            for i in range(dim):
                st[i] = float(p[i])
            return st

        pdef = ob.ProblemDefinition(si)
        # lattice validity: OMPL plans between the free cells the hover points attach to
        ompl_s = s0 if q.s_att is None else q.s_att
        ompl_g = g0 if q.g_att is None else q.g_att
        pdef.setStartAndGoalStates(state(ompl_s), state(ompl_g))
        obj = ob.PathLengthOptimizationObjective(si)
        if not self.optimizing:
            # Any solution satisfies the objective, so roadmap planners (PRM) stop at the first.
            obj.setCostThreshold(ob.Cost(math.inf))
        elif self.config["cost_threshold_factor"] > 0:
            straight = float(np.linalg.norm((g0 - s0)[:dim]))
            obj.setCostThreshold(ob.Cost(self.config["cost_threshold_factor"] * straight))
        pdef.setOptimizationObjective(obj)
        planner = getattr(og, self.ompl_class)(si)
        if self.config["range_m"] > 0 and hasattr(planner, "setRange"):
            planner.setRange(float(self.config["range_m"]))
        planner.setProblemDefinition(pdef)
        planner.setup()

        budget = max(q.deadline - time.perf_counter(), 1e-3)
        max_checks = int(self.config["max_checks"])
        ptc = ob.timedPlannerTerminationCondition(budget)
        if max_checks > 0 and self.ompl_class not in _THREADED:
            ptc = ob.plannerOrTerminationCondition(
                ptc, ob.PlannerTerminationCondition(lambda: counts[0] >= max_checks))
        t_solve = time.perf_counter()
        status = planner.solve(ptc)
        solve_s = time.perf_counter() - t_solve
        code = status.getStatus()
        info["ompl_status"] = str(status)
        info["validity_checks"] = int(counts[0])
        info["exact_fallbacks"] = int(counts[1])
        if lat is not None:
            info["motion_checks"] = int(counts[0])
        info["checks_per_s"] = counts[0] / solve_s if solve_s > 0 else None
        info["solve_ms"] = solve_s * 1e3
        # What ended the solve: only "work budget" and "planner" runs are reproducible.
        info["stopped_by"] = ("work budget" if max_checks and counts[0] >= max_checks else
                              "time budget" if solve_s >= 0.999 * budget else "planner")
        expansions: int | None = None
        if self.ompl_class not in _NO_PLANNER_DATA:
            pd = ob.PlannerData(si)
            planner.getPlannerData(pd)
            expansions = int(pd.numVertices()) or None  # 0: the planner exports no graph
        elif hasattr(planner, "numIterations"):
            info["iterations"] = int(planner.numIterations())
            info["batches"] = int(planner.numBatches())
        exact = code == ob.PlannerStatus.EXACT_SOLUTION and pdef.hasExactSolution()
        if not exact:
            ms = (time.perf_counter() - t0) * 1e3
            if code == ob.PlannerStatus.INFEASIBLE:
                return self.result(problem, NO_PATH, time_ms=ms, expansions=expansions,
                                   info=info, message="OMPL proved the problem infeasible")
            why = ("work budget" if max_checks and counts[0] >= max_checks else
                   f"time budget {problem.time_budget_s:g} s")
            return self.result(problem, TIMEOUT, time_ms=ms, expansions=expansions, info=info,
                               message=f"no exact solution within the {why} ({status})")

        path = og.PathGeometric(pdef.getSolutionPath())
        info["raw_states"] = int(path.getStateCount())
        info["raw_length_m"] = float(path.length())
        if self.config["simplify"]:
            t_simp = time.perf_counter()
            og.PathSimplifier(si).simplifyMax(path)
            info["simplify_ms"] = (time.perf_counter() - t_simp) * 1e3
        pts = np.array([q.point(path.getState(i)) for i in range(path.getStateCount())])
        if lat is not None and self.config["simplify"] and len(pts) > 2:
            from ._lattice_motion import shorten_on_lattice

            t_short = time.perf_counter()
            xy = shorten_on_lattice(np.ascontiguousarray(pts[:, :2]), mask, float(ox),
                                    float(oy), float(lat.grid.resolution))
            pts = np.column_stack([xy, np.full(len(xy), q.z_fixed)])
            info["lattice_shorten_ms"] = (time.perf_counter() - t_short) * 1e3
        # OMPL's goal test has a (tiny) tolerance: make the ends exactly the hover points
        # (lattice validity: this splices in the legs from the hover points to the cells
        # they attach to, checked exactly when attached and again below).
        if np.linalg.norm(pts[0] - s0) > 1e-9:
            pts = np.vstack([s0, pts])
        if np.linalg.norm(pts[-1] - g0) > 1e-9:
            pts = np.vstack([pts, g0])
        pts[0], pts[-1] = s0, g0
        t_cert = time.perf_counter()
        pts, repairs, ok = _certify_and_repair(pts, ex, si, state, q.point, og, ob, q.deadline)
        info["certify_ms"] = (time.perf_counter() - t_cert) * 1e3
        info["repaired_segments"] = repairs
        route = np.vstack([np.array(q.pre[:1]).reshape(-1, 3), pts,
                           np.array(q.post[-1:]).reshape(-1, 3)])
        ms = (time.perf_counter() - t0) * 1e3
        if not ok:
            return self.result(problem, FAILED, time_ms=ms, expansions=expansions, info=info,
                               message="OMPL's route comes inside the margin between motion "
                               "checks and could not be repaired")
        excess = float(ex.excess_segments(route[:-1], route[1:]).min()) if len(route) > 1 \
            else 0.0
        info["min_excess_m"] = excess
        if excess < 0:  # cannot happen after the checks above; never return it as solved
            return self.result(problem, FAILED, time_ms=ms, expansions=expansions, info=info,
                               message=f"route comes {-excess:.3f} m inside its margin")
        return self.result(problem, SOLVED, waypoints=tuple(map(tuple, route)),
                           length_m=route_length(route), time_ms=ms, expansions=expansions,
                           info=info)


def _certify_and_repair(pts: np.ndarray, ex: ClearanceModel, si: Any,
                        state: Callable[[np.ndarray], Any], to_point: Callable[[Any], Any],
                        og: Any, ob: Any, deadline: float, rounds: int = 4
                        ) -> tuple[np.ndarray, int, bool]:
    """Check every segment exactly; replan offending ones locally with RRTConnect.
    ``state`` makes an OMPL state of a world point, ``to_point`` a world point of a state."""
    repairs = 0
    for _ in range(rounds):
        if len(pts) < 2:
            return pts, repairs, True
        e = ex.excess_segments(pts[:-1], pts[1:])
        bad = np.flatnonzero(e < 0)
        if len(bad) == 0:
            return pts, repairs, True
        k = int(bad[0])
        left = max(deadline - time.perf_counter(), 0.2)
        sub = _local_plan(pts[k], pts[k + 1], si, state, to_point, og, ob, min(left, 2.0))
        if sub is None:
            return pts, repairs, False
        pts = np.vstack([pts[:k], sub, pts[k + 2:]])
        repairs += 1
    e = ex.excess_segments(pts[:-1], pts[1:])
    return pts, repairs, bool(np.all(e >= 0))


def _local_plan(a: np.ndarray, b: np.ndarray, si: Any, state: Callable[[np.ndarray], Any],
                to_point: Callable[[Any], Any], og: Any, ob: Any,
                budget_s: float) -> np.ndarray | None:
    pdef = ob.ProblemDefinition(si)
    pdef.setStartAndGoalStates(state(a), state(b))
    pl = og.RRTConnect(si)
    pl.setProblemDefinition(pdef)
    pl.setup()
    st = pl.solve(ob.timedPlannerTerminationCondition(budget_s))
    if st.getStatus() != ob.PlannerStatus.EXACT_SOLUTION:
        return None
    path = og.PathGeometric(pdef.getSolutionPath())
    og.PathSimplifier(si).reduceVertices(path)
    return np.array([to_point(path.getState(i)) for i in range(path.getStateCount())])


class _Forked:
    """``target(*args, conn)`` run in a forked child process, ``conn`` the sending end of a
    pipe whose receiving end is :attr:`conn` here. ``os.fork`` itself, not
    ``multiprocessing.Process``: a daemonic process (a Dask worker of ``utm sweep`` or
    ``utm compare --workers``) may fork, while multiprocessing refuses it children. The
    child ends with the parent (``PR_SET_PDEATHSIG`` on Linux) and never returns from
    ``target`` into the parent's code (``os._exit``)."""

    def __init__(self, target: Callable[..., None], args: tuple[Any, ...]) -> None:
        import multiprocessing as mp
        import os

        self.conn, send = mp.Pipe(duplex=False)
        pid = os.fork()
        if pid == 0:  # the child
            try:
                self.conn.close()
                _die_with_parent()
                target(*args, send)
            finally:
                os._exit(0)
        send.close()
        self.pid = pid
        self.exitcode: int | None = None

    def poll_exit(self) -> bool:
        """Whether the child has ended (reaped; :attr:`exitcode` set, negative: a signal)."""
        import os

        if self.exitcode is not None:
            return True
        try:
            pid, status = os.waitpid(self.pid, os.WNOHANG)
        except ChildProcessError:  # reaped elsewhere
            self.exitcode = -1
            return True
        if pid == 0:
            return False
        self.exitcode = os.waitstatus_to_exitcode(status)
        return True

    def join(self, timeout: float) -> None:
        end = time.monotonic() + timeout
        while not self.poll_exit() and time.monotonic() < end:
            time.sleep(0.005)

    def kill(self) -> None:
        import os
        import signal

        if not self.poll_exit():
            with contextlib.suppress(ProcessLookupError):
                os.kill(self.pid, signal.SIGKILL)

    def close(self) -> None:
        """Kill the child if it still runs, reap it, close the pipe."""
        self.join(5.0)
        if not self.poll_exit():
            self.kill()
            self.join(5.0)
        self.conn.close()


def _die_with_parent() -> None:
    """In a forked child: be killed when the parent dies (Linux prctl; elsewhere nothing)."""
    import ctypes
    import signal
    import sys

    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError, AttributeError):  # no prctl: nothing
            ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGKILL))  # PR_SET_PDEATHSIG


def _layers_child(planner: OMPLPlanner, problem: Problem, prep: _Prepared,
                  model: ClearanceModel, layers: list[tuple[float, float, float]], flat: bool,
                  deadline: float, nxt: Any, conn: Any) -> None:
    """Body of the forked children of OMPLPlanner._layers_parallel: solve the next layer
    until none is left, sending ``(index, (result | None, why))`` or ``(index, exception)``."""
    import faulthandler
    import os

    faulthandler.disable()  # a crash is reported by the parent, in one line
    try:
        while True:
            with nxt.get_lock():
                i = int(nxt.value)
                nxt.value = i + 1
            if i >= len(layers):
                break
            try:
                item: Any = planner._layer(problem, prep, model, layers[i], flat, deadline,
                                           isolated=True)
            except Exception as exc:  # sent to the parent, raised there in level order
                item = exc
            conn.send((i, item))
    except BaseException:  # pragma: no cover - interrupted: the parent reports it
        pass
    finally:
        conn.close()
        os._exit(0)  # no interpreter teardown in the child (nanobind leak report, atexit)


def _child_solve(planner: OMPLPlanner, q: _Query, conn: Any) -> None:
    """Body of the forked child of OMPLPlanner._solve_isolated."""
    import faulthandler
    import os

    faulthandler.disable()  # a crash is reported by the parent, in one line
    try:
        conn.send(planner._solve(q))
    except BaseException as exc:  # report, never raise across the fork
        conn.send(planner.result(q.problem, FAILED,
                                 time_ms=(time.perf_counter() - q.t0) * 1e3, info=dict(q.info),
                                 message=f"{type(exc).__name__}: {exc}"))
    finally:
        conn.close()
        os._exit(0)  # no interpreter teardown in the child (nanobind leak report, atexit)


def _make_class(ompl_name: str, optimizing: bool) -> type[OMPLPlanner]:
    threaded = ompl_name in _THREADED
    checks = (_MAX_CHECKS.get(ompl_name, OPTIMIZING_MAX_CHECKS)
              if optimizing and not threaded else 0)
    opts = (_COMMON_OPTIONS + (_max_checks_option(checks, threaded),)
            + (_OPT_OPTIONS if optimizing else ()))
    doc = (f"OMPL's {ompl_name} ({'optimising, ' if optimizing else ''}geometric) on each "
           "flight level (2D) or in an altitude band (3D); routes certified exactly.")
    specs = PlannerSpecs(deterministic=not threaded,
                         optimal="asymptotic" if optimizing else "none",
                         complete="probabilistic", airspaces=frozenset({"levels", "band"}),
                         needs_world=True)
    return type(ompl_name, (OMPLPlanner,), {
        "name": ompl_name.lower(), "ompl_class": ompl_name, "optimizing": optimizing,
        "specs": specs, "options": opts,
        "summary": doc, "__doc__": doc, "__module__": __name__,
    })


#: One class per wrapped OMPL planner, whether or not the installed ompl binds it.
_CLASSES: tuple[type[OMPLPlanner], ...] = tuple(
    _make_class(n, o) for n, o in OMPL_PLANNERS.items())
globals().update({c.__name__: c for c in _CLASSES})
