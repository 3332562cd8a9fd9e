"""OMPL's geometric planners behind the planner protocol (lazy import of ``ompl``).

Every geometric planner the installed ``ompl`` package binds among :data:`OMPL_PLANNERS` is
exposed as a planner class named after the OMPL class in lower case (``rrtconnect``,
``bitstar``, ...). :func:`available_planners` is the registry's entry point: it returns
``[]`` when ``ompl`` does not import, and :func:`ompl_unavailable_reason` says why.

How a query is posed
--------------------
* State space: ``RealVectorStateSpace(3)`` bounded by ``world.bounds`` in x and y and by
  ``[max(zmin, min_altitude_m), zmax]`` in z (zmax is the flight ceiling).
* Start or goal on the ground (z = zmin): OMPL plans between the points straight above them
  at the cruise altitude (``takeoff_altitude_m``, default ``world.levels[0]``), and the
  vertical take-off and landing columns are prepended/appended (and checked exactly).
* Validity: with per-building margins ``m_i`` (``world.building_margins``; no-fly elements of
  a regulation become columns up to the ceiling) the *excess* ``e(p) = min_i d_i(p) - m_i``
  is what matters. A state is valid when ``e(p) >= pad``, with ``pad = s / 2`` and ``s`` the
  motion-check spacing (``resolution_m``). Because ``e`` is 1-Lipschitz, two valid states
  at most ``s`` apart bound every point between them to ``e >= 0``: motions OMPL accepts are
  then provably at least the margin from every building.
* Hot loop: ``e`` is precomputed on a vertex grid (``world.distance``, vectorised) and a
  query uses the nearest vertex ``v``: ``e(v) - |p - v| <= e(p) <= e(v) + |p - v|`` decides
  most states in a few Python operations; only states in the uncertain band call the exact
  ``world.distance``.
* Final route: every segment is checked exactly (``segments_clearance``); a segment below
  its margin (a planner that skipped a motion check) is replanned locally with RRTConnect and
  spliced in, or the run is reported ``failed``. A route below its margin is never solved.
* The field is built once per (World, margin/regulation, bounds, field size) and cached
  (weakly, per World); ``info['field_ms']`` is its build time (0-ish when reused) and is not
  part of ``time_ms``, which counts the connectivity proof, OMPL's solve, simplification and
  the exact certification/repair.
* Seeding: ``ompl.util.RNG.setSeed(seed + 1)`` (OMPL ignores 0) before any OMPL object of
  the run is made; OMPL then logs "random number generation already started" on reseeding,
  which concerns RNGs made earlier only. Optimising planners stop on a work budget
  (``max_checks`` validity checks) by default, so a run that ends on it is reproducible;
  PRM and PRMstar grow their roadmap in a thread and are not reproducible
  (``deterministic = False``).
* ``no_path`` is reported when it is proven: the start and goal cells of the distance field
  are not 26-connected through cells that could contain a point with ``e >= 0``.
"""

from __future__ import annotations

import array
import math
import time
import weakref
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from ..errors import InputError, PlanningError
from .base import FAILED, NO_PATH, SOLVED, TIMEOUT, BasePlanner, Option, PlanResult, Problem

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
@dataclass(frozen=True)
class _Excess:
    """Exact excess ``e(p) = min_k (d_k(p) - m_k)`` over groups of buildings sharing a margin."""

    groups: tuple[tuple[Any, float], ...]  # (World, margin_m)

    def points(self, P: np.ndarray) -> np.ndarray:
        out = np.full(len(P), math.inf)
        for w, m in self.groups:
            if len(w.buildings):
                out = np.minimum(out, w.distance(P) - m)
        return out

    def segments(self, A: np.ndarray, B: np.ndarray) -> np.ndarray:
        out = np.full(len(A), math.inf)
        for w, m in self.groups:
            if len(w.buildings):
                out = np.minimum(out, np.asarray(w.segments_clearance(A, B)) - m)
        return out


def _excess(problem: Problem) -> _Excess:
    from ..geometry.world import World, no_fly_columns

    world = problem.world
    assert world is not None
    margins = world.building_margins(problem.margin_m, problem.regulation)
    nofly = np.zeros(len(world.buildings), bool)
    if problem.regulation:
        from ..geometry.regulations import get_profile

        prof = get_profile(problem.regulation)
        nofly = np.array([prof.is_no_fly(b.kind) for b in world.buildings], bool)
    groups: list[tuple[Any, float]] = []
    for m in sorted(set(margins.tolist())):
        idx = np.flatnonzero((margins == m) & ~nofly)
        if len(idx):
            groups.append((world.subset(idx.tolist()), float(m)))
        idx = np.flatnonzero((margins == m) & nofly)
        if len(idx):  # a no-fly element may not be overflown: its column is the obstacle
            cols = no_fly_columns(world, idx.tolist())
            groups.append((World(cols.buildings, world.bounds, world.levels), float(m)))
    return _Excess(tuple(groups))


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


