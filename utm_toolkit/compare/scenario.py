"""Scenarios (one start/goal query on one world or grid) and random valid ground pairs."""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import InputError, PlanningError
from ..io.inputs import parse_json, read_text, shown
from ..io.limits import MAX_PAIRS
from ..planners.base import Airspace, Point3, Problem, parse_point

if TYPE_CHECKING:  # pragma: no cover
    from ..geometry.grid import OccupancyGrid
    from ..geometry.world import World


@dataclass(frozen=True, eq=False)
class Scenario:
    """One planning query of a comparison.

    Parameters
    ----------
    name
        Label used in the tables (unique within a comparison).
    start, goal
        World points (m); z = 0 is on the ground.
    grid, world
        Where to plan (at least one).
    margin_m
        Minimum clearance (m) from buildings.
    regulation
        Regulation profile name (per-building margins; needs a world).
    time_budget_s
        Planning time budget per run (s), > 0.
    airspace
        Where routes may cruise (``"levels"`` or ``"band:MIN,MAX"``), the same for every
        planner of a comparison.
    """

    name: str
    start: Point3
    goal: Point3
    grid: OccupancyGrid | None = None
    world: World | None = None
    margin_m: float = 0.0
    regulation: str | None = None
    time_budget_s: float = 10.0
    airspace: Airspace | str = "levels"

    def __post_init__(self) -> None:
        object.__setattr__(self, "start", parse_point(self.start, f"scenario {self.name!r} start"))
        object.__setattr__(self, "goal", parse_point(self.goal, f"scenario {self.name!r} goal"))
        if self.grid is None and self.world is None:
            raise InputError(f"scenario {self.name!r} needs a grid or a world")
        # Validate margin, budget and airspace once, with the Problem's own rules and messages.
        object.__setattr__(self, "airspace", self.problem(0).airspace)

    def problem(self, seed: int) -> Problem:
        """The :class:`Problem` of this scenario for one run's seed."""
        return Problem(self.start, self.goal, grid=self.grid, world=self.world,
                       margin_m=self.margin_m, regulation=self.regulation,
                       time_budget_s=self.time_budget_s, seed=seed, airspace=self.airspace)


def _grid_of(source: Any) -> OccupancyGrid:
    """An occupancy grid for a World or OccupancyGrid (worlds rasterised at 1 m or coarser)."""
    from ..geometry.grid import OccupancyGrid

    if isinstance(source, OccupancyGrid):
        return source
    from ..planners.grid import planning_grid

    # the grid planners' own raster, so a drawn pair is one they accept too
    return planning_grid(source)


def effective_margin(source: Any, margin_m: float, regulation: str | None) -> float:
    """The largest margin (m) any building gets (a regulation's per-building margins), from
    the source's clearance model."""
    from ..geometry.clearance import ClearanceModel, check_margin
    from ..geometry.world import World

    if regulation is None:
        return check_margin(margin_m)
    if not isinstance(source, World):
        raise InputError(f"regulation {regulation!r} needs a world with buildings, not a grid")
    return ClearanceModel.for_world(source, margin_m, regulation).max_margin_m


def ground_point_ok(grid: OccupancyGrid, x: float, y: float, margin_m: float,
                    mask: np.ndarray | None = None, world: Any = None) -> bool:
    """Whether a ground point can take off: its vertical column up to the lowest flight level
    keeps the margin (the grid's conservative clearance test; with a World also its exact
    FCL clearance, since a raster at the flight levels may not see low buildings) and it
    lies in the grid."""
    iy, ix = grid.cell_of(x, y)
    if not grid.in_bounds(iy, ix):
        return False
    if mask is None:
        mask = grid.clearance_mask(0.0, grid.levels[0], margin_m)
    if mask[iy, ix]:
        return False
    if world is not None and hasattr(world, "segment_clearance"):
        return float(world.segment_clearance((x, y, 0.0), (x, y, grid.levels[0]))) >= margin_m
    return True


def random_pairs(world_or_grid: Any, n: int, seed: int, margin_m: float = 0.0, *,
                 regulation: str | None = None, min_distance_m: float | None = None,
                 max_tries: int = 100_000) -> list[tuple[Point3, Point3]]:
    """``n`` random ground start/goal pairs whose take-off columns keep the margin.

    Points are drawn uniformly over the grid's extent with ``numpy.random.default_rng(seed)``
    (the same seed gives the same pairs); a pair is kept when both points pass
    :func:`ground_point_ok` and they are at least ``min_distance_m`` apart (default a quarter
    of the extent's diagonal).

    Raises
    ------
    InputError
        ``n < 1``, or fewer than ``n`` valid pairs found in ``max_tries`` draws.
    """
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or not 1 <= n <= MAX_PAIRS:
        raise InputError(f"number of pairs {shown(n)} must be an integer in 1..{MAX_PAIRS}")
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise InputError(f"seed {shown(seed)} must be an integer >= 0")
    margin = effective_margin(world_or_grid, margin_m, regulation)
    grid = _grid_of(world_or_grid)
    world = None if world_or_grid is grid else world_or_grid
    xmin, ymin, xmax, ymax = grid.extent
    if min_distance_m is None:
        min_distance_m = 0.25 * math.hypot(xmax - xmin, ymax - ymin)
    mask = grid.clearance_mask(0.0, grid.levels[0], margin)
    rng = np.random.default_rng(seed)
    pairs: list[tuple[Point3, Point3]] = []
    tries = 0
    while len(pairs) < n:
        if tries >= max_tries:
            raise InputError(
                f"found only {len(pairs)} of {n} valid start/goal pairs in {max_tries} draws "
                f"with a {margin:g} m margin on {grid.source or 'the grid'}; use a smaller "
                "margin or fewer pairs"
            )
        tries += 1
        x0, x1 = rng.uniform(xmin, xmax, 2)
        y0, y1 = rng.uniform(ymin, ymax, 2)
        if math.hypot(x1 - x0, y1 - y0) < min_distance_m:
            continue
        if ground_point_ok(grid, x0, y0, margin, mask, world) and \
                ground_point_ok(grid, x1, y1, margin, mask, world):
            pairs.append(((round(float(x0), 3), round(float(y0), 3), 0.0),
                          (round(float(x1), 3), round(float(y1), 3), 0.0)))
    return pairs


