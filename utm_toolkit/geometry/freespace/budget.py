"""Planning rasters of a World and what they cost: the cell size, the memory estimate and the
refusal of a raster that does not fit, the band's vertical lattice.

A World is rasterised at :data:`DEFAULT_RESOLUTION_M` unless the user asks for another cell
size; it is never coarsened silently. :func:`check_planning_fits` estimates the raster and
lattice memory before anything is allocated and refuses in one line with the estimate and
the resolution that would fit.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from ..grid import OccupancyGrid
    from ..world import World

#: Cell size (m) of a World's planning raster unless the user asks for another.
DEFAULT_RESOLUTION_M = 1.0
#: Levels of the vertical lattice in band airspace, at most (automatic spacing).
BAND_LEVELS = 25
#: The paper's flight levels, for worlds and grids that do not declare any (m).
DEFAULT_LEVELS = (55.0, 65.0, 75.0, 85.0, 95.0, 105.0, 115.0)


def memory_limit_bytes() -> float:
    """What one planning grid and its lattice may take (bytes): the toolkit's memory budget
    (:func:`utm_toolkit.io.limits.memory_budget`: ``UTM_MEMORY_LIMIT``, 8 GB, at most 80 % of
    the physical memory and of what ``ulimit -v`` leaves)."""
    from ...io.limits import memory_budget

    return memory_budget()


def planning_bytes(world: World, resolution_m: float, n_levels: int, *, three_d: bool = True,
                   groups: int = 1) -> float:
    """Estimated peak memory (bytes) of rasterising ``world`` at ``resolution_m`` on
    ``n_levels`` levels and preparing its lattice (the search's own memory included).

    Per level and cell: the occupancy (1 byte) and its obstacle altitudes (2 float32) per
    group of obstacles sharing a margin, the node and level-change restrictions (2 bytes),
    the search's bit planes (about 2 bytes with the 3D event planes); per cell of one level
    the transient arrays of the distance transform (3 float64)."""
    from ...io.inputs import check_number
    from ...io.limits import MAX_RESOLUTION_M, MIN_RESOLUTION_M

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
    from ...errors import ResourceError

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


def band_levels(min_m: float, max_m: float, step_m: float, cell_m: float) -> tuple[float, ...]:
    """The vertical lattice of a band airspace ``[min_m, max_m]``: both ends included, evenly
    spaced at ``step_m`` or less (``step_m <= 0``: the band's height / (BAND_LEVELS - 1), at
    least ``cell_m``)."""
    height = max_m - min_m
    step = step_m if step_m > 0 else max(cell_m, height / (BAND_LEVELS - 1))
    n = max(2, int(math.ceil(height / step - 1e-9)) + 1)
    return tuple(float(v) for v in np.linspace(min_m, max_m, n))


def planning_grid(world: World, resolution_m: float = 0.0, *, paper: bool = False,
                  levels: tuple[float, ...] | None = None) -> OccupancyGrid:
    """The occupancy grid a World is planned on (``resolution_m <= 0``: the default cell
    size) at ``levels`` (default the world's flight levels), cached on the world.

    With a margin the grid must hold, at each level, every building that reaches the band
    between neighbouring levels (and at level 0 everything below it), since that is what
    :meth:`OccupancyGrid.clearance_mask` assumes (``vertical="band"``); the paper's protocol
    uses the 2D-map plugin's cross-sections instead.
    """
    from ..derived import derived
    from ..raster import rasterize

    res = float(resolution_m) if resolution_m > 0 else DEFAULT_RESOLUTION_M
    lv = tuple(levels) if levels else (tuple(world.levels) or DEFAULT_LEVELS)
    vertical = "section" if paper else "band"
    return derived(world, "planning-grid", (res, lv, vertical),
                   lambda: rasterize(world, lv, res, vertical=vertical))
