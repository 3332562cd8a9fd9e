"""How OMPL's states and motions are checked: two strategies behind one interface.

- :class:`FieldValidity`: the excess field (:mod:`.field`), any airspace; states checked with
  a pad of half the motion-check spacing, motions by OMPL's discrete checker; ``no_path`` is
  proven when the field's may-be-free cells do not connect start and goal.
- :class:`LatticeValidity` (``levels`` airspace): the free space's lattice of each flight level
  (:mod:`utm_toolkit.geometry.freespace`). A motion is accepted iff every cell its segment
  passes through is free, both end cells included (one compiled call per motion,
  :func:`~utm_toolkit.geometry.freespace.traverse.segment_free`), so an accepted motion keeps
  the margin at every point; a returned path is made of such motions, so states need no check
  of their own (OMPL's C++ all-valid checker). OMPL's 3-argument ``checkMotion`` (with
  ``lastValid``) is forwarded by the bindings to the 2-argument one and leaves ``lastValid``
  untouched, so planners that keep partial motions (the KPIECE family) discard them instead.
  Hover points in a blocked cell are attached to free cells by certified legs
  (:func:`~utm_toolkit.geometry.freespace.attach`); start and goal in different 4-connected
  components of the level's free cells give ``failed`` (not ``no_path``: the lattice is
  conservative). After OMPL's simplification the route is string-pulled on the lattice.

Each strategy has ``prepare`` (per world, cached), ``pose`` (one layer's query),
``unreachable`` (a result before solving, or None), ``install`` (on OMPL's
``SpaceInformation``) and ``refine`` (after OMPL's simplifier).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from ...errors import InputError
from .field import ExcessField, build_field, connected, field_spacing, make_checker

if TYPE_CHECKING:  # pragma: no cover
    from ...geometry.clearance import ClearanceModel
    from ...geometry.freespace import Lattice
    from ..base import PlanResult, Problem

#: ``validity='auto'`` keeps the field while its vertex spacing is at most this many lattice
#: cells (and at most the smallest margin): small worlds keep the field, whose free space is
#: not shrunk by a cell slack.
AUTO_LATTICE_CELLS = 4.0


@dataclass
class Posed:
    """One OMPL solve, posed: the space (2D at ``z_fixed`` or 3D), where OMPL starts and
    ends, the vertical columns around them, the validity's own data."""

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
    model: ClearanceModel
    deadline: float  # time.perf_counter() value at which the query's budget runs out
    t0: float  # time.perf_counter() when this solve started
    start: np.ndarray  # where OMPL plans from and to (the hover points, or attached cells)
    goal: np.ndarray
    data: Any = None  # the validity's own (pad, field / lattice level, cells)
    info: dict[str, Any] = field(default_factory=dict)

    def point(self, st: Any) -> list[float]:
        """A state as a 3D world point."""
        return [st[0], st[1], self.z_fixed] if self.dim == 2 else [st[0], st[1], st[2]]


# ============================================================================ field
@dataclass(frozen=True)
class FieldPrep:
    """The world box and its excess field."""

    lo: np.ndarray
    hi: np.ndarray
    s_res: float
    fld: ExcessField
    ms: float


