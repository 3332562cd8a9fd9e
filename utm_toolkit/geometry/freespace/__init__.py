"""Free space of a World for planning, in one place: what every planner and traffic fly in.

- :mod:`.budget`: the planning raster (:func:`planning_grid`), its default cell size, the
  memory estimate and the one-line refusal of a raster that does not fit, a band's levels;
- :mod:`.lattice`: :class:`Lattice`, the raster restricted by the clearance model (node
  restrictions per level, level-change restrictions per column, padded copies, connected
  components), :func:`lattice_for` (a World's lattice under a clearance model, cached on the
  World and, when large, on disk) and :func:`prepare_lattice` (a given grid, or the paper's
  protocol);
- :mod:`.terminals`: the certified ways between a point and the lattice (:func:`terminals`,
  :func:`attach`) and the reason when there is none;
- :mod:`.traverse`: the compiled segment traversal of a level and the string pulling on it;
- :mod:`.cache`: the disk cache of large lattices.

The grid planners search the lattice, OMPL's lattice validity checks motions on it and
traffic routes flights on it, so a route any of them returns keeps the same margins.
"""

from __future__ import annotations

from ..._lazy import lazy_exports

_EXPORTS = {
    "DEFAULT_RESOLUTION_M": "budget",
    "DEFAULT_LEVELS": "budget",
    "band_levels": "budget",
    "check_planning_fits": "budget",
    "memory_limit_bytes": "budget",
    "planning_bytes": "budget",
    "planning_grid": "budget",
    "Lattice": "lattice",
    "LatticeSpec": "lattice",
    "lattice_for": "lattice",
    "pad_flat": "lattice",
    "prepare_lattice": "lattice",
    "Terminal": "terminals",
    "attach": "terminals",
    "terminals": "terminals",
    "refusal": "terminals",
}

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, globals())

__all__ = sorted(_EXPORTS)
