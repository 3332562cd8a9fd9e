"""Constraint volumes as obstacles: a World whose buildings are the world's plus the chosen
volumes (grown by a buffer), so that every consumer of free space (the lattice, the
planners, their shortening and certification) avoids them exactly as it avoids buildings.

A polygon volume becomes a vertical prism from its (grown) lower to its upper limit, a circle
a vertical cylinder; an upper limit above the world's ceiling stops at the ceiling, a volume
entirely above the ceiling or outside the world's ground extent is left out. The derived
world is cached on the original (the one cache policy), keyed by the volumes, the buffer and
the levels, so the planners' lattices of it are built once.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

from .model import ConstraintSet, ConstraintVolume, VolumeRef

if TYPE_CHECKING:  # pragma: no cover
    from ..building import Building
    from ..world import World

#: The kind of a constraint's obstacle (what a regulation profile could refer to).
KIND = "constraint"
#: Thinnest obstacle (m) a volume becomes (a volume clipped to a sliver is left out).
MIN_THICKNESS_M = 1e-3


def volume_obstacle(v: ConstraintVolume, name: str, grow_m: float, ceiling_m: float
                    ) -> Building | None:
    """The obstacle of a placed volume grown by ``grow_m`` (m), clipped to
    ``[0, ceiling_m]``; None when nothing of it is left."""
    from ..building import Building

    g = v.grown(grow_m) if grow_m > 0 else v
    base = max(0.0, g.lower_m)
    top = min(g.upper_m, ceiling_m)
    if not math.isfinite(base) or not top - base > MIN_THICKNESS_M:
        return None
    s = g.shape
    assert s is not None
    if s.center is not None:
        b = Building.cylinder_building(name, s.radius_m, top - base,
                                       (s.center[0], s.center[1], 0.5 * (base + top)),
                                       kind=KIND)
    else:
        b = Building.prism(name, g.geometry, top - base, base, kind=KIND)
    return b


def constraint_world(world: World, constraints: ConstraintSet, refs: Sequence[VolumeRef],
                     grow_m: float = 0.0, levels: Sequence[float] | None = None) -> World:
    """``world`` with the volumes ``refs`` of the placed ``constraints`` as obstacles (grown
    by ``grow_m``), at ``levels`` (default the world's); the world itself when there are no
    volumes and no levels to change. Cached on ``world``."""
    from ..derived import derived
    from ..world import World

    keep = sorted(set(refs))
    lv = tuple(float(h) for h in levels) if levels is not None else None
    if not keep and lv is None:
        return world
    key = (constraints.digest, tuple(keep), float(grow_m), lv)

    def build() -> World:
        ceiling = float(world.bounds[5])
        extra = []
        for i, k in keep:
            c = constraints.constraints[i]
            b = volume_obstacle(c.volumes[k], f"{KIND}:{c.id}#{k}", grow_m, ceiling)
            if b is not None:
                extra.append(b)
        return World([*world.buildings, *extra], world.bounds,
                      world.levels if lv is None else lv, world.source, dict(world.meta),
                      world.georef, list(world.zones))

    return derived(world, "constraint-world", key, build)
