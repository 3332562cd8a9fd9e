"""The paper's grid A*: ``astar2d`` (8-connected, each level, best level) and ``astar3d``
(26-connected across levels), with euclidean, manhattan and octile heuristics.

Everything but the search (rasters, margins or the paper's inflation, endpoints, routes) is
the grid-planner base (:mod:`utm_toolkit.planners.grid`). The search runs in numba: by
default (corner cutting allowed) the jump-point search of :mod:`._jps_core`, which returns
the same optimal cost as the plain A* of :mod:`._astar_core` while expanding only jump
points, on bit-packed restrictions (1 bit per node) and a workspace that holds only the nodes
it touches; the plain A* serves ``search=plain`` and the no-corner-cutting rule.

astar3d on a large lattice (``suboptimality`` auto: 2e7 nodes or more) whose levels are
nested (ground-standing buildings) uses the nested-levels search of :mod:`._nested`: the
levels' 2D optima bound the 3D optimum from below, and the best level's route, refined into
the cheapest 3D route over its cells, is returned when within 1 % of that bound (the exact
3D search runs otherwise); ``info`` reports the bound and the gap.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace
from typing import Any, ClassVar

import numpy as np

from .base import NO_PATH, SOLVED, TIMEOUT, Option, PlannerSpecs, Problem, Status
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
    return SOLVED, {"grid_cost_m": cost - query.starts[si].cost_m - query.goals[gi].cost_m,
                    "lattice_cost_m": cost}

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
        # only the kernel this configuration runs: loading a compiled kernel from numba's
        # cache costs a fresh process tens of milliseconds each
        if self._jps:
            from ._jps_core import warm_up as warm_jps

            warm_jps()
            if self.three_d:  # the nested levels' refinement (astar3d on stacked levels)
                from ._nested import warm_up as warm_nested

                warm_nested()
        else:
            from ._astar_core import warm_up

            warm_up()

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

    def ready(self, lat: Lattice, problem: Problem) -> None:
        super().ready(lat, problem)
        if not self._jps:
            # the workspace allocated, its pages touched and the lattice's restrictions
            # marked in it: the first query then pays for its search alone
            self._workspace(lat.shape).ready(lat.padded_blocked)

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


#: Lattices of at least this many nodes let astar3d's ``suboptimality=-1`` (auto) accept a
#: route within 1 % of the optimum (see :mod:`._nested`); smaller ones are searched exactly.
NESTED_AUTO_NODES = 20_000_000
NESTED_AUTO_GAP = 0.01


class AStar3D(_GridAStar):
    """26-connected A* across flight levels; ground start/goal climb to the lowest level."""

    name: ClassVar[str] = "astar3d"
    summary: ClassVar[str] = "grid A*, 26-connected across flight levels (the paper's 3D)"
    mode: ClassVar[str] = "3d"
    options: ClassVar[tuple[Option, ...]] = _A_STAR_OPTIONS + (
        Option("suboptimality", float, -1.0,
               "largest relative excess over the lattice optimum accepted from the nested-"
               "levels search (2D optima bound the 3D optimum from below; see "
               "planners/_nested.py): 0 = exact; -1 = auto (0.01 on lattices of "
               f"{NESTED_AUTO_NODES:.0e} nodes or more, else exact); at most 0.01",
               min=-1.0, max=NESTED_AUTO_GAP),
    )

    def _allowed_gap(self, lat: Lattice) -> float:
        eps = float(self.config["suboptimality"])
        if eps < 0:
            nl, ny, nx = lat.shape
            eps = NESTED_AUTO_GAP if nl * ny * nx >= NESTED_AUTO_NODES else 0.0
        return eps

    @staticmethod
    def _levels_nested(lat: Lattice) -> bool:
        """Whether ``lat`` (margin protocol, several levels) has nested levels (see
        :mod:`._nested`), computed once per lattice (or restored from the disk cache)."""
        from ..geometry.derived import derived
        from ._nested import nested

        if not lat.certified or lat.shape[0] < 2:
            return False
        return bool(derived(lat, "nested-levels", None,
                            lambda: nested(lat.blocked, lat.between)))

    def _nested(self, lat: Lattice) -> bool:
        return float(self.config["weight"]) == 1.0 and self._levels_nested(lat)

    def cache_arrays(self, lat: Lattice) -> dict[str, np.ndarray]:
        out = super().cache_arrays(lat)
        if out and lat.certified and lat.shape[0] > 1:
            out["nested_levels"] = np.array([self._levels_nested(lat)], np.uint8)
        return out

    def restore_arrays(self, lat: Lattice, arrays: dict[str, np.ndarray]) -> None:
        from ..geometry.derived import derived

        super().restore_arrays(lat, arrays)
        flag = arrays.get("nested_levels")
        if flag is not None and flag.shape == (1,):
            derived(lat, "nested-levels", None, lambda: bool(flag[0]))

    def _search_jps(self, query: GridQuery) -> SearchOutcome:
        lat = query.lattice
        if query.three_d and self._nested(lat):
            eps = self._allowed_gap(lat)
            if eps > 0:
                return self._search_nested(query, eps)
        return super()._search_jps(query)

    def _search_nested(self, query: GridQuery, eps: float) -> SearchOutcome:
        """The 2D optimum of every level (jump points, pruned by the best so far) bounds the
        3D optimum from below; the best level's route, refined into the cheapest 3D route
        over its cells, is returned when it is within ``eps`` of that bound, else the exact
        3D search runs with it as its pruning bound (see :mod:`._nested`)."""
        from ._astar_core import HEURISTICS
        from ._jps_core import search
        from ._nested import expand_run, peak_savings, refine

        lat = query.lattice
        bits = self._bits(lat, True)
        res = lat.grid.resolution
        lv = np.asarray(lat.levels, np.float64)
        nl = lat.shape[0]
        heur = HEURISTICS[self.config["heuristic"]]
        s_lv = [t.node[0] for t in query.starts]
        g_lv = [t.node[0] for t in query.goals]
        save = peak_savings(lv, res, s_lv, g_lv)
        t0 = time.perf_counter()
        expansions = 0
        best = math.inf
        best_run: tuple[int, np.ndarray, int, int] | None = None
        lower = math.inf  # min over peaks M of (2D optimum at M, or its bound) - savings
        for M in range(nl - 1, max(min(s_lv), min(g_lv)) - 1, -1):
            si_map = [i for i, t in enumerate(query.starts) if t.node[0] <= M]
            gi_map = [i for i, t in enumerate(query.goals) if t.node[0] <= M]
            if not si_map or not gi_map:
                continue
            starts = [((M, query.starts[i].node[1], query.starts[i].node[2]),
                       query.starts[i].cost_m + lv[M] - lv[query.starts[i].node[0]])
                      for i in si_map]
            goals = [((M, query.goals[i].node[1], query.goals[i].node[2]),
                      query.goals[i].cost_m + lv[M] - lv[query.goals[i].node[0]])
                     for i in gi_map]
            prune = min(best, query.bound)
            cost, exp, path, si, gi, timed_out, _ = search(
                bits, res, lv, starts, goals, heur, False, deadline=query.deadline,
                bound=prune)
            expansions += exp
            if timed_out:
                return SearchOutcome(TIMEOUT, expansions=expansions,
                                     search_ms=(time.perf_counter() - t0) * 1e3)
            if math.isfinite(cost):
                lower = min(lower, cost - save[M])
                if cost < best:
                    best = cost
                    best_run = (M, path, si_map[si], gi_map[gi])
            elif math.isfinite(prune):
                lower = min(lower, prune - save[M])  # no route at M below the bound
        info: dict[str, Any] = {"search": "jps-nested-levels", "levels_nested": True}
        if best_run is None:
            # no level connects them below the bound: nor does any 3D route (its unimodal
            # raise projects onto a route on its peak level)
            return SearchOutcome(NO_PATH, expansions=expansions,
                                 search_ms=(time.perf_counter() - t0) * 1e3, info=info)
        M, path, si, gi = best_run
        s_t, g_t = query.starts[si], query.goals[gi]
        cells = expand_run(np.asarray(path, np.int64))
        r_cost, nodes = refine(cells, lat.blocked, lv, float(res), s_t.node[0], s_t.cost_m,
                               g_t.node[0], g_t.cost_m)
        if not math.isfinite(r_cost) or r_cost > best + 1e-6:  # pragma: no cover - defensive
            raise RuntimeError(f"nested refinement lost the level route ({r_cost} > {best})")
        lower = min(lower, r_cost)
        gap = r_cost - lower
        info.update(peak_level_m=float(lv[M]), level_route_cost_m=best - s_t.cost_m - g_t.cost_m,
                    lower_bound_m=lower, gap_m=gap, allowed_gap=eps)
        if gap <= eps * lower + 1e-9:
            ms = (time.perf_counter() - t0) * 1e3
            info.update(optimality="exact" if gap <= 1e-9 else "bounded",
                        grid_cost_m=r_cost - s_t.cost_m - g_t.cost_m, lattice_cost_m=r_cost)
            return SearchOutcome(SOLVED, self.cell_centres(lat, nodes), si, gi, expansions, ms,
                                 info)
        # too far from the bound: the exact search, pruned by the refined route
        out = super()._search_jps(replace(query, bound=min(query.bound, r_cost + 1e-9)))
        ms = (time.perf_counter() - t0) * 1e3
        info.update(optimality="exact", exact_search_expansions=out.expansions)
        if out.status is SOLVED:
            info.update(out.info, search="jps-nested-levels+jps", gap_m=0.0)
            info["lower_bound_m"] = info["lattice_cost_m"]
            return SearchOutcome(SOLVED, out.points, out.start, out.goal,
                                 expansions + out.expansions, ms, info)
        if out.status is TIMEOUT:
            return SearchOutcome(TIMEOUT, expansions=expansions + out.expansions, search_ms=ms)
        # nothing cheaper than the refined route: it is optimal
        info.update(gap_m=0.0, lower_bound_m=r_cost, lattice_cost_m=r_cost,
                    grid_cost_m=r_cost - s_t.cost_m - g_t.cost_m)
        return SearchOutcome(SOLVED, self.cell_centres(lat, nodes), si, gi,
                             expansions + out.expansions, ms, info)


class AStar2D(_GridAStar):
    """8-connected A* on each flight level separately; the shortest route over levels wins
    (vertical take-off and landing included)."""

    name: ClassVar[str] = "astar2d"
    summary: ClassVar[str] = "grid A*, 8-connected on each flight level, best level (paper's 2D)"
    mode: ClassVar[str] = "2d"