class FieldValidity:
    """States checked on the excess field (see the module docstring)."""

    kind: ClassVar[str] = "field"

    def __init__(self, config: dict[str, Any]) -> None:
        self.config = config

    @staticmethod
    def spacing(config: dict[str, Any], model: ClearanceModel, extent: float) -> float:
        """The motion-check spacing (m): the ``resolution_m`` option, or fine enough not to
        close passages a margin-wide gap apart and coarse enough to be fast."""
        s = float(config["resolution_m"])
        if s > 0:
            return s
        return float(np.clip(0.5 * model.min_margin_m, 0.002 * extent, 0.02 * extent))

    def _key(self, problem: Problem) -> tuple[Any, ...]:
        model = problem.clearance
        assert problem.world is not None and model is not None
        b = problem.world.bounds
        lo, hi = np.array(b[:3], float), np.array(b[3:], float)
        s_res = self.spacing(self.config, model, float(np.linalg.norm(hi - lo)))
        return (problem.margin_m, model.regulation, tuple(lo.tolist()), tuple(hi.tolist()),
                int(self.config["field_points"]), round(s_res, 9))

    def prepared(self, problem: Problem) -> bool:
        """Whether the problem's field is already built."""
        from ...geometry.derived import peek

        assert problem.world is not None
        return peek(problem.world, "ompl-field", self._key(problem)) is not None

    def prepare(self, problem: Problem) -> FieldPrep:
        """The excess field over the world's box (ground to ceiling), built once per world
        and settings (one exact distance per vertex) and shared by every OMPL planner."""
        from ...geometry.derived import derived

        model = problem.clearance
        assert problem.world is not None and model is not None
        key = self._key(problem)
        lo, hi = np.array(key[2], float), np.array(key[3], float)
        s_res = float(key[5])

        def build() -> FieldPrep:
            t = time.perf_counter()
            # h_min and tau (>= pad) depend on the spacing only, not on the endpoints.
            fld = build_field(model, lo, hi, int(key[4]), h_min=0.5 * s_res, tau=s_res)
            return FieldPrep(lo, hi, s_res, fld, (time.perf_counter() - t) * 1e3)

        return derived(problem.world, "ompl-field", key, build)

    def pose(self, base: dict[str, Any], prep: FieldPrep, flat: bool, zlo: float, zhi: float,
             reused: bool) -> tuple[Posed | None, str]:
        """Pose the query for OMPL on the excess field; ``(None, reason)`` when it cannot be posed.
        """
        model = base["model"]
        s0, g0, cruise = base["s0"], base["g0"], base["z_fixed"]
        e_ends = model.excess_points(np.vstack([s0, g0]))
        s_res = prep.s_res
        # The hover points must pass the padded check; shrink the spacing if they are close.
        pad = min(0.5 * s_res, 0.5 * float(e_ends.min())) if e_ends.min() < s_res else 0.5 * s_res
        if pad <= 1e-6:
            which = "start" if e_ends[0] <= e_ends[1] else "goal"
            return None, (f"{which}: the {which}'s hover point at {cruise:g} m is at its "
                          f"margin (excess {float(e_ends.min()):.3g} m)")
        if flat:
            lo, hi = prep.lo[:2].copy(), prep.hi[:2].copy()
        else:
            lo = np.array([prep.lo[0], prep.lo[1], zlo])
            hi = np.array([prep.hi[0], prep.hi[1], zhi])
        q = Posed(dim=2 if flat else 3, lo=lo, hi=hi, s_res=2.0 * pad, start=s0, goal=g0,
                  data=(pad, prep.fld), **base)
        q.info.update({
            "validity": "field", "resolution_m": q.s_res, "pad_m": pad,
            "cruise_altitude_m": cruise, "field_spacing_m": prep.fld.h,
            "field_shape": list(prep.fld.shape), "field_ms": prep.ms, "field_reused": reused,
        })
        return q, ""

    def unreachable(self, q: Posed, result: Any) -> PlanResult | None:
        """A proven ``no_path`` when the field's may-be-free cells do not connect the ends."""
        from ..base import NO_PATH

        _, fld = q.data
        flat = q.dim == 2
        if connected(fld, q.s0, q.g0, flat):
            return None
        q.info["proof"] = "distance-field connectivity: start and goal regions are disjoint"
        return result(q.problem, NO_PATH, time_ms=(time.perf_counter() - q.t0) * 1e3,
                      info=q.info, message="no route keeps the margin: the goal is not "
                      "reachable from the start" + (f" at {q.z_fixed:g} m" if flat
                                                    else " in the band"))

    def install(self, ob: Any, si: Any, q: Posed) -> tuple[list[int], Any]:
        """The state checker on ``si``; the counters ``[checks, exact fallbacks]``."""
        pad, fld = q.data
        stats: dict[str, Any] = {}
        si.setStateValidityChecker(make_checker(fld, q.model, pad, stats,
                                                q.z_fixed if q.dim == 2 else None))
        return stats["_counts"], None

    def refine(self, pts: np.ndarray, q: Posed, info: dict[str, Any]) -> np.ndarray:
        """The solved path's points, unchanged (the field checks motions exactly)."""
        return pts


# ============================================================================ lattice
@dataclass(frozen=True)
class LatticePrep:
    """The world box and the free space's 2D lattice of the flight levels."""

    lo: np.ndarray
    hi: np.ndarray
    lat: Lattice
    ms: float


