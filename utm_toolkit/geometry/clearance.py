"""The clearance model: what "keeps the margin" means for one World, margin and regulation.

Every planner, the certification, random start/goal pairs and the viewer ask their margin
questions here, so two planners given the same problem solve the same problem.

Semantics (the "Margin" contract of docs/ARCHITECTURE.md):

- each building ``i`` has a margin ``m_i``: the problem's ``margin_m``, or with a regulation
  profile the larger of ``margin_m`` and the profile's largest distance for any of the
  building's kinds (``Building.kinds``; the largest over the world's altitudes ``[zmin,
  zmax]``, since a route may fly at any of them);
- a building one of whose kinds the profile makes a no-fly zone may not be overflown either:
  its obstacle is its column from its base up to the ceiling (upright boxes stay boxes,
  prisms keep their footprint, other shapes become prisms of their ground projection's
  convex hull, a superset);
- the world's *zones* (regulation areas that are not obstacles by themselves: aerodromes,
  military or populated areas, railways, roads) become obstacles only when the profile names
  one of their kinds: with the profile's distance as margin (``margin_m`` does not apply to
  them), or as a column when the rule is no-fly. :attr:`ClearanceModel.obstacles` lists the
  buildings followed by the active zones;
- a route keeps the margin when every point of every segment is at least ``m_i`` (3D
  Euclidean distance to the surface, roofs included) from every obstacle ``i``. The *excess*
  ``e(p) = min_i (d_i(p) - m_i)`` is what the planners bound; ``e >= 0`` is the rule.

The model is cached on its World (:mod:`.derived`), so it is built once per world and
settings and freed with the world.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import InputError
from ..io.inputs import shown
from ..io.limits import MAX_MARGIN_M
from .building import Building
from .derived import derived

if TYPE_CHECKING:  # pragma: no cover
    from .regulations import Profile
    from .world import World

#: Slack (m) for floating-point round-off when a route runs exactly at its margin.
TOL_M = 1e-7


def check_margin(value: Any, what: str = "margin") -> float:
    """``value`` as a finite margin in metres >= 0, or an InputError naming ``what``."""
    try:
        m = float(value)
    except (TypeError, ValueError, OverflowError):
        raise InputError(f"{what} {shown(value)} is not a number of metres") from None
    if not math.isfinite(m) or m < 0 or m > MAX_MARGIN_M:
        raise InputError(f"{what} {shown(value)} must be a finite number of metres >= 0 "
                         f"(at most {MAX_MARGIN_M:g})")
    return m


def resolve_profile(regulation: Any) -> Profile | None:
    """A regulation profile from a name, a file path or a Profile (None stays None)."""
    if regulation is None:
        return None
    from .regulations import get_profile

    return get_profile(regulation)


@dataclass(frozen=True)
class Violation:
    """The worst breach of a route: the obstacle, its measured distance and its margin."""

    building: int  # index in model.obstacles (= world.buildings, then the active zones)
    name: str
    kind: str
    clearance_m: float  # distance of the route to the obstacle (m; < 0 inside)
    margin_m: float
    no_fly: bool  # the obstacle is a no-fly element's column (it was overflown or entered)

    @property
    def shortfall_m(self) -> float:
        """How much closer than its margin the route comes (m)."""
        return self.margin_m - self.clearance_m

    def describe(self) -> str:
        """One phrase naming the element and the margin it breaks."""
        what = ("overflies or enters no-fly element" if self.no_fly else
                f"comes within {self.clearance_m:.3f} m of")
        return f"it {what} {self.kind} {self.name!r} (margin {self.margin_m:g} m)"


@dataclass(frozen=True)
class Certification:
    """The exact check of a route against its clearance model."""

    passed: bool
    min_clearance_m: float  # min distance (m) of the route to any building surface
    min_excess_m: float  # min over obstacles of distance - margin (m); >= 0 when passed
    margin_min_m: float
    margin_max_m: float
    regulation: str | None
    buildings: int
    worst: Violation | None = None

    def to_json(self) -> dict[str, Any]:
        """The certification as JSON (non-finite numbers as null)."""
        def num(v: float) -> float | None:
            return float(v) if math.isfinite(v) else None

        out: dict[str, Any] = {
            "passed": self.passed, "buildings": self.buildings,
            "min_clearance_m": num(self.min_clearance_m),
            "min_excess_m": num(self.min_excess_m),
            "margin_min_m": self.margin_min_m, "margin_max_m": self.margin_max_m,
        }
        if self.regulation:
            out["regulation"] = self.regulation
        if self.worst is not None:
            w = self.worst
            out.update(building=w.name, kind=w.kind, clearance_m=w.clearance_m,
                       margin_m=w.margin_m, no_fly=w.no_fly)
        return out


class ClearanceModel:
    """Margins, no-fly elements and exact excess queries for one World (see module doc).

    Build it with :meth:`for_world` (cached on the world); its arrays are read-only.
    """

    def __init__(self, world: World, margin_m: float, profile: Profile | None) -> None:
        self.world = world
        self.margin_m = check_margin(margin_m)
        self.profile = profile
        n = len(world.buildings)
        margins = np.full(n, self.margin_m)
        no_fly = np.zeros(n, dtype=bool)
        zones: list[Building] = []
        zone_margins: list[float] = []
        zone_no_fly: list[bool] = []
        if profile is not None:
            lo, hi = world.bounds[2], world.bounds[5]
            per_kinds: dict[tuple[str, ...], tuple[float, bool]] = {}

            def rule(kinds: tuple[str, ...]) -> tuple[float, bool]:
                if kinds not in per_kinds:
                    per_kinds[kinds] = (max(profile.max_margin(k, lo, hi) for k in kinds),
                                        any(profile.is_no_fly(k) for k in kinds))
                return per_kinds[kinds]

            for i, b in enumerate(world.buildings):
                d, nf = rule(b.kinds)
                margins[i] = max(self.margin_m, d)
                no_fly[i] = nf
            for z in world.zones:
                d, nf = rule(z.kinds)
                if d > 0 or nf:
                    zones.append(z)
                    zone_margins.append(d)
                    zone_no_fly.append(nf)
        margins.flags.writeable = False
        no_fly.flags.writeable = False
        #: Per building of ``world.buildings``: margin (m) and no-fly flag.
        self.margins = margins
        self.no_fly = no_fly
        #: The zones the profile names, with their margins (m) and no-fly flags.
        self.zones = tuple(zones)
        self.zone_margins = np.asarray(zone_margins, float)
        self.zone_no_fly = np.asarray(zone_no_fly, bool)
        self._all_margins = np.concatenate([margins, self.zone_margins])
        self._all_no_fly = np.concatenate([no_fly, self.zone_no_fly])

    @cached_property
    def obstacles(self) -> World:
        """The world's buildings followed by the active zones (the world itself when no zone
        is active): what the margins and the excess are about."""
        if not self.zones:
            return self.world
        from .world import World

        w = self.world
        return World([*w.buildings, *self.zones], w.bounds, w.levels, w.source, {}, w.georef)

    # ------------------------------------------------------------------ construction
    @staticmethod
    def for_world(world: World, margin_m: float = 0.0, regulation: Any = None
                  ) -> ClearanceModel:
        """The model of ``world`` at ``margin_m`` (m) and ``regulation`` (a profile name,
        file or Profile), built once per world and settings."""
        m = check_margin(margin_m)
        profile = resolve_profile(regulation)
        key = (m, None if profile is None else (profile.source, profile.name))
        return derived(world, "clearance", key, lambda: ClearanceModel(world, m, profile))

    # ------------------------------------------------------------------ summaries
    @property
    def regulation(self) -> str | None:
        """The regulation profile's name, or None."""
        return None if self.profile is None else self.profile.name

    @property
    def max_margin_m(self) -> float:
        """The largest margin of any obstacle (``margin_m`` without obstacles)."""
        m = self._all_margins
        return float(m.max()) if len(m) else self.margin_m

    @property
    def min_margin_m(self) -> float:
        """The smallest margin (m) any obstacle has (the base margin when there are none)."""
        m = self._all_margins
        return float(m.min()) if len(m) else self.margin_m

    @property
    def uniform(self) -> bool:
        """True when the obstacles are the world's buildings, all with the same margin, and
        none is a no-fly element (then one inflated raster of the world is the model)."""
        return not self.zones and not self.no_fly.any() and (
            len(self.margins) == 0 or bool(np.all(self.margins == self.margins[0])))

    @cached_property
    def groups(self) -> tuple[tuple[World, float, bool], ...]:
        """Obstacles sharing a margin: ``(world of those obstacles, margin_m, no_fly)``;
        no-fly elements as their columns up to the ceiling. What grid planners rasterise
        (one raster per group) and what the excess is computed over."""
        w = self.obstacles
        out: list[tuple[World, float, bool]] = []
        for idx in self._group_index:
            m, nf = float(self._all_margins[idx[0]]), bool(self._all_no_fly[idx[0]])
            if nf:
                sub = no_fly_columns(w, [int(i) for i in idx])
            else:
                sub = w if len(idx) == len(w.buildings) else w.subset([int(i) for i in idx])
            out.append((sub, m, nf))
        return tuple(out)

    @cached_property
    def _group_index(self) -> tuple[np.ndarray, ...]:
        """For each group, the obstacle indices of its members (in the group's order)."""
        out = []
        mm, nn = self._all_margins, self._all_no_fly
        for m in sorted(set(mm.tolist())):
            for nf in (False, True):
                idx = np.flatnonzero((mm == m) & (nn == nf))
                if len(idx):
                    out.append(idx)
        return tuple(out)

    # ------------------------------------------------------------------ exact queries
    def excess_points(self, points: np.ndarray | Sequence[Sequence[float]]) -> np.ndarray:
        """``e(p) = min_i (d_i(p) - m_i)`` (m) for each point (N, 3); inf without obstacles."""
        P = np.asarray(points, dtype=float).reshape(-1, 3)
        out = np.full(len(P), math.inf)
        for w, m, _ in self.groups:
            out = np.minimum(out, w.distance(P) - m)
        return out

    def excess_segments(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Minimum excess (m) over each segment ``a[k]-b[k]`` ((S, 3) arrays), exact."""
        A = np.asarray(a, dtype=float).reshape(-1, 3)
        B = np.asarray(b, dtype=float).reshape(-1, 3)
        out = np.full(len(A), math.inf)
        for w, m, _ in self.groups:
            out = np.minimum(out, np.asarray(w.segments_clearance(A, B)) - m)
        return out

    def segments_keep(self, a: np.ndarray, b: np.ndarray, tol_m: float = 0.0) -> np.ndarray:
        """Whether each segment keeps every margin: ``excess_segments(a, b) >= -tol_m``,
        decided without the minimum (only the buildings within their margin are examined)."""
        A = np.asarray(a, dtype=float).reshape(-1, 3)
        B = np.asarray(b, dtype=float).reshape(-1, 3)
        bad = np.zeros(len(A), dtype=bool)
        for w, m, _ in self.groups:
            todo = ~bad
            if todo.any():
                bad[todo] = w.segments_below(A[todo], B[todo], m - tol_m)
        return ~bad

    def route_excess(self, waypoints: np.ndarray | Sequence[Sequence[float]]) -> float:
        """Minimum excess (m) over a polyline (a single point: its point excess)."""
        p = np.asarray(waypoints, dtype=float).reshape(-1, 3)
        if len(p) == 0:
            return math.inf
        if len(p) == 1:
            return float(self.excess_points(p)[0])
        return float(self.excess_segments(p[:-1], p[1:]).min())

    def keeps_margin(self, waypoints: np.ndarray | Sequence[Sequence[float]]) -> bool:
        """Whether every point of the polyline keeps every obstacle's margin."""
        return self.route_excess(waypoints) >= -TOL_M

    def violations(self, waypoints: np.ndarray | Sequence[Sequence[float]]
                   ) -> tuple[Violation, ...]:
        """Every obstacle the polyline comes closer to than its margin, worst first."""
        p = np.asarray(waypoints, dtype=float).reshape(-1, 3)
        if len(p) == 0:
            return ()
        out: list[Violation] = []
        for (w, m, nf), idx in zip(self.groups, self._group_index, strict=True):
            d = w.route_building_clearance(p, cutoff_m=m + 1.0)
            for k in np.flatnonzero(d < m - TOL_M):
                b = self.obstacles.buildings[int(idx[k])]
                out.append(Violation(int(idx[k]), b.name, b.kind, float(d[k]), m, nf))
        out.sort(key=lambda v: -v.shortfall_m)
        return tuple(out)

    def certify(self, waypoints: np.ndarray | Sequence[Sequence[float]]) -> Certification:
        """The exact check of a route (the "Margin" contract), with its worst violation."""
        p = np.asarray(waypoints, dtype=float).reshape(-1, 3)
        n = len(self.world.buildings)
        clearance = self.world.route_clearance(p) if n else math.inf
        excess = self.route_excess(p) if len(self._all_margins) else math.inf
        worst = None
        if excess < -TOL_M:
            bad = self.violations(p)
            worst = bad[0] if bad else None
        return Certification(
            passed=excess >= -TOL_M, min_clearance_m=float(clearance),
            min_excess_m=float(excess), margin_min_m=self.min_margin_m,
            margin_max_m=self.max_margin_m, regulation=self.regulation, buildings=n,
            worst=worst)


def no_fly_columns(world: World, indices: Sequence[int]) -> World:
    """The buildings ``indices`` as columns from their base up to the world's ceiling (what a
    no-fly zone forbids: overflying it). Upright boxes stay boxes and prisms keep their
    footprint (exact); other shapes become prisms of their ground projection's convex hull
    (a superset)."""
    from .world import World

    zmax = world.bounds[5]
    out: list[Building] = []
    for i in indices:
        b = world.buildings[int(i)]
        lo, hi = b.bounds
        height = max(zmax, float(hi[2])) - float(lo[2])
        T = b.box_transform
        if b.analytic_box and T is not None and b.box_extents is not None \
                and abs(T[2, 2]) > 1 - 1e-12:
            T2 = T.copy()
            T2[2, 3] = float(lo[2]) + height / 2
            out.append(Building.box(b.name, (b.box_extents[0], b.box_extents[1], height),
                                    (0, 0, 0), kind=b.kind, transform=T2))
        else:
            out.append(Building.prism(b.name, b.ground_shape(), height, float(lo[2]), b.kind,
                                      also=b.also))
    return World(out, world.bounds, world.levels, world.source, {}, world.georef)
