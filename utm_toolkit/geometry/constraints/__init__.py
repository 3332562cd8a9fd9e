"""Airspace constraints: time-bounded restrictions (UAS geographical zones, F3548 constraint
references) in the world's frame, their readers, exact 4D queries, and volumes as obstacles.

- :mod:`.model`: :class:`Constraint`, :class:`ConstraintVolume`, :class:`Schedule`,
  :class:`ConstraintSet` (``at``, ``known_at``, ``restricting``, ``place``, the spatial index);
- :mod:`.readers`: :func:`read_constraints` (ED-269, F3548, GeoJSON, ``utm-constraints/1``);
- :mod:`.spacetime`: :class:`TimedPieces`, :func:`occupancy`, :func:`intrusions` (exact);
- :mod:`.obstacles`: :func:`constraint_world` (volumes as buildings of a derived World);
- :mod:`.timeutil`: the epoch, instants, durations, interval arithmetic.
"""

from __future__ import annotations

from .model import (
    Constraint,
    ConstraintSet,
    ConstraintVolume,
    Ground,
    Limit,
    Outline,
    Restriction,
    Schedule,
    VolumeRef,
    WeeklyPeriod,
    Window,
)
from .obstacles import constraint_world
from .readers import FORMATS, parse_constraints, read_constraints
from .spacetime import Intrusion, Occupancy, TimedPieces, intrusions, occupancy
from .timeutil import DEFAULT_EPOCH, parse_duration, parse_epoch, parse_instant

__all__ = [
    "DEFAULT_EPOCH", "FORMATS", "Constraint", "ConstraintSet", "ConstraintVolume", "Ground",
    "Intrusion", "Limit", "Occupancy", "Outline", "Restriction", "Schedule", "TimedPieces",
    "VolumeRef", "WeeklyPeriod", "Window", "constraint_world", "intrusions", "occupancy",
    "parse_constraints", "parse_duration", "parse_epoch", "parse_instant", "read_constraints",
]
