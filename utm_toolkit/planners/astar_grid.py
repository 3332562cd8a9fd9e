"""The paper's grid A*: ``astar2d`` (8-connected, each level, best level) and ``astar3d``
(26-connected across levels), with euclidean, manhattan and octile heuristics.

Two ways to keep away from buildings:

- the margin (default): restricted cells come from :meth:`OccupancyGrid.clearance_mask`,
  which is conservative in 3D and includes a segment slack, so every segment of the route,
  the vertical take-off and landing columns included, keeps ``margin_m`` from every
  obstacle the grid knows of;
- the paper's protocol (``paper_inflation=K``): a square of K cells on each level and
  ``K // 10`` levels upward, applied before the ``reduce`` block reduction; no clearance
  guarantee, kept to reproduce the paper's tables.

The search itself runs in :mod:`._astar_core` (numba); ``time_ms`` is the search time only
(grid preparation is reported as ``info['prep_ms']`` and cached per grid and settings).
"""

from __future__ import annotations

import math
import time
from collections import OrderedDict
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from ..errors import PlanningError
from ..geometry.grid import OccupancyGrid, check_allocation
from .base import NO_PATH, SOLVED, BasePlanner, Option, PlanResult, Point3, Problem

if TYPE_CHECKING:  # pragma: no cover
    from ..geometry.world import World

_GROUND_TOL_M = 1e-6


@dataclass(frozen=True, eq=False)
class PreparedGrid:
    """A grid ready for search: node and level-change restrictions as flat uint8 arrays."""

    grid: OccupancyGrid  # the (reduced) occupancy the restrictions were derived from
    blocked: np.ndarray  # [L, iy, ix] uint8, 1 = node forbidden
    between: np.ndarray  # [L, iy, ix] for L in 0..nl-2 (level change L<->L+1), or empty
    certified: bool  # True when derived from a margin (not the paper's protocol)
    margin_m: float  # the largest margin of any component
    prep_ms: float
    #: (occupancy, margin) pairs whose restrictions are OR-ed: one per distinct margin when
    #: buildings have their own (regulation) margins, else just (grid, margin_m)
    components: tuple[tuple[OccupancyGrid, float], ...] = ()
    _columns: dict[tuple[float, float], np.ndarray] = field(default_factory=dict)

    def column_mask(self, lo_m: float, hi_m: float) -> np.ndarray:
        """Cells whose vertical leg between ``lo_m`` and ``hi_m`` would break the margin."""
        key = (round(lo_m, 6), round(hi_m, 6))
        m = self._columns.get(key)
        if m is None:
            m = self._columns[key] = _restricted(self.components, lo_m, hi_m)
        return m

    @property
    def shape(self) -> tuple[int, int, int]:
        return self.grid.shape


def _restricted(components: tuple[tuple[OccupancyGrid, float], ...], lo_m: float,
                hi_m: float) -> np.ndarray:
    out = components[0][0].clearance_mask(lo_m, hi_m, components[0][1])
    for g, m in components[1:]:
        out |= g.clearance_mask(lo_m, hi_m, m)
    return out


def prepare_grid(grid: OccupancyGrid, margin_m: float, *, reduce: int = 1,
                 paper_inflation: int = -1, three_d: bool = True,
                 components: tuple[tuple[OccupancyGrid, float], ...] = ()) -> PreparedGrid:
    """Restrictions for searching ``grid`` with a margin (or the paper's inflation).

    ``components`` (occupancy, margin) pairs, on the same frame as ``grid``, give buildings
    their own margins: a cell is restricted when any component restricts it.
    """
    t0 = time.perf_counter()
    nl, ny, nx = grid.shape
    check_allocation(nl * ny * nx * 30.0, f"A* on a {nl}x{ny}x{nx} grid")
    if paper_inflation >= 0:
        g = grid.inflate_paper(paper_inflation).reduce(reduce)
        blocked = g.data.astype(np.uint8)
        between = np.zeros((0, 0, 0), np.uint8)
        certified = False
        comps: tuple[tuple[OccupancyGrid, float], ...] = ((g, 0.0),)
    else:
        g = grid.reduce(reduce)
        comps = tuple((c.reduce(reduce), float(m)) for c, m in components) or ((g, margin_m),)
        margin_m = max(m for _, m in comps)
        blocked = np.stack([_restricted(comps, h, h) for h in g.levels]).astype(np.uint8)
        if three_d and g.n_levels > 1:
            between = np.stack([
                _restricted(comps, g.levels[L], g.levels[L + 1]) for L in range(g.n_levels - 1)
            ]).astype(np.uint8)
        else:
            between = np.zeros((0, 0, 0), np.uint8)
        certified = True
    ms = (time.perf_counter() - t0) * 1e3
    return PreparedGrid(g, np.ascontiguousarray(blocked), np.ascontiguousarray(between),
                        certified, float(margin_m), ms, comps)


