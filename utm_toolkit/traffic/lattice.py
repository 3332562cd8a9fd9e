"""The flight-level lattice traffic plans on: the grid planners' restrictions, in one place.

This is the only module of :mod:`utm_toolkit.traffic` that touches the grid-planner base
(``planners.grid``: :func:`planning_grid`, :func:`prepare_lattice` and the
:class:`~utm_toolkit.planners.grid.Lattice` it returns). Everything else asks a
:class:`Lattice` of this module:

- ``free[L]``: cells whose centre at level ``L`` keeps the margin plus the lattice slack (any
  point of an unrestricted cell's closed square keeps the margin at that altitude, which is
  what makes straight segments over unrestricted cells certifiable);
- :meth:`Lattice.column_free`: cells whose vertical leg between two altitudes keeps the margin
  (take-off and landing columns, level changes), from the grid lattice's ``column_mask`` and
  ``between``.

The lattice is what ``astar3d`` searches with the same world, margin and resolution, so a
traffic route is a route the grid planner could also have flown.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import InputError

if TYPE_CHECKING:  # pragma: no cover
    from ..geometry.world import World


@dataclass(eq=False)
class Lattice:
    """Flight levels over a square-cell grid, with the margin's restrictions.

    Attributes
    ----------
    levels
        Flight-level altitudes (m), increasing.
    resolution
        Cell size (m).
    origin
        World (x, y) (m) of the lower-left corner of cell (0, 0).
    free
        ``[L, iy, ix]`` bool, True where a drone may be at level ``L`` (margin kept).
    margin_m
        The building margin (m) the restrictions enforce.
    """

    levels: tuple[float, ...]
    resolution: float
    origin: tuple[float, float]
    free: np.ndarray
    margin_m: float
    _prep: object = field(repr=False, default=None)
    _columns: dict[tuple[int, int], np.ndarray] = field(default_factory=dict, repr=False)

    @property
    def shape(self) -> tuple[int, int, int]:
        s = self.free.shape
        return (int(s[0]), int(s[1]), int(s[2]))

    @property
    def n_levels(self) -> int:
        return len(self.levels)

    def cell_of(self, x: float, y: float) -> tuple[int, int]:
        """``(iy, ix)`` of the cell containing (x, y) (m); may lie outside the grid."""
        r = self.resolution
        return (math.floor((y - self.origin[1]) / r), math.floor((x - self.origin[0]) / r))

    def cells_of(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Vectorised :meth:`cell_of` for ``(N, 2)`` points."""
        p = np.asarray(xy, dtype=float).reshape(-1, 2)
        r = self.resolution
        return (np.floor((p[:, 1] - self.origin[1]) / r).astype(np.int64),
                np.floor((p[:, 0] - self.origin[0]) / r).astype(np.int64))

    def in_grid(self, iy: int, ix: int) -> bool:
        _, ny, nx = self.shape
        return 0 <= iy < ny and 0 <= ix < nx

    def cell_center(self, iy: np.ndarray | int, ix: np.ndarray | int
                    ) -> tuple[np.ndarray, np.ndarray]:
        r = self.resolution
        return (self.origin[0] + (np.asarray(ix) + 0.5) * r,
                self.origin[1] + (np.asarray(iy) + 0.5) * r)

    def column_free(self, lo_level: int, hi_level: int) -> np.ndarray:
        """``[iy, ix]`` bool: cells whose vertical leg between two altitudes keeps the margin.

        ``lo_level = -1`` stands for the ground (z = 0): the take-off/landing column up to
        level ``hi_level``. Between two levels the result is the grid planners' level-change
        restriction. The end levels' own restrictions are included. Cached.
        """
        key = (int(lo_level), int(hi_level))
        out = self._columns.get(key)
        if out is None:
            lo, hi = key
            if not (-1 <= lo < hi < self.n_levels):
                raise InputError(f"column from level {lo} to {hi}: expected -1 <= lo < hi < "
                                 f"{self.n_levels}")
            prep: Any = self._prep
            z_lo = 0.0 if lo < 0 else self.levels[lo]
            mask = np.asarray(prep.column_mask(z_lo, self.levels[hi])).astype(np.bool_)
            if lo >= 0 and hi == lo + 1 and prep.between.size:
                mask = mask | prep.between[lo].astype(np.bool_)
            ok = np.logical_not(mask) & self.free[hi]
            if lo >= 0:
                ok &= self.free[lo]
            out = self._columns[key] = ok
            out.flags.writeable = False
        return out


def build_lattice(world: World, margin_m: float = 0.0, resolution_m: float = 0.0) -> Lattice:
    """The grid planners' restricted flight-level lattice of ``world`` at ``margin_m``.

    ``resolution_m <= 0`` is the grid planners' default cell size (1 m; a world too large
    for it is refused with the resolution that fits, never coarsened). Cached on the world
    (:mod:`utm_toolkit.geometry.derived`) per margin and resolution.

    Raises
    ------
    InputError
        For a negative or non-finite margin, or a world without flight levels' room.
    """
    from ..geometry.clearance import check_margin
    from ..geometry.derived import derived
    from ..planners.grid import (
        DEFAULT_LEVELS,
        DEFAULT_RESOLUTION_M,
        check_planning_fits,
        planning_grid,
        prepare_lattice,
    )

    m = check_margin(margin_m)
    res = float(resolution_m) if resolution_m > 0 else DEFAULT_RESOLUTION_M

    def build() -> Lattice:
        check_planning_fits(world, res, len(world.levels or DEFAULT_LEVELS))
        grid = planning_grid(world, res)
        prep = prepare_lattice(grid, m, three_d=True)
        free = np.asarray(prep.blocked) == 0
        free.flags.writeable = False
        return Lattice(tuple(float(h) for h in prep.grid.levels), float(prep.grid.resolution),
                       (float(prep.grid.origin[0]), float(prep.grid.origin[1])), free, m, prep)

    return derived(world, "traffic-lattice", (m, res), build)
