"""The grid-planner base: a planner adds a kernel, the base does the rest.

A grid planner (the paper's A*, the Theta* plugin, a third party's) subclasses
:class:`GridPlanner` and implements :meth:`GridPlanner.search` on a :class:`GridQuery`. The base
does everything else, the same way for all of them, on the free space of
:mod:`utm_toolkit.geometry.freespace`:

- **preparation** (:meth:`GridPlanner.prepare` -> :class:`~..geometry.freespace.Lattice`):
  the problem's grid restricted by its margin, or its World's lattice under the problem's
  clearance model (:func:`~..geometry.freespace.lattice_for`: per-building regulation margins,
  no-fly elements as columns to the ceiling; cached on the World and, when large, on disk),
  at the flight levels (``levels`` airspace) or on a vertical lattice spanning the band; or
  the paper's protocol (``paper_inflation = K >= 0``: a square of K cells on each level and
  ``K // 10`` levels upward, applied before the ``reduce`` block reduction; no clearance
  guarantee, kept to reproduce the paper's tables);
- **endpoints**: the query's :class:`~..geometry.freespace.Terminal` s, the certified ways on
  and off the lattice (:func:`~..geometry.freespace.terminals`); a point is refused only
  where no certified connection exists, and the message says which part failed;
- **2D / 3D**: ``mode = "3d"`` searches across levels; ``"2d"`` searches each level alone
  and keeps the shortest route (vertical take-off and landing included);
- **routes**: the take-off leg, the kernel's vertices, the landing leg, straight runs merged;
  length by the contract (sum of segment lengths).

``time_ms`` is the query time (search and route); preparation is ``info['prep_ms']`` and is
not counted in ``time_budget_s``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from typing import Any, ClassVar

import numpy as np

from ..errors import InvalidEndpointError, PlanningError
from ..geometry.freespace import budget as _budget
from ..geometry.freespace.lattice import GROUND_TOL_M, Lattice, LatticeSpec
from ..geometry.freespace.terminals import Terminal, refusal, terminals
from ..geometry.grid import OccupancyGrid
from .base import (
    NO_PATH,
    SOLVED,
    TIMEOUT,
    BasePlanner,
    Option,
    PlanResult,
    Point3,
    Problem,
    Status,
    Termination,
    route_length,
)

__all__ = ["GRID_OPTIONS", "GridPlanner", "GridQuery", "Lattice", "SearchOutcome", "Terminal",
           "simplify_route"]

#: Levels of the vertical lattice in band airspace, at most (automatic spacing).
BAND_LEVELS = _budget.BAND_LEVELS

#: Options every grid planner has (a subclass appends its own).
GRID_OPTIONS: tuple[Option, ...] = (
    Option("reduce", int, 1, "group K x K cells into one before searching (any occupied -> "
           "occupied; the paper: 5)", min=1, max=1000),
    Option("paper_inflation", int, -1,
           "use the paper's protocol: square inflation of K cells (and K // 10 levels up) "
           "instead of the margin, no clearance guarantee; -1 = off (use the margin)",
           min=-1, max=10000),
    Option("resolution_m", float, 0.0,
           "cell size when rasterising a World (0 = the default, 1 m; never coarsened: a "
           "request that does not fit the memory is refused with the resolution that fits)",
           min=0.0, max=1000.0),
    Option("cache_dir", str, "",
           "directory of the disk cache of large prepared lattices ('' = $UTM_CACHE_DIR or "
           "~/.cache/utm-toolkit; 'off' = no cache)"),
    Option("band_step_m", float, 0.0,
           "vertical spacing (m) of the lattice in band airspace (0 = automatic: the band's "
           f"height / {BAND_LEVELS - 1}, at least one cell)", min=0.0, max=1000.0),
)


# ============================================================================ queries
@dataclass(frozen=True)
class GridQuery:
    """One search: the lattice, the ways on and off it, when to stop."""

    lattice: Lattice
    problem: Problem
    starts: tuple[Terminal, ...]
    goals: tuple[Terminal, ...]
    three_d: bool
    deadline: float  # time.perf_counter() value at which the budget runs out
    #: a route no shorter than this (m, legs included) is of no use (2D: the best level's so
    #: far); a kernel may stop early and return no route once it knows it cannot beat it
    bound: float = math.inf
    #: the query's termination (its ``deadline`` is the field above; a kernel that can
    #: check a Python callable may also call it)
    termination: Termination | None = None


@dataclass(frozen=True)
class SearchOutcome:
    """What a kernel returns: status, the vertices it found between a start terminal's
    attach point and a goal terminal's (world m; the base adds the legs), and counts."""

    status: Status
    points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    start: int = -1  # index into GridQuery.starts
    goal: int = -1  # index into GridQuery.goals
    expansions: int = 0
    search_ms: float = 0.0
    info: dict[str, Any] = field(default_factory=dict)


