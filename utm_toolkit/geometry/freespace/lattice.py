"""The lattice: a planning raster restricted by the clearance model, ready for search.

One :class:`Lattice` serves every consumer of free space: the grid planners search it, OMPL's
lattice validity checks motions on it, traffic routes its flights on it. Its guarantee
(margin protocol): every unrestricted cell centre keeps margin + ``resolution / sqrt(2)``
from every obstacle, so every point of an unrestricted cell's closed square keeps the margin
at that level's altitude, and every segment between neighbouring unrestricted centres or
through unrestricted cells only keeps it too (:mod:`.traverse`).

:func:`lattice_for` builds the lattice of a World for a clearance model (one raster per group
of obstacles sharing a margin: per-building regulation margins, no-fly elements as columns to
the ceiling), cached on the World under the one cache policy (:mod:`..derived`) and, when
large, on disk (:mod:`.cache`). :func:`prepare_lattice` restricts a given grid (the paper's
protocol included: square inflation in cells, no clearance guarantee).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ...errors import InputError
from ..grid import OccupancyGrid, check_allocation
from .budget import DEFAULT_LEVELS, DEFAULT_RESOLUTION_M, check_planning_fits, planning_grid

if TYPE_CHECKING:  # pragma: no cover
    from ..clearance import ClearanceModel
    from ..world import World

#: Below the ground by more than this (m) is an error; closer to a level than this is on it.
GROUND_TOL_M = 1e-6

#: Arrays derived from a lattice and kept beside it in the disk cache by its users (the
#: jump-point search's bit planes): ``save(lat) -> {name: array}`` and ``restore(lat,
#: arrays)``, which puts back what it finds of its own.
Extras = tuple[Callable[["Lattice"], dict[str, np.ndarray]],
               Callable[["Lattice", Mapping[str, np.ndarray]], None]]


@dataclass(frozen=True, eq=False)
class Lattice:
    """A grid ready for search: node and level-change restrictions as uint8 arrays.

    ``blocked[L, iy, ix] = 1`` forbids the node; ``between[L, iy, ix] = 1`` forbids the
    vertical segment between levels L and L+1 above that cell's centre (margin protocol;
    under the paper's protocol it is ``blocked[L] | blocked[L+1]``; empty for a lattice
    prepared for 2D searches). Derived arrays (free masks, column masks, padded copies,
    connected components) are cached on the lattice under the one cache policy.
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

    # ------------------------------------------------------------------ frame
    @property
    def shape(self) -> tuple[int, int, int]:
        """``(levels, ny, nx)``."""
        return self.grid.shape

    @property
    def n_levels(self) -> int:
        """Number of flight levels."""
        return int(self.grid.shape[0])

    @property
    def levels(self) -> tuple[float, ...]:
        """The flight levels' altitudes (m)."""
        return self.grid.levels

    @property
    def resolution(self) -> float:
        """Cell size (m)."""
        return float(self.grid.resolution)

    @property
    def origin(self) -> tuple[float, float]:
        """World (x, y) (m) of the lower-left corner of cell (0, 0)."""
        return (float(self.grid.origin[0]), float(self.grid.origin[1]))

    @property
    def protocol(self) -> str:
        """``margin`` (restricted by the clearance model) or ``paper`` (the paper's inflation)."""
        return "margin" if self.certified else "paper"

    def cell_of(self, x: float, y: float) -> tuple[int, int]:
        """``(iy, ix)`` of the cell containing (x, y) (m); may lie outside the grid."""
        r = self.resolution
        ox, oy = self.origin
        return (math.floor((y - oy) / r), math.floor((x - ox) / r))

    def cells_of(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Vectorised :meth:`cell_of` for ``(N, 2)`` points."""
        p = np.asarray(xy, dtype=float).reshape(-1, 2)
        r = self.resolution
        ox, oy = self.origin
        return (np.floor((p[:, 1] - oy) / r).astype(np.int64),
                np.floor((p[:, 0] - ox) / r).astype(np.int64))

    def in_grid(self, iy: int, ix: int) -> bool:
        """Whether cell ``(iy, ix)`` is inside the grid."""
        _, ny, nx = self.shape
        return 0 <= iy < ny and 0 <= ix < nx

    def cell_center(self, iy: np.ndarray | int, ix: np.ndarray | int
                    ) -> tuple[np.ndarray, np.ndarray]:
        """World x, y (m) of the centres of cells ``(iy, ix)``."""
        return self.grid.cell_center(iy, ix)  # type: ignore[no-any-return]

    # ------------------------------------------------------------------ derived masks
    def _derived(self, what: str, key: Any, build: Callable[[], Any]) -> Any:
        from ..derived import derived

        return derived(self, f"lattice:{what}", key, build)

    @property
    def free(self) -> np.ndarray:
        """``[L, iy, ix]`` bool, True where a drone may be at level ``L`` (read-only)."""
        def build() -> np.ndarray:
            out = np.asarray(self.blocked) == 0
            out.flags.writeable = False
            return out

        return self._derived("free", None, build)  # type: ignore[no-any-return]

    def column_mask(self, lo_m: float, hi_m: float) -> np.ndarray:
        """Cells whose vertical leg between ``lo_m`` and ``hi_m`` would break the margin."""
        key = (round(lo_m, 6), round(hi_m, 6))
        return self._derived(  # type: ignore[no-any-return]
            "column", key, lambda: _restricted(self.components, lo_m, hi_m))

    def column_ok(self, iy: int, ix: int, z: float, L: int) -> bool:
        """Whether the vertical leg from altitude ``z`` to level ``L`` above (iy, ix) is
        allowed by the grid: the node is free and (margin) the leg keeps the margin over its
        height, or (paper) every level the leg passes is free in that cell."""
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

    def column_free(self, lo_level: int, hi_level: int) -> np.ndarray:
        """``[iy, ix]`` bool: cells whose vertical leg between two levels keeps the margin
        by the grid, both end nodes free (read-only).

        ``lo_level = -1`` stands for the ground (z = 0): the take-off/landing column up to
        level ``hi_level``. Between neighbouring levels it is the level-change restriction.
        """
        lo, hi = int(lo_level), int(hi_level)
        if not (-1 <= lo < hi < self.n_levels):
            raise InputError(f"column from level {lo} to {hi}: expected -1 <= lo < hi < "
                             f"{self.n_levels}")

        def build() -> np.ndarray:
            z_lo = 0.0 if lo < 0 else self.levels[lo]
            mask = np.asarray(self.column_mask(z_lo, self.levels[hi])).astype(np.bool_)
            if lo >= 0 and hi == lo + 1 and self.between.size:
                mask = mask | self.between[lo].astype(np.bool_)
            ok = np.logical_not(mask) & self.free[hi]
            if lo >= 0:
                ok &= self.free[lo]
            ok.flags.writeable = False
            return ok

        return self._derived("column-free", (lo, hi), build)  # type: ignore[no-any-return]

    @property
    def padded_blocked(self) -> np.ndarray:
        """``blocked`` padded by one blocked cell on every side, flattened (for kernels)."""
        return self._derived("padded", "blocked",  # type: ignore[no-any-return]
                             lambda: pad_flat(self.blocked))

    @property
    def padded_between(self) -> np.ndarray:
        """``between`` padded like :attr:`padded_blocked` (``[L]`` for L in 0..n_levels-1,
        the top level all blocked)."""
        def build() -> np.ndarray:
            nl, ny, nx = self.shape
            full = np.ones((nl, ny, nx), np.uint8)  # no level change where none is known
            k = min(nl - 1, self.between.shape[0])
            full[:k] = self.between[:k]
            return pad_flat(full)

        return self._derived("padded", "between", build)  # type: ignore[no-any-return]

    def labels(self, L: int) -> tuple[int, np.ndarray | None]:
        """Connected components of the free cells of level ``L``: their number and the label
        array (0 = blocked), or None for the array when the level has one component.

        4-connectivity, which is what a traversal of free cells can cross: consecutive cells
        of a traversal share a side, and where a segment passes (near) a corner both cells
        beside it must be free too (:func:`.traverse.segment_free`), so two free cells
        touching at a corner only are not joined by any checked motion."""
        def build() -> tuple[int, np.ndarray | None]:
            from scipy import ndimage

            labels, n = ndimage.label(self.blocked[L] == 0)  # 4-connectivity
            if n <= 1:
                return int(n), None
            dtype = np.uint8 if n < 2**8 else np.uint16 if n < 2**16 else np.int32
            return int(n), labels.astype(dtype, copy=False)

        return self._derived("labels", int(L), build)  # type: ignore[no-any-return]

    def component(self, L: int, iy: int, ix: int) -> int:
        """The component label of free cell (iy, ix) of level ``L`` (see :meth:`labels`)."""
        _, labels = self.labels(L)
        return 1 if labels is None else int(labels[iy, ix])

    def label_arrays(self) -> dict[str, np.ndarray]:
        """Every level's components as arrays for the disk cache (:data:`LABELS`)."""
        out: dict[str, np.ndarray] = {}
        for L in range(self.n_levels):
            n, labels = self.labels(L)
            out[f"labels_{L}_count"] = np.array([n], np.int64)
            out[f"labels_{L}"] = np.zeros(0, np.uint8) if labels is None else labels
        return out

    def restore_labels(self, arrays: Mapping[str, np.ndarray]) -> None:
        """Put back the components :meth:`label_arrays` stored (what is there of them)."""
        from ..derived import derived

        for L in range(self.n_levels):
            count, labels = arrays.get(f"labels_{L}_count"), arrays.get(f"labels_{L}")
            if count is None or labels is None or count.shape != (1,):
                continue
            n = int(count[0])
            if labels.size == 0 and n <= 1:
                value: tuple[int, np.ndarray | None] = (n, None)
            elif labels.shape == self.shape[1:] and labels.dtype.kind in "ui":
                value = (n, labels)
            else:
                continue
            derived(self, "lattice:labels", int(L), lambda v=value: v)  # type: ignore[misc]

    def has_labels(self, L: int) -> bool:
        """Whether level ``L``'s components are computed already."""
        from ..derived import peek

        return peek(self, "lattice:labels", int(L)) is not None

    def note(self) -> str:
        """What a user should know about this lattice (padding of a block reduction)."""
        pad = self.grid.reduce_padding
        if not any(pad):
            return ""
        k = self.grid.reduce_factor
        return (f"the grid is not a multiple of --reduce {k}: {pad[1]} column(s) on the east "
                f"and {pad[0]} row(s) on the north edge were padded as occupied")


#: The connected components of every level kept in the disk cache beside the lattice
#: (:data:`Extras`): what OMPL's lattice validity needs, a fraction of a second per level
#: to label again.
LABELS: Extras = (Lattice.label_arrays, Lattice.restore_labels)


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
    of that grid and margin (2D and 3D), never written to."""
    def build() -> np.ndarray:
        out = np.stack([_restricted(comps, h, h) for h in g.levels]).astype(np.uint8)
        out.flags.writeable = False
        return out

    if len(comps) == 1 and comps[0][0] is g:
        from ..derived import derived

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


# ============================================================================ worlds
@dataclass(frozen=True)
class LatticeSpec:
    """What a World's lattice is built from, besides the World and its clearance model.

    Parameters
    ----------
    resolution_m
        Cell size (m); 0 = :data:`~.budget.DEFAULT_RESOLUTION_M`.
    levels
        The altitudes (m) of the lattice's levels (flight levels, or a band's lattice).
    three_d
        Compute the level-change restrictions (3D searches, traffic); 2D searches skip them.
    reduce
        Group K x K cells into one (any occupied -> occupied; the paper: 5).
    paper_inflation
        The paper's protocol (square inflation of K cells, no clearance guarantee); -1 = off.
    cache
        The disk cache directory option (``''`` = ``$UTM_CACHE_DIR`` or the default,
        ``'off'`` = none; see :mod:`.cache`).
    """

    resolution_m: float = 0.0
    levels: tuple[float, ...] = ()
    three_d: bool = True
    reduce: int = 1
    paper_inflation: int = -1
    cache: str = ""

    @property
    def res(self) -> float:
        """The cell size (m): the one asked for, else the default."""
        return float(self.resolution_m) if self.resolution_m > 0 else DEFAULT_RESOLUTION_M

    @property
    def paper(self) -> bool:
        """Whether the spec asks for the paper's inflation protocol."""
        return self.paper_inflation >= 0


