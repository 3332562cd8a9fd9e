"""The flight-level lattice traffic plans on: the free space's lattice of the world's flight
levels under the traffic's clearance model (:mod:`utm_toolkit.geometry.freespace`), the same
lattice ``astar3d`` searches for that world, margin or regulation and cell size, so a
traffic route is a route the grid planner could also have flown."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # pragma: no cover
    from ..geometry.clearance import ClearanceModel
    from ..geometry.freespace import Lattice
    from ..geometry.world import World


def traffic_model(world: World, margin_m: float = 0.0, regulation: Any = None
                  ) -> ClearanceModel:
    """The clearance model of traffic on ``world``: ``margin_m`` for every building, or a
    regulation profile's per-building margins, no-fly elements and zones (name, file or
    :class:`~utm_toolkit.geometry.regulations.Profile`)."""
    from ..geometry.clearance import ClearanceModel

    return ClearanceModel.for_world(world, margin_m, regulation)


def build_lattice(world: World, margin_m: float = 0.0, resolution_m: float = 0.0, *,
                  regulation: Any = None, cache_dir: str = "") -> Lattice:
    """The restricted flight-level lattice of ``world`` at ``margin_m`` (or under
    ``regulation``).

    ``resolution_m <= 0`` is the default cell size (1 m; a world too large for it is refused
    with the resolution that fits, never coarsened). Cached on the world per settings, and
    on disk when large (``cache_dir``: ``''`` = ``$UTM_CACHE_DIR`` or the default, ``'off'``).

    Raises
    ------
    InputError
        For a negative or non-finite margin, or an unknown regulation.
    ResourceError
        When the lattice does not fit the memory budget (naming the resolution that would).
    """
    from ..geometry.freespace.lattice import LatticeSpec, lattice_for

    model = traffic_model(world, margin_m, regulation)
    return lattice_for(world, model, LatticeSpec(resolution_m, tuple(world.levels), True,
                                                 cache=cache_dir))