def regulation_components(world: World, grid: OccupancyGrid, margin_m: float,
                          regulation: str, resolution_m: float
                          ) -> tuple[tuple[OccupancyGrid, float], ...]:
    """One (occupancy, margin) component per distinct per-building margin of a regulation,
    plus the no-fly elements as columns up to the ceiling (they may not be overflown)."""
    from ..geometry.regulations import get_profile
    from ..geometry.world import no_fly_columns

    margins = world.building_margins(margin_m, regulation)
    prof = get_profile(regulation)
    nofly = np.array([prof.is_no_fly(b.kind) for b in world.buildings], dtype=bool)
    comps: list[tuple[OccupancyGrid, float]] = []
    res = grid.resolution
    for m in sorted(set(margins[~nofly].tolist())):
        idx = [int(i) for i in np.flatnonzero((margins == m) & ~nofly)]
        comps.append((world_planning_grid(world.subset(idx), res), float(m)))
    if nofly.any():
        cols = no_fly_columns(world, [int(i) for i in np.flatnonzero(nofly)])
        comps.append((world_planning_grid(cols, res), float(margin_m)))
    return tuple(comps)


def auto_resolution(world: World) -> float:
    """Cell size (m) for rasterising a world: 1 m, coarser so a level stays near 1M cells."""
    xmin, ymin, _, xmax, ymax, _ = world.bounds
    area = max((xmax - xmin) * (ymax - ymin), 1.0)
    return max(1.0, math.ceil(math.sqrt(area / 1.0e6) * 2) / 2)


def world_planning_grid(world: World, resolution_m: float = 0.0, *, paper: bool = False
                        ) -> OccupancyGrid:
    """The occupancy grid grid planners search on a World (``resolution_m <= 0``: automatic).

    With a margin the grid must hold, at each level, every building that reaches the band
    between neighbouring levels (and at level 0 everything below it), since that is what
    :meth:`OccupancyGrid.clearance_mask` assumes (``vertical="band"``); the paper's protocol
    uses the 2D-map plugin's cross-sections instead.
    """
    from ..geometry.raster import rasterize

    res = float(resolution_m) if resolution_m > 0 else auto_resolution(world)
    levels = tuple(world.levels) or (55.0, 65.0, 75.0, 85.0, 95.0, 105.0, 115.0)
    return rasterize(world, levels, res, vertical="section" if paper else "band")


def _padding_note(prep: PreparedGrid) -> str:
    pad: Any = prep.grid.meta.get("reduce_padding")
    if not pad:
        return ""
    k = prep.grid.meta.get("reduce_factor")
    return (f"the grid is not a multiple of --reduce {k}: {pad[1]} column(s) on the east and "
            f"{pad[0]} row(s) on the north edge were padded as occupied")


def _simplify(points: list[Point3]) -> list[Point3]:
    """Drop repeated points and interior points of straight runs (length unchanged)."""
    out: list[Point3] = []
    for p in points:
        if out and np.allclose(out[-1], p, atol=1e-9):
            continue
        if len(out) >= 2:
            a = np.subtract(out[-1], out[-2])
            b = np.subtract(p, out[-1])
            cr = np.cross(a, b)
            if np.linalg.norm(cr) <= 1e-9 * max(1.0, float(np.linalg.norm(a) * np.linalg.norm(b))) \
                    and float(np.dot(a, b)) > 0:
                out[-1] = p
                continue
        out.append(p)
    return out