def _build_field(ex: _Excess, lo: np.ndarray, hi: np.ndarray, max_points: int,
                 h_min: float, tau: float, coarse: int = 4) -> _Field:
    """Sample the excess on a vertex grid of about ``max_points`` vertices.

    Coarse to fine: ``e`` is computed exactly every ``coarse`` vertices first; a fine vertex
    whose Lipschitz lower bound ``e(c) - |v - c|`` from its nearest coarse vertex ``c`` is
    already ``>= tau`` stores that lower bound (far from every building, where only the
    "certainly valid" test ``e(v) - r >= pad`` is used, and ``tau >= pad`` keeps the
    "certainly invalid" test from firing on a bound); every other vertex is exact.
    """
    vol = float(np.prod(hi - lo))
    h = max((vol / max_points) ** (1 / 3), h_min)
    n = np.maximum(np.ceil((hi - lo) / h).astype(int) + 1, 2)
    while int(np.prod(n)) > max_points * 1.5:  # ceil() may overshoot on thin boxes
        h *= 1.1
        n = np.maximum(np.ceil((hi - lo) / h).astype(int) + 1, 2)
    axes = [lo[i] + h * np.arange(n[i]) for i in range(3)]  # x, y, z
    # Coarse pass: vertices 0, k, 2k, ... (and the last one) of each axis.
    cidx = [np.unique(np.r_[np.arange(0, n[i], coarse), n[i] - 1]) for i in range(3)]
    cax = [axes[i][cidx[i]] for i in range(3)]
    Zc, Yc, Xc = np.meshgrid(cax[2], cax[1], cax[0], indexing="ij")
    Ec = ex.points(np.column_stack([Xc.ravel(), Yc.ravel(), Zc.ravel()])).reshape(Zc.shape)
    # Nearest coarse vertex of every fine vertex, per axis, and the offset to it (m).
    near = [np.abs(axes[i][:, None] - cax[i][None, :]).argmin(axis=1) for i in range(3)]
    off = [axes[i] - cax[i][near[i]] for i in range(3)]
    dist = np.sqrt(off[2][:, None, None] ** 2 + off[1][None, :, None] ** 2
                   + off[0][None, None, :] ** 2)
    vals = Ec[np.ix_(near[2], near[1], near[0])] - dist
    exact = vals < tau
    Z, Y, X = np.meshgrid(axes[2], axes[1], axes[0], indexing="ij")
    vals[exact] = ex.points(np.column_stack([X[exact], Y[exact], Z[exact]]))
    return _Field((float(lo[0]), float(lo[1]), float(lo[2])), float(h),
                  (len(axes[2]), len(axes[1]), len(axes[0])), vals)


#: Per world (weakly held): excess and distance fields already built, by their parameters.
_FIELD_CACHE: weakref.WeakKeyDictionary[Any, dict[tuple, _Excess | _Field]] = (
    weakref.WeakKeyDictionary())


def _cached_excess(problem: Problem) -> _Excess:
    """The excess of ``problem`` (margins, no-fly columns), reused per World."""
    per_world = _FIELD_CACHE.setdefault(problem.world, {})
    key = ("excess", problem.margin_m, str(problem.regulation),
           len(problem.world.buildings))  # type: ignore[union-attr]
    if key not in per_world:
        per_world[key] = _excess(problem)
    return per_world[key]  # type: ignore[return-value]


def _cached_field(problem: Problem, ex: _Excess, lo: np.ndarray, hi: np.ndarray,
                  max_points: int, h_min: float, tau: float) -> tuple[_Field, bool]:
    """The excess field for ``problem``, reused across plans on the same World (building
    it is the expensive part: one ``world.distance`` per vertex)."""
    key = ("field", problem.margin_m, str(problem.regulation), tuple(lo.tolist()),
           tuple(hi.tolist()), int(max_points), round(float(h_min), 9), round(float(tau), 9),
           len(problem.world.buildings))  # type: ignore[union-attr]
    per_world = _FIELD_CACHE.setdefault(problem.world, {})
    hit = per_world.get(key)
    if hit is not None:
        return hit, True  # type: ignore[return-value]
    fld = _build_field(ex, lo, hi, max_points, h_min, tau)
    fields = [k for k in per_world if k[0] == "field"]
    for k in fields[: max(len(fields) - 3, 0)]:  # fields are large: keep a few per world
        per_world.pop(k)
    per_world[key] = fld
    return fld, False


