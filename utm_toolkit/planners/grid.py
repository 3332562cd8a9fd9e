"""The grid-planner base: rasterising, preparing, endpoints, routes; a planner adds a kernel.

A grid planner (the paper's A*, the Theta* plugin, a third party's) subclasses
:class:`GridPlanner` and implements :meth:`GridPlanner.search` on a :class:`GridQuery`. The base
does everything else, the same way for all of them:

- **raster**: the problem's grid, or its World rasterised by :func:`planning_grid` (cached
  on the world) so every building reaching a level's band is in that level;
- **preparation** (:meth:`GridPlanner.prepare` -> :class:`Lattice`, cached on the grid):
  node restrictions per level and level-change restrictions per column, from

  * the margin (default): one raster per group of obstacles sharing a margin (the problem's
    :class:`~utm_toolkit.geometry.clearance.ClearanceModel`: per-building regulation margins,
    no-fly elements as columns to the ceiling), each restricted with
    :meth:`OccupancyGrid.clearance_mask`, which is conservative in 3D and includes a segment
    slack of ``resolution / sqrt(2)``; so every segment between unrestricted cell centres,
    and the hop from a point inside a cell to its centre, keeps every obstacle's margin;
  * or the paper's protocol (``paper_inflation = K >= 0``): a square of K cells on each level
    and ``K // 10`` levels upward, applied before the ``reduce`` block reduction; no
    clearance guarantee, kept to reproduce the paper's tables;

- **endpoints**: the ways on and off the lattice are the query's :class:`Terminal` s. The
  cell holding the point serves when the grid allows its vertical leg to a level over the
  leg's whole height (:meth:`Lattice.column_ok`). The grid's restriction is conservative (it
  includes a cell slack and treats every occupied cell as a full column band), so where it
  refuses and the problem has a World, the point is joined exactly instead: its vertical
  column is checked against the clearance model, then straight legs at the level's altitude
  to the nearest unrestricted nodes (up to :data:`NEARBY_NODES` per level, within a few
  margins) are certified by exact segment clearance. Only where no certified connection
  exists is the point refused, and the message says which part failed;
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
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from ..errors import PlanningError
from ..geometry.clearance import TOL_M
from ..geometry.grid import OccupancyGrid, check_allocation
from .base import (
    DEFAULT_LEVELS,
    NO_PATH,
    SOLVED,
    TIMEOUT,
    Airspace,
    BasePlanner,
    Option,
    PlanResult,
    Point3,
    Problem,
    Status,
    route_length,
)

if TYPE_CHECKING:  # pragma: no cover
    from ..geometry.clearance import ClearanceModel
    from ..geometry.world import World

#: Below the ground by more than this (m) is an error.
GROUND_TOL_M = 1e-6
#: Levels of the vertical lattice in band airspace, at most (automatic spacing).
BAND_LEVELS = 25
#: Nearby unrestricted nodes joined per level, by certified legs, when the point's own cell
#: cannot take it.
NEARBY_NODES = 8

#: Above this many cells per level, terminals check a point's column exactly against the
#: World instead of computing the grid's column mask (a distance transform of every level).
COLUMN_MASK_MAX_CELLS = 1_000_000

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


# ============================================================================ rasters
#: Cell size (m) of a World's planning raster unless the user asks for another.
DEFAULT_RESOLUTION_M = 1.0


def auto_resolution(world: World | None = None) -> float:
    """The cell size (m) used when none is asked for: :data:`DEFAULT_RESOLUTION_M`, for every
    world (no silent coarsening: a world too large for it is refused by
    :func:`check_planning_fits` with the resolution that would fit)."""
    return DEFAULT_RESOLUTION_M


def memory_limit_bytes() -> float:
    """What one planning grid and its lattice may take (bytes): the toolkit's memory budget
    (:func:`utm_toolkit.io.limits.memory_budget`: ``UTM_MEMORY_LIMIT``, 8 GB, at most 80 % of
    the physical memory and of what ``ulimit -v`` leaves)."""
    from ..io.limits import memory_budget

    return memory_budget()


def planning_bytes(world: World, resolution_m: float, n_levels: int, *, three_d: bool = True,
                   groups: int = 1) -> float:
    """Estimated peak memory (bytes) of rasterising ``world`` at ``resolution_m`` on
    ``n_levels`` levels and preparing its lattice (the search's own memory included).

    Per level and cell: the occupancy (1 byte) and its obstacle altitudes (2 float32) per
    group of obstacles sharing a margin, the node and level-change restrictions (2 bytes),
    the search's bit planes (about 2 bytes with the 3D event planes); per cell of one level
    the transient arrays of the distance transform (3 float64)."""
    from ..io.inputs import check_number
    from ..io.limits import MAX_RESOLUTION_M, MIN_RESOLUTION_M

    # a cell size too small for the division to stay finite is refused, not overflowed
    check_number(resolution_m, "resolution", MIN_RESOLUTION_M, MAX_RESOLUTION_M, unit="m")
    xmin, ymin, _, xmax, ymax, _ = world.bounds
    nx = max(1, int(math.ceil((xmax - xmin) / resolution_m - 1e-9)))
    ny = max(1, int(math.ceil((ymax - ymin) / resolution_m - 1e-9)))
    n = float(nx) * float(ny)
    per_node = 9.0 * max(1, groups) + 2.0 + (2.0 if three_d else 0.5)
    return n * (n_levels * per_node + 24.0)


def check_planning_fits(world: World, resolution_m: float, n_levels: int, *,
                        three_d: bool = True, groups: int = 1, what: str = "") -> None:
    """Refuse, in one line with the estimate and the finest resolution that fits, a planning
    grid of ``world`` too large for :func:`memory_limit_bytes`."""
    from ..errors import ResourceError

    limit = memory_limit_bytes()
    need = planning_bytes(world, resolution_m, n_levels, three_d=three_d, groups=groups)
    if need <= limit:
        return
    fit = resolution_m * math.sqrt(need / limit)
    fit = math.ceil(fit * 10.0) / 10.0
    while planning_bytes(world, fit, n_levels, three_d=three_d, groups=groups) > limit:
        fit = round(fit + 0.1, 1)
    name = what or world.source or "the world"
    raise ResourceError(
        f"{name}: planning at {resolution_m:g} m cells on {n_levels} levels needs about "
        f"{need / 1e9:.1f} GB, more than the {limit / 1e9:.1f} GB allowed "
        f"(UTM_MEMORY_LIMIT); --resolution {fit:g} would fit (about "
        f"{planning_bytes(world, fit, n_levels, three_d=three_d, groups=groups) / 1e9:.1f} GB)")


def band_levels(air: Airspace, step_m: float, cell_m: float) -> tuple[float, ...]:
    """The vertical lattice of a band airspace: from its minimum to its maximum, both
    included, evenly spaced at ``step_m`` or less (``step_m <= 0``: the band's height /
    (BAND_LEVELS - 1), at least ``cell_m``)."""
    height = air.max_m - air.min_m
    step = step_m if step_m > 0 else max(cell_m, height / (BAND_LEVELS - 1))
    n = max(2, int(math.ceil(height / step - 1e-9)) + 1)
    return tuple(float(v) for v in np.linspace(air.min_m, air.max_m, n))


def planning_grid(world: World, resolution_m: float = 0.0, *, paper: bool = False,
                  levels: tuple[float, ...] | None = None) -> OccupancyGrid:
    """The occupancy grid grid planners search on a World (``resolution_m <= 0``: automatic)
    at ``levels`` (default the world's flight levels), cached on the world.

    With a margin the grid must hold, at each level, every building that reaches the band
    between neighbouring levels (and at level 0 everything below it), since that is what
    :meth:`OccupancyGrid.clearance_mask` assumes (``vertical="band"``); the paper's protocol
    uses the 2D-map plugin's cross-sections instead.
    """
    from ..geometry.derived import derived
    from ..geometry.raster import rasterize

    res = float(resolution_m) if resolution_m > 0 else DEFAULT_RESOLUTION_M
    lv = tuple(levels) if levels else (tuple(world.levels) or DEFAULT_LEVELS)
    vertical = "section" if paper else "band"
    return derived(world, "planning-grid", (res, lv, vertical),
                   lambda: rasterize(world, lv, res, vertical=vertical))


# ============================================================================ lattice
@dataclass(frozen=True, eq=False)
class Lattice:
    """A grid ready for search: node and level-change restrictions as uint8 arrays.

    ``blocked[L, iy, ix] = 1`` forbids the node; ``between[L, iy, ix] = 1`` forbids the
    vertical segment between levels L and L+1 above that cell's centre (margin protocol;
    under the paper's protocol it is ``blocked[L] | blocked[L+1]``). ``padded_blocked`` and
    ``padded_between`` are the flat copies kernels search, padded by one blocked cell on
    every side (``padded_between[L]`` for L in 0..n_levels-1, the top level all blocked).
    """

    grid: OccupancyGrid  # the (reduced) occupancy the restrictions were derived from
    blocked: np.ndarray
    between: np.ndarray
    certified: bool  # derived from a margin (not the paper's protocol)
    margin_m: float  # the largest margin of any component
    paper_inflation: int  # -1 under the margin protocol
    prep_ms: float
    #: (occupancy, margin) pairs whose restrictions are OR-ed: one per group of obstacles
    #: sharing a margin, or just (grid, margin_m)
    components: tuple[tuple[OccupancyGrid, float], ...]
    _columns: dict[tuple[float, float], np.ndarray] = field(default_factory=dict)
    _padded: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def shape(self) -> tuple[int, int, int]:
        return self.grid.shape

    @property
    def levels(self) -> tuple[float, ...]:
        return self.grid.levels

    @property
    def protocol(self) -> str:
        return "margin" if self.certified else "paper"

    def column_mask(self, lo_m: float, hi_m: float) -> np.ndarray:
        """Cells whose vertical leg between ``lo_m`` and ``hi_m`` would break the margin."""
        key = (round(lo_m, 6), round(hi_m, 6))
        m = self._columns.get(key)
        if m is None:
            m = self._columns[key] = _restricted(self.components, lo_m, hi_m)
        return m

    def column_ok(self, iy: int, ix: int, z: float, L: int) -> bool:
        """Whether the vertical leg from altitude ``z`` to level ``L`` above (iy, ix) is
        allowed: the node is free and (margin) the leg keeps the margin over its height, or
        (paper) every level the leg passes is free in that cell."""
        if self.blocked[L, iy, ix]:
            return False
        h = self.levels[L]
        lo, hi = min(z, h), max(z, h)
        if hi - lo <= GROUND_TOL_M:
            return True
        if not self.certified:
            return not any(self.blocked[k, iy, ix] for k, hk in enumerate(self.levels)
                           if lo - 1e-9 <= hk <= hi + 1e-9)
        return not bool(self.column_mask(lo, hi)[iy, ix])

    @property
    def padded_blocked(self) -> np.ndarray:
        p = self._padded.get("blocked")
        if p is None:
            p = self._padded["blocked"] = pad_flat(self.blocked)
        return p

    @property
    def padded_between(self) -> np.ndarray:
        p = self._padded.get("between")
        if p is None:
            nl, ny, nx = self.shape
            full = np.ones((nl, ny, nx), np.uint8)  # no level change where none is known
            k = min(nl - 1, self.between.shape[0])
            full[:k] = self.between[:k]
            p = self._padded["between"] = pad_flat(full)
        return p


def pad_flat(a: np.ndarray, value: int = 1) -> np.ndarray:
    """``a`` ([L, iy, ix]) with one cell of ``value`` around it on every side, flattened
    (uint8): kernels then need no bounds checks per move."""
    return np.pad(np.asarray(a, dtype=np.uint8), 1, constant_values=value).reshape(-1)


def _restricted(components: tuple[tuple[OccupancyGrid, float], ...], lo_m: float,
                hi_m: float) -> np.ndarray:
    out = components[0][0].clearance_mask(lo_m, hi_m, components[0][1]).copy()
    for g, m in components[1:]:
        out |= g.clearance_mask(lo_m, hi_m, m)
    return out


def _node_restrictions(g: OccupancyGrid, comps: tuple[tuple[OccupancyGrid, float], ...]
                       ) -> np.ndarray:
    """``blocked[L]`` of every level; with one component (one margin) shared by the lattices
    of that grid and margin (astar2d's and astar3d's), never written to."""
    def build() -> np.ndarray:
        out = np.stack([_restricted(comps, h, h) for h in g.levels]).astype(np.uint8)
        out.flags.writeable = False
        return out

    if len(comps) == 1 and comps[0][0] is g:
        from ..geometry.derived import derived

        return derived(g, "lattice-node-restrictions", float(comps[0][1]), build)
    return build()


def prepare_lattice(grid: OccupancyGrid, margin_m: float, *, reduce: int = 1,
                    paper_inflation: int = -1, three_d: bool = True,
                    components: tuple[tuple[OccupancyGrid, float], ...] = ()) -> Lattice:
    """Restrictions for searching ``grid`` with a margin (or the paper's inflation).

    ``components`` (occupancy, margin) pairs on the frame of ``grid`` give groups of obstacles
    their own margins: a cell is restricted when any component restricts it. ``three_d``
    computes the level-change restrictions (not needed by 2D searches).
    """
    t0 = time.perf_counter()
    nl, ny, nx = grid.shape
    # node and level-change restrictions, their padded copies, one level's transients (the
    # plain A*'s workspace checks its own; the jump-point search's bit planes are 1/8 byte)
    check_allocation(nl * ny * nx * 4.5 + ny * nx * 24.0,
                     f"a grid planner on a {nl}x{ny}x{nx} grid")
    if paper_inflation >= 0:
        g = grid.inflate_paper(paper_inflation).reduce(reduce)
        blocked = g.data.astype(np.uint8)
        between = (blocked[:-1] | blocked[1:]) if three_d and nl > 1 else \
            np.zeros((0, g.shape[1], g.shape[2]), np.uint8)
        comps: tuple[tuple[OccupancyGrid, float], ...] = ((g, 0.0),)
        certified = False
        margin = 0.0
    else:
        g = grid.reduce(reduce)
        comps = tuple((c.reduce(reduce), float(m)) for c, m in components) or \
            ((g, float(margin_m)),)
        margin = max(m for _, m in comps)
        blocked = _node_restrictions(g, comps)
        if three_d and g.n_levels > 1:
            lv = g.levels
            # a level-change restriction is its level's own when the obstacles are at the
            # same vertical gaps from the segment as from its foot (no distance transform)
            between = np.stack([
                blocked[L] if all(c.same_clearance((lv[L], lv[L]), (lv[L], lv[L + 1]), m)
                                  for c, m in comps)
                else _restricted(comps, lv[L], lv[L + 1]).astype(np.uint8)
                for L in range(g.n_levels - 1)]).astype(np.uint8)
        else:
            between = np.zeros((0, g.shape[1], g.shape[2]), np.uint8)
        certified = True
    ms = (time.perf_counter() - t0) * 1e3
    return Lattice(g, np.ascontiguousarray(blocked), np.ascontiguousarray(between),
                   certified, float(margin), int(paper_inflation), ms, comps)


def _lattice_arrays(lat: Lattice) -> dict[str, np.ndarray]:
    """What the disk cache keeps of a lattice: restrictions and the occupancy (bit-packed)."""
    return {"blocked": lat.blocked, "between": lat.between,
            "occupancy": np.packbits(lat.grid.data.reshape(-1))}


def _lattice_meta(lat: Lattice) -> dict[str, Any]:
    g = lat.grid
    return {"shape": list(g.shape), "resolution": g.resolution, "origin": list(g.origin),
            "levels": list(g.levels), "source": g.source, "vertical": g.vertical,
            "reduce_factor": g.reduce_factor, "reduce_padding": list(g.reduce_padding),
            "certified": lat.certified, "margin_m": lat.margin_m,
            "paper_inflation": lat.paper_inflation,
            "component_margins": [m for _, m in lat.components]}


def _lattice_from_arrays(arrays: dict[str, np.ndarray], meta: dict[str, Any],
                         ms: float) -> Lattice:
    """A lattice reloaded from the disk cache. Its occupancy has no per-cell obstacle
    altitudes (so its column masks are the conservative band ones; terminals then rely on
    the exact checks against the World, as they do wherever the grid refuses)."""
    shape = tuple(int(v) for v in meta["shape"])
    n = shape[0] * shape[1] * shape[2]
    occ = np.unpackbits(arrays["occupancy"], count=n).reshape(shape).astype(bool)
    grid = OccupancyGrid(occ, float(meta["resolution"]), tuple(meta["origin"]),
                         tuple(float(v) for v in meta["levels"]), source=str(meta["source"]),
                         vertical=str(meta["vertical"]), reduce_factor=int(meta["reduce_factor"]),
                         reduce_padding=tuple(meta["reduce_padding"]))
    blocked, between = arrays["blocked"], arrays["between"]
    if blocked.shape != shape or blocked.dtype != np.uint8 or between.dtype != np.uint8:
        raise ValueError("restriction arrays do not match the grid")
    margins = meta["component_margins"]
    return Lattice(grid, blocked, between, bool(meta["certified"]), float(meta["margin_m"]),
                   int(meta["paper_inflation"]), ms, tuple((grid, float(m)) for m in margins))


# ============================================================================ queries
@dataclass(frozen=True)
class Terminal:
    """A way onto (start) or off (goal) the lattice: the node ``(L, iy, ix)``, the leg's
    length (m) and its points from the problem's point to the attach point at the node's
    level (for a start; a goal's leg is read in reverse)."""

    node: tuple[int, int, int]
    cost_m: float
    leg: tuple[Point3, ...]

    @property
    def attach(self) -> Point3:
        """Where the leg meets the lattice (the point's x, y at the node's altitude)."""
        return self.leg[-1]


@dataclass(frozen=True)
class GridQuery:
    """One search: the lattice, the ways on and off it, the budget."""

    lattice: Lattice
    problem: Problem
    starts: tuple[Terminal, ...]
    goals: tuple[Terminal, ...]
    three_d: bool
    deadline: float  # time.perf_counter() value at which the budget runs out
    #: a route no shorter than this (m, legs included) is of no use (2D: the best level's so
    #: far); a kernel may stop early and return no route once it knows it cannot beat it
    bound: float = math.inf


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
    out: list[Point3] = []
    for p in points:
        if out and np.allclose(out[-1], p, atol=1e-9):
            continue
        if len(out) >= 2:
            a = np.subtract(out[-1], out[-2])
            b = np.subtract(p, out[-1])
            cr = np.cross(a, b)
            scale = max(1.0, float(np.linalg.norm(a) * np.linalg.norm(b)))
            if np.linalg.norm(cr) <= 1e-9 * scale and float(np.dot(a, b)) > 0:
                out[-1] = p
                continue
        out.append(p)
    return out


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

    # ------------------------------------------------------------------ preparation
    @property
    def three_d(self) -> bool:
        return str(self.config.get("mode", self.mode)) == "3d"

    def grid_for(self, problem: Problem) -> OccupancyGrid:
        """The grid to plan on, in the problem's airspace: the problem's grid (in a band:
        its levels inside the band), or its World's planning raster at the flight levels
        (``levels``) or on a vertical lattice spanning the band (``band``)."""
        air = problem.space
        paper = self.config["paper_inflation"] >= 0
        if problem.grid is not None:
            grid = problem.grid
            if air.kind == "levels":
                return grid
            keep = air.levels_within(grid.levels, "the grid")
            if keep == tuple(grid.levels):
                return grid
            from ..geometry.derived import derived

            idx = [grid.levels.index(h) for h in keep]
            return derived(grid, "band-levels", keep, lambda: grid.select_levels(idx))
        world = problem.world
        assert world is not None
        levels = self._world_levels(problem)
        model = problem.clearance
        groups = 1 if (paper or model is None or model.uniform) else 1 + len(model.groups)
        check_planning_fits(world, self.resolution_m, len(levels), three_d=self.three_d,
                            groups=groups)
        return planning_grid(world, self.resolution_m, paper=paper, levels=levels)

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
        return tuple(band_levels(air, self.config["band_step_m"], self.resolution_m))

    @property
    def resolution_m(self) -> float:
        """The cell size (m) this planner rasterises a World at (the option, default 1 m)."""
        return float(self.config["resolution_m"]) or DEFAULT_RESOLUTION_M

    def prepare(self, problem: Problem) -> Lattice:
        """The problem's lattice, built once per grid and settings (cached on the grid; a
        large World's also on disk, see :mod:`.lattice_cache`)."""
        fields = self._cache_fields(problem)
        if fields is not None:
            from .lattice_cache import key_text

            assert problem.world is not None
            return self.derived(problem.world, ("disk", key_text(fields)),
                                lambda: self._disk_lattice(problem, fields))
        return self._prepare_grid(problem)

    # ------------------------------------------------------------------ disk cache
    def cache_arrays(self, lat: Lattice) -> dict[str, np.ndarray]:
        """Arrays a subclass derives from a lattice and wants kept in the disk cache beside
        it (default none); :meth:`restore_arrays` gets them back on reload."""
        return {}

    def restore_arrays(self, lat: Lattice, arrays: dict[str, np.ndarray]) -> None:
        """Put the arrays of :meth:`cache_arrays` back on a reloaded lattice."""

    def _cache_fields(self, problem: Problem) -> dict[str, Any] | None:
        """The disk-cache key of the problem's lattice, or None when it is not cached (a
        given grid, per-building margins, a small lattice, the cache off)."""
        from . import lattice_cache as lc

        world = problem.world
        model = problem.clearance
        if problem.grid is not None or world is None or lc.cache_dir(
                str(self.config["cache_dir"])) is None:
            return None
        paper = self.config["paper_inflation"] >= 0
        if not paper and model is not None and not model.uniform:
            return None
        regulation = None if model is None else model.regulation
        if regulation is not None and " at 0x" in repr(regulation):
            return None  # no stable description of it
        levels = self._world_levels(problem)
        res = self.resolution_m
        xmin, ymin, _, xmax, ymax, _ = world.bounds
        nodes = len(levels) * math.ceil((xmax - xmin) / res) * math.ceil((ymax - ymin) / res)
        if nodes < lc.MIN_NODES:
            return None
        margin = problem.margin_m if model is None else model.max_margin_m
        return {"kind": "grid-lattice", "planner": type(self).__name__,
                "world": lc.world_digest(world), "resolution_m": res, "levels": list(levels),
                "vertical": "section" if paper else "band", "margin_m": margin,
                "problem_margin_m": problem.margin_m,
                "regulation": None if regulation is None else repr(regulation),
                "reduce": int(self.config["reduce"]),
                "paper_inflation": int(self.config["paper_inflation"]),
                "three_d": self.three_d}

    def _disk_lattice(self, problem: Problem, fields: dict[str, Any]) -> Lattice:
        from . import lattice_cache as lc

        directory = lc.cache_dir(str(self.config["cache_dir"]))
        assert directory is not None
        path = lc.path_for(directory, fields)
        t0 = time.perf_counter()
        got = lc.load(path, fields)
        if got is not None:
            arrays, meta = got
            try:
                lat = _lattice_from_arrays(arrays, meta, (time.perf_counter() - t0) * 1e3)
                self.restore_arrays(lat, arrays)
                return lat
            except (KeyError, ValueError, TypeError) as e:
                import warnings

                warnings.warn(f"lattice cache {path.name}: unusable ({e}); rebuilding it",
                              lc.CacheWarning, stacklevel=2)
        lat = self._prepare_grid(problem)
        arrays = _lattice_arrays(lat)
        arrays.update(self.cache_arrays(lat))
        lc.save(path, fields, arrays, _lattice_meta(lat))
        return lat

    def _prepare_grid(self, problem: Problem) -> Lattice:
        grid = self.grid_for(problem)
        cfg = self.config
        paper = cfg["paper_inflation"] >= 0
        model = problem.clearance
        per_group = (not paper and problem.grid is None and model is not None
                     and not model.uniform)
        margin = problem.margin_m if model is None else model.max_margin_m
        key = (margin, problem.margin_m, None if model is None else model.regulation,
               per_group, cfg["reduce"], cfg["paper_inflation"], self.three_d,
               tuple(grid.levels))

        def build() -> Lattice:
            comps: tuple[tuple[OccupancyGrid, float], ...] = ()
            if per_group:
                assert model is not None
                res, lv = grid.resolution, tuple(grid.levels)
                comps = tuple((planning_grid(w, res, levels=lv), m) for w, m, _ in model.groups)
            # a given grid cannot tell buildings apart: the largest margin for all
            return prepare_lattice(grid, margin, reduce=cfg["reduce"],
                                   paper_inflation=cfg["paper_inflation"],
                                   three_d=self.three_d, components=comps)

        return self.derived(grid, key, build)

    # ------------------------------------------------------------------ endpoints
    def terminals(self, lat: Lattice, problem: Problem, p: Point3, levels: list[int]
                  ) -> tuple[tuple[Terminal, ...], dict[int, str]]:
        """The ways between point ``p`` and the lattice at ``levels`` (see the module
        docstring), and for each level without one, why."""
        model = problem.clearance if lat.certified else None
        iy, ix = lat.grid.cell_of(p[0], p[1])
        out: list[Terminal] = []
        why: dict[int, str] = {}
        for L in levels:
            h = lat.levels[L]
            col: tuple[Point3, ...] = (p,) if abs(p[2] - h) <= GROUND_TOL_M else \
                (p, (p[0], p[1], h))
            vert = abs(p[2] - h)
            # on a large lattice one exact column check beats a full-grid column mask
            if (model is None or lat.shape[1] * lat.shape[2] <= COLUMN_MASK_MAX_CELLS) and \
                    lat.column_ok(iy, ix, p[2], L):
                out.append(Terminal((L, iy, ix), vert, col))
                continue
            if model is None:
                why[L] = "grid"
                continue
            excess = model.route_excess(np.asarray(col, float))
            if excess < -TOL_M:
                inside = float(model.world.distance(np.asarray([p], float))[0]) <= 1e-9
                why[L] = "grid" if inside else (f"its vertical leg to {h:g} m comes "
                                                f"{-excess:.2f} m inside the margin")
                continue
            if not lat.blocked[L, iy, ix]:
                # its own node is free; only the grid's conservative column test refused
                out.append(Terminal((L, iy, ix), vert, col))
                continue
            near, radius = self._nearby(lat, model, p, L, col, vert)
            if near:
                out.extend(near)
            else:
                why[L] = (f"no straight leg at {h:g} m from it to an unrestricted node "
                          f"within {radius:.0f} m keeps the margin")
        return tuple(out), why

    def _nearby(self, lat: Lattice, model: ClearanceModel, p: Point3, L: int,
                col: tuple[Point3, ...], vert: float) -> tuple[list[Terminal], float]:
        """Terminals to the nearest unrestricted nodes of level ``L`` whose straight leg from
        the top of ``p``'s column is certified exactly; and the search radius (m)."""
        g = lat.grid
        res = g.resolution
        h = lat.levels[L]
        radius = min(max(4.0 * res, 3.0 * model.max_margin_m + 2.0 * res), 100.0 * res)
        r = int(math.ceil(radius / res))
        iy, ix = g.cell_of(p[0], p[1])
        _, ny, nx = lat.shape
        y0, y1 = max(iy - r, 0), min(iy + r + 1, ny)
        x0, x1 = max(ix - r, 0), min(ix + r + 1, nx)
        if y0 >= y1 or x0 >= x1:
            return [], radius
        fy, fx = np.nonzero(lat.blocked[L, y0:y1, x0:x1] == 0)
        fy, fx = fy + y0, fx + x0
        cx, cy = g.cell_center(fy, fx)
        d = np.hypot(np.asarray(cx) - p[0], np.asarray(cy) - p[1])
        keep = d <= radius
        order = np.argsort(d[keep], kind="stable")
        fy, fx, d = fy[keep][order], fx[keep][order], d[keep][order]
        cx, cy = np.asarray(cx)[keep][order], np.asarray(cy)[keep][order]
        out: list[Terminal] = []
        top = np.array([p[0], p[1], h])
        for k0 in range(0, len(d), 32):  # exact checks in batches, nearest first
            B = np.column_stack([cx[k0:k0 + 32], cy[k0:k0 + 32],
                                 np.full(len(cx[k0:k0 + 32]), h)])
            ok = model.excess_segments(np.repeat(top[None], len(B), 0), B) >= -TOL_M
            for k in np.flatnonzero(ok):
                j = k0 + int(k)
                centre = (float(cx[j]), float(cy[j]), float(h))
                out.append(Terminal((L, int(fy[j]), int(fx[j])), vert + float(d[j]),
                                    (*col, centre)))
                if len(out) >= NEARBY_NODES:
                    return out, radius
        return out, radius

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
        cell = lat.grid.locate(p, what)
        if p[2] < -GROUND_TOL_M:
            raise PlanningError(f"{what} z = {p[2]:g} m is below the ground (z >= 0 expected)")
        return cell

    def explain_blocked(self, lat: Lattice, p: Point3, L: int, what: str) -> PlanningError:
        """Why no way connects ``p`` to level ``L`` (an obstacle, or the margin)."""
        g = lat.grid
        iy, ix = g.cell_of(p[0], p[1])
        where_p = f"{what} ({p[0]:g}, {p[1]:g}, {p[2]:g})"
        if g.data[L, iy, ix]:
            dist = g.nearest_free_distance(L, iy, ix)
            where = f"at {g.levels[L]:g} m"
            if L == 0 and g.vertical == "band":
                where = f"at or below {g.levels[0]:g} m"
            return PlanningError(f"{where_p} is inside an obstacle {where}; the nearest free "
                                 f"cell is {dist:.1f} m away")
        restricted = g.with_data(lat.blocked.astype(bool))
        dist = restricted.nearest_free_distance(L, iy, ix)
        rule = (f"the {lat.margin_m:g} m margin" if lat.certified
                else f"the paper's {lat.paper_inflation}-cell inflation")
        more = (f"; the nearest unrestricted cell is {dist:.1f} m away" if math.isfinite(dist)
                else "; that level has no unrestricted cell")
        return PlanningError(f"{where_p} is within {rule} of a building at "
                             f"{g.levels[L]:g} m{more}")

    # ------------------------------------------------------------------ planning
    def plan(self, problem: Problem) -> PlanResult:
        """One query (see the module docstring); raises PlanningError for a start or goal
        outside the grid, below the ground or with no allowed way onto the lattice."""
        self.check_airspace(problem)
        lat = self.prepare(problem)
        self.warm_up()
        t0 = time.perf_counter()
        deadline = t0 + problem.time_budget_s
        s, g = problem.start, problem.goal
        self._locate(lat, s, "start")
        self._locate(lat, g, "goal")
        if self.three_d:
            queries = [self._query_3d(lat, problem, deadline)]
        else:
            queries = self._queries_2d(lat, problem, deadline)
        best: tuple[float, list[Point3], SearchOutcome, GridQuery] | None = None
        expansions = 0
        search_ms = 0.0
        per_level: list[dict[str, Any]] = []
        timed_out = False
        for q in queries:
            if best is not None:
                q = replace(q, bound=best[0] + 1e-9)
            out = self.search(q)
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
                return self.result(problem, TIMEOUT, time_ms=ms, expansions=expansions,
                                   info=info, message=f"the {problem.time_budget_s:g} s time "
                                   f"budget ran out after {expansions} expansions")
            return self.result(problem, NO_PATH, time_ms=ms, expansions=expansions, info=info,
                               message="the goal is not reachable on "
                               + ("this grid" if self.three_d else "any flight level"))
        _, pts, out, q = best
        info.update(out.info)
        if not self.three_d:
            info["level_m"] = lat.levels[q.starts[out.start].node[0]]
        return self.result(problem, SOLVED, waypoints=tuple(pts), length_m=route_length(pts),
                           time_ms=ms, expansions=expansions, info=info,
                           message=_padding_note(lat))

    def _query_3d(self, lat: Lattice, problem: Problem, deadline: float) -> GridQuery:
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
                raise self._refusal(lat, p, what, levels, why)
            ends.append(t)
        return GridQuery(lat, problem, ends[0], ends[1], True, deadline)

    def _queries_2d(self, lat: Lattice, problem: Problem, deadline: float) -> list[GridQuery]:
        levels = list(range(lat.grid.n_levels))
        s_all, s_why = self.terminals(lat, problem, problem.start, levels)
        g_all, g_why = self.terminals(lat, problem, problem.goal, levels)
        for what, p, t, why in (("start", problem.start, s_all, s_why),
                                ("goal", problem.goal, g_all, g_why)):
            if not t:
                raise self._refusal(lat, p, what, levels, why)
        out = []
        for L in levels:
            s = tuple(t for t in s_all if t.node[0] == L)
            g = tuple(t for t in g_all if t.node[0] == L)
            if s and g:
                out.append(GridQuery(lat, problem, s, g, False, deadline))
        if not out:
            raise PlanningError("no flight level has ways on and off the lattice for both "
                                "start and goal")
        return out

    def _refusal(self, lat: Lattice, p: Point3, what: str, levels: list[int],
                 why: dict[int, str]) -> PlanningError:
        """No way connects ``p`` to any of ``levels``: the grid's reason, or (with a World)
        which exact check failed."""
        first = levels[0]
        reason = why.get(first, "grid")
        if reason == "grid":
            err = self.explain_blocked(lat, p, first, what)
            if len(levels) > 1:
                return PlanningError(f"{err} (and no other flight level is reachable there)")
            return err
        more = " (and on every other level)" if len(levels) > 1 else ""
        return PlanningError(f"{what} ({p[0]:g}, {p[1]:g}, {p[2]:g}) cannot be joined to the "
                             f"lattice by a certified connection: {reason}{more}")

    def _route(self, q: GridQuery, out: SearchOutcome) -> list[Point3]:
        s = q.starts[out.start]
        g = q.goals[out.goal]
        pts: list[Point3] = list(s.leg)
        pts += [(float(a), float(b), float(c)) for a, b, c in np.asarray(out.points)]
        pts += list(reversed(g.leg))
        return simplify_route(pts)

    # ------------------------------------------------------------------ helpers for kernels
    @staticmethod
    def cell_centres(lat: Lattice, cells: np.ndarray) -> np.ndarray:
        """World points (N, 3) of the centres of lattice nodes ``cells`` ((N, 3) L, iy, ix)."""
        c = np.asarray(cells, dtype=np.int64).reshape(-1, 3)
        xs, ys = lat.grid.cell_center(c[:, 1], c[:, 2])
        zs = np.asarray(lat.levels, dtype=float)[c[:, 0]]
        return np.column_stack([np.atleast_1d(xs), np.atleast_1d(ys), zs])


def _padding_note(lat: Lattice) -> str:
    pad = lat.grid.reduce_padding
    if not any(pad):
        return ""
    k = lat.grid.reduce_factor
    return (f"the grid is not a multiple of --reduce {k}: {pad[1]} column(s) on the east and "
            f"{pad[0]} row(s) on the north edge were padded as occupied")