class _GridAStar(BasePlanner):
    """Shared machinery of astar2d and astar3d."""

    three_d: ClassVar[bool] = True
    options: ClassVar[tuple[Option, ...]] = (
        Option("heuristic", str, "euclidean",
               "euclidean, manhattan (the paper's; inadmissible here) or octile (exact "
               "obstacle-free lattice cost: admissible and tight)",
               choices=("euclidean", "manhattan", "octile", "dijkstra")),
        Option("corner_cutting", bool, True,
               "allow a diagonal move whose side cells are restricted (the paper's rule)"),
        Option("reduce", int, 1, "group K x K cells into one before searching (paper: 5)",
               min=1, max=1000),
        Option("paper_inflation", int, -1,
               "use the paper's protocol: square inflation of K cells (and K // 10 levels "
               "up) instead of the margin, no clearance guarantee; -1 = off (use the margin)",
               min=-1, max=10000),
        Option("weight", float, 1.0, "heuristic weight (>1 trades optimality for speed)",
               min=1.0, max=100.0),
        Option("resolution_m", float, 0.0,
               "cell size when rasterising a World (0 = automatic: 1 m, coarser for large "
               "worlds)", min=0.0, max=1000.0),
    )

    def __init__(self, **opts: Any) -> None:
        super().__init__(**opts)
        # caches keyed by the id of a grid or world; each entry keeps that object too and is
        # used only while it is the same object (an id can be reused after collection)
        self._cache: OrderedDict[tuple, tuple[object, Any]] = OrderedDict()
        self._workspaces: dict[tuple[int, int, int], Any] = {}

    # ---------------------------------------------------------------- preparation
    def _cached(self, key: tuple, anchor: object) -> Any:
        hit = self._cache.get(key)
        if hit is None or hit[0] is not anchor:
            return None
        self._cache.move_to_end(key)
        return hit[1]

    def _remember(self, key: tuple, anchor: object, value: Any) -> None:
        self._cache[key] = (anchor, value)
        while len(self._cache) > 8:
            self._cache.popitem(last=False)

    def _grid_for(self, problem: Problem) -> OccupancyGrid:
        if problem.grid is not None:
            return problem.grid
        world = problem.world
        assert world is not None
        paper = self.config["paper_inflation"] >= 0
        key = ("raster", id(world), self.config["resolution_m"], paper)
        grid = self._cached(key, world)
        if grid is None:
            grid = world_planning_grid(world, self.config["resolution_m"], paper=paper)
            self._remember(key, world, grid)
        return grid  # type: ignore[no-any-return]

    def prepare(self, problem: Problem) -> PreparedGrid:
        grid = self._grid_for(problem)
        key = ("prepared", id(grid), problem.margin_m, problem.regulation,
               self.config["reduce"], self.config["paper_inflation"], self.three_d)
        prep = self._cached(key, grid)
        if prep is None:
            comps: tuple[tuple[OccupancyGrid, float], ...] = ()
            margin = problem.margin_m
            if problem.regulation and problem.world is not None and problem.world.buildings:
                if problem.grid is None and self.config["paper_inflation"] < 0:
                    comps = regulation_components(problem.world, grid, problem.margin_m,
                                                  problem.regulation, grid.resolution)
                else:  # a given grid cannot tell buildings apart: the largest margin for all
                    margin = float(np.max(problem.world.building_margins(
                        problem.margin_m, problem.regulation)))
            prep = prepare_grid(grid, margin, reduce=self.config["reduce"],
                                paper_inflation=self.config["paper_inflation"],
                                three_d=self.three_d, components=comps)
            self._remember(key, grid, prep)
        return prep  # type: ignore[no-any-return]

    def _workspace(self, shape: tuple[int, int, int]) -> Any:
        from ._astar_core import Workspace, warm_up

        ws = self._workspaces.get(shape)
        if ws is None:
            warm_up()  # load the compiled kernels now, so time_ms is the search alone
            self._workspaces.clear()  # one grid size at a time: workspaces can be large
            ws = self._workspaces[shape] = Workspace(shape)
        return ws

    # ---------------------------------------------------------------- endpoints
    def _endpoint(self, prep: PreparedGrid, p: Point3, what: str) -> tuple[int, int]:
        g = prep.grid
        iy, ix = g.locate(p, what)
        if p[2] < -_GROUND_TOL_M:
            raise PlanningError(f"{what} z = {p[2]:g} m is below the ground (z >= 0 expected)")
        return iy, ix

    def _column_ok(self, prep: PreparedGrid, iy: int, ix: int, z: float, L: int) -> bool:
        """Whether the vertical leg from altitude z to level L above (iy, ix) is clear."""
        g = prep.grid
        if not prep.certified:
            return prep.blocked[L, iy, ix] == 0
        h = g.levels[L]
        if abs(z - h) <= _GROUND_TOL_M:
            return prep.blocked[L, iy, ix] == 0
        lo, hi = min(z, h), max(z, h)
        return prep.blocked[L, iy, ix] == 0 and not prep.column_mask(lo, hi)[iy, ix]

    def _explain_blocked(self, prep: PreparedGrid, p: Point3, cell: tuple[int, int], L: int,
                         what: str) -> PlanningError:
        g = prep.grid
        iy, ix = cell
        Lraw = L
        if g.data[Lraw, iy, ix]:
            dist = g.nearest_free_distance(Lraw, iy, ix)
            where = f"at {g.levels[Lraw]:g} m"
            if Lraw == 0 and g.meta.get("raster_vertical") == "band":
                where = f"at or below {g.levels[0]:g} m"
            return PlanningError(
                f"{what} ({p[0]:g}, {p[1]:g}, {p[2]:g}) is inside an obstacle {where}; the "
                f"nearest free cell is {dist:.1f} m away")
        restricted = g.with_data(prep.blocked.astype(bool))
        dist = restricted.nearest_free_distance(L, iy, ix)
        rule = (f"the {prep.margin_m:g} m margin" if prep.certified
                else f"the paper's {self.config['paper_inflation']}-cell inflation")
        more = f"; the nearest unrestricted cell is {dist:.1f} m away" if math.isfinite(dist) \
            else "; that level has no unrestricted cell"
        return PlanningError(
            f"{what} ({p[0]:g}, {p[1]:g}, {p[2]:g}) is within {rule} of a building at "
            f"{g.levels[L]:g} m{more}")

    # ---------------------------------------------------------------- search
    def _search(self, prep: PreparedGrid, L0: int, c0: tuple[int, int], L1: int,
                c1: tuple[int, int], three_d: bool) -> tuple[float, int, np.ndarray, float]:
        from ._astar_core import HEURISTICS

        ws = self._workspace(prep.shape)
        levels = np.asarray(prep.grid.levels, dtype=np.float64)
        cost, exp, path = ws.search(
            prep.blocked, prep.between, prep.grid.resolution, levels, (L0, *c0), (L1, *c1),
            HEURISTICS[self.config["heuristic"]], float(self.config["weight"]),
            bool(self.config["corner_cutting"]), three_d)
        return cost, exp, path, ws.last_search_ms

    def _route(self, prep: PreparedGrid, start: Point3, goal: Point3, path: np.ndarray
               ) -> list[Point3]:
        g = prep.grid
        L, iy, ix = path[:, 0], path[:, 1], path[:, 2]
        xs, ys = g.cell_center(iy, ix)
        zs = np.asarray(g.levels)[L]
        pts: list[Point3] = [start, (start[0], start[1], float(zs[0]))]
        pts += [(float(a), float(b), float(c)) for a, b, c in zip(xs, ys, zs, strict=True)]
        pts += [(goal[0], goal[1], float(zs[-1])), goal]
        return _simplify(pts)

    def _solved(self, problem: Problem, prep: PreparedGrid, pts: list[Point3], search_ms: float,
                expansions: int, info: dict[str, Any]) -> PlanResult:
        from .base import route_length

        info = dict(info, prep_ms=prep.prep_ms, grid_shape=list(prep.shape),
                    cell_m=prep.grid.resolution, protocol="margin" if prep.certified else "paper")
        return self.result(problem, SOLVED, waypoints=tuple(pts), length_m=route_length(pts),
                           time_ms=search_ms, expansions=expansions, info=info,
                           message=_padding_note(prep))