class LatticeValidity:
    """Motions checked on the lattice of each flight level (see the module docstring)."""

    kind: ClassVar[str] = "lattice"

    def __init__(self, config: dict[str, Any]) -> None:
        self.config = config

    @property
    def resolution_m(self) -> float:
        """The lattice cell size (m): the option's, else the default."""
        from ...geometry.freespace.budget import DEFAULT_RESOLUTION_M

        return float(self.config["lattice_resolution_m"]) or DEFAULT_RESOLUTION_M

    def _lattice(self, problem: Problem) -> Lattice:
        from ...geometry.freespace.lattice import LABELS, LatticeSpec, lattice_for

        world, model = problem.world, problem.clearance
        assert world is not None and model is not None
        levels = tuple(problem.space.levels_within(world.levels))
        # the levels' components kept in the disk cache beside the lattice
        return lattice_for(world, model, LatticeSpec(self.resolution_m, levels, False,
                                                     cache=str(self.config["cache_dir"])),
                           extras=LABELS)

    def prepared(self, problem: Problem) -> bool:
        """Whether the problem's lattice validity is already built."""
        from ...geometry.derived import peek

        return peek(problem.world, "ompl-lattice", self._key(problem)) is not None

    def _key(self, problem: Problem) -> tuple[Any, ...]:
        model = problem.clearance
        assert model is not None
        return (self.resolution_m, model.margin_m, model.regulation,
                str(problem.space), str(self.config["cache_dir"]))

    def prepare(self, problem: Problem) -> LatticePrep:
        """The lattice of the problem's flight levels and the connected components of each
        level's free cells; the compiled kernels loaded now, not in the first query."""
        from ...geometry.derived import derived

        world = problem.world
        assert world is not None

        def build() -> LatticePrep:
            from ...geometry.freespace.traverse import warm_up

            t = time.perf_counter()
            lat = self._lattice(problem)
            for L in range(lat.n_levels):
                lat.labels(L)
            warm_up()
            b = world.bounds
            return LatticePrep(np.array(b[:3], float), np.array(b[3:], float), lat,
                               (time.perf_counter() - t) * 1e3)

        return derived(world, "ompl-lattice", self._key(problem), build)

    def pose(self, base: dict[str, Any], prep: LatticePrep, flat: bool, zlo: float,
             zhi: float, reused: bool) -> tuple[Posed | None, str]:
        """Pose the query for OMPL on the lattice; ``(None, reason)`` when it cannot be posed."""
        from ...geometry.freespace.terminals import attach

        lat, model = prep.lat, base["model"]
        problem, cruise = base["problem"], base["z_fixed"]
        near = [k for k, h in enumerate(lat.levels) if abs(h - cruise) <= 1e-6]
        if not near:  # cannot happen: the lattice is rasterised at the airspace's levels
            return None, f"start: the lattice has no level at {cruise:g} m"
        L = near[0]
        att = []
        for what, p, hover in (("start", problem.start, base["s0"]),
                               ("goal", problem.goal, base["g0"])):
            a = attach(lat, L, model, hover)
            if not a:
                return None, (
                    f"{what}: {what} ({p[0]:g}, {p[1]:g}, {p[2]:g}): no free cell of the "
                    f"{lat.resolution:g} m lattice at {cruise:g} m is joined to the point "
                    f"above it by a straight leg that keeps the margin (within a few margins); "
                    f"validity='field' or a finer lattice_resolution_m may join it")
            att.append(a[0])
        s_res = lat.resolution
        q = Posed(dim=2, lo=prep.lo[:2].copy(), hi=prep.hi[:2].copy(), s_res=s_res,
                  start=np.asarray(att[0][2], float), goal=np.asarray(att[1][2], float),
                  data=(lat, L, att[0][0], att[1][0]), **base)
        q.info.update({
            "validity": "lattice", "resolution_m": s_res, "lattice_resolution_m": s_res,
            "cruise_altitude_m": cruise, "lattice_shape": list(lat.shape),
            "lattice_ms": prep.ms, "lattice_reused": reused,
            "attach_m": [att[0][1], att[1][1]],
        })
        return q, ""

    def unreachable(self, q: Posed, result: Any) -> PlanResult | None:
        """A failed result when the attached start and goal lie in different components of
        the level's free cells (not a proof that no route exists: the lattice is
        conservative)."""
        from ..base import FAILED

        lat, L, s_node, g_node = q.data
        if lat.component(L, s_node[1], s_node[2]) == lat.component(L, g_node[1], g_node[2]):
            return None
        return result(
            q.problem, FAILED, time_ms=(time.perf_counter() - q.t0) * 1e3, info=q.info,
            message=f"the {lat.resolution:g} m lattice at {q.z_fixed:g} m does not connect "
            f"the start and the goal (its free cells are a conservative subset of the airspace "
            f"keeping the margin); validity='field' or a finer lattice_resolution_m may")

    def install(self, ob: Any, si: Any, q: Posed) -> tuple[list[int], Any]:
        """OMPL's all-valid state checker and the lattice motion validator on ``si``; the
        counters ``[motion checks, exact fallbacks (none)]`` and the validator (kept alive
        until the solve is over: OMPL calls it)."""
        lat, L, _, _ = q.data
        counts = [0, 0]
        si.setStateValidityChecker(ob.AllValidStateValidityChecker(si))
        ox, oy = lat.origin
        mv = _motion_validator(ob, si, lat.blocked[L], ox, oy, lat.resolution, counts)
        si.setMotionValidator(mv)
        return counts, mv

    def refine(self, pts: np.ndarray, q: Posed, info: dict[str, Any]) -> np.ndarray:
        """String pulling and corner relaxation of the route on the lattice."""
        from ...geometry.freespace.traverse import shorten_on_lattice

        if len(pts) <= 2:
            return pts
        lat, L, _, _ = q.data
        ox, oy = lat.origin
        t = time.perf_counter()
        xy = shorten_on_lattice(np.ascontiguousarray(pts[:, :2]), lat.blocked[L], float(ox),
                                float(oy), lat.resolution)
        info["lattice_shorten_ms"] = (time.perf_counter() - t) * 1e3
        return np.column_stack([xy, np.full(len(xy), q.z_fixed)])