def _make_checker(fld: _Field, ex: _Excess, pad: float, stats: dict[str, int]
                  ) -> Callable[[Any], bool]:
    """The OMPL validity callback: a plain closure (no OMPL object inside it, so no
    reference cycle through C++ that Python's GC cannot see)."""
    x0, y0, z0 = fld.lo
    h = fld.h
    inv = 1.0 / h
    nz, ny, nx = fld.shape
    vals = array.array("d", fld.values.ravel().tolist())
    sqrt = math.sqrt
    exact_points = ex.points
    counts = [0, 0]  # [checks, exact fallbacks]

    def valid(s: Any) -> bool:
        x = s[0]
        y = s[1]
        z = s[2]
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


def _connected(fld: _Field, a: np.ndarray, b: np.ndarray) -> bool:
    """Whether cells that may hold a point with ``e >= 0`` connect ``a`` to ``b`` (26-
    neighbourhood). ``False`` proves that no route within the bounds keeps the margins."""
    from scipy import ndimage

    if fld.labels is None:
        maybe = fld.values >= -fld.cell_half_diagonal
        fld.labels = ndimage.label(maybe, structure=np.ones((3, 3, 3), bool))[0]
    la, lb = fld.labels[fld.index(a)], fld.labels[fld.index(b)]
    return bool(la != 0 and la == lb)


# ============================================================================ planners
_COMMON_OPTIONS: tuple[Option, ...] = (
    Option("simplify", bool, True, "shorten the route with OMPL's PathSimplifier (simplifyMax)"),
    Option("range_m", float, 0.0, "planner step range (m); 0 = OMPL's default", min=0.0),
    Option("resolution_m", float, 0.0,
           "motion-check spacing s (m); states keep margin + s/2; 0 = derived from margin and "
           "world size", min=0.0),
    Option("takeoff_altitude_m", float, 0.0,
           "cruise altitude (m) above a ground start/goal; 0 = world.levels[0] or mid-height",
           min=0.0),
    Option("min_altitude_m", float, 0.0, "lowest altitude (m) of the planning space", min=0.0),
    Option("field_points", int, 500_000,
           "distance-field vertices (memory/precompute vs exact fallbacks)", min=1000,
           max=50_000_000),
    Option("verbose", bool, False, "let OMPL print its log messages"),
)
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


