"""Templates for a new planner: copy one into your own package and rename it.

Two complete, working examples of the planner contract (see README.md beside this file):

- :class:`DirectRoute`: a geometric planner on the World. It climbs vertically to a cruise
  altitude, flies straight to above the goal and lands; it asks the problem's clearance model
  whether that route keeps every building's margin and says ``no_path`` when it does not. A
  baseline any planner should beat, and the smallest complete planner.
- :class:`DijkstraGrid`: a grid planner on the grid-planner base. The base rasterises the
  world, restricts the lattice by the margins, finds the ways on and off it and builds the
  route; the subclass supplies only :meth:`~DijkstraGrid.search`, here a plain Python
  Dijkstra over 8-connected moves on one level (slow, but obviously right) from every start
  terminal to every goal terminal, each at its leg's cost.

Neither is registered by the toolkit. Register yours with an entry point in your package's
pyproject (group ``utm_toolkit.planners``) or, in a notebook or a test, with
``utm_toolkit.planners.registry.registry.register(DirectRoute)``.
"""

from __future__ import annotations

import heapq
import math
import time
from typing import ClassVar

import numpy as np

from ..errors import InputError
from .base import (
    NO_PATH,
    SOLVED,
    TIMEOUT,
    BasePlanner,
    Option,
    PlannerSpecs,
    PlanResult,
    Problem,
    Termination,
    route_length,
)
from .grid import GRID_OPTIONS, GridPlanner, GridQuery, SearchOutcome


class DirectRoute(BasePlanner):
    """Straight up, straight across, straight down; ``no_path`` if that breaks a margin."""

    name: ClassVar[str] = "direct"
    summary: ClassVar[str] = "vertical climb, straight cruise, vertical landing (a baseline)"
    # Every option is typed and documented; BasePlanner validates values at construction.
    options: ClassVar[tuple[Option, ...]] = (
        Option("cruise_altitude_m", float, 0.0,
               "cruise altitude (m); 0 = the lowest altitude the problem's airspace allows "
               "(its lowest flight level, or the band's minimum)", min=0.0),
    )
    # What the planner promises: the contract tests read these, not a list of names.
    specs: ClassVar[PlannerSpecs] = PlannerSpecs(
        deterministic=True, optimal="none", complete="none",
        airspaces=frozenset({"levels", "band"}), needs_world=True)

    def plan(self, problem: Problem, termination: Termination | None = None) -> PlanResult:
        t0 = time.perf_counter()
        world, model = problem.world, problem.clearance
        assert world is not None and model is not None  # specs.needs_world: plan() checks
        air = problem.space  # honour the problem's airspace: cruise on a level, or in the band
        allowed = air.levels_within(world.levels) if air.kind == "levels" else ()
        z = float(self.config["cruise_altitude_m"]) or (allowed[0] if allowed else air.min_m)
        if (air.kind == "levels" and z not in allowed) or \
                (air.kind == "band" and not air.min_m <= z <= air.max_m):
            raise InputError(f"cruise altitude {z:g} m is not allowed by airspace {air}")
        (sx, sy, sz), (gx, gy, gz) = problem.start, problem.goal
        route = np.array([(sx, sy, sz), (sx, sy, z), (gx, gy, z), (gx, gy, gz)])
        ms = (time.perf_counter() - t0) * 1e3
        if not model.keeps_margin(route):  # exact, per building, no-fly columns included
            return self.result(problem, NO_PATH, time_ms=ms,
                               message=f"the direct route at {z:g} m breaks a margin")
        pts = tuple(map(tuple, route))
        return self.result(problem, SOLVED, waypoints=pts, length_m=route_length(route),
                           time_ms=ms)


class DijkstraGrid(GridPlanner):
    """Dijkstra on one flight level at a time (8-connected), on the grid-planner base."""

    name: ClassVar[str] = "dijkstragrid"
    summary: ClassVar[str] = "Dijkstra on each flight level (a grid-planner template)"
    mode: ClassVar[str] = "2d"  # the base runs the search on each level, keeps the best
    options: ClassVar[tuple[Option, ...]] = GRID_OPTIONS
    specs: ClassVar[PlannerSpecs] = PlannerSpecs(
        deterministic=True, optimal="lattice", complete="resolution",
        airspaces=frozenset({"levels", "band"}))

    def search(self, query: GridQuery) -> SearchOutcome:
        lat = query.lattice
        t0 = time.perf_counter()
        L = query.starts[0].node[0]  # a 2D query: every terminal is on this level
        blocked = lat.blocked[L]
        ny, nx = blocked.shape
        res = lat.grid.resolution
        # Every terminal counts, at its leg's cost: the point may join the lattice at several
        # nodes (its own cell is restricted, or a leg to another node is shorter), and the
        # best route may use any of them. Each start node is a source at its leg's cost.
        dist: dict[tuple[int, int], float] = {}
        source: dict[tuple[int, int], int] = {}  # the start terminal a source node is for
        for i, t in enumerate(query.starts):
            cell = (t.node[1], t.node[2])
            if t.cost_m < dist.get(cell, math.inf):
                dist[cell], source[cell] = t.cost_m, i
        sink: dict[tuple[int, int], tuple[float, int]] = {}  # goal node: (leg cost, index)
        for j, t in enumerate(query.goals):
            cell = (t.node[1], t.node[2])
            if t.cost_m < sink.get(cell, (math.inf, -1))[0]:
                sink[cell] = (t.cost_m, j)
        parent: dict[tuple[int, int], tuple[int, int]] = {}
        heap = [(d, y, x) for (y, x), d in dist.items()]
        heapq.heapify(heap)
        done: set[tuple[int, int]] = set()
        # the best route so far: total cost (legs included), its goal node and terminal;
        # one no shorter than query.bound is of no use to the base
        best: tuple[float, tuple[int, int] | None, int] = (query.bound, None, -1)
        while heap:
            if time.perf_counter() > query.deadline:  # honour the time budget
                return SearchOutcome(TIMEOUT, expansions=len(done))
            d, y, x = heapq.heappop(heap)
            if d >= best[0]:
                break  # costs are >= 0: nothing left in the heap can beat the best route
            if (y, x) in done:
                continue
            done.add((y, x))
            if (y, x) in sink and d + sink[(y, x)][0] < best[0]:
                best = (d + sink[(y, x)][0], (y, x), sink[(y, x)][1])
            for dy in (-1, 0, 1):
                for dx in (-1, 0, 1):
                    y2, x2 = y + dy, x + dx
                    if (dy or dx) and 0 <= y2 < ny and 0 <= x2 < nx and not blocked[y2, x2]:
                        d2 = d + res * math.hypot(dx, dy)
                        if d2 < dist.get((y2, x2), math.inf):
                            dist[(y2, x2)] = d2
                            parent[(y2, x2)] = (y, x)
                            heapq.heappush(heap, (d2, y2, x2))
        ms = (time.perf_counter() - t0) * 1e3
        _, end, goal = best
        if end is None:
            return SearchOutcome(NO_PATH, expansions=len(done), search_ms=ms)
        cells = [end]
        while cells[-1] in parent:
            cells.append(parent[cells[-1]])
        # the chain ends at a source node that kept its leg's cost (a cheaper way there
        # would have given it a parent)
        cells.reverse()
        path = np.array([(L, cy, cx) for cy, cx in cells])
        return SearchOutcome(SOLVED, self.cell_centres(lat, path), source[cells[0]], goal,
                             len(done), ms)