_MOTION_VALIDATOR: list[type] = []


def _motion_validator(ob: Any, si: Any, mask: np.ndarray, ox: float, oy: float, res: float,
                      counts: list[int]) -> Any:
    """An ``ompl.base.MotionValidator`` whose ``checkMotion(s1, s2)`` accepts a motion iff
    every cell of ``mask`` the segment passes through is free: one compiled call per motion
    (the class is made once, on first use, since ``ob`` is imported lazily)."""
    from ...geometry.freespace.traverse import compiled_segment_free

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


# ============================================================================ choice
def choose(config: dict[str, Any], problem: Problem, name: str
           ) -> FieldValidity | LatticeValidity:
    """The ``validity`` option resolved for ``problem``: ``auto`` picks the lattice in the
    ``levels`` airspace when the excess field's vertex spacing for this world exceeds both
    the smallest margin and :data:`AUTO_LATTICE_CELLS` lattice cells (the field is then too
    coarse to decide most states near buildings) and the lattice fits the memory budget;
    the field otherwise (always in a band)."""
    v = str(config["validity"])
    kind = problem.space.kind
    if v == "lattice" and kind != "levels":
        raise InputError(
            f"option 'validity' of planner {name!r}: 'lattice' plans on the flight levels only "
            f"(the lattice knows their altitudes, not a band's), airspace {problem.space} is a "
            "band; use validity='field' or 'auto' there")
    if v == "lattice":
        return LatticeValidity(config)
    if v == "field":
        return FieldValidity(config)
    world, model = problem.world, problem.clearance
    if kind != "levels" or world is None or model is None:
        return FieldValidity(config)
    b = world.bounds
    lo, hi = np.array(b[:3], float), np.array(b[3:], float)
    s_res = FieldValidity.spacing(config, model, float(np.linalg.norm(hi - lo)))
    h, _ = field_spacing(lo, hi, int(config["field_points"]), 0.5 * s_res)
    lv = LatticeValidity(config)
    res = lv.resolution_m
    if h <= max(model.min_margin_m, AUTO_LATTICE_CELLS * res):
        return FieldValidity(config)
    from ...geometry.freespace.budget import memory_limit_bytes, planning_bytes

    groups = 1 if model.uniform else 1 + len(model.groups)
    n_levels = len(problem.space.levels_within(world.levels))
    if planning_bytes(world, res, n_levels, three_d=False, groups=groups) > memory_limit_bytes():
        return FieldValidity(config)
    return lv


def validity_kind(config: dict[str, Any], problem: Problem, name: str) -> str:
    """``"lattice"`` or ``"field"``: what :func:`choose` picks."""
    return choose(config, problem, name).kind


__all__ = ["AUTO_LATTICE_CELLS", "FieldValidity", "LatticeValidity", "Posed", "choose",
           "validity_kind"]