def simplify_route(points: list[Point3]) -> list[Point3]:
    """Drop repeated points and interior points of straight runs (length unchanged)."""
    from ..geometry.freespace.traverse import simplified

    if len(points) < 2:
        return list(points)
    P = np.asarray(points, dtype=float).reshape(-1, 3)
    return [points[int(i)] for i in simplified(P)]


# ============================================================================ the base
class GridPlanner(BasePlanner):
    """Base of grid planners (see the module docstring). Subclasses set ``name``,
    ``options`` (``GRID_OPTIONS`` plus their own), ``specs``, ``summary`` and implement
    :meth:`search`; ``mode`` is ``"3d"``/``"2d"``, or comes from a ``mode`` option."""

    mode: ClassVar[str] = "3d"
    #: Levels a 3D search may enter/leave at: "entry" (ground points the lowest level,
    #: others the nearest one; the paper's 3D A*) or "all" (any level the column reaches).
    terminal_levels: ClassVar[str] = "entry"
    options: ClassVar[tuple[Option, ...]] = GRID_OPTIONS

    # ------------------------------------------------------------------ kernel
    def search(self, query: GridQuery) -> SearchOutcome:  # pragma: no cover - abstract
        """Find a route from one of ``query.starts`` to one of ``query.goals``."""
        raise NotImplementedError

    def warm_up(self) -> None:
        """Compile or load the kernel before any clock starts (default: nothing to do)."""

    def ready(self, lat: Lattice, problem: Problem) -> None:
        """What a query on ``lat`` needs that is preparation, not query, done before the
        clock starts: the spatial index of the problem's obstacles (the terminals' exact
        checks), built once per World, and the compiled route simplification loaded;
        subclasses add their workspaces."""
        from ..geometry.freespace.traverse import simplified

        simplified(np.zeros((1, 3)))
        model = problem.clearance
        if model is not None:
            for w, _, _ in model.groups:
                w._index()

    # ------------------------------------------------------------------ preparation
    @property
    def three_d(self) -> bool:
        """Whether the planner searches in 3D (else each level in 2D)."""
        return str(self.config.get("mode", self.mode)) == "3d"

    def grid_for(self, problem: Problem) -> OccupancyGrid:
        """The problem's grid in the problem's airspace (in a band: its levels inside the
        band); only for problems that come with a grid."""
        air = problem.space
        grid = problem.grid
        assert grid is not None
        if air.kind == "levels":
            return grid
        keep = air.levels_within(grid.levels, "the grid")
        if keep == tuple(grid.levels):
            return grid
        from ..geometry.derived import derived

        idx = [grid.levels.index(h) for h in keep]
        return derived(grid, "band-levels", keep, lambda: grid.select_levels(idx))

    def _world_levels(self, problem: Problem) -> tuple[float, ...]:
        """The levels a World is rasterised at in the problem's airspace."""
        air = problem.space
        world = problem.world
        assert world is not None
        if air.kind == "levels":
            return tuple(air.levels_within(world.levels))
        if self.config["paper_inflation"] >= 0:
            raise PlanningError("the paper's protocol plans on the flight levels; it "
                                f"cannot honour airspace {air}")
        return _budget.band_levels(air.min_m, air.max_m, self.config["band_step_m"],
                                   self.resolution_m)

    @property
    def resolution_m(self) -> float:
        """The cell size (m) this planner rasterises a World at (the option, default 1 m)."""
        return float(self.config["resolution_m"]) or _budget.DEFAULT_RESOLUTION_M

    def lattice_spec(self, problem: Problem) -> LatticeSpec:
        """The settings of the problem's lattice (levels, cell size, protocol, cache)."""
        cfg = self.config
        levels = (tuple(self.grid_for(problem).levels) if problem.grid is not None
                  else self._world_levels(problem))
        return LatticeSpec(self.resolution_m, levels, self.three_d, int(cfg["reduce"]),
                           int(cfg["paper_inflation"]), str(cfg["cache_dir"]))

    def prepare(self, problem: Problem) -> Lattice:
        """The problem's lattice (:mod:`utm_toolkit.geometry.freespace`): built once per
        World or grid and settings and shared with every other consumer of that free
        space; a large World's also on disk, with this planner's :meth:`cache_arrays`."""
        from ..geometry.freespace.lattice import grid_lattice, lattice_for

        spec = self.lattice_spec(problem)
        model = problem.clearance
        if problem.grid is not None:
            # a given grid cannot tell buildings apart: the largest margin for all
            margin = problem.margin_m if model is None else model.max_margin_m
            return grid_lattice(self.grid_for(problem), margin, spec)
        assert model is not None
        return lattice_for(problem.world, model, spec,  # type: ignore[arg-type]
                           extras=(self.cache_arrays, self.restore_arrays))

    # ------------------------------------------------------------------ disk cache
    def cache_arrays(self, lat: Lattice) -> dict[str, np.ndarray]:
        """Arrays a subclass derives from a lattice and wants kept in the disk cache beside
        it (default none); :meth:`restore_arrays` gets them back on reload."""
        return {}

    def restore_arrays(self, lat: Lattice, arrays: Any) -> None:
        """Put the arrays of :meth:`cache_arrays` back on a reloaded lattice."""

    # ------------------------------------------------------------------ endpoints
    def terminals(self, lat: Lattice, problem: Problem, p: Point3, levels: list[int]
                  ) -> tuple[tuple[Terminal, ...], dict[int, str]]:
        """The ways between point ``p`` and the lattice at ``levels``
        (:func:`utm_toolkit.geometry.freespace.terminals`), and for each level without one,
        why."""
        return terminals(lat, problem.clearance, p, levels)

    def entry_levels(self, lat: Lattice, z: float) -> list[int]:
        """Levels a 3D route may start or end on, in the order they are tried (see
        ``terminal_levels``): ground points from the lowest level up, airborne ones from
        the nearest level outwards. The paper's protocol keeps the entry level only."""
        lv = lat.levels
        if self.terminal_levels == "all":
            return list(range(len(lv)))
        if z <= lv[0] + GROUND_TOL_M:
            order = list(range(len(lv)))
        else:
            order = sorted(range(len(lv)), key=lambda L: (abs(lv[L] - z), L))
        return order if lat.certified else order[:1]

    def _locate(self, lat: Lattice, p: Point3, what: str) -> tuple[int, int]:
        try:
            cell = lat.grid.locate(p, what)
        except PlanningError as e:
            raise InvalidEndpointError(what, str(e)) from None
        if p[2] < -GROUND_TOL_M:
            raise InvalidEndpointError(what, f"{what} z = {p[2]:g} m is below the ground "
                                       "(z >= 0 expected)")
        return cell

    # ------------------------------------------------------------------ planning
    def plan(self, problem: Problem, termination: Termination | None = None) -> PlanResult:
        """One query (see the module docstring), until ``termination`` (default: the
        problem's time budget from now; the compiled kernels honour its deadline, its work
        budget in expansions and its stop event are checked between searches). A start or
        goal outside the grid, below the ground or with no certified way onto the lattice
        gives ``invalid_start`` / ``invalid_goal``."""
        self.check_airspace(problem)
        lat = self.prepare(problem)
        self.warm_up()
        self.ready(lat, problem)
        t0 = time.perf_counter()
        term = self.termination(problem, termination)
        try:
            self._locate(lat, problem.start, "start")
            self._locate(lat, problem.goal, "goal")
            if self.three_d:
                queries = [self._query_3d(lat, problem, term)]
            else:
                queries = self._queries_2d(lat, problem, term)
        except InvalidEndpointError as e:
            return self.invalid(problem, e, time_ms=(time.perf_counter() - t0) * 1e3)
        best: tuple[float, list[Point3], SearchOutcome, GridQuery] | None = None
        expansions = 0
        search_ms = 0.0
        per_level: list[dict[str, Any]] = []
        timed_out = False
        for q in queries:
            if best is not None:
                q = replace(q, bound=best[0] + 1e-9)
            if term():
                timed_out = True
                break
            out = self.search(q)
            term.count(out.expansions)
            expansions += out.expansions
            search_ms += out.search_ms
            entry: dict[str, Any] = {"status": out.status.value, "expansions": out.expansions}
            if not self.three_d:
                entry["altitude_m"] = lat.levels[q.starts[0].node[0]]
            if out.status is TIMEOUT:
                timed_out = True
                per_level.append(entry)
                break
            if out.status is NO_PATH and math.isfinite(q.bound):
                entry["status"] = "no_shorter_route"
            if out.status is SOLVED:
                pts = self._route(q, out)
                length = route_length(pts)
                entry["length_m"] = length
                if best is None or length < best[0] - 1e-9:
                    best = (length, pts, out, q)
            per_level.append(entry)
        ms = (time.perf_counter() - t0) * 1e3
        info: dict[str, Any] = {"prep_ms": lat.prep_ms, "grid_shape": list(lat.shape),
                                "cell_m": lat.grid.resolution, "protocol": lat.protocol,
                                "search_ms": search_ms}
        if not self.three_d:
            info["levels"] = per_level
        if best is None:
            if timed_out:
                why = (f"the {problem.time_budget_s:g} s time budget" if term.why ==
                       "time budget" else f"the {term.why}")
                return self.result(problem, TIMEOUT, time_ms=ms, expansions=expansions,
                                   info=info, message=f"{why} ran out after {expansions} "
                                   "expansions")
            return self.result(problem, NO_PATH, time_ms=ms, expansions=expansions, info=info,
                               message="the goal is not reachable on "
                               + ("this grid" if self.three_d else "any flight level"))
        _, pts, out, q = best
        info.update(out.info)
        if not self.three_d:
            info["level_m"] = lat.levels[q.starts[out.start].node[0]]
        return self.result(problem, SOLVED, waypoints=tuple(pts), length_m=route_length(pts),
                           time_ms=ms, expansions=expansions, info=info,
                           message=lat.note())

    def _query_3d(self, lat: Lattice, problem: Problem, term: Termination) -> GridQuery:
        ends = []
        for what, p in (("start", problem.start), ("goal", problem.goal)):
            levels = self.entry_levels(lat, p[2])
            if self.terminal_levels == "all":
                t, why = self.terminals(lat, problem, p, levels)
            else:
                # the entry level; if it has no way on, the next levels in turn
                t, why = (), {}
                for L in levels:
                    t, w = self.terminals(lat, problem, p, [L])
                    why.update(w)
                    if t:
                        break
            if not t:
                raise refusal(lat, p, what, levels, why)
            ends.append(t)
        return GridQuery(lat, problem, ends[0], ends[1], True, term.deadline, termination=term)

    def _queries_2d(self, lat: Lattice, problem: Problem, term: Termination) -> list[GridQuery]:
        levels = list(range(lat.grid.n_levels))
        s_all, s_why = self.terminals(lat, problem, problem.start, levels)
        g_all, g_why = self.terminals(lat, problem, problem.goal, levels)
        for what, p, t, why in (("start", problem.start, s_all, s_why),
                                ("goal", problem.goal, g_all, g_why)):
            if not t:
                raise refusal(lat, p, what, levels, why)
        out = []
        for L in levels:
            s = tuple(t for t in s_all if t.node[0] == L)
            g = tuple(t for t in g_all if t.node[0] == L)
            if s and g:
                out.append(GridQuery(lat, problem, s, g, False, term.deadline,
                                     termination=term))
        if not out:
            raise InvalidEndpointError("goal", "no flight level has ways on and off the "
                                       "lattice for both start and goal")
        return out

    def _route(self, q: GridQuery, out: SearchOutcome) -> list[Point3]:
        from ..geometry.freespace.traverse import simplified

        s = q.starts[out.start]
        g = q.goals[out.goal]
        P = np.vstack([np.asarray(s.leg, float).reshape(-1, 3),
                       np.asarray(out.points, float).reshape(-1, 3),
                       np.asarray(g.leg[::-1], float).reshape(-1, 3)])
        if len(P) < 2:
            return [tuple(p) for p in P.tolist()]  # type: ignore[misc]
        return [tuple(p) for p in P[simplified(P)].tolist()]  # type: ignore[misc]

    # ------------------------------------------------------------------ helpers for kernels
    @staticmethod
    def cell_centres(lat: Lattice, cells: np.ndarray) -> np.ndarray:
        """World points (N, 3) of the centres of lattice nodes ``cells`` ((N, 3) L, iy, ix)."""
        c = np.asarray(cells, dtype=np.int64).reshape(-1, 3)
        xs, ys = lat.grid.cell_center(c[:, 1], c[:, 2])
        zs = np.asarray(lat.levels, dtype=float)[c[:, 0]]
        return np.column_stack([np.atleast_1d(xs), np.atleast_1d(ys), zs])