def grid_lattice(grid: OccupancyGrid, margin_m: float, spec: LatticeSpec) -> Lattice:
    """The lattice of a given grid (no World to tell obstacles apart: ``margin_m`` for all),
    cached on the grid and shared by every consumer."""
    from ..derived import derived

    key = (float(margin_m), int(spec.reduce), int(spec.paper_inflation), bool(spec.three_d))
    return derived(grid, "freespace-lattice", key, lambda: prepare_lattice(
        grid, margin_m, reduce=spec.reduce, paper_inflation=spec.paper_inflation,
        three_d=spec.three_d))


def lattice_for(world: World, model: ClearanceModel, spec: LatticeSpec,
                extras: Extras | None = None) -> Lattice:
    """The lattice of ``world`` under ``model`` (margins, regulation) and ``spec``.

    Built once per World and settings and shared by every consumer (cached on the World);
    large lattices of one margin are also kept on disk (:mod:`.cache`). ``extras`` (see
    :data:`Extras`) stores arrays derived from the lattice beside it in the disk file and
    restores them on reload. Refuses, before allocating, a lattice that does not fit the
    memory budget.
    """
    from ..derived import derived
    from . import cache as lc

    levels = tuple(float(h) for h in spec.levels) or tuple(world.levels) or DEFAULT_LEVELS
    per_group = not spec.paper and not model.uniform
    groups = 1 + len(model.groups) if per_group else 1
    check_planning_fits(world, spec.res, len(levels), three_d=spec.three_d, groups=groups)
    fields = _fields(model, spec, levels)
    disk = None if per_group else _disk_fields(world, spec, levels, fields)
    lat: Lattice = derived(world, "freespace-lattice", lc.key_text(fields),
                           lambda: _load_or_build(world, model, spec, levels, disk, extras))
    if extras is not None and disk is not None:
        _ensure_extras(lat, spec, disk, extras)
    return lat


