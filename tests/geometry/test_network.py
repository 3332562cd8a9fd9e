"""Air-route networks: the generator's certification (exact clearance per edge, widths,
capacities, no dangling edge), heading-allocated layers, files written and read back."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from utm_toolkit.errors import InputError, WorldError
from utm_toolkit.geometry.clearance import ClearanceModel
from utm_toolkit.geometry.loaders import load_world
from utm_toolkit.geometry.network import (
    NetworkFileError,
    NetworkSpec,
    build_network,
    edges_touching,
    read_network,
    write_network,
)
from utm_toolkit.geometry.network.build import Layers, heading_deg
from utm_toolkit.geometry.network.model import CRUISE, TRANSITION, VERTIPORT


@pytest.fixture(scope="module")
def city() -> object:
    return load_world("city:1:600")


@pytest.fixture(scope="module")
def grid_net(city: object) -> object:
    model = ClearanceModel.for_world(city, 2.0)  # type: ignore[arg-type]
    pads = [("p1", -250.0, -250.0), ("p2", 250.0, 250.0)]
    return build_network(city, model, NetworkSpec(style="grid"), pads)  # type: ignore[arg-type]


def _independent_excess(world: object, net: object, margin: float) -> np.ndarray:
    """Per edge, the smallest segment clearance to the buildings minus the margin (FCL
    distances through the World, not the clearance model)."""
    out = []
    for g in net.geometry:  # type: ignore[attr-defined]
        d = world.segments_clearance(g[:-1], g[1:])  # type: ignore[attr-defined]
        out.append(float(np.min(d)) - margin)
    return np.asarray(out)


def test_grid_edges_keep_the_margin_and_their_width(city: object, grid_net: object) -> None:
    net = grid_net
    ex = _independent_excess(city, net, 2.0)
    assert net.n_edges > 1000  # type: ignore[attr-defined]
    assert ex.min() >= -1e-6
    # the width is the corridor that keeps the margin: half of it within the excess
    assert np.all(net.width_m / 2 <= ex + 1e-6)  # type: ignore[attr-defined]
    cruise = net.kinds == CRUISE  # type: ignore[attr-defined]
    assert np.all(net.width_m[cruise] >= 2.0 - 1e-9)  # type: ignore[attr-defined]
    assert net.capacity.min() >= 1  # type: ignore[attr-defined]
    L = net.length_m  # type: ignore[attr-defined]
    assert np.array_equal(net.capacity[cruise],  # type: ignore[attr-defined]
                          np.maximum(1, np.floor(L[cruise] / 30.0 + 1e-9)).astype(int))
    assert net.largest_component_share() >= 0.9  # type: ignore[attr-defined]


def test_no_dangling_edge_and_pads_linked(grid_net: object) -> None:
    net = grid_net
    n_in = np.bincount(net.dst, minlength=net.n_nodes)  # type: ignore[attr-defined]
    n_out = np.bincount(net.src, minlength=net.n_nodes)  # type: ignore[attr-defined]
    air = net.nodes[:, 2] > 0  # type: ignore[attr-defined]
    assert np.all(n_in[air] > 0) and np.all(n_out[air] > 0)
    pads = {net.node_ids[i] for i in net.pads}  # type: ignore[attr-defined]
    assert pads == {"pad:p1", "pad:p2"}
    v = np.flatnonzero(net.kinds == VERTIPORT)  # type: ignore[attr-defined]
    assert len(v) >= 4
    for e in v:  # a column above the pad, then a level leg
        g = net.geometry[e]  # type: ignore[attr-defined]
        ground = g[0] if g[0, 2] == 0 else g[-1]
        assert ground[2] == 0 and len(g) in (2, 3)


def test_cruise_layers_by_heading_and_transitions_vertical(grid_net: object) -> None:
    net = grid_net
    layers = Layers.of(net.meta["levels_m"])  # type: ignore[attr-defined]
    for e in np.flatnonzero(net.kinds == CRUISE):  # type: ignore[attr-defined]
        g = net.geometry[e]  # type: ignore[attr-defined]
        assert np.ptp(g[:, 2]) == 0
        assert g[0, 2] == layers.altitude(heading_deg(g[0, :2], g[-1, :2]))
    # opposite headings never share a layer
    h = np.array([0.0, 90.0, 180.0, 270.0])
    z = layers.altitude(h)
    assert z[0] != z[2] and z[1] != z[3]
    for e in np.flatnonzero(net.kinds == TRANSITION):  # type: ignore[attr-defined]
        g = net.geometry[e]  # type: ignore[attr-defined]
        assert np.allclose(g[0, :2], g[-1, :2]) and g[0, 2] != g[-1, 2]


def test_a_regulation_zone_closes_edges(city: object) -> None:
    plain = ClearanceModel.for_world(city, 2.0)  # type: ignore[arg-type]
    larger = ClearanceModel.for_world(city, 8.0)  # type: ignore[arg-type]
    spec = NetworkSpec(style="grid", spacing_m=25.0)
    a = build_network(city, plain, spec)  # type: ignore[arg-type]
    b = build_network(city, larger, spec)  # type: ignore[arg-type]
    assert b.n_edges < a.n_edges
    assert _independent_excess(city, b, 8.0).min() >= -1e-6


def test_file_round_trip_world_frame(tmp_path: Path, city: object, grid_net: object) -> None:
    p = write_network(tmp_path / "n.geojson", grid_net)  # type: ignore[arg-type]
    doc = json.loads(p.read_text())
    assert doc["frame"] == "world" and doc["type"] == "FeatureCollection"
    props = doc["features"][0]["properties"]
    assert {"id", "from", "to", "kind", "capacity", "width_m"} <= set(props)
    back = read_network(p, city)  # type: ignore[arg-type]
    assert back.edge_ids == grid_net.edge_ids  # type: ignore[attr-defined]
    assert np.array_equal(back.capacity, grid_net.capacity)  # type: ignore[attr-defined]
    for g0, g1 in zip(back.geometry, grid_net.geometry, strict=True):  # type: ignore[attr-defined]
        assert np.allclose(g0, g1)


def _doc(features: list[dict]) -> dict:
    return {"type": "FeatureCollection", "frame": "world", "features": features}


def _edge(eid: str, a: str, b: str, pts: list, capacity: object = 1) -> dict:
    return {"type": "Feature", "geometry": {"type": "LineString", "coordinates": pts},
            "properties": {"id": eid, "from": a, "to": b, "kind": "cruise",
                           "capacity": capacity, "width_m": 4.0}}


@pytest.mark.parametrize("features, needle", [
    ([_edge("e1", "A", "B", [[0, 0, 55], [50, 0, 55]])], "dangling"),
    ([_edge("e1", "A", "B", [[0, 0, 55], [50, 0, 55]]),
      _edge("e2", "B", "A", [[50, 0, 55], [0, 0, 55]], capacity=-3)], "capacity -3"),
    ([_edge("e1", "A", "B", [[0, 0, 55], [50, 0, 55]]),
      _edge("e2", "B", "A", [[51, 0, 55], [0, 0, 55]])], "node 'B' is at"),
])
def test_bad_files_name_the_edge(tmp_path: Path, features: list, needle: str) -> None:
    p = tmp_path / "bad.geojson"
    p.write_text(json.dumps(_doc(features)))
    with pytest.raises(NetworkFileError) as ei:
        read_network(p)
    msg = str(ei.value)
    assert needle in msg and str(p) in msg and "\n" not in msg


def test_an_edge_through_a_building_is_refused(tmp_path: Path, city: object) -> None:
    b = city.buildings[len(city.buildings) // 2]  # type: ignore[attr-defined]
    lo, hi = b.bounds
    c = (lo + hi) / 2
    a, z = [c[0] - 8, c[1], 1.0], [c[0] + 8, c[1], 1.0]
    p = tmp_path / "thru.geojson"
    p.write_text(json.dumps(_doc([_edge("e1", "A", "B", [a, z]), _edge("e2", "B", "A", [z, a])])))
    read_network(p)  # without a world nothing says where the buildings are
    with pytest.raises(NetworkFileError, match=f"passes through building '{b.name}'"):
        read_network(p, city)  # type: ignore[arg-type]


def test_streets_need_an_osm_world(city: object) -> None:
    with pytest.raises(WorldError, match="has no streets"):
        build_network(city, ClearanceModel.for_world(city, 2.0),  # type: ignore[arg-type]
                      NetworkSpec(style="streets"))


def test_spec_checks_numbers() -> None:
    with pytest.raises(InputError, match="headway_m"):
        NetworkSpec(headway_m=-1)
    with pytest.raises(InputError, match="style"):
        NetworkSpec(style="tubes")


def test_edges_touching_a_volume(grid_net: object) -> None:
    net = grid_net
    e = int(np.flatnonzero(net.kinds == CRUISE)[0])  # type: ignore[attr-defined]
    g = net.geometry[e]  # type: ignore[attr-defined]
    mid = g[:2].mean(axis=0)
    box = np.array([[mid[0] - 1, mid[1] - 1], [mid[0] + 1, mid[1] - 1],
                    [mid[0] + 1, mid[1] + 1], [mid[0] - 1, mid[1] + 1]])
    hit = edges_touching(net, box, g[0, 2] - 1, g[0, 2] + 1)  # type: ignore[arg-type]
    assert net.edge_ids[e] in hit  # type: ignore[attr-defined]
    assert not edges_touching(net, box, 500.0, 600.0)  # type: ignore[arg-type]


@pytest.mark.slow
def test_helsinki_streets(tmp_path: Path) -> None:
    from utm_toolkit.geometry.loaders.highways import read_streets

    world = load_world("helsinki")
    model = ClearanceModel.for_world(world, 2.0)
    net = build_network(world, model, NetworkSpec(style="streets"))
    assert _independent_excess(world, net, 2.0).min() >= -1e-6
    assert net.largest_component_share() >= 0.9
    # cruise edges on streets: every vertex within merge + simplify distance of a street way
    import shapely

    ways = read_streets("helsinki")
    lines = []
    for w in ways:
        x, y = world.georef.to_local(w.lon, w.lat)  # type: ignore[union-attr]
        lines.append(shapely.LineString(np.column_stack([x, y])))
    streets = shapely.union_all(lines)
    cruise = np.concatenate([g[:, :2] for g, k in zip(net.geometry, net.kinds, strict=True)
                             if k == CRUISE])
    d = shapely.distance(streets, shapely.points(cruise))
    assert float(np.max(d)) <= net.meta.get("merge_m", 10.0) + 4.0 + 1e-6
    p = write_network(tmp_path / "h.geojson", net, world.georef)
    doc = json.loads(p.read_text())
    assert "frame" not in doc and abs(doc["features"][0]["geometry"]["coordinates"][0][0]
                                      - 24.9) < 0.5  # WGS84 longitude in Helsinki
    back = read_network(p, world)
    assert back.n_edges == net.n_edges
    assert max(float(np.abs(a - b).max()) for a, b in zip(back.geometry, net.geometry,
                                                           strict=True)) < 1e-3
