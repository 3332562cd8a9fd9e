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
from ..geometry.clearance import check_margin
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


def effective_margin(source: Any, margin_m: float, regulation: str | None) -> float:
    """The largest margin (m) any building gets (a regulation's per-building margins), from
    the source's clearance model."""
    from ..geometry.clearance import ClearanceModel
    from ..geometry.world import World

    if regulation is None:
        return check_margin(margin_m)
    if not isinstance(source, World):
        raise InputError(f"regulation {regulation!r} needs a world with buildings, not a grid")
    return ClearanceModel.for_world(source, margin_m, regulation).max_margin_m


def _column_test(world_or_grid: Any, margin_m: float, regulation: str | None,
                 airspace: Airspace | str | None, extra_m: float
                 ) -> tuple[Any, tuple[float, float, float, float], float]:
    """``(ok(xs, ys) -> bool array, (xmin, ymin, xmax, ymax), top_m)``: whether ground points
    can take off, i.e. their vertical column from the ground up to ``top_m`` (the lowest
    altitude the airspace cruises at) keeps the margin plus ``extra_m``.

    With a World the test is exact (the clearance model: per-building margins, no-fly
    columns), which is what the grid planners' certified connections accept. An occupancy
    grid alone can only be tested conservatively (its clearance mask).
    """
    from ..geometry.clearance import ClearanceModel
    from ..geometry.grid import OccupancyGrid
    from ..planners.base import DEFAULT_LEVELS

    air = Airspace.parse(airspace)
    if isinstance(world_or_grid, OccupancyGrid):
        if regulation is not None:
            raise InputError(f"regulation {regulation!r} needs a world with buildings, not a "
                             "grid")
        grid = world_or_grid
        lv = air.levels_within(grid.levels, "the grid")
        top = lv[0]
        mask = grid.clearance_mask(0.0, top, check_margin(margin_m) + extra_m)

        def ok_grid(xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
            out = np.zeros(len(xs), bool)
            for k, (x, y) in enumerate(zip(xs, ys, strict=True)):
                iy, ix = grid.cell_of(float(x), float(y))
                out[k] = grid.in_bounds(iy, ix) and not mask[iy, ix]
            return out

        return ok_grid, grid.extent, top
    world = world_or_grid
    model = ClearanceModel.for_world(world, margin_m, regulation)
    top = air.min_m if air.kind == "band" else \
        air.levels_within(world.levels or DEFAULT_LEVELS)[0]
    xmin, ymin, _, xmax, ymax, _ = world.bounds

    def ok_world(xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
        inside = (xs >= xmin) & (xs <= xmax) & (ys >= ymin) & (ys <= ymax)
        a = np.column_stack([xs, ys, np.zeros(len(xs))])
        b = np.column_stack([xs, ys, np.full(len(xs), max(top, 1e-6))])
        return inside & (model.excess_segments(a, b) >= extra_m)

    return ok_world, (xmin, ymin, xmax, ymax), top


def random_pairs(world_or_grid: Any, n: int, seed: int, margin_m: float = 0.0, *,
                 regulation: str | None = None, min_distance_m: float | None = None,
                 max_tries: int = 100_000, airspace: Airspace | str | None = None,
                 column_extra_m: float = 0.0) -> list[tuple[Point3, Point3]]:
    """``n`` random ground start/goal pairs whose take-off columns keep the margin.

    Points are drawn uniformly over the extent with ``numpy.random.default_rng(seed)`` (the
    same seed gives the same pairs); a pair is kept when both points' vertical columns, from
    the ground to the lowest cruise altitude of ``airspace``, keep the margin plus
    ``column_extra_m`` (exactly on a World, see :func:`_column_test`) and they are at least
    ``min_distance_m`` apart (default a quarter of the extent's diagonal).

    Raises
    ------
    InputError
        ``n < 1``, or fewer than ``n`` valid pairs found in ``max_tries`` draws.
    """
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or not 1 <= n <= MAX_PAIRS:
        raise InputError(f"number of pairs {shown(n)} must be an integer in 1..{MAX_PAIRS}")
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise InputError(f"seed {shown(seed)} must be an integer >= 0")
    ok, (xmin, ymin, xmax, ymax), _ = _column_test(world_or_grid, margin_m, regulation,
                                                   airspace, column_extra_m)
    if min_distance_m is None:
        min_distance_m = 0.25 * math.hypot(xmax - xmin, ymax - ymin)
    rng = np.random.default_rng(seed)
    pairs: list[tuple[Point3, Point3]] = []
    tries = 0
    batch = 64
    while len(pairs) < n:
        if tries >= max_tries:
            margin = effective_margin(world_or_grid, margin_m, regulation)
            raise InputError(
                f"found only {len(pairs)} of {n} valid start/goal pairs in {max_tries} draws "
                f"with a {margin:g} m margin on {getattr(world_or_grid, 'source', '') or 'it'}"
                "; use a smaller margin or fewer pairs")
        k = min(batch, max_tries - tries)
        tries += k
        # the same stream of draws whatever the batch: (x0, x1, y0, y1) per pair
        draws = rng.uniform(0.0, 1.0, (k, 4))
        x0 = xmin + draws[:, 0] * (xmax - xmin)
        x1 = xmin + draws[:, 1] * (xmax - xmin)
        y0 = ymin + draws[:, 2] * (ymax - ymin)
        y1 = ymin + draws[:, 3] * (ymax - ymin)
        far = np.hypot(x1 - x0, y1 - y0) >= min_distance_m
        good = far.copy()
        if far.any():
            good[far] = ok(x0[far], y0[far]) & ok(x1[far], y1[far])
        for j in np.flatnonzero(good):
            if len(pairs) < n:
                pairs.append(((round(float(x0[j]), 3), round(float(y0[j]), 3), 0.0),
                              (round(float(x1[j]), 3), round(float(y1[j]), 3), 0.0)))
    return pairs


def check_pairs(world_or_grid: Any, pairs: Sequence[tuple[Point3, Point3]], margin_m: float,
                regulation: str | None = None, what: str = "pair",
                airspace: Airspace | str | None = None) -> None:
    """Raise a PlanningError naming the first pair whose start or goal is outside the world
    or whose vertical column to the lowest cruise altitude breaks the margin."""
    ok, (xmin, ymin, xmax, ymax), top = _column_test(world_or_grid, margin_m, regulation,
                                                     airspace, 0.0)
    margin = effective_margin(world_or_grid, margin_m, regulation)
    for i, pair in enumerate(pairs):
        for label, p in zip(("start", "goal"), pair, strict=True):
            where = f"{what} {i + 1}: {label} ({p[0]:g}, {p[1]:g}, {p[2]:g})"
            if not (xmin <= p[0] <= xmax and ymin <= p[1] <= ymax):
                raise PlanningError(f"{where} is outside the world (x in [{xmin:g}, "
                                    f"{xmax:g}], y in [{ymin:g}, {ymax:g}] m)")
            if p[2] < top and not ok(np.array([p[0]]), np.array([p[1]]))[0]:
                raise PlanningError(f"{where} is inside the {margin:g} m margin of a "
                                    f"building (its column up to {top:g} m)")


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