def known_lattices(world: World | None, grid: OccupancyGrid | None,
                   model: ClearanceModel) -> tuple[Lattice, ...]:
    """The certified lattices already built for this free space (none is built here): the
    World's under ``model`` (:func:`lattice_for`, any settings) and a given grid's at a
    margin of at least the model's largest (:func:`grid_lattice`); unreduced ones first."""
    import json

    from ..derived import entries

    out: list[Lattice] = []
    if world is not None:
        want = {"margin_m": model.margin_m,
                "regulation": None if model.profile is None else repr(model.profile)}
        for key, lat in entries(world, "freespace-lattice"):
            try:
                fields = json.loads(str(key))
            except (TypeError, ValueError):
                continue
            if lat.certified and all(fields.get(k) == v for k, v in want.items()):
                out.append(lat)
    if grid is not None:
        for key, lat in entries(grid, "freespace-lattice"):
            if lat.certified and isinstance(key, tuple) and \
                    float(key[0]) >= model.max_margin_m - 1e-9:
                out.append(lat)
    return tuple(sorted(out, key=lambda lat: lat.resolution))


def grid_obstacles(world: World | None, grid: OccupancyGrid | None
                   ) -> tuple[np.ndarray, ...] | None:
    """For a World made of a grid's columns (:func:`~..world.world_from_grid` of ``grid``),
    each level's cells whose column reaches the level's altitude (``[iy, ix]``, read-only):
    at that altitude the World's obstacles are exactly their closed squares, so a segment
    there crossing none of them keeps a margin of 0. None for any other World."""
    if world is None or grid is None or world.meta.get("from_grid") is not True:
        return None
    xmin, ymin, xmax, ymax = grid.extent
    if tuple(world.levels) != tuple(grid.levels) or \
            tuple(world.bounds[:2]) + tuple(world.bounds[3:5]) != (xmin, ymin, xmax, ymax):
        return None
    from ..derived import derived

    def build() -> tuple[np.ndarray, ...]:
        # a column rises from the ground to its highest occupied level
        reach = np.flip(np.logical_or.accumulate(np.flip(np.asarray(grid.data), 0), 0), 0)
        reach = np.ascontiguousarray(reach.astype(np.uint8))
        reach.flags.writeable = False
        return tuple(reach)

    return derived(grid, "column-obstacles", None, build)  # type: ignore[no-any-return]


