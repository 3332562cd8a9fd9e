"""OMPL's geometric planners behind the planner protocol (``ompl`` imported lazily).

Every geometric planner the installed ``ompl`` package binds among :data:`OMPL_PLANNERS` is
a planner class named after the OMPL class in lower case (``rrtconnect``, ``bitstar``, ...).
:func:`available_planners` is the registry's entry point: it returns ``[]`` when ``ompl``
does not import, and :func:`ompl_unavailable_reason` says why.

- :mod:`.planner`: the planner classes: posing a problem (flight levels in 2D, a band in
  3D, vertical columns to the ground), solving, certifying and repairing the route;
- :mod:`.validity`: how states and motions are checked, field or lattice, behind one
  interface (option ``validity``);
- :mod:`.field`: the excess field of field validity;
- :mod:`.fork`: crash isolation and parallel flight levels in forked processes.
"""

from __future__ import annotations

from .planner import (
    OMPL_PLANNERS,
    OMPLPlanner,
    available_planners,
    ompl_unavailable_reason,
)

__all__ = ["OMPL_PLANNERS", "OMPLPlanner", "available_planners", "ompl_unavailable_reason"]