class OMPLPlanner(BasePlanner):
    """Base of the OMPL planner classes; subclasses set ``name`` and ``ompl_class``."""

    ompl_class: ClassVar[str] = ""
    optimizing: ClassVar[bool] = False
    #: Same seed -> same route (False for the multi-threaded roadmap planners).
    deterministic: ClassVar[bool] = True

    # ------------------------------------------------------------------ setup helpers
    def _resolution(self, problem: Problem, extent: float) -> float:
        s = float(self.config["resolution_m"])
        if s > 0:
            return s
        margins = problem.world.building_margins(problem.margin_m, problem.regulation)  # type: ignore[union-attr]
        m = float(margins.min()) if len(margins) else problem.margin_m
        # Fine enough not to close passages a margin-wide gap apart, coarse enough to be fast.
        return float(np.clip(0.5 * m, 0.002 * extent, 0.02 * extent))

    def _endpoints(self, problem: Problem, zlo: float, zhi: float
                   ) -> tuple[np.ndarray, np.ndarray, list[np.ndarray], list[np.ndarray]]:
        """OMPL start/goal states and the take-off/landing columns (point lists)."""
        world = problem.world
        assert world is not None
        zmin = world.bounds[2]
        cruise = float(self.config["takeoff_altitude_m"])
        if cruise <= 0:
            inside = [lv for lv in world.levels if zlo <= lv <= zhi]
            cruise = inside[0] if inside else 0.5 * (zlo + zhi)
        if not (zlo <= cruise <= zhi):
            raise InputError(
                f"option 'takeoff_altitude_m' of planner {self.name!r}: {cruise:g} m is outside "
                f"the planning altitudes [{zlo:g}, {zhi:g}] m")
        pre: list[np.ndarray] = []
        post: list[np.ndarray] = []
        out = []
        for what, pt, cols in (("start", problem.start, pre), ("goal", problem.goal, post)):
            p = np.asarray(pt, float)
            b = world.bounds
            if not (b[0] <= p[0] <= b[3] and b[1] <= p[1] <= b[4] and b[2] <= p[2] <= b[5]):
                raise PlanningError(
                    f"{what} ({p[0]:g}, {p[1]:g}, {p[2]:g}) is outside the world bounds {b}")
            if p[2] <= zmin + 1e-9 and cruise > p[2]:
                q = np.array([p[0], p[1], cruise])
                cols.extend([p, q])
                out.append(q)
            else:
                if not (zlo <= p[2] <= zhi):
                    raise PlanningError(
                        f"{what} altitude {p[2]:g} m is outside the planning altitudes "
                        f"[{zlo:g}, {zhi:g}] m")
                out.append(p)
        post.reverse()  # landing column goes down: cruise point first
        return out[0], out[1], pre, post

    # ------------------------------------------------------------------ plan
    def plan(self, problem: Problem) -> PlanResult:
        """Plan ``problem`` (needs ``problem.world``); see the module docstring."""
        if problem.world is None:
            raise InputError(f"planner {self.name!r} needs a Problem with a world (buildings)")
        import ompl.util as ou

        ou.setLogLevel(ou.LOG_INFO if self.config["verbose"] else ou.LOG_NONE)
        world = problem.world
        b = world.bounds
        zlo = max(b[2], float(self.config["min_altitude_m"]))
        zhi = b[5]
        if zlo >= zhi:
            raise InputError(f"option 'min_altitude_m' of planner {self.name!r}: "
                             f"{zlo:g} m is not below the ceiling {zhi:g} m")
        lo = np.array([b[0], b[1], zlo])
        hi = np.array([b[3], b[4], zhi])
        extent = float(np.linalg.norm(hi - lo))
        s0, g0, pre, post = self._endpoints(problem, zlo, zhi)
        s_res = self._resolution(problem, extent)
        ex = _cached_excess(problem)

        # Endpoints and columns, exactly: a start/goal in the margin is the caller's error.
        for what, p, col in (("start", problem.start, pre), ("goal", problem.goal, post)):
            e_p = float(ex.points(np.asarray([p], float))[0])
            if e_p < 0:
                d_p = float(world.distance(np.asarray([p], float))[0])
                raise PlanningError(
                    f"{what} ({p[0]:g}, {p[1]:g}, {p[2]:g}) is inside the safety margin: "
                    f"clearance {d_p:.3f} m is {-e_p:.3f} m short of its margin")
            if col:
                e_c = float(ex.segments(np.asarray([col[0]]), np.asarray([col[1]]))[0])
                if e_c < 0:
                    raise PlanningError(
                        f"{what}'s vertical column at ({p[0]:g}, {p[1]:g}) up to "
                        f"{max(col[0][2], col[1][2]):g} m comes {-e_c:.3f} m inside the margin "
                        "(choose another takeoff_altitude_m or point)")
        e_ends = ex.points(np.vstack([s0, g0]))
        # The hover points must pass the padded check; shrink the spacing if they are close.
        pad = min(0.5 * s_res, 0.5 * float(e_ends.min())) if e_ends.min() < s_res else 0.5 * s_res
        if pad <= 1e-6:
            raise PlanningError(
                f"start/goal hover point is at its margin (excess {float(e_ends.min()):.3g} m); "
                "move it or choose another takeoff_altitude_m")
        t_prep = time.perf_counter()
        # s_res before the endpoint shrink: h_min and tau (>= pad) do not depend on endpoints.
        fld, reused = _cached_field(problem, ex, lo, hi, int(self.config["field_points"]),
                                    h_min=0.5 * s_res, tau=s_res)
        prep_ms = (time.perf_counter() - t_prep) * 1e3
        s_res = 2.0 * pad

        info: dict[str, Any] = {
            "ompl_planner": self.ompl_class, "resolution_m": s_res, "pad_m": pad,
            "cruise_altitude_m": float(s0[2]) if pre else None,
            "field_spacing_m": fld.h, "field_shape": list(fld.shape),
            "field_ms": prep_ms, "field_reused": reused,
        }
        t0 = time.perf_counter()
        if not _connected(fld, s0, g0):
            info["proof"] = "distance-field connectivity: start and goal regions are disjoint"
            return self.result(problem, NO_PATH, time_ms=(time.perf_counter() - t0) * 1e3,
                               info=info, message="no route keeps the margin: the goal is "
                               "not reachable from the start within the bounds")

        args = (problem, lo, hi, s0, g0, pre, post, s_res, ex, fld, pad, info, t0)
        if self.ompl_class in _CRASH_PRONE:
            return self._solve_isolated(args)
        return self._solve(*args)

    def _solve_isolated(self, args: tuple) -> PlanResult:
        """Run :meth:`_solve` in a forked child so a crash inside OMPL becomes a failed run
        instead of killing the caller (AORRTC in ompl 2.0.1 can segfault in
        AOXRRTConnect::findNeighbour when no tree node lies within its neighbourhood radius,
        an upstream bug). The child inherits the distance field; only the result comes back.
        """
        import multiprocessing as mp

        problem, t0 = args[0], args[-1]
        ctx = mp.get_context("fork")
        recv, send = ctx.Pipe(duplex=False)
        child = ctx.Process(target=_child_solve, args=(self, args, send), daemon=True)
        child.start()
        send.close()
        result: PlanResult | None = None
        try:
            if recv.poll(problem.time_budget_s + 60.0):
                result = recv.recv()
        except (EOFError, OSError):
            result = None
        finally:
            recv.close()
            child.join(5.0)
            if child.is_alive():
                child.kill()
                child.join()
        if result is not None:
            return result
        code = child.exitcode
        why = (f"signal {-code}" if code is not None and code < 0 else f"exit status {code}")
        return self.result(problem, FAILED, time_ms=(time.perf_counter() - t0) * 1e3,
                           info=dict(args[11], crashed=why),
                           message=f"OMPL's {self.ompl_class} crashed ({why}); a known "
                           "upstream bug in ompl 2.0.1, the run is recorded as failed")

    def _solve(self, problem: Problem, lo: np.ndarray, hi: np.ndarray, s0: np.ndarray,
               g0: np.ndarray, pre: list, post: list, s_res: float, ex: _Excess,
               fld: _Field, pad: float, info: dict[str, Any], t0: float) -> PlanResult:
        """Set up OMPL on the distance field and solve; certify and repair the route."""
        import ompl.base as ob
        import ompl.geometric as og
        import ompl.util as ou

        stats: dict[str, Any] = {}
        checker = _make_checker(fld, ex, pad, stats)
        counts = stats["_counts"]
        # Seed before any OMPL object exists: the space's default projection (KPIECE) is
        # random too. OMPL ignores seed 0.
        ou.RNG.setSeed(int(problem.seed) % 2_147_483_646 + 1)
        space = ob.RealVectorStateSpace(3)
        bounds = ob.RealVectorBounds(3)
        for i in range(3):
            bounds.setLow(i, float(lo[i]))
            bounds.setHigh(i, float(hi[i]))
        space.setBounds(bounds)
        space.setLongestValidSegmentFraction(s_res / space.getMaximumExtent())
        si = ob.SpaceInformation(space)
        si.setStateValidityChecker(checker)
        si.setup()

        def state(p: np.ndarray) -> Any:
            st = space.allocState()
            for i in range(3):
                st[i] = float(p[i])
            return st

        pdef = ob.ProblemDefinition(si)
        pdef.setStartAndGoalStates(state(s0), state(g0))
        obj = ob.PathLengthOptimizationObjective(si)
        if not self.optimizing:
            # Any solution satisfies the objective, so roadmap planners (PRM) stop at the first.
            obj.setCostThreshold(ob.Cost(math.inf))
        elif self.config["cost_threshold_factor"] > 0:
            straight = float(np.linalg.norm(g0 - s0))
            obj.setCostThreshold(ob.Cost(self.config["cost_threshold_factor"] * straight))
        pdef.setOptimizationObjective(obj)
        planner = getattr(og, self.ompl_class)(si)
        if self.config["range_m"] > 0 and hasattr(planner, "setRange"):
            planner.setRange(float(self.config["range_m"]))
        planner.setProblemDefinition(pdef)
        planner.setup()

        budget = problem.time_budget_s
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
        info["checks_per_s"] = counts[0] / solve_s if solve_s > 0 else None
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
                   f"time budget {budget:g} s")
            return self.result(problem, TIMEOUT, time_ms=ms, expansions=expansions, info=info,
                               message=f"no exact solution within the {why} ({status})")

        path = og.PathGeometric(pdef.getSolutionPath())
        info["raw_states"] = int(path.getStateCount())
        info["raw_length_m"] = float(path.length())
        if self.config["simplify"]:
            og.PathSimplifier(si).simplifyMax(path)
        pts = np.array([[path.getState(i)[k] for k in range(3)]
                        for i in range(path.getStateCount())])
        # OMPL's goal test has a (tiny) tolerance: make the ends exactly the hover points.
        if np.linalg.norm(pts[0] - s0) > 1e-9:
            pts = np.vstack([s0, pts])
        if np.linalg.norm(pts[-1] - g0) > 1e-9:
            pts = np.vstack([pts, g0])
        pts[0], pts[-1] = s0, g0
        deadline = t_solve + budget
        pts, repairs, ok = _certify_and_repair(pts, ex, si, space, state, og, ob, deadline)
        info["repaired_segments"] = repairs
        route = np.vstack([np.array(pre[:1]).reshape(-1, 3), pts,
                           np.array(post[-1:]).reshape(-1, 3)])
        ms = (time.perf_counter() - t0) * 1e3
        if not ok:
            return self.result(problem, FAILED, time_ms=ms, expansions=expansions, info=info,
                               message="OMPL's route comes inside the margin between motion "
                               "checks and could not be repaired")
        from .base import route_length

        excess = float(ex.segments(route[:-1], route[1:]).min()) if len(route) > 1 else 0.0
        info["min_excess_m"] = excess
        if excess < 0:  # cannot happen after the checks above; never return it as solved
            return self.result(problem, FAILED, time_ms=ms, expansions=expansions, info=info,
                               message=f"route comes {-excess:.3f} m inside its margin")
        return self.result(problem, SOLVED, waypoints=tuple(map(tuple, route)),
                           length_m=route_length(route), time_ms=ms, expansions=expansions,
                           info=info)