class AStar3D(_GridAStar):
    """26-connected A* across flight levels; ground start/goal climb to the lowest level."""

    name: ClassVar[str] = "astar3d"
    summary: ClassVar[str] = "grid A*, 26-connected across flight levels (the paper's 3D)"
    three_d: ClassVar[bool] = True

    def _entry_level(self, prep: PreparedGrid, z: float) -> int:
        lv = prep.grid.levels
        if z <= lv[0] + _GROUND_TOL_M:
            return 0
        return int(np.argmin([abs(h - z) for h in lv]))

    def plan(self, problem: Problem) -> PlanResult:
        prep = self.prepare(problem)
        c0 = self._endpoint(prep, problem.start, "start")
        c1 = self._endpoint(prep, problem.goal, "goal")
        L0 = self._entry_level(prep, problem.start[2])
        L1 = self._entry_level(prep, problem.goal[2])
        for what, p, c, L in (("start", problem.start, c0, L0), ("goal", problem.goal, c1, L1)):
            if not self._column_ok(prep, c[0], c[1], p[2], L):
                raise self._explain_blocked(prep, p, c, L, what)
        cost, exp, path, ms = self._search(prep, L0, c0, L1, c1, True)
        if not math.isfinite(cost):
            return self.result(problem, NO_PATH, time_ms=ms, expansions=exp,
                               message="the goal is not reachable on this grid")
        pts = self._route(prep, problem.start, problem.goal, path)
        return self._solved(problem, prep, pts, ms, exp, {"grid_cost_m": cost})


