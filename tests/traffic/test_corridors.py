"""The ``corridors`` strategy: the capacity rule (against brute force, and counted again from
the flown trajectories), separation, trajectories on the network's edges, and a prohibited
volume closing the edges it touches while active."""

from __future__ import annotations

import json
import random
from pathlib import Path

import numpy as np
import pytest

from utm_toolkit.geometry.clearance import ClearanceModel
from utm_toolkit.geometry.loaders import load_world
from utm_toolkit.geometry.network import NetworkSpec, build_network, read_network, write_network
from utm_toolkit.traffic.core import plan_traffic
from utm_toolkit.traffic.demand import generate_demand, place_vertiports
from utm_toolkit.traffic.lattice import build_lattice
from utm_toolkit.traffic.network import earliest, occupancy_forbidden, peak_occupancy
from utm_toolkit.traffic.strategies import available


def test_registered() -> None:
    e = available()["corridors"]
    assert e.builtin and e.cls.separates


@pytest.mark.parametrize("seed", range(6))
def test_occupancy_forbidden_against_brute_force(seed: int) -> None:
    rng = random.Random(seed)
    spans = []
    for _ in range(rng.randrange(1, 9)):
        s = rng.uniform(0, 100)
        spans.append((s, s + rng.uniform(1, 30)))
    a, b = 5.0, 5.0 + rng.uniform(1, 20)
    cap = rng.randrange(1, 4)
    bad = occupancy_forbidden(spans, a, b, cap)
    for tau in np.linspace(-60, 140, 2001):
        s, f = tau + a, tau + b
        # the edge holds the others overlapping [s, f] and this one: over capacity?
        inside = [iv for iv in spans if iv[0] < f and s < iv[1]]
        over = peak_occupancy([*inside, (s, f)]) > cap
        flagged = any(lo < tau < hi for lo, hi in bad)
        on_edge = any(abs(tau - lo) < 1e-9 or abs(tau - hi) < 1e-9 for lo, hi in bad)
        if not on_edge:
            assert flagged == over, (tau, spans, a, b, cap, bad)


def test_earliest_skips_closed_intervals() -> None:
    assert earliest(0.0, 10.0, []) == 0.0
    t = earliest(0.0, 10.0, [(-1.0, 2.0), (1.5, 4.0), (6.0, 7.0)])
    assert t is not None and 4.0 < t < 4.001
    assert earliest(0.0, 10.0, [(-1.0, 11.0)]) is None


@pytest.fixture(scope="module")
def setting(tmp_path_factory: pytest.TempPathFactory) -> dict:
    world = load_world("city:1:400")
    model = ClearanceModel.for_world(world, 2.0)
    # a tight network: few lanes, one drone per 60 m of edge
    net = build_network(world, model, NetworkSpec(style="grid", spacing_m=50.0,
                                                  headway_m=60.0))
    d = tmp_path_factory.mktemp("corr")
    path = write_network(d / "grid.geojson", net)
    ports = place_vertiports(build_lattice(world, 2.0), 6, 0, 60.0)
    demand = generate_demand(ports, 40, 240.0, seed=3)
    return {"world": world, "file": path, "demand": demand, "dir": d}


def _run(setting: dict, **opts: str) -> object:
    return plan_traffic(setting["world"], setting["demand"], "corridors",
                        strategy_options={"network": str(setting["file"]), **opts},
                        max_delay_s=900.0)


def test_capacity_separation_and_tracks(setting: dict) -> None:
    r = _run(setting)
    m = r.metrics  # type: ignore[attr-defined]
    assert m["flights_accepted"] >= 20
    assert m["los_events"] == 0 and m["intent_conflict_pairs"] == 0
    assert m["network_edges_over_capacity"] == 0
    assert m["network_offtrack_max_m"] == 0.0
    assert m["min_excess_m"] >= -1e-6
    net = read_network(setting["file"], setting["world"])
    # counted again from the trajectories: at sampled instants, the drones inside each
    # edge's polyline (away from its end nodes) never exceed its capacity
    acc = list(r.accepted)  # type: ignore[attr-defined]
    t0 = min(o.departure_s for o in acc)
    t1 = max(o.arrival_s for o in acc)
    A = np.concatenate([g[:-1] for g in net.geometry])
    B = np.concatenate([g[1:] for g in net.geometry])
    seg_edge = np.repeat(np.arange(net.n_edges), [len(g) - 1 for g in net.geometry])
    ends = np.concatenate([net.nodes[net.src], net.nodes[net.dst]])
    D = B - A
    DD = np.maximum((D * D).sum(axis=1), 1e-18)
    worst = 0
    for t in np.arange(t0 + 0.123, t1, 0.5):
        live = [o for o in acc if o.departure_s < t < o.arrival_s]
        if len(live) < 2:
            continue
        P = np.array([o.plan.position([t])[0] for o in live])
        u = np.clip(((P[:, None] - A[None]) * D[None]).sum(axis=2) / DD[None], 0, 1)
        dist = np.linalg.norm(P[:, None] - (A[None] + u[..., None] * D[None]), axis=2)
        away = np.min(np.linalg.norm(P[:, None] - ends[None], axis=2), axis=1) > 0.5
        for i in np.flatnonzero(away):
            on = np.unique(seg_edge[dist[i] < 1e-6])
            for e in on:
                n = int(np.sum(np.any(dist[:, seg_edge == e] < 1e-6, axis=1) & away))
                worst = max(worst, n - int(net.capacity[e]))
    assert worst <= 0


def test_a_prohibited_volume_closes_its_edges(setting: dict) -> None:
    base = _run(setting)
    # a prohibited column over the middle of the city for the whole traffic
    doc = {"format": "utm-constraints/1", "constraints": [
        {"id": "closed", "restriction": "prohibited",
         "volumes": [{"outline_polygon": [[-60, -60], [60, -60], [60, 60], [-60, 60]],
                      "altitude_lower": 0, "altitude_upper": 200,
                      "time_start": 0, "time_end": 3600}]}]}
    p = Path(setting["dir"]) / "closed.json"
    p.write_text(json.dumps(doc))
    r = _run(setting, constraints=str(p))
    m = r.metrics  # type: ignore[attr-defined]
    assert m["network_edges_closed_by_constraints"] > 0
    assert m["los_events"] == 0
    for o in r.accepted:  # type: ignore[attr-defined]
        xy = o.xyz[:, :2]
        inside = (np.abs(xy[:, 0]) < 60 - 2.0) & (np.abs(xy[:, 1]) < 60 - 2.0)
        assert not inside.any(), o.request.flight_id
    used = sum(1 for o in base.accepted  # type: ignore[attr-defined]
               if ((np.abs(o.xyz[:, 0]) < 58) & (np.abs(o.xyz[:, 1]) < 58)).any())
    assert used > 0  # the volume was in the way without it