def _certify_and_repair(pts: np.ndarray, ex: _Excess, si: Any, space: Any,
                        state: Callable[[np.ndarray], Any], og: Any, ob: Any,
                        deadline: float, rounds: int = 4) -> tuple[np.ndarray, int, bool]:
    """Check every segment exactly; replan offending ones locally with RRTConnect."""
    repairs = 0
    for _ in range(rounds):
        if len(pts) < 2:
            return pts, repairs, True
        e = ex.segments(pts[:-1], pts[1:])
        bad = np.flatnonzero(e < 0)
        if len(bad) == 0:
            return pts, repairs, True
        k = int(bad[0])
        left = max(deadline - time.perf_counter(), 0.2)
        sub = _local_plan(pts[k], pts[k + 1], si, state, og, ob, min(left, 2.0))
        if sub is None:
            return pts, repairs, False
        pts = np.vstack([pts[:k], sub, pts[k + 2:]])
        repairs += 1
    e = ex.segments(pts[:-1], pts[1:])
    return pts, repairs, bool(np.all(e >= 0))


def _local_plan(a: np.ndarray, b: np.ndarray, si: Any, state: Callable[[np.ndarray], Any],
                og: Any, ob: Any, budget_s: float) -> np.ndarray | None:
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
    return np.array([[path.getState(i)[k] for k in range(3)]
                     for i in range(path.getStateCount())])


