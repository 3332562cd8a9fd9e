"""utm_toolkit.sim: closed-loop flights of planned routes (reference, PID, CasADi dynamics)."""

from __future__ import annotations

from ..dynamics.quad import VehicleParams, list_vehicles, load_vehicle
from .flight import (
    CSV_COLUMNS,
    FlightResult,
    SimTrace,
    Trajectory,
    fly,
    read_trajectory_csv,
    simulate,
    write_trajectory_csv,
)
from .reference import RouteReference, distance_to_polyline

__all__ = [
    "CSV_COLUMNS",
    "FlightResult",
    "RouteReference",
    "SimTrace",
    "Trajectory",
    "VehicleParams",
    "distance_to_polyline",
    "fly",
    "list_vehicles",
    "load_vehicle",
    "read_trajectory_csv",
    "simulate",
    "write_trajectory_csv",
]