class AStar2D(_GridAStar):
    """8-connected A* on each flight level separately; the shortest route over levels wins
    (vertical take-off and landing included)."""

    name: ClassVar[str] = "astar2d"
    summary: ClassVar[str] = "grid A*, 8-connected on each flight level, best level (paper's 2D)"
    three_d: ClassVar[bool] = False

    def plan(self, problem: Problem) -> PlanResult:
        prep = self.prepare(problem)
        c0 = self._endpoint(prep, problem.start, "start")
        c1 = self._endpoint(prep, problem.goal, "goal")
        g = prep.grid
        best: tuple[float, int, np.ndarray] | None = None
        total_ms = 0.0
        total_exp = 0
        per_level: list[dict[str, Any]] = []
        usable = 0
        for L, h in enumerate(g.levels):
            if not (self._column_ok(prep, c0[0], c0[1], problem.start[2], L)
                    and self._column_ok(prep, c1[0], c1[1], problem.goal[2], L)):
                per_level.append({"altitude_m": h, "status": "endpoint restricted"})
                continue
            usable += 1
            cost, exp, path, ms = self._search(prep, L, c0, L, c1, False)
            total_ms += ms
            total_exp += exp
            if not math.isfinite(cost):
                per_level.append({"altitude_m": h, "status": NO_PATH, "expansions": exp})
                continue
            length = cost + abs(problem.start[2] - h) + abs(problem.goal[2] - h)
            per_level.append({"altitude_m": h, "status": SOLVED, "length_m": length,
                              "grid_cost_m": cost, "expansions": exp, "time_ms": ms})
            if best is None or length < best[0] - 1e-9:
                best = (length, L, path)
        if usable == 0:
            for what, p, c in (("start", problem.start, c0), ("goal", problem.goal, c1)):
                if not any(self._column_ok(prep, c[0], c[1], p[2], L) for L in range(g.n_levels)):
                    raise self._explain_blocked(prep, p, c, 0, what)
            raise PlanningError("no flight level has both start and goal unrestricted")
        if best is None:
            return self.result(problem, NO_PATH, time_ms=total_ms, expansions=total_exp,
                               message="the goal is not reachable on any flight level",
                               info={"levels": per_level})
        pts = self._route(prep, problem.start, problem.goal, best[2])
        return self._solved(problem, prep, pts, total_ms, total_exp,
                            {"level_m": g.levels[best[1]], "levels": per_level})