def _child_solve(planner: OMPLPlanner, args: tuple, conn: Any) -> None:
    """Body of the forked child of OMPLPlanner._solve_isolated."""
    import faulthandler
    import os

    faulthandler.disable()  # a crash is reported by the parent, in one line
    try:
        conn.send(planner._solve(*args))
    except BaseException as exc:  # report, never raise across the fork
        problem, t0 = args[0], args[-1]
        conn.send(planner.result(problem, FAILED, time_ms=(time.perf_counter() - t0) * 1e3,
                                 info=dict(args[11]),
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
    doc = (f"OMPL's {ompl_name} ({'optimising, ' if optimizing else ''}geometric) in a 3D "
           "box bounded by the world and its ceiling; routes certified exactly.")
    return type(ompl_name, (OMPLPlanner,), {
        "name": ompl_name.lower(), "ompl_class": ompl_name, "optimizing": optimizing,
        "deterministic": ompl_name not in _THREADED, "options": opts,
        "summary": doc, "__doc__": doc, "__module__": __name__,
    })


#: One class per wrapped OMPL planner, whether or not the installed ompl binds it.
_CLASSES: tuple[type[OMPLPlanner], ...] = tuple(
    _make_class(n, o) for n, o in OMPL_PLANNERS.items())
globals().update({c.__name__: c for c in _CLASSES})