def _fields(model: ClearanceModel, spec: LatticeSpec, levels: tuple[float, ...]
            ) -> dict[str, Any]:
    """The settings a World's lattice depends on (the World aside)."""
    return {"kind": "lattice", "resolution_m": spec.res, "levels": list(levels),
            "vertical": "section" if spec.paper else "band", "margin_m": model.margin_m,
            "regulation": None if model.profile is None else repr(model.profile),
            "reduce": int(spec.reduce), "paper_inflation": int(spec.paper_inflation),
            "three_d": bool(spec.three_d)}


def _disk_fields(world: World, spec: LatticeSpec, levels: tuple[float, ...],
                 fields: dict[str, Any]) -> dict[str, Any] | None:
    """The disk-cache key of this lattice, or None when it is not kept on disk (the cache
    off, or a lattice small enough to rebuild faster than a file is checked)."""
    from . import cache as lc

    if lc.cache_dir(spec.cache) is None:
        return None
    xmin, ymin, _, xmax, ymax, _ = world.bounds
    res = spec.res
    nodes = len(levels) * math.ceil((xmax - xmin) / res) * math.ceil((ymax - ymin) / res)
    if nodes < lc.MIN_NODES:
        return None
    return {**fields, "world": lc.world_digest(world)}


def _build(world: World, model: ClearanceModel, spec: LatticeSpec,
           levels: tuple[float, ...]) -> Lattice:
    grid = planning_grid(world, spec.res, paper=spec.paper, levels=levels)
    comps: tuple[tuple[OccupancyGrid, float], ...] = ()
    if not spec.paper and not model.uniform:
        comps = tuple((planning_grid(w, spec.res, levels=levels), m)
                      for w, m, _ in model.groups)
    return prepare_lattice(grid, model.max_margin_m, reduce=spec.reduce,
                           paper_inflation=spec.paper_inflation, three_d=spec.three_d,
                           components=comps)


