"""utm-toolkit: plan and simulate drone routes through cities for UAS Traffic Management.

The public API, re-exported lazily so ``import utm_toolkit`` stays fast.
"""

from __future__ import annotations

from ._lazy import lazy_exports
from ._version import __version__ as __version__  # re-exported

_EXPORTS = {
    "UTMError": "errors",
    "InputError": "errors",
    "PlanningError": "errors",
    "InvalidEndpointError": "errors",
    "OccupancyGrid": "geometry.grid",
    "load_map_stack": "geometry.loaders.occupancy",
    "load_npy_grid": "geometry.loaders.occupancy",
    "load_grid": "geometry.loaders.occupancy",
    "save_map_stack": "geometry.loaders.occupancy",
    "Problem": "planners.base",
    "PlanResult": "planners.base",
    "Status": "planners.base",
    "Termination": "planners.base",
    "Option": "planners.base",
    "BasePlanner": "planners.base",
    "available_planners": "planners.registry:available",
    "make_planner": "planners.registry",
    "plan": "planners.run",
    "plan_timed": "planners.timed",
    "read_constraints": "geometry.constraints",
    "ConstraintSet": "geometry.constraints",
    "paper_maps_dir": "paper",
    "paper_world_path": "paper",
    "reproduce_paper": "paper",
    "World": "geometry.world",
    "Building": "geometry.building",
    "load_world": "geometry.loaders",
    "load_source": "geometry.loaders",
    "world_from_grid": "geometry.world",
    "rasterize": "geometry.raster",
    "generate_city": "geometry.loaders.city",
    "city_path": "geometry.loaders.osm",
    "Georef": "geometry.georef",
    "WorldSummary": "geometry.world",
    "LoadReport": "geometry.world",
    "write_sdf": "geometry.export",
    "write_glb": "geometry.export",
    "write_world_geojson": "geometry.export",
    "route_geojson": "geometry.export",
    "margin_for": "geometry.regulations",
    "get_profile": "geometry.regulations",
    "list_profiles": "geometry.regulations",
    "certify": "planners.certify",
    "fly": "sim",
    "Controller": "control",
    "Setpoint": "control",
    "CascadedPID": "control",
    "FlightResult": "sim",
    "load_vehicle": "sim",
    "list_vehicles": "sim",
    "write_trajectory_csv": "sim",
    "read_trajectory_csv": "sim",
    "show": "viz",
    "export_html": "viz",
    "build_scene": "viz",
    "compare": "compare",
    "Scenario": "compare",
    "random_pairs": "compare",
    "plan_traffic": "traffic.core",
    "TrafficResult": "traffic.core",
    "fly_traffic": "traffic.fly",
}


__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, globals())

__all__ = sorted(_EXPORTS)
