"""OccupancyGrid: stacked flight-level occupancy, world<->cell conversion, inflation, reduction.

Arrays are indexed ``[level, iy, ix]`` with ``iy`` growing north (ROS nav_msgs convention).
``origin`` is the world (x, y) of the lower-left corner of cell (iy=0, ix=0).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError, PlanningError
from ..io.limits import MEMORY_LIMIT_BYTES as _MEMORY_LIMIT_BYTES
from ..io.limits import check_memory

#: Memory the toolkit allows itself for one grid-derived allocation before refusing (bytes);
#: the machine's own limits may lower it (see :func:`utm_toolkit.io.memory_budget`).
MEMORY_LIMIT_BYTES = _MEMORY_LIMIT_BYTES


def check_allocation(n_bytes: float, what: str, limit: float | None = None,
                     hint: str = "use a coarser --resolution, --reduce K or smaller bounds"
                     ) -> None:
    """Refuse an allocation estimated at ``n_bytes`` if it exceeds ``limit`` (default the
    memory budget: :data:`MEMORY_LIMIT_BYTES` or less on a smaller machine or under
    ``ulimit -v``); :func:`utm_toolkit.io.check_memory` under its grid name.

    Raises
    ------
    ResourceError
        With the estimate in GB, so the user can choose a coarser resolution.
    """
    check_memory(n_bytes, what, limit, hint)


@dataclass(frozen=True, eq=False)
class OccupancyGrid:
    """A stack of 2D occupancy layers at flight levels.

    Parameters
    ----------
    data
        Boolean array ``[level, iy, ix]``, True = occupied (or restricted).
    resolution
        Cell size in metres (x and y).
    origin
        World (x, y) in metres of the lower-left corner of cell (0, 0).
    levels
        Altitude in metres of each level, strictly increasing.
    source
        Where the grid came from (file or description), for messages.
    vertical
        What a level's occupancy covers: ``"section"`` (the cross-section at its altitude,
        like Gazebo's 2D-map plugin and the paper's maps) or ``"band"`` (every obstacle
        reaching the slab down to the level below, everything below for level 0; see
        :func:`~utm_toolkit.geometry.raster.rasterize`).
    reduce_factor, reduce_padding
        Set by :meth:`reduce`: cells grouped per side, and the (rows north, columns east)
        padded as occupied to make the grid a multiple of the factor.
    z_lo, z_hi
        Optional ``[level, iy, ix]`` float arrays (float32 or float64): the altitudes (m)
        between which the obstacles of each occupied cell lie (a raster of a World knows
        them, in float32 rounded outwards; a stack of maps does not). With them
        :meth:`clearance_mask` uses each cell's true vertical extent; without, the band
        between the neighbouring levels. Transforms that change the occupancy drop them
        (conservative), :meth:`reduce` and :meth:`select_levels` keep them.
    meta
        Provenance only (loader details); nothing reads it to decide anything.
    """

    data: np.ndarray
    resolution: float
    origin: tuple[float, float]
    levels: tuple[float, ...]
    source: str = ""
    vertical: str = "section"
    reduce_factor: int = 1
    reduce_padding: tuple[int, int] = (0, 0)
    z_lo: np.ndarray | None = field(default=None, repr=False, compare=False)
    z_hi: np.ndarray | None = field(default=None, repr=False, compare=False)
    meta: dict[str, object] = field(default_factory=dict, compare=False)

    def __post_init__(self) -> None:
        data = np.asarray(self.data)
        if data.ndim == 2:
            data = data[None]
        if data.ndim != 3:
            raise InputError(
                f"{self.source or 'grid'}: occupancy data must be 3D [level, iy, ix], "
                f"got shape {data.shape}"
            )
        if data.dtype != np.bool_:
            data = data.astype(bool)
        data = np.ascontiguousarray(data)
        data.flags.writeable = False
        object.__setattr__(self, "data", data)
        res = float(self.resolution)
        if not math.isfinite(res) or res <= 0:
            raise InputError(f"{self.source or 'grid'}: resolution must be > 0 m, got {res}")
        object.__setattr__(self, "resolution", res)
        ox, oy = (float(v) for v in self.origin)
        if not (math.isfinite(ox) and math.isfinite(oy)):
            raise InputError(f"{self.source or 'grid'}: origin must be finite, got {self.origin}")
        object.__setattr__(self, "origin", (ox, oy))
        levels = tuple(float(v) for v in self.levels)
        if len(levels) != data.shape[0]:
            raise InputError(
                f"{self.source or 'grid'}: {len(levels)} level altitudes for "
                f"{data.shape[0]} layers"
            )
        if any(not math.isfinite(v) for v in levels) or any(
            b <= a for a, b in zip(levels, levels[1:], strict=False)
        ):
            raise InputError(
                f"{self.source or 'grid'}: level altitudes must be finite and strictly "
                f"increasing, got {list(levels)}"
            )
        object.__setattr__(self, "levels", levels)
        if self.vertical not in ("section", "band"):
            raise InputError(f"{self.source or 'grid'}: vertical {self.vertical!r} must be "
                             "'section' or 'band'")
        if (self.z_lo is None) != (self.z_hi is None):
            raise InputError(f"{self.source or 'grid'}: give both z_lo and z_hi, or neither")
        if self.z_lo is not None:
            for name in ("z_lo", "z_hi"):
                a = np.asarray(getattr(self, name))
                if a.dtype not in (np.float32, np.float64):
                    a = a.astype(np.float64)
                if a.shape != data.shape:
                    raise InputError(f"{self.source or 'grid'}: {name} has shape {a.shape}, "
                                     f"expected the occupancy's {data.shape}")
                a.flags.writeable = False
                object.__setattr__(self, name, a)

    # ------------------------------------------------------------------ shape and frames
    @property
    def shape(self) -> tuple[int, int, int]:
        """``(n_levels, ny, nx)``."""
        s = self.data.shape
        return (int(s[0]), int(s[1]), int(s[2]))

    @property
    def n_levels(self) -> int:
        """Number of flight levels."""
        return self.shape[0]

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """World bounds ``(xmin, ymin, xmax, ymax)`` in metres."""
        _, ny, nx = self.shape
        ox, oy = self.origin
        return (ox, oy, ox + nx * self.resolution, oy + ny * self.resolution)

    def level_index(self, z: float, tol: float = 1e-6) -> int:
        """Index of the level at altitude ``z`` (m), or -1 if no level is there."""
        for i, h in enumerate(self.levels):
            if abs(h - z) <= tol:
                return i
        return -1

    def cell_of(self, x: float, y: float) -> tuple[int, int]:
        """Cell ``(iy, ix)`` containing world point (x, y); may be outside the grid."""
        ix = math.floor((x - self.origin[0]) / self.resolution)
        iy = math.floor((y - self.origin[1]) / self.resolution)
        return iy, ix

    def in_bounds(self, iy: int, ix: int) -> bool:
        """Whether cell ``(iy, ix)`` is inside the grid."""
        _, ny, nx = self.shape
        return 0 <= iy < ny and 0 <= ix < nx

    def cell_center(self, iy: int | np.ndarray, ix: int | np.ndarray) -> tuple:
        """World (x, y) in metres of the centre of cell(s) ``(iy, ix)``."""
        x = self.origin[0] + (np.asarray(ix) + 0.5) * self.resolution
        y = self.origin[1] + (np.asarray(iy) + 0.5) * self.resolution
        if np.ndim(x) == 0:
            return float(x), float(y)
        return x, y

    def world_of(self, level: int, iy: int, ix: int) -> tuple[float, float, float]:
        """World (x, y, z) of the centre of cell ``(level, iy, ix)``."""
        x, y = self.cell_center(iy, ix)
        return (float(x), float(y), self.levels[level])

    def row_col_to_cell(self, row: int, col: int) -> tuple[int, int]:
        """Paper/image indices (row from the top edge, column) -> ``(iy, ix)``."""
        return self.shape[1] - 1 - row, col

    def with_data(self, data: np.ndarray, **changes: object) -> OccupancyGrid:
        """A copy with new data (and optionally other fields changed); the obstacle extents
        are dropped unless given again (``z_lo=``, ``z_hi=``): new occupancy, new meaning."""
        kw: dict[str, object] = dict(
            resolution=self.resolution, origin=self.origin, levels=self.levels,
            source=self.source, vertical=self.vertical, reduce_factor=self.reduce_factor,
            reduce_padding=self.reduce_padding, meta=dict(self.meta),
        )
        kw.update(changes)
        return OccupancyGrid(data, **kw)  # type: ignore[arg-type]

    def select_levels(self, indices: Sequence[int]) -> OccupancyGrid:
        """The grid restricted to the levels at ``indices`` (their altitudes and obstacle heights
        kept)."""
        idx = list(indices)
        ext: dict[str, object] = {}
        if self.z_lo is not None and self.z_hi is not None:
            ext = {"z_lo": self.z_lo[idx], "z_hi": self.z_hi[idx]}
        return self.with_data(self.data[idx], levels=tuple(self.levels[i] for i in idx), **ext)

    # ------------------------------------------------------------------ transforms
    def reduce(self, k: int) -> OccupancyGrid:
        """Group ``k x k`` cells into one (any occupied -> occupied).

        A grid whose size is not a multiple of ``k`` is padded on its east and north edges
        with occupied cells (so no route can use space that is not in the map); the padding
        is recorded in ``reduce_padding``.
        """
        if not isinstance(k, int | np.integer) or k < 1:
            raise InputError(f"reduction factor must be a positive integer, got {k!r}")
        k = int(k)
        if k == 1:
            return self
        nl, ny, nx = self.shape
        py, px = (-ny) % k, (-nx) % k
        check_allocation(2.0 * nl * (ny + py) * (nx + px),
                         f"reducing a {nl}x{ny}x{nx} grid by {k}", hint="use a smaller --reduce")
        data = self.data
        if py or px:
            data = np.pad(data, ((0, 0), (0, py), (0, px)), constant_values=True)
        nyr, nxr = (ny + py) // k, (nx + px) // k
        red = data.reshape(nl, nyr, k, nxr, k).any(axis=(2, 4))
        ext: dict[str, object] = {}
        if self.z_lo is not None and self.z_hi is not None:
            # padding is occupied at every altitude; a block spans its cells' extents
            lo = np.pad(self.z_lo, ((0, 0), (0, py), (0, px)), constant_values=-np.inf)
            hi = np.pad(self.z_hi, ((0, 0), (0, py), (0, px)), constant_values=np.inf)
            ext = {"z_lo": lo.reshape(nl, nyr, k, nxr, k).min(axis=(2, 4)),
                   "z_hi": hi.reshape(nl, nyr, k, nxr, k).max(axis=(2, 4))}
        return self.with_data(np.asarray(red), resolution=self.resolution * k,
                              reduce_factor=k * self.reduce_factor, reduce_padding=(py, px),
                              **ext)

    def inflate_paper(self, k: int) -> OccupancyGrid:
        """The paper's inflation: every cell within a ``(2k+1)`` square of an occupied cell,
        on its level and ``k // 10`` levels upward, becomes occupied.

        This reproduces the paper's protocol; it guarantees nothing about Euclidean clearance.
        """
        if not isinstance(k, int | np.integer) or k < 0:
            raise InputError(f"paper inflation must be a non-negative integer of cells, got {k!r}")
        k = int(k)
        if k == 0:
            return self
        from scipy.ndimage import maximum_filter

        # A square wider than the grid covers it all, as does one of the grid's own size, and
        # no level lies more than n_levels upward: clamping keeps the result and the cost.
        nl, ny, nx = self.shape
        ks = min(k, max(ny, nx))
        sq = maximum_filter(self.data, size=(1, 2 * ks + 1, 2 * ks + 1), mode="constant",
                            cval=0)
        out = sq.copy()
        up = min(k // 10, nl)
        for d in range(1, up + 1):
            out[d:] |= sq[:-d]
        meta = dict(self.meta)
        meta["paper_inflation_cells"] = k
        return self.with_data(out, meta=meta)

    def clearance_mask(
        self, reach_lo_m: float, reach_hi_m: float, margin_m: float,
        segment_slack_m: float | None = None,
    ) -> np.ndarray:
        """Cells (2D ``[iy, ix]``) whose vertical reach may come closer than the margin to an
        obstacle.

        Each occupied cell ``(L, iy, ix)`` stands for an obstacle somewhere inside its closed
        square and inside its altitude extent: ``[z_lo, z_hi]`` when the grid knows it (a
        raster of a World), else the open band ``(levels[L-1], levels[L+1])`` (unbounded
        below level 0 and above the top level), which is all a stack of 2D maps says. A cell
        is blocked when the 3D distance between the vertical segment ``[reach_lo_m,
        reach_hi_m]`` above its centre and such an obstacle box is below ``margin_m +
        segment_slack_m``: exact per cell with the extents (a weighted distance transform,
        the vertical gap of each obstacle cell as its weight), by one radius per level
        without.

        Why the slack: any point of a move between two unblocked cell centres, or of the hop
        from a point inside a cell to its centre, lies within ``segment_slack_m`` (half a
        horizontal diagonal by default, ``resolution / sqrt(2)``) of an endpoint
        horizontally, and within the endpoints' reach vertically; the triangle inequality
        then keeps it at least ``margin_m`` from every obstacle.
        """
        m = float(margin_m)
        if not math.isfinite(m) or m < 0:
            raise InputError(f"margin must be a finite number of metres >= 0, got {margin_m!r}")
        slack = self.resolution / math.sqrt(2.0) if segment_slack_m is None else segment_slack_m
        R = m + float(slack)
        if self.z_lo is not None and self.z_hi is not None:
            return self._clearance_mask_extents(reach_lo_m, reach_hi_m, R)
        nl = self.n_levels
        lv = self.levels
        acc = np.zeros(self.shape[1:], dtype=bool)
        for Lp in range(nl):
            layer = self.data[Lp]
            if not layer.any():
                continue
            olo = lv[Lp - 1] if Lp > 0 else -math.inf
            ohi = lv[Lp + 1] if Lp + 1 < nl else math.inf
            gap = max(0.0, olo - reach_hi_m, reach_lo_m - ohi)
            if gap >= R:
                continue
            r = math.sqrt(R * R - gap * gap)
            acc |= self._dilated(Lp, r)
        return acc

    def _clearance_mask_extents(self, reach_lo: float, reach_hi: float, R: float) -> np.ndarray:
        """:meth:`clearance_mask` with each cell's obstacle extent: ``min over obstacle cells
        of (horizontal distance to its square)^2 + (vertical gap)^2 < R^2`` (numba, one
        pass over the layers and a half-lattice distance transform along x only, so the
        memory is about 3 x 8 bytes per cell of a level whatever the number of levels)."""
        from ._edt import clearance_extents

        assert self.z_lo is not None and self.z_hi is not None
        return clearance_extents(self.data, self.z_lo, self.z_hi, reach_lo, reach_hi, R,
                                 self.resolution / 2.0, self._extent_bounds())

    def _extent_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Per layer, the lowest and highest obstacle altitude (cached on the grid)."""
        from ._edt import layer_extent_bounds
        from .derived import derived

        assert self.z_lo is not None and self.z_hi is not None
        z_lo, z_hi = self.z_lo, self.z_hi
        return derived(self, "layer-extent-bounds", None,
                       lambda: layer_extent_bounds(self.data, z_lo, z_hi))

    def same_clearance(self, reach_a: tuple[float, float], reach_b: tuple[float, float],
                       margin_m: float, segment_slack_m: float | None = None) -> bool:
        """Whether :meth:`clearance_mask` is the same for the two vertical reaches ``(lo,
        hi)`` (m) without computing either: every cell's obstacles are at the same vertical
        gaps from both (with the extents), or every level's obstacles are (without). A
        level-change restriction equals its level's node restriction when this holds for
        the level's altitude and the segment up to the next level (ground-standing
        buildings), which spares its distance transform."""
        slack = self.resolution / math.sqrt(2.0) if segment_slack_m is None else segment_slack_m
        R = float(margin_m) + float(slack)
        if self.z_lo is not None and self.z_hi is not None:
            from ._edt import same_gaps

            return same_gaps(self.data, self.z_lo, self.z_hi, reach_a, reach_b, R,
                             self.resolution / 2.0, self._extent_bounds())
        lv = self.levels
        nl = self.n_levels
        for Lp in range(nl):
            if not self.data[Lp].any():
                continue
            olo = lv[Lp - 1] if Lp > 0 else -math.inf
            ohi = lv[Lp + 1] if Lp + 1 < nl else math.inf
            ga, gb = (max(0.0, olo - hi, lo - ohi) for lo, hi in (reach_a, reach_b))
            if (ga < R or gb < R) and ga != gb:
                return False
        return True

    def square_distance(self, level: int) -> np.ndarray:
        """Distance (m) from each cell centre of ``level`` to the nearest occupied cell's
        closed square (0 inside one, ``inf`` when the level is empty). Cached per level."""
        cache = self.__dict__.setdefault("_square_distance_cache", {})
        out = cache.get(level)
        if out is None:
            out = cache[level] = _square_distance(self.data[level]) * self.resolution
            out.flags.writeable = False
        return out  # type: ignore[no-any-return]

    def _dilated(self, level: int, r_m: float) -> np.ndarray:
        """Cells of ``level`` whose centre lies strictly within ``r_m`` of an occupied
        cell's closed square (the occupied cells themselves when ``r_m <= 0``)."""
        if r_m <= 0:
            return self.data[level]
        return self.square_distance(level) < r_m

    def inflate(self, margin_m: float, *, segment_slack_m: float | None = None) -> OccupancyGrid:
        """Restrict every cell whose centre may lie closer than ``margin_m`` (+ slack) to an
        obstacle, by true 3D Euclidean distance (a disc horizontally; obstacles on other
        levels count with their vertical gap). See :meth:`clearance_mask`."""
        out = np.stack([
            self.clearance_mask(h, h, margin_m, segment_slack_m) for h in self.levels
        ])
        meta = dict(self.meta)
        meta["margin_m"] = float(margin_m)
        return self.with_data(out, meta=meta)

    # ------------------------------------------------------------------ queries
    def nearest_free_distance(self, level: int, iy: int, ix: int) -> float:
        """Distance in metres from the centre of a cell to the nearest free cell centre on
        its level (``inf`` if the level has none)."""
        from scipy.ndimage import distance_transform_edt

        layer = self.data[level]
        if not layer.any():
            return 0.0
        if layer.all():
            return math.inf
        d = distance_transform_edt(layer)
        return float(d[iy, ix]) * self.resolution

    def locate(self, point: Sequence[float], what: str) -> tuple[int, int]:
        """Cell ``(iy, ix)`` of a world point, or a :class:`PlanningError` naming ``what``."""
        x, y = float(point[0]), float(point[1])
        if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(float(point[2]))):
            raise PlanningError(f"{what} {tuple(point)} has a non-finite coordinate")
        iy, ix = self.cell_of(x, y)
        if not self.in_bounds(iy, ix):
            xmin, ymin, xmax, ymax = self.extent
            raise PlanningError(
                f"{what} ({x:g}, {y:g}) is outside the grid, which covers "
                f"x in [{xmin:g}, {xmax:g}) and y in [{ymin:g}, {ymax:g}) m"
            )
        return iy, ix


def _square_distance(mask: np.ndarray) -> np.ndarray:
    """Exact distance (cell units) from each cell centre to the union of the closed unit
    squares of the occupied cells.

    The point of a square nearest to a cell centre has coordinates that are integers or
    half-integers (each is the centre's own or the square's edge), so the exact distance is
    the Euclidean distance transform on the half-cell lattice, read at the cell centres.
    """
    from ._edt import sq_edt

    ny, nx = mask.shape
    if not mask.any():
        return np.full((ny, nx), np.inf)
    fine = np.zeros((2 * ny + 1, 2 * nx + 1), dtype=bool)
    # an occupied cell covers the 3x3 half-lattice points of its closed square
    for dy in (0, 1, 2):
        for dx in (0, 1, 2):
            fine[dy:dy + 2 * ny:2, dx:dx + 2 * nx:2] |= mask
    return np.sqrt(sq_edt(fine)[1::2, 1::2]) * 0.5