def check_pairs(world_or_grid: Any, pairs: Sequence[tuple[Point3, Point3]], margin_m: float,
                regulation: str | None = None, what: str = "pair") -> None:
    """Raise a PlanningError naming the first pair whose start or goal is inside the margin
    (or outside the grid)."""
    margin = effective_margin(world_or_grid, margin_m, regulation)
    grid = _grid_of(world_or_grid)
    masks: dict[tuple[float, float], np.ndarray] = {}
    for i, pair in enumerate(pairs):
        for label, p in zip(("start", "goal"), pair, strict=True):
            iy, ix = grid.cell_of(p[0], p[1])
            if not grid.in_bounds(iy, ix):
                xmin, ymin, xmax, ymax = grid.extent
                raise PlanningError(
                    f"{what} {i + 1}: {label} ({p[0]:g}, {p[1]:g}, {p[2]:g}) is outside the grid "
                    f"(x in [{xmin:g}, {xmax:g}), y in [{ymin:g}, {ymax:g}) m)")
            # The vertical leg between the point and the lowest flight level.
            span = (min(p[2], grid.levels[0]), max(p[2], grid.levels[0]))
            if span not in masks:
                masks[span] = grid.clearance_mask(span[0], span[1], margin)
            w_ok = True
            if world_or_grid is not grid and hasattr(world_or_grid, "segment_clearance"):
                w_ok = float(world_or_grid.segment_clearance(
                    (p[0], p[1], span[0]), (p[0], p[1], span[1]))) >= margin
            if masks[span][iy, ix] or not w_ok:
                raise PlanningError(
                    f"{what} {i + 1}: {label} ({p[0]:g}, {p[1]:g}, {p[2]:g}) is inside the "
                    f"{margin:g} m margin of a building")


def load_pairs_file(path: str | os.PathLike[str]) -> list[tuple[Point3, Point3]]:
    """Start/goal pairs from a file: JSON ``[[[x,y,z],[x,y,z]], ...]`` (or a list of
    ``{"start": [...], "goal": [...]}``), or text/CSV lines ``sx,sy,sz,gx,gy,gz``.

    Raises
    ------
    InputError
        Naming the file and the line or entry that is malformed.
    """
    p = Path(path)
    if not p.exists() and not p.is_symlink():
        raise InputError(f"--pairs-file {p}: cannot read (no such file)")
    text = read_text(p, "pairs file")
    pairs: list[tuple[Point3, Point3]] = []
    stripped = text.lstrip()
    if stripped.startswith("[") or stripped.startswith("{"):
        doc = parse_json(text, f"--pairs-file {p}")
        if not isinstance(doc, list):
            raise InputError(f"--pairs-file {p}: expected a JSON list of pairs")
        if len(doc) > MAX_PAIRS:
            raise InputError(f"--pairs-file {p}: {len(doc)} pairs, more than the {MAX_PAIRS} "
                             "a comparison may have")
        for i, e in enumerate(doc):
            where = f"{p} entry {i + 1}"
            if isinstance(e, dict):
                if "start" not in e or "goal" not in e:
                    raise InputError(f"{where}: expected keys 'start' and 'goal'")
                s, g = e["start"], e["goal"]
            elif isinstance(e, list) and len(e) == 2:
                s, g = e
            else:
                raise InputError(f"{where}: expected [[sx,sy,sz],[gx,gy,gz]]")
            pairs.append((parse_point(s, f"{where} start"), parse_point(g, f"{where} goal")))
    else:
        for ln, line in enumerate(text.splitlines(), 1):
            line = line.split("#", 1)[0].strip()
            if not line or line.lower().startswith("sx"):
                continue
            if len(pairs) >= MAX_PAIRS:
                raise InputError(f"--pairs-file {p}: more than the {MAX_PAIRS} pairs a "
                                 "comparison may have")
            parts = [v for v in line.replace(";", ",").replace(" ", ",").split(",") if v]
            if len(parts) != 6:
                raise InputError(f"{p} line {ln}: expected 6 numbers sx,sy,sz,gx,gy,gz, "
                                 f"got {len(parts)}")
            where = f"{p} line {ln}"
            pairs.append((parse_point(",".join(parts[:3]), f"{where} start"),
                          parse_point(",".join(parts[3:]), f"{where} goal")))
    if not pairs:
        raise InputError(f"--pairs-file {p}: contains no start/goal pairs")
    return pairs


def scenarios_from_pairs(pairs: Sequence[tuple[Point3, Point3]], *, grid: Any = None,
                         world: Any = None, margin_m: float = 0.0,
                         regulation: str | None = None, time_budget_s: float = 10.0,
                         prefix: str = "pair", airspace: Airspace | str = "levels"
                         ) -> list[Scenario]:
    """One :class:`Scenario` per pair, named ``pair001``, ``pair002``, ..."""
    return [Scenario(f"{prefix}{i + 1:03d}", s, g, grid=grid, world=world, margin_m=margin_m,
                     regulation=regulation, time_budget_s=time_budget_s, airspace=airspace)
            for i, (s, g) in enumerate(pairs)]
