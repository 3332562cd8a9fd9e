"""Demand: vertiports on free ground, the seeded generator, the demand CSV and bad input
(one-line errors naming the row and field)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from utm_toolkit.errors import InputError
from utm_toolkit.io.limits import MAX_FLIGHTS, MAX_SUMMED, MAX_VERTIPORTS, MIN_WEIGHT
from utm_toolkit.traffic.core import plan_traffic
from utm_toolkit.traffic.demand import (
    DEMAND_COLUMNS,
    Demand,
    FlightRequest,
    Vertiport,
    generate_demand,
    place_vertiports,
    read_demand,
    read_vertiports,
)
from utm_toolkit.traffic.lattice import build_lattice


def test_vertiports_on_free_ground_apart_and_seeded(world) -> None:  # type: ignore[no-untyped-def]
    lat = build_lattice(world, 2.0)
    ports = place_vertiports(lat, 8, seed=3, min_spacing_m=40.0)
    assert ports == place_vertiports(lat, 8, seed=3, min_spacing_m=40.0)
    assert ports != place_vertiports(lat, 8, seed=4, min_spacing_m=40.0)
    xy = np.array([(v.x, v.y) for v in ports])
    d = np.hypot(xy[:, None, 0] - xy[None, :, 0], xy[:, None, 1] - xy[None, :, 1])
    assert d[~np.eye(8, dtype=bool)].min() >= 40.0
    # every pad's column up to the top level keeps the margin: exact clearance >= 2 m
    top = lat.levels[-1]
    a = np.column_stack([xy, np.zeros(8)])
    b = np.column_stack([xy, np.full(8, top)])
    assert world.segments_clearance(a, b).min() >= 2.0
    with pytest.raises(InputError, match="only .* vertiports fit"):
        place_vertiports(lat, 500, seed=0, min_spacing_m=60.0)


def test_generator_counts_windows_priorities_and_seed(world) -> None:  # type: ignore[no-untyped-def]
    lat = build_lattice(world, 2.0)
    ports = place_vertiports(lat, 6, seed=0, min_spacing_m=40.0)
    d = generate_demand(ports, 400, 600.0, seed=1, priorities={0: 0.5, 3: 0.5})
    assert len(d) == 400 and d == generate_demand(ports, 400, 600.0, seed=1,
                                                  priorities={0: 0.5, 3: 0.5})
    t = np.array([f.requested_departure_s for f in d.flights])
    assert t.min() >= 0 and t.max() < 600 and np.all(np.diff(t) >= 0)
    assert {f.priority for f in d.flights} == {0, 3}
    assert all(f.start != f.goal for f in d.flights)
    share = np.mean([f.priority == 3 for f in d.flights])
    assert 0.4 < share < 0.6
    # Poisson: the count varies around rate * window, gaps are exponential
    counts = [len(generate_demand(ports, 200, 600.0, seed=s, arrivals="poisson"))
              for s in range(20)]
    assert 170 < np.mean(counts) < 230 and len(set(counts)) > 5
    p = generate_demand(ports, 2000, 600.0, seed=5, arrivals="poisson")
    gaps = np.diff([f.requested_departure_s for f in p.flights])
    assert np.mean(gaps) == pytest.approx(600.0 / 2000, rel=0.1)
    assert np.std(gaps) == pytest.approx(np.mean(gaps), rel=0.15)  # exponential: std = mean


def test_csv_round_trip(tmp_path, world) -> None:  # type: ignore[no-untyped-def]
    lat = build_lattice(world, 2.0)
    d = generate_demand(place_vertiports(lat, 5, 0, 40.0), 30, 100.0, seed=2)
    path = d.to_csv(tmp_path / "demand.csv")
    assert path.read_text().splitlines()[0] == ",".join(DEMAND_COLUMNS)
    back = read_demand(path)
    for a, b in zip(d.flights, back.flights, strict=True):
        assert a.flight_id == b.flight_id and a.priority == b.priority
        assert a.start == pytest.approx(b.start, abs=1e-6)
        assert a.requested_departure_s == pytest.approx(b.requested_departure_s, abs=1e-6)


def _write(tmp_path, header, rows):  # type: ignore[no-untyped-def]
    p = tmp_path / "d.csv"
    p.write_text("\n".join([",".join(header)] + [",".join(map(str, r)) for r in rows]) + "\n")
    return p


GOOD = ["F1", 0, -100, 100, 100, 5, 0]


@pytest.mark.parametrize("header, row, match", [
    (list(DEMAND_COLUMNS) + ["colour"], GOOD + ["red"], "unknown column 'colour'"),
    (list(DEMAND_COLUMNS[:-1]), GOOD[:-1], "missing column 'priority'"),
    (list(DEMAND_COLUMNS), ["F1", 0, -100, 100, 100, -3, 0],
     r"row 1 \(flight 'F1'\): requested_departure_s = -3.0 must be"),
    (list(DEMAND_COLUMNS), ["F1", 0, -100, 100, 100, "nan", 0],
     r"row 1 \(flight 'F1'\): requested_departure_s = nan"),
    (list(DEMAND_COLUMNS), ["F1", "x", -100, 100, 100, 5, 0],
     r"row 1 \(flight 'F1'\): start_x = 'x' is not a number"),
    (list(DEMAND_COLUMNS), ["F1", 0, -100, 100, 100, 5, 1.5],
     r"row 1 \(flight 'F1'\): priority = '1.5' must be an integer"),
])
def test_bad_demand_rows(tmp_path, header, row, match) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(InputError, match=match) as exc:
        read_demand(_write(tmp_path, header, [row]))
    assert "\n" not in str(exc.value)


def test_duplicate_ids_and_bad_places(tmp_path, world) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(InputError, match="row 2: flight_id 'F1' duplicates row 1"):
        read_demand(_write(tmp_path, DEMAND_COLUMNS, [GOOD, GOOD]))
    # a start inside a building (the block centred at (50, 50))
    d = Demand((FlightRequest("in", (50.0, 50.0), (100.0, 100.0), 0.0, 0, 7),))
    with pytest.raises(InputError, match=r"demand row 7 \(flight 'in'\): start \(50, 50\) is "
                                         r"inside building"):
        plan_traffic(world, d, "none")
    d = Demand((FlightRequest("out", (0.0, 0.0), (400.0, 0.0), 0.0, 0, 2),))
    with pytest.raises(InputError, match=r"row 2 \(flight 'out'\): goal \(400, 0\) is outside"):
        plan_traffic(world, d, "none")
    with pytest.raises(InputError, match="goal .* is the start"):
        Demand((FlightRequest("same", (0.0, 0.0), (0.0, 0.0), 0.0),))


def test_bad_parameters(world) -> None:  # type: ignore[no-untyped-def]
    d = Demand((FlightRequest("a", (0.0, -100.0), (0.0, 100.0), 0.0),))
    for sep in ((0.0, 10.0), (30.0, 0.0), (-1.0, 10.0)):
        with pytest.raises(InputError, match="separation"):
            plan_traffic(world, d, "deconflict", sep)
    with pytest.raises(InputError, match="maximum delay -1 must be"):
        plan_traffic(world, d, "deconflict", max_delay_s=-1)
    with pytest.raises(InputError, match="maximum delay nan"):
        plan_traffic(world, d, "deconflict", max_delay_s=math.nan)
    with pytest.raises(InputError, match="unknown traffic strategy 'zigzag'"):
        plan_traffic(world, d, "zigzag")
    with pytest.raises(InputError, match="option of strategy 'deconflict': 'warp'"):
        plan_traffic(world, d, "deconflict", strategy_options={"warp": 1})


def test_unplannable_flight_is_rejected_with_its_reason(world) -> None:  # type: ignore[no-untyped-def]
    # 1 m from the wall of the block centred (50, -50) (x in [35, 65]): outside it, but its
    # take-off column cannot keep a 2 m margin; the others still go
    flights = (FlightRequest("tight", (34.0, -50.0), (100.0, 100.0), 0.0, 0, 1),
               FlightRequest("fine", (0.0, -100.0), (0.0, 100.0), 0.0, 0, 2))
    res = plan_traffic(world, Demand(flights), "deconflict")
    assert res.outcome("tight").status == "rejected"
    why = res.outcome("tight").reason
    assert why.startswith("take-off at the start (34, -50, 0) cannot be joined")
    assert "its vertical leg to 30 m comes 1.00 m inside the margin" in why
    assert res.outcome("fine").status == "accepted"


def test_vertiport_file(tmp_path) -> None:  # type: ignore[no-untyped-def]
    p = tmp_path / "v.csv"
    p.write_text("name,x,y,weight\nA,0,-100,2\nB,0,100,1\n")
    ports = read_vertiports(p)
    assert [v.name for v in ports] == ["A", "B"] and ports[0].weight == 2.0
    p.write_text("name,x,y,height\nA,0,0,3\n")
    with pytest.raises(InputError, match="unknown column 'height'"):
        read_vertiports(p)
    p.write_text("name,x,y\nA,0,0\nA,1,1\n")
    with pytest.raises(InputError, match="row 2: name 'A' appears twice"):
        read_vertiports(p)


def _reference_pads(lat, n, seed, spacing):  # type: ignore[no-untyped-def]
    """The placement rule itself: free cells in the seeded order, each kept when no kept
    pad is closer than the spacing (every distance computed)."""
    cells = np.argwhere(lat.column_free(-1, lat.n_levels - 1))
    order = np.random.default_rng(seed).permutation(len(cells))
    xs, ys = lat.cell_center(cells[order, 0], cells[order, 1])
    kept: list[tuple[float, float]] = []
    for x, y in zip(xs.tolist(), ys.tolist(), strict=True):
        if all(np.hypot(px - x, py - y) >= spacing for px, py in kept):
            kept.append((x, y))
            if len(kept) == n:
                break
    return kept


@pytest.mark.parametrize(("n", "spacing"), [(8, 40.0), (60, 13.0), (300, 2.0), (40, 0.0),
                                            (25, 1e-6), (2000, 7.5)])
def test_vertiport_placement_is_the_greedy_rule(world, n, spacing) -> None:  # type: ignore[no-untyped-def]
    lat = build_lattice(world, 2.0)
    for seed in (0, 1):
        want = _reference_pads(lat, n, seed, spacing)
        if len(want) < n:
            with pytest.raises(InputError, match=f"only {len(want)} vertiports fit"):
                place_vertiports(lat, n, seed, spacing)
        else:
            got = place_vertiports(lat, n, seed, spacing)
            assert [(v.x, v.y) for v in got] == want


def test_vertiport_counts_and_spacings_past_the_caps(world) -> None:  # type: ignore[no-untyped-def]
    lat = build_lattice(world, 2.0)
    for n in (100_000, MAX_VERTIPORTS + 1, 1, True, 2.5):
        with pytest.raises(InputError, match=f"from 2 to {MAX_VERTIPORTS}"):
            place_vertiports(lat, n, 0, 0.0)  # type: ignore[arg-type]
    for spacing in (math.nan, math.inf, -1.0, 1e300):
        with pytest.raises(InputError, match="vertiport spacing"):
            place_vertiports(lat, 4, 0, spacing)


def test_weights_and_shares_whose_sums_would_overflow_are_refused(tmp_path) -> None:  # type: ignore[no-untyped-def]
    p = tmp_path / "v.csv"
    p.write_text("name,x,y,weight\nA,0,-100,1e308\nB,0,100,1e308\n")
    with pytest.raises(InputError, match=r"row 1: weight = '1e308': expected a number >= "
                                         r"1e-12 and <= 1e\+12"):
        read_vertiports(p)
    # at the caps the normalised weights and shares are finite and every flight is drawn
    heavy = (Vertiport("A", 0.0, -100.0, MAX_SUMMED), Vertiport("B", 0.0, 100.0, MAX_SUMMED),
             Vertiport("C", -100.0, 0.0, MIN_WEIGHT))
    d = generate_demand(heavy, 50, 60.0, priorities={0: MAX_SUMMED, 1: MAX_SUMMED})
    assert len(d) == 50 and {f.priority for f in d.flights} == {0, 1}
    for bad in ({0: 1e308, 1: 1e308}, {0: math.inf}, {0: 0.0}, {-1: 1.0}, {1001: 1.0}):
        with pytest.raises(InputError, match="priorit"):
            generate_demand(heavy, 5, 60.0, priorities=bad)
    for w in (1e308, 0.0, 5e-324, math.nan):
        with pytest.raises(InputError, match="vertiport 'A': weight"):
            generate_demand((Vertiport("A", 0.0, -100.0, w), *heavy[1:]), 5, 60.0)
    with pytest.raises(InputError, match="window"):
        generate_demand(heavy, 5, 1e300)


@pytest.mark.parametrize(("field", "value", "match"), [
    ("flight_id", '"' + "x" * 200_000 + '"', "row 1: longer than"),  # past csv's own limit
    ("flight_id", "x" * 257, "row 1: flight_id is 257 characters long; at most 256"),
    ("flight_id", "", "row 1: flight_id is empty"),
    ("start_x", "inf", "start_x = inf must be a finite number of metres"),
    ("goal_y", "1e300", "goal_y = 1e\\+300 must be a finite number of metres"),
    ("requested_departure_s", "1e300", "requested_departure_s = 1e\\+300 must be a finite "
                                       "number of seconds from 0 to 1e\\+07"),
    ("priority", "1001", "priority = '1001' must be an integer from 0 to 1000"),
    ("priority", "-1", "priority = '-1' must be an integer from 0 to 1000"),
    ("priority", "1e300", "priority = '1e300' must be an integer"),
])
def test_hostile_demand_fields_are_one_line(tmp_path, field, value, match) -> None:  # type: ignore[no-untyped-def]
    row = dict(zip(DEMAND_COLUMNS, map(str, GOOD), strict=True), **{field: value})
    p = tmp_path / "d.csv"
    p.write_text(",".join(DEMAND_COLUMNS) + "\n" + ",".join(row.values()) + "\n")
    with pytest.raises(InputError, match=match) as exc:
        read_demand(p)
    assert "\n" not in str(exc.value) and len(str(exc.value)) < 400


def test_demand_files_of_the_wrong_shape(tmp_path, world) -> None:  # type: ignore[no-untyped-def]
    p = tmp_path / "d.csv"
    header = ",".join(DEMAND_COLUMNS) + "\n"
    for text, match in (("", "is empty"), ("," * 1_000_000 + "\n", "header: longer than"),
                        (header + "F1,0,0\n", "row 1: 3 fields; expected 7"),
                        (header + "".join(f"F{i},0,-100,100,100,5,0\n"
                                          for i in range(MAX_FLIGHTS + 1)),
                         f"more than {MAX_FLIGHTS} rows")):
        p.write_text(text)
        with pytest.raises(InputError, match=match):
            read_demand(p)
    # a header alone is a demand of no flights: planned, nothing accepted
    p.write_text(header)
    d = read_demand(p)
    assert len(d) == 0 and plan_traffic(world, d, "none").metrics["flights_requested"] == 0


def test_vertiport_files_of_the_wrong_shape(tmp_path, world) -> None:  # type: ignore[no-untyped-def]
    p = tmp_path / "v.csv"
    for text, match in (("name,x,y\nA,1\nB,2,3\n", "row 1: 2 fields; expected 3"),
                        ("name,x\nA,1\n", "missing column 'y'"),
                        ("name,x,y\n,0,0\nB,1,1\n", "row 1: name is empty"),
                        ("name,x,y\nA,nan,0\nB,1,1\n", "row 1: x = 'nan': expected"),
                        ("name,x,y\n" + "".join(f"V{i},0,0\n" for i in range(10_001)),
                         "more than 10000 rows")):
        p.write_text(text)
        with pytest.raises(InputError, match=match):
            read_vertiports(p)
    # a vertiport off the world is named, not the first flight drawn from it
    p.write_text("name,x,y\nfar,500,500\nB,0,100\n")
    d = generate_demand(read_vertiports(p), 4, 60.0)
    with pytest.raises(InputError, match=r"vertiport 'far' \(500, 500\) is outside the world"):
        plan_traffic(world, d, "none")
