"""Solo routes on the flight-level lattice: take-off column, a string-pulled 2D path on one
level, landing column.

A pad joins a level by its terminal (:func:`utm_toolkit.geometry.freespace.terminals`): its
vertical column certified exactly against the clearance model and, where its own cell is
restricted, a certified straight leg at the level to the nearest free cell, as the grid
planners' endpoints. The 2D search is a weighted jump-point search on the level's
unrestricted cells (8-connected, the grid planners' kernel :mod:`utm_toolkit.planners._jps_core`
on the lattice's bit planes) between the pads' terminal cells; its jump points are joined by
straight or diagonal lattice runs, then the path is string-pulled and its corners relaxed on
the lattice (:func:`~utm_toolkit.geometry.freespace.traverse.shorten_on_lattice`): every
segment stays in unrestricted cells, so each of its points keeps the margin (the lattice's
slack argument), the attach legs are kept as they were certified. The legs a flight is
accepted with are certified exactly again when it is accepted
(:meth:`.core.TrafficContext.certify`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from ..geometry.clearance import ClearanceModel
    from ..geometry.freespace import Lattice, Terminal

#: Heuristic weight of the 2D search: routes within this factor of the lattice optimum, found
#: with far fewer expansions than the optimal search.
DEFAULT_WEIGHT = 1.2


@dataclass(frozen=True, eq=False)
class LevelRoute:
    """A route cruising at one level: ``points`` (N, 3) from the start pad on the ground to
    the goal pad on the ground (m), take-off and landing columns included."""

    level: int
    points: np.ndarray
    length_m: float
    expansions: int

    @property
    def path2d(self) -> np.ndarray:
        """The cruise polyline's (x, y) (m), from above the start pad to above the goal."""
        return self.points[1:-1, :2]


class RouteFinder:
    """Solo routes between ground points on a lattice under a clearance model, cached per
    (start, goal, level)."""

    def __init__(self, lattice: Lattice, model: ClearanceModel,
                 weight: float = DEFAULT_WEIGHT) -> None:
        self.lat = lattice
        self.model = model
        self.weight = float(weight)
        self._pads: dict[tuple[float, float], tuple[list[Terminal | None], dict[int, str]]] = {}
        self._cache: dict[tuple, LevelRoute | None] = {}
        self.expansions = 0
        self.searches = 0

    def _bits(self) -> Any:
        """The lattice's bit planes for in-plane jump-point search (made once, shared with
        the grid planners through the lattice's derived data)."""
        from ..geometry.derived import derived
        from ..planners._jps_core import build_bits

        lat = self.lat
        return derived(lat, "jump-bits", False, lambda: build_bits(
            lat.blocked, np.zeros((0,) + lat.shape[1:], np.uint8), False))

    def pad(self, x: float, y: float) -> tuple[list[Terminal | None], dict[int, str]]:
        """The ground point's terminal on each level (None where it has none) and, for
        those levels, why (cached per point)."""
        from ..geometry.freespace.terminals import terminals

        key = (round(float(x), 6), round(float(y), 6))
        hit = self._pads.get(key)
        if hit is None:
            lat = self.lat
            ts, why = terminals(lat, self.model, (float(x), float(y), 0.0),
                                list(range(lat.n_levels)), max_nodes=1)
            per: list[Terminal | None] = [None] * lat.n_levels
            for t in ts:
                if per[t.level] is None:
                    per[t.level] = t
            hit = self._pads[key] = (per, why)
        return hit

    def pad_levels(self, x: float, y: float) -> np.ndarray:
        """Levels a pad at (x, y) on the ground can take off to or land from."""
        per, _ = self.pad(x, y)
        return np.array([L for L, t in enumerate(per) if t is not None], dtype=np.int64)

    def route(self, start: tuple[float, float], goal: tuple[float, float], level: int,
              bound_m: float = math.inf) -> LevelRoute | None:
        """The route at ``level`` from ground point ``start`` to ``goal`` (x, y in m), or
        None when a column is restricted, the level does not connect them or the search
        exceeds ``bound_m`` of 2D lattice length."""
        key = (round(start[0], 6), round(start[1], 6), round(goal[0], 6), round(goal[1], 6),
               int(level))
        if key in self._cache:
            hit = self._cache[key]
            if hit is not None or math.isinf(bound_m):
                return hit
        out = self._search(start, goal, int(level), bound_m)
        if out is not None or math.isinf(bound_m):
            self._cache[key] = out
        return out

    def _search(self, start: tuple[float, float], goal: tuple[float, float], L: int,
                bound_m: float) -> LevelRoute | None:
        from ..geometry.freespace.traverse import shorten_on_lattice
        from ..planners._astar_core import HEURISTICS
        from ..planners._jps_core import search

        lat = self.lat
        ts, tg = self.pad(*start)[0][L], self.pad(*goal)[0][L]
        if ts is None or tg is None:
            return None
        res = lat.resolution
        # a finite bound only prunes the optimal search: with weight the bound is not used
        bound = bound_m if math.isfinite(bound_m) else math.inf
        cost, exp, path, *_ = search(self._bits(), float(res),
                                     np.asarray(lat.levels, np.float64), [(ts.node, 0.0)],
                                     [(tg.node, 0.0)], HEURISTICS["octile"], False,
                                     weight=self.weight, bound=bound)
        self.expansions += int(exp)
        self.searches += 1
        if not math.isfinite(cost) or (math.isfinite(bound_m) and cost > bound_m):
            return None
        # the pads' exact positions at both ends, their attach points (a free cell's centre
        # reached by a certified leg, or the pad itself), the lattice path between
        cx, cy = lat.cell_center(path[:, 1], path[:, 2])
        centres = np.column_stack([np.atleast_1d(cx), np.atleast_1d(cy)])
        head = [start, ts.attach[:2]]
        tail = [tg.attach[:2], goal]
        xy = _dedupe(np.vstack([np.asarray(head, float), centres, np.asarray(tail, float)]))
        if len(xy) > 2:
            ox, oy = lat.origin
            xy = shorten_on_lattice(np.ascontiguousarray(xy), lat.blocked[L], float(ox),
                                    float(oy), float(res))
        xy[0] = start
        xy[-1] = goal
        xy = _dedupe(xy)
        h = lat.levels[L]
        p3 = np.column_stack([xy, np.full(len(xy), h)])
        points = np.vstack([[start[0], start[1], 0.0], p3, [goal[0], goal[1], 0.0]])
        seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
        points = points[np.concatenate([[True], seg > 1e-9])]
        length = float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum())
        return LevelRoute(L, points, length, int(exp))


def _dedupe(xy: np.ndarray) -> np.ndarray:
    keep = np.concatenate([[True], np.linalg.norm(np.diff(xy, axis=0), axis=1) > 1e-9])
    return xy[keep]
