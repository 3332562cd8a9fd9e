"""Traffic on the one clearance model: the grid planners' endpoints (a vertiport is refused
only where no certified take-off or landing exists), per-building regulation margins,
no-fly elements and zones kept by every trajectory, exactly."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from utm_toolkit.cli import main
from utm_toolkit.geometry.building import Building
from utm_toolkit.geometry.clearance import ClearanceModel
from utm_toolkit.geometry.loaders import load_world
from utm_toolkit.geometry.world import World
from utm_toolkit.paper import paper_world_path
from utm_toolkit.traffic import (
    Demand,
    FlightRequest,
    Vertiport,
    build_lattice,
    generate_demand,
    place_vertiports,
    plan_traffic,
)

PROFILE = """format: utm-regulations/1
ceiling: {value: 400, unit: ft}
profiles:
  towers:
    title: towers need 12 m, buildings 3 m
    rules:
      - {element: "buildings", kinds: [building], distance: {value: 3, unit: m}, distance_m: 3}
      - {element: "towers", kinds: [tower], distance: {value: 12, unit: m}, distance_m: 12}
      - {element: "crowds", kinds: [crowd], no_fly: true}
"""


def _column_ports(world: World, n: int, clearance_m: float, seed: int = 1,
                  spacing_m: float = 20.0) -> list[Vertiport]:
    """Seeded pads whose vertical column from the ground to 120 m keeps ``clearance_m`` from
    every building, by exact segment distance (independent of the lattice)."""
    rng = np.random.default_rng(seed)
    b = world.bounds
    out: list[Vertiport] = []
    for _ in range(200_000):
        if len(out) == n:
            return out
        x, y = rng.uniform(b[0] + 5, b[3] - 5), rng.uniform(b[1] + 5, b[4] - 5)
        d = world.segments_clearance(np.array([[x, y, 0.0]]), np.array([[x, y, 120.0]]))[0]
        if d >= clearance_m and all(np.hypot(x - p.x, y - p.y) > spacing_m for p in out):
            out.append(Vertiport(f"v{len(out)}", float(x), float(y)))
    raise AssertionError("not enough free pads")


@pytest.mark.parametrize("source", ["city:3:500", "paper-sdf"])
def test_every_vertiport_whose_column_keeps_the_margin_is_accepted(source: str) -> None:
    """Pads whose exact column keeps margin + 1 m (many of them in cells the lattice
    restricts: the grid's cell slack) all take off and land: 100 % accepted under none, each
    trajectory certified exactly."""
    world = load_world(str(paper_world_path()) if source == "paper-sdf" else source)
    margin = 3.0
    ports = _column_ports(world, 6, margin + 1.0)
    lat = build_lattice(world, margin)
    cells = [lat.cell_of(p.x, p.y) for p in ports]
    restricted = sum(not lat.column_free(-1, 0)[iy, ix] for iy, ix in cells)
    demand = generate_demand(ports, 40, 600.0, 0)
    res = plan_traffic(world, demand, "none", margin_m=margin, intents=False)
    assert res.metrics["flights_accepted"] == 40, res.metrics["rejected_reasons"]
    for f in res.accepted:
        p = f.xyz
        assert float(world.segments_clearance(p[:-1], p[1:]).min()) >= margin - 1e-7
    if source == "paper-sdf":  # the dense paper city: the grid alone would refuse some
        assert restricted >= 1


def _towers_world() -> World:
    blocks = [Building.box(f"b{i}", (20, 20, 40), (x, y, 20))
              for i, (x, y) in enumerate([(-60, -60), (60, -60), (-60, 60), (60, 60), (0, 0)])]
    towers = [Building.box(f"t{i}", (6, 6, 110), (x, y, 55), kind="tower")
              for i, (x, y) in enumerate([(0, -60), (0, 60), (-60, 0), (60, 0)])]
    crowd = [Building.box("crowd", (30, 30, 1), (-100, 100, 0.5), kind="crowd")]
    return World(blocks + towers + crowd, (-130, -130, 0, 130, 130, 121.92),
                 (35.0, 45.0, 55.0))


@pytest.fixture()
def profile(tmp_path: Path) -> str:
    p = tmp_path / "regs.yaml"
    p.write_text(PROFILE)
    return str(p)


def test_each_building_keeps_its_own_margin_and_no_fly_is_never_overflown(profile: str
                                                                         ) -> None:
    w = _towers_world()
    model = ClearanceModel.for_world(w, 0.0, profile)
    assert sorted(set(model.margins.tolist())) == [0.0, 3.0, 12.0]
    ports = place_vertiports(build_lattice(w, 0.0, regulation=profile), 10, 2, 25.0)
    demand = generate_demand(ports, 40, 600.0, 3)
    res = plan_traffic(w, demand, "deconflict", (20.0, 8.0), margin_m=0.0,
                       regulation=profile)
    assert res.metrics["regulation"] == "towers" and res.metrics["margin_max_m"] == 12.0
    assert res.metrics["flights_accepted"] >= 36, res.metrics["rejected_reasons"]
    assert res.metrics["conflict_pairs"] == 0
    closest_block = np.inf
    for f in res.accepted:
        p = f.xyz
        for i, b in enumerate(w.buildings):
            d = float(w.subset([i]).route_clearance(p))
            if b.kind == "tower":
                assert d >= 12.0 - 1e-7, (f.request.flight_id, b.name, d)
            elif b.kind == "building":
                assert d >= 3.0 - 1e-7, (f.request.flight_id, b.name, d)
                closest_block = min(closest_block, d)
        # the crowd's column (x, y in [-115, -85] x [85, 115]) is never entered or overflown
        inside = (np.abs(p[:, 0] + 100) <= 15) & (np.abs(p[:, 1] - 100) <= 15)
        assert not inside.any()
        assert model.route_excess(p) >= -1e-7
    # buildings keep their own 3 m, not the towers' 12 m everywhere (another problem)
    assert closest_block < 12.0


def test_a_vertiport_refused_says_which_part_failed(profile: str) -> None:
    w = _towers_world()
    flights = (FlightRequest("near-tower", (0.0, -51.0), (100.0, -100.0), 0.0, 0, 1),
               FlightRequest("fine", (-100.0, -100.0), (100.0, -100.0), 0.0, 0, 2))
    res = plan_traffic(w, Demand(flights), "none", margin_m=0.0, regulation=profile)
    assert res.outcome("fine").accepted
    why = res.outcome("near-tower").reason
    assert why.startswith("take-off at the start (0, -51, 0) cannot be joined to the lattice")
    assert "inside the margin" in why


def test_helsinki_zones_are_avoided_under_brazil() -> None:
    """The shipped extract's populated areas are no-fly under brazil and its buildings keep
    30 m: every trajectory keeps the whole clearance model exactly."""
    w = load_world("helsinki")
    model = ClearanceModel.for_world(w, 0.0, "brazil")
    assert model.zones and model.zone_no_fly.all()
    ports = place_vertiports(build_lattice(w, 0.0, 2.0, regulation="brazil"), 10, 0, 60.0)
    res = plan_traffic(w, generate_demand(ports, 20, 600.0, 0), "deconflict",
                       margin_m=0.0, resolution_m=2.0, regulation="brazil", intents=False)
    assert res.metrics["flights_accepted"] == 20, res.metrics["rejected_reasons"]
    from shapely.geometry import LineString

    footprints = [z.ground_shape() for z in model.zones]
    for f in res.accepted:
        assert model.route_excess(f.xyz) >= -1e-7
        # no part of the flight's ground track over a populated area
        track = LineString(f.xyz[:, :2])
        assert not any(track.intersects(fp) for fp in footprints)


def test_cli_traffic_regulation(tmp_path: Path, profile: str,
                                capsys: pytest.CaptureFixture[str]) -> None:
    w = _towers_world()
    out = tmp_path / "out"
    demand = generate_demand(place_vertiports(build_lattice(w, 0.0, regulation=profile), 6,
                                              1, 25.0), 12, 300.0, 1)
    # the CLI loads the world from a file: an SDF export of this one
    from utm_toolkit.geometry.export import write_sdf

    sdf = tmp_path / "towers.world"
    write_sdf(sdf, w)
    demand.to_csv(tmp_path / "demand.csv")
    rc = main(["traffic", "--world", str(sdf), "--demand", str(tmp_path / "demand.csv"),
               "--margin", "0", "--regulation", profile, "--out", str(out), "--json"])
    assert rc == 0
    m = json.loads(capsys.readouterr().out)
    assert m["regulation"] == "towers" and m["flights_accepted"] >= 10
    assert m["min_excess_m"] >= 0
    rc = main(["traffic", "--world", str(sdf), "--demand", str(tmp_path / "demand.csv"),
               "--regulation", "no-such-profile"])
    assert rc == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "no-such-profile" in err
