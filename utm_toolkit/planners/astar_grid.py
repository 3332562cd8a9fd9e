"""The paper's grid A*: ``astar2d`` (8-connected, each level, best level) and ``astar3d``
(26-connected across levels), with euclidean, manhattan and octile heuristics.

Everything but the search (rasters, margins or the paper's inflation, endpoints, routes) is
the grid-planner base (:mod:`.grid`). The search runs in numba: by default (corner cutting
allowed) the jump-point search of :mod:`._jps_core`, which returns the same optimal cost as
the plain A* of :mod:`._astar_core` while expanding only jump points, on bit-packed
restrictions (1 bit per node) and a workspace that holds only the nodes it touches; the plain
A* serves ``search=plain`` and the no-corner-cutting rule.
"""

from __future__ import annotations

import math
import time
from typing import Any, ClassVar

import numpy as np

from .base import NO_PATH, SOLVED, TIMEOUT, Option, PlannerSpecs, Status
from .grid import GRID_OPTIONS, GridPlanner, GridQuery, Lattice, SearchOutcome

#: The arrays of a JumpBits, in its constructor's order (after the shape).
_BIT_PLANES = ("rows", "cols", "between", "ev_rows", "ev_cols")
#: An empty level-change array: the kernel then checks no column between levels.
_EMPTY = np.zeros(0, np.uint8)

_A_STAR_OPTIONS: tuple[Option, ...] = (
    Option("heuristic", str, "euclidean",
           "euclidean, manhattan (the paper's; inadmissible here) or octile (exact "
           "obstacle-free lattice cost: admissible and tight)",
           choices=("euclidean", "manhattan", "octile", "dijkstra")),
    Option("corner_cutting", bool, True,
           "allow a diagonal move whose side cells are restricted (the paper's rule)"),
    *GRID_OPTIONS,
    Option("weight", float, 1.0, "heuristic weight (>1 trades optimality for speed)",
           min=1.0, max=100.0),
    Option("search", str, "jps",
           "jps (jump points: the plain A*'s optimum, far fewer expansions; with corner "
           "cutting and an admissible heuristic, else plain) or plain (every lattice node)",
           choices=("jps", "plain")),
)



def _outcome(query: GridQuery, cost: float, timed_out: bool, si: int, gi: int
             ) -> tuple[Status, dict[str, Any]]:
    """A kernel's result as a status and its info (the lattice cost between the terminals'
    legs when solved)."""
    if timed_out:
        return TIMEOUT, {}
    if not math.isfinite(cost):
        return NO_PATH, {}
    return SOLVED, {"grid_cost_m": cost - query.starts[si].cost_m - query.goals[gi].cost_m}

