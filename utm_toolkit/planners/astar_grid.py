"""The paper's grid A*: ``astar2d`` (8-connected, each level, best level) and ``astar3d``
(26-connected across levels), with euclidean, manhattan and octile heuristics.

Everything but the search (rasters, margins or the paper's inflation, endpoints, routes) is
the grid-planner base (:mod:`.grid`); the search runs in :mod:`._astar_core` (numba).
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numpy as np

from .base import NO_PATH, SOLVED, TIMEOUT, Option, PlannerSpecs, Status
from .grid import GRID_OPTIONS, GridPlanner, GridQuery, SearchOutcome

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
)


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

    def _workspace(self, shape: tuple[int, int, int]) -> Any:
        from ._astar_core import Workspace

        if self._ws is None or self._ws.shape != shape:
            self._ws = None  # one grid size at a time: workspaces can be large
            self._ws = Workspace(shape)
        return self._ws

    def search(self, query: GridQuery) -> SearchOutcome:
        from ._astar_core import HEURISTICS

        lat = query.lattice
        ws = self._workspace(lat.shape)
        between = lat.padded_between if (query.three_d and lat.certified and lat.shape[0] > 1) \
            else _EMPTY
        cost, exp, path, si, gi, timed_out = ws.search(
            lat.padded_blocked, between, lat.grid.resolution, lat.levels,
            [(t.node, t.cost_m) for t in query.starts], [(t.node, t.cost_m) for t in query.goals],
            HEURISTICS[self.config["heuristic"]], float(self.config["weight"]),
            bool(self.config["corner_cutting"]), query.three_d, deadline=query.deadline)
        if timed_out:
            status: Status = TIMEOUT
        elif math.isfinite(cost):
            status = SOLVED
        else:
            status = NO_PATH
        info = {}
        if status is SOLVED:
            info["grid_cost_m"] = cost - query.starts[si].cost_m - query.goals[gi].cost_m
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