def _load_or_build(world: World, model: ClearanceModel, spec: LatticeSpec,
                   levels: tuple[float, ...], fields: dict[str, Any] | None,
                   extras: Extras | None) -> Lattice:
    import warnings

    from . import cache as lc

    if fields is None:
        return _build(world, model, spec, levels)
    directory = lc.cache_dir(spec.cache)
    assert directory is not None
    path = lc.path_for(directory, fields)
    t0 = time.perf_counter()
    got = lc.load(path, fields)
    if got is not None:
        arrays, meta = got
        try:
            lat = _from_arrays(arrays, meta, (time.perf_counter() - t0) * 1e3)
            lat.__dict__["_disk_arrays"] = arrays
            if extras is not None:
                extras[1](lat, arrays)
            return lat
        except (KeyError, ValueError, TypeError) as e:
            warnings.warn(f"lattice cache {path.name}: unusable ({e}); rebuilding it",
                          lc.CacheWarning, stacklevel=2)
    lat = _build(world, model, spec, levels)
    arrays = _to_arrays(lat)
    if extras is not None:
        arrays.update(extras[0](lat))
    lc.save(path, fields, arrays, _meta(lat))
    lat.__dict__["_disk_arrays"] = arrays
    return lat


def _ensure_extras(lat: Lattice, spec: LatticeSpec, fields: dict[str, Any],
                   extras: Extras) -> None:
    """A lattice on disk without a user's extras (saved by another consumer) gets them
    added to its file once, so the next process reloads them instead of rebuilding."""
    from . import cache as lc

    have = lat.__dict__.get("_disk_arrays")
    if have is None:
        return
    more = extras[0](lat)
    if set(more) <= set(have):
        return
    directory = lc.cache_dir(spec.cache)
    if directory is None:
        return
    # every consumer's arrays kept (the file's mapped ones are read from the old file,
    # which the rename below leaves intact for its maps)
    arrays = {**have, **_to_arrays(lat), **more}
    lc.save(lc.path_for(directory, fields), fields, arrays, _meta(lat))
    lat.__dict__["_disk_arrays"] = arrays


def _to_arrays(lat: Lattice) -> dict[str, np.ndarray]:
    """What the disk cache keeps of a lattice: restrictions and the occupancy, as they are in
    memory (a reload maps them, unpacking nothing)."""
    return {"blocked": lat.blocked, "between": lat.between, "occupancy": lat.grid.data}


def _meta(lat: Lattice) -> dict[str, Any]:
    g = lat.grid
    return {"shape": list(g.shape), "resolution": g.resolution, "origin": list(g.origin),
            "levels": list(g.levels), "source": g.source, "vertical": g.vertical,
            "reduce_factor": g.reduce_factor, "reduce_padding": list(g.reduce_padding),
            "certified": lat.certified, "margin_m": lat.margin_m,
            "paper_inflation": lat.paper_inflation,
            "component_margins": [m for _, m in lat.components]}


def _from_arrays(arrays: Mapping[str, np.ndarray], meta: Mapping[str, Any],
                 ms: float) -> Lattice:
    """A lattice reloaded from the disk cache. Its occupancy has no per-cell obstacle
    altitudes (so its column masks are the conservative band ones; terminals then rely on
    the exact checks against the World, as they do wherever the grid refuses)."""
    shape = tuple(int(v) for v in meta["shape"])
    occ = arrays["occupancy"]
    if occ.shape != shape or occ.dtype != np.bool_:
        raise ValueError("the occupancy does not match the grid")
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