class _GridAStar(GridPlanner):
    """The A* kernel behind astar2d and astar3d."""

    options: ClassVar[tuple[Option, ...]] = _A_STAR_OPTIONS
    specs: ClassVar[PlannerSpecs] = PlannerSpecs(
        deterministic=True, optimal="lattice", complete="resolution",
        airspaces=frozenset({"levels", "band"}))

    def __init__(self, **opts: Any) -> None:
        super().__init__(**opts)
        self._ws: Any = None

    def clear(self) -> None:
        super().clear()
        self._ws = None

    def warm_up(self) -> None:
        from ._astar_core import warm_up

        warm_up()
        if self._jps:
            from ._jps_core import warm_up as warm_jps

            warm_jps()

    @property
    def _jps(self) -> bool:
        # the plain A* with the (inadmissible) manhattan heuristic is the paper's, order and all
        return (self.config["search"] == "jps" and bool(self.config["corner_cutting"])
                and self.config["heuristic"] != "manhattan")

    def _bits(self, lat: Lattice, three: bool) -> Any:
        from ..geometry.derived import derived
        from ._jps_core import build_bits

        # the paper's protocol checks no column between levels (as the plain A*)
        nl, ny, nx = lat.shape
        between = lat.between if lat.certified else np.zeros((max(nl - 1, 0), ny, nx), np.uint8)
        return derived(lat, "jump-bits", three, lambda: build_bits(lat.blocked, between, three))

    def cache_arrays(self, lat: Lattice) -> dict[str, np.ndarray]:
        if not self._jps:
            return {}
        three = bool(self.three_d and lat.shape[0] > 1)
        b = self._bits(lat, three)
        return {f"jps_{name}": getattr(b, name) for name in _BIT_PLANES}

    def restore_arrays(self, lat: Lattice, arrays: dict[str, np.ndarray]) -> None:
        from ..geometry.derived import derived
        from ._jps_core import JumpBits

        if not all(f"jps_{name}" in arrays for name in _BIT_PLANES):
            return
        three = bool(self.three_d and lat.shape[0] > 1)
        bits = JumpBits(lat.shape, *(arrays[f"jps_{name}"] for name in _BIT_PLANES))
        if bits.three_d == three:
            derived(lat, "jump-bits", three, lambda: bits)

    def _search_jps(self, query: GridQuery) -> SearchOutcome:
        from ._astar_core import HEURISTICS
        from ._jps_core import search

        lat = query.lattice
        three = bool(query.three_d and lat.shape[0] > 1)
        bits = self._bits(lat, three)
        t0 = time.perf_counter()
        cost, exp, path, si, gi, timed_out, records = search(
            bits, lat.grid.resolution, np.asarray(lat.levels, np.float64),
            [(t.node, t.cost_m) for t in query.starts], [(t.node, t.cost_m) for t in query.goals],
            HEURISTICS[self.config["heuristic"]], three, deadline=query.deadline,
            weight=float(self.config["weight"]), bound=query.bound)
        ms = (time.perf_counter() - t0) * 1e3
        status, info = _outcome(query, cost, timed_out, si, gi)
        info.update(search="jps", jps_records=records)
        return SearchOutcome(status, self.cell_centres(lat, path), si, gi, exp, ms, info)

    def _workspace(self, shape: tuple[int, int, int]) -> Any:
        from ._astar_core import Workspace

        if self._ws is None or self._ws.shape != shape:
            self._ws = None  # one grid size at a time: workspaces can be large
            self._ws = Workspace(shape)
        return self._ws

    def search(self, query: GridQuery) -> SearchOutcome:
        from ._astar_core import HEURISTICS

        if self._jps:
            return self._search_jps(query)
        lat = query.lattice
        ws = self._workspace(lat.shape)
        between = lat.padded_between if (query.three_d and lat.certified and lat.shape[0] > 1) \
            else _EMPTY
        cost, exp, path, si, gi, timed_out = ws.search(
            lat.padded_blocked, between, lat.grid.resolution, lat.levels,
            [(t.node, t.cost_m) for t in query.starts], [(t.node, t.cost_m) for t in query.goals],
            HEURISTICS[self.config["heuristic"]], float(self.config["weight"]),
            bool(self.config["corner_cutting"]), query.three_d, deadline=query.deadline)
        status, info = _outcome(query, cost, timed_out, si, gi)
        return SearchOutcome(status, self.cell_centres(lat, path), si, gi, exp,
                             ws.last_search_ms, info)


class AStar3D(_GridAStar):
    """26-connected A* across flight levels; ground start/goal climb to the lowest level."""

    name: ClassVar[str] = "astar3d"
    summary: ClassVar[str] = "grid A*, 26-connected across flight levels (the paper's 3D)"
    mode: ClassVar[str] = "3d"


class AStar2D(_GridAStar):
    """8-connected A* on each flight level separately; the shortest route over levels wins
    (vertical take-off and landing included)."""

    name: ClassVar[str] = "astar2d"
    summary: ClassVar[str] = "grid A*, 8-connected on each flight level, best level (paper's 2D)"
    mode: ClassVar[str] = "2d"
