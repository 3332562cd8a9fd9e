"""The ``network`` planner: the shortest route on an air-route network.

The network is a file (``network=FILE``, :func:`~utm_toolkit.geometry.network.read_network`:
validated against the problem's world) or one generated for the world (``auto``, ``streets``,
``grid``; cached on the world), with the edges that do not keep the problem's clearance model
(margin or regulation, zones) closed. The start and the goal join it by certified legs (the
vertiport links of :func:`~utm_toolkit.geometry.network.links`: a column above the point to
a node's altitude, then a level leg to the node; to the ``link_nodes`` nearest nodes whose
leg keeps the margin), and the route is the shortest on that graph (Dijkstra over the
lightest edge of each node pair, by length). The route is the network's as it is: never
shortened (``specs.shortens`` is false), certified like every planner's.
"""

from __future__ import annotations

import time
from typing import ClassVar

import numpy as np

from .base import (
    NO_PATH,
    SOLVED,
    BasePlanner,
    Option,
    PlannerSpecs,
    PlanResult,
    Problem,
    Termination,
    route_length,
)

#: The ids of the two points a query links to the network.
START, GOAL = "pad:@start", "pad:@goal"


class NetworkPlanner(BasePlanner):
    """The shortest route on an air-route network between two linked points."""

    name: ClassVar[str] = "network"
    summary: ClassVar[str] = ("shortest route on an air-route network (-o network=FILE, or "
                              "streets/grid generated for the world)")
    options: ClassVar[tuple[Option, ...]] = (
        Option("network", str, "auto",
               "a network GeoJSON file (`utm network build`), or auto|streets|grid: "
               "generated for the world (streets for OpenStreetMap worlds, grid otherwise)"),
        Option("link_nodes", int, 8, "network positions the start and the goal are linked to "
                                     "(nearest whose leg keeps the margin)", min=1, max=50),
        Option("link_radius_m", float, 400.0, "farthest node a start or goal is linked to (m)",
               min=1.0, max=100_000.0),
    )
    specs: ClassVar[PlannerSpecs] = PlannerSpecs(
        deterministic=True, optimal="none", complete="none", airspaces=frozenset({"levels"}),
        needs_world=True, shortens=False)

    def plan(self, problem: Problem, termination: Termination | None = None) -> PlanResult:
        from dataclasses import replace

        from ..geometry.network import NetworkSpec, links, network_for
        from ..geometry.network.model import VERTIPORT
        from ..geometry.network.route import Router, route_points

        t0 = time.perf_counter()
        world, model = problem.world, problem.clearance
        assert world is not None and model is not None  # specs.needs_world: plan() checks
        resolved = network_for(world, model, str(self.config["network"]))
        net = resolved.network
        spec = replace(NetworkSpec(), link_nodes=int(self.config["link_nodes"]),
                       link_radius_m=float(self.config["link_radius_m"]))
        (sx, sy, sz), (gx, gy, gz) = problem.start, problem.goal
        up = links(net, model, START[4:], sx, sy, spec, descend=False, z=sz)
        down = links(net, model, GOAL[4:], gx, gy, spec, climb=False, z=gz)
        info = {"network": resolved.source, "edges": net.n_edges,
                "edges_closed_by_margin": resolved.closed_by_margin,
                "start_links": len(up), "goal_links": len(down)}

        def no_path(msg: str) -> PlanResult:
            return self.result(problem, NO_PATH, time_ms=(time.perf_counter() - t0) * 1e3,
                               message=msg, info=info)

        for what, legs in (("start", up), ("goal", down)):
            if not legs:
                return no_path(f"no leg from the {what} to a node within "
                               f"{spec.link_radius_m:g} m of the network keeps the margin")
        full = net.with_edges(up + down)
        # the network's own vertiport links are not flown through: a route does not land
        # on a pad on its way
        others = np.zeros(full.n_edges, bool)
        others[:net.n_edges] = net.kinds == VERTIPORT
        found = Router(full, exclude=others).route(full.node(START), full.node(GOAL))
        if found is None:
            return no_path("the start's and the goal's nodes are not connected on the "
                           "network")
        edges, _ = found
        pts = route_points(full, edges)
        info.update(route_edges=[full.edge_ids[e] for e in edges],
                    cruise_levels_m=sorted({float(full.geometry[e][0, 2]) for e in edges
                                            if full.kind_of(e) == "cruise"}))
        return self.result(problem, SOLVED, waypoints=tuple(map(tuple, pts)),
                           length_m=route_length(np.asarray(pts)),
                           time_ms=(time.perf_counter() - t0) * 1e3, info=info)
