"""The ``network`` planner: registered like the others, its routes the shortest on the network
(against networkx on the same linked graph), certified, never shortened, on the network."""

from __future__ import annotations

import json
from pathlib import Path

import networkx as nx
import numpy as np
import pytest

from utm_toolkit.geometry.clearance import ClearanceModel
from utm_toolkit.geometry.loaders import load_world
from utm_toolkit.geometry.network import NetworkSpec, build_network, links, write_network
from utm_toolkit.geometry.network.model import VERTIPORT
from utm_toolkit.planners.base import Problem
from utm_toolkit.planners.network import GOAL, START
from utm_toolkit.planners.registry import available
from utm_toolkit.planners.run import plan


@pytest.fixture(scope="module")
def world() -> object:
    return load_world("city:1:400")


@pytest.fixture(scope="module")
def net_file(tmp_path_factory: pytest.TempPathFactory, world: object) -> Path:
    model = ClearanceModel.for_world(world, 2.0)  # type: ignore[arg-type]
    net = build_network(world, model, NetworkSpec(style="grid", spacing_m=40.0))  # type: ignore[arg-type]
    return write_network(tmp_path_factory.mktemp("net") / "grid.geojson", net)


def test_registered_through_entry_points() -> None:
    e = available()["network"]
    assert e.builtin and not e.cls.specs.shortens


# free ground of city:1:400 (vertiports `utm traffic` places there)
PAIRS = [((-34.5, -98.5), (135.5, 173.5)), ((-111.5, 190.5), (99.5, -29.5)),
         ((-195.5, -14.5), (185.5, 10.5)), ((-194.5, -92.5), (-16.5, 31.5))]


@pytest.mark.parametrize("start, goal", PAIRS)
def test_shortest_on_the_network_against_networkx(world: object, net_file: Path,
                                                  start: tuple, goal: tuple) -> None:
    from utm_toolkit.geometry.network import read_network

    problem = Problem((*start, 0.0), (*goal, 0.0), world=world, margin_m=2.0)  # type: ignore[arg-type]
    r = plan(problem, "network", network=str(net_file))
    assert r.solved, r.message
    assert r.min_clearance_m is not None and r.min_clearance_m >= 2.0 - 1e-6
    # the same linked graph, searched by networkx
    net = read_network(net_file, world)  # type: ignore[arg-type]
    model = problem.clearance
    spec = NetworkSpec(link_nodes=8)
    up = links(net, model, START[4:], *start, spec, descend=False)  # type: ignore[arg-type]
    down = links(net, model, GOAL[4:], *goal, spec, climb=False)  # type: ignore[arg-type]
    full = net.with_edges(up + down)
    g = nx.DiGraph()
    for e in range(full.n_edges):
        if e < net.n_edges and net.kinds[e] == VERTIPORT:
            continue
        u, v = full.node_ids[full.src[e]], full.node_ids[full.dst[e]]
        w = float(full.length_m[e])
        if not g.has_edge(u, v) or g[u][v]["weight"] > w:
            g.add_edge(u, v, weight=w)
    best = nx.dijkstra_path_length(g, START, GOAL)
    assert r.length_m == pytest.approx(best, rel=1e-9, abs=1e-6)
    # the route is the network's: every waypoint on a vertex of one of its edges
    pts = np.asarray(r.waypoints)
    verts = np.concatenate(full.geometry)
    d = np.min(np.linalg.norm(pts[:, None, :] - verts[None], axis=2), axis=1)
    assert d.max() < 1e-6
    assert r.info["route_edges"][0].startswith("v:@start:")


def test_unlinked_goal_is_no_path(world: object, net_file: Path) -> None:
    problem = Problem((-34.5, -98.5, 0.0), (135.5, 173.5, 0.0), world=world, margin_m=2.0)
    r = plan(problem, "network", network=str(net_file), link_radius_m=1.0)
    assert r.status.value == "no_path" and "keeps the margin" in r.message


def test_bad_network_file_is_one_line(tmp_path: Path, world: object) -> None:
    from utm_toolkit.errors import InputError

    p = tmp_path / "bad.geojson"
    p.write_text(json.dumps({"type": "FeatureCollection", "frame": "world", "features": [
        {"type": "Feature", "geometry": {"type": "LineString",
                                         "coordinates": [[0, 0, 55], [9, 0, 55]]},
         "properties": {"id": "e", "from": "a", "to": "b", "kind": "cruise", "capacity": 1,
                        "width_m": 3}}]}))
    problem = Problem((-34.5, -98.5, 0.0), (135.5, 173.5, 0.0), world=world, margin_m=2.0)
    with pytest.raises(InputError, match="dangling"):
        plan(problem, "network", network=str(p))
