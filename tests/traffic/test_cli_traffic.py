"""`utm traffic` end to end: result files with the contract's columns, JSON metrics, a demand
file, flying and the scene, and bad input as a one-line error with status 2."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from utm_toolkit.cli import main
from utm_toolkit.traffic.core import FLIGHT_COLUMNS, read_trajectories_csv
from utm_toolkit.traffic.separation import detect_conflicts

BASE = ["traffic", "--world", "city:1:400", "--vertiports", "8", "--flights", "24",
        "--window", "120"]
DESIGN_FLIGHT_COLUMNS = ("flight_id", "start_x", "start_y", "goal_x", "goal_y", "priority",
                         "requested_departure_s", "departure_s", "arrival_s", "delay_s",
                         "length_m", "status")


def test_out_dir_and_json(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "run"
    assert main(BASE + ["--out", str(out), "--json"]) == 0
    m = json.loads(capsys.readouterr().out)
    for key in ("flights_requested", "flights_accepted", "flights_rejected", "conflict_pairs",
                "los_events", "min_separation_m", "delay_mean_s", "delay_p95_s",
                "delay_max_s", "extra_distance_mean_m", "planning_time_s",
                "planning_time_per_flight_ms", "throughput_per_h",
                "unmanaged_conflict_pairs", "conflict_pairs_removed", "intent_conflict_pairs"):
        assert key in m, key
    assert m["flights_requested"] == 24 and m["conflict_pairs"] == 0
    with (out / "flights.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert tuple(rows[0].keys())[: len(DESIGN_FLIGHT_COLUMNS)] == DESIGN_FLIGHT_COLUMNS
    assert tuple(rows[0].keys()) == FLIGHT_COLUMNS and len(rows) == 24
    assert {r["status"] for r in rows} <= {"accepted", "rejected"}
    traj = read_trajectories_csv(out / "trajectories.csv")
    assert len(traj) == m["flights_accepted"]
    assert detect_conflicts(traj, 30.0, 10.0).conflict_pairs == 0
    intents = json.loads((out / "intents.json").read_text())
    vol = intents["intents"][0]["volumes"][0]
    assert {"volume", "time_start", "time_end"} <= set(vol)
    assert {"altitude_lower", "altitude_upper"} <= set(vol["volume"])
    assert json.loads((out / "metrics.json").read_text())["flights_accepted"] == \
        m["flights_accepted"]
    assert (out / "vertiports.csv").read_text().startswith("name,x,y,weight")


def test_demand_file_with_none_and_a_rejection(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    demand = tmp_path / "d.csv"
    assert main(BASE + ["--write-demand", str(demand), "--strategy", "none", "--json"]) == 0
    first = json.loads(capsys.readouterr().out)
    assert first["conflict_pairs"] == first["unmanaged_conflict_pairs"]
    # the same demand from the file gives the same result
    assert main(["traffic", "--world", "city:1:400", "--demand", str(demand), "--strategy",
                 "none", "--json"]) == 0
    again = json.loads(capsys.readouterr().out)
    assert again["conflict_pairs"] == first["conflict_pairs"]
    assert again["flights_accepted"] == 24


@pytest.mark.parametrize("extra, match", [
    (["--separation", "0,10"], "horizontal separation H 0.0 must be"),
    (["--separation", "30"], "separation"),
    (["--max-delay", "-5"], "--max-delay -5.0: expected a number of s >= 0"),
    (["--strategy", "warp"], "unknown traffic strategy 'warp'"),
    (["-o", "hover=maybe"], "'hover' of strategy 'deconflict': 'maybe' is not a boolean"),
    (["--vertiports", "1"], "--vertiports '1': expected a number of vertiports from 2 to"),
    # a count past the cap is refused before the lattice is built or any pad is placed
    (["--vertiports", "100000", "--vertiport-spacing", "0"],
     "--vertiports '100000': expected a number of vertiports from 2 to 10000"),
    # shares whose sum overflows, and a class given twice
    (["--priorities", "0:1e308,1:1e308"], "--priorities '0:1e308,1:1e308': expected"),
    (["--priorities", "0:0.5,0:0.5"], "each once"),
    (["--resolution", "1e-310"], "--resolution 1e-310: expected 0 (automatic) or a number"),
])
def test_bad_options_exit_2_with_one_line(extra, match, capsys) -> None:  # type: ignore[no-untyped-def]
    assert main(BASE + extra) == 2
    err = capsys.readouterr().err
    assert err.startswith("utm traffic: error: ") and err.count("\n") == 1
    assert match in err


def test_bad_demand_file(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    demand = tmp_path / "d.csv"
    demand.write_text("flight_id,start_x,start_y,goal_x,goal_y,requested_departure_s,priority\n"
                      "A,0,0,100,100,5,0\nA,0,0,100,100,6,0\n")
    assert main(["traffic", "--world", "city:1:400", "--demand", str(demand)]) == 2
    err = capsys.readouterr().err
    assert "row 2: flight_id 'A' duplicates row 1" in err and err.count("\n") == 1


@pytest.fixture(scope="module")
def envelope_file(tmp_path_factory) -> str:  # type: ignore[no-untyped-def]
    """A small measured envelope (few runs: the tests' time), written by the command."""
    path = tmp_path_factory.mktemp("env") / "ardrone2.json"
    assert main(["vehicle", "envelope", "ardrone2", "--wind", "0,4", "--runs", "3",
                 "--landings", "4", "--out", str(path)]) == 0
    return str(path)


def test_vehicle_envelope_file(envelope_file, capsys) -> None:  # type: ignore[no-untyped-def]
    from utm_toolkit.sim.envelope import read_envelopes

    envs = read_envelopes(envelope_file)
    assert [e.wind_m_s for e in envs] == [0.0, 4.0]
    assert envs[0].horizontal_m < envs[1].horizontal_m
    assert envs[1].cruise_speed_m_s < envs[0].cruise_speed_m_s  # slower in wind
    assert all(e.quantile == 0.999 and e.runs == 3 and e.landings == 4 for e in envs)
    assert main(["vehicle", "list"]) == 0
    assert "ardrone2" in capsys.readouterr().out


def test_fly_png_html_and_listing(tmp_path, capsys, envelope_file) -> None:  # type: ignore[no-untyped-def]
    assert main(["traffic", "--list-strategies"]) == 0
    assert "deconflict" in capsys.readouterr().out
    png, html = tmp_path / "f.png", tmp_path / "s.html"
    args = ["traffic", "--world", "city:1:400", "--vertiports", "6", "--flights", "6",
            "--window", "60", "--fly", "--envelope", envelope_file, "--png", str(png),
            "--html", str(html), "--intents", "2", "--out", str(tmp_path / "o")]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "flown" in out and "landed" in out and "conformance" in out
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert html.read_text().startswith("<!DOCTYPE html>")
    m = json.loads((tmp_path / "o" / "metrics.json").read_text())
    assert m["flown_landed"] == m["flights_accepted"]
    assert m["flown_conflict_pairs"] == 0


def test_robust_traffic_in_wind_end_to_end(tmp_path, capsys, envelope_file) -> None:  # type: ignore[no-untyped-def]
    """--fly --wind with an envelope: robust plan, flown.csv within its contract, the
    flown columns of flights.csv, F3548 intents on a given georeference and epoch."""
    from implicitdict import ImplicitDict
    from uas_standards.astm.f3548.v21.api import Volume4D

    out = tmp_path / "o"
    assert main(BASE + ["--fly", "--wind", "4,0,0", "--envelope", envelope_file,
                        "--georef", "60.17,24.94", "--epoch", "2026-06-01T08:00:00Z",
                        "--out", str(out), "--json"]) == 0
    m = json.loads(capsys.readouterr().out)
    assert m["envelope"]["wind_m_s"] == 4.0 and m["flown_los_events"] == 0
    assert m["flown_landed"] == m["flights_accepted"] and m["flown_margin_kept"]
    assert m["intersecting_intent_pairs"]["equal_priority"] == 0
    with (out / "flights.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    acc = [r for r in rows if r["status"] == "accepted"]
    assert acc and all(r["flown_status"] == "landed" and float(r["conformance"]) >= 0.95
                       for r in acc)
    with (out / "flown.csv").open() as fh:
        flown = list(csv.reader(fh))
    assert flown[0] == ["flight_id", "t", "x", "y", "z"]
    assert {r[0] for r in flown[1:]} == {r["flight_id"] for r in acc}
    doc = json.loads((out / "intents.json").read_text())
    assert doc["epoch"].startswith("2026-06-01T08:00:00")
    for e in doc["intents"]:
        for v in e["volumes"]:
            ImplicitDict.parse(v, Volume4D)
    local = json.loads((out / "intents_local.json").read_text())
    assert len(local["intents"]) == len(doc["intents"])


@pytest.mark.parametrize("extra, match", [
    (["--epoch", "tomorrow"], "epoch 'tomorrow': expected an RFC3339 date-time"),
    (["--georef", "95,10"], "--georef '95,10': georeference origin"),
    (["--georef", "60"], "--georef '60': expected 2 numbers"),
    (["--noise", "-1,0"], "sensor noise '-1,0'"),
])
def test_bad_flight_inputs_exit_2_with_one_line(extra, match, capsys) -> None:  # type: ignore[no-untyped-def]
    assert main(BASE + extra) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and match in err, err


def test_an_envelope_file_with_negative_errors_is_one_line(tmp_path, capsys,
                                                           envelope_file) -> None:  # type: ignore[no-untyped-def]
    doc = json.loads(Path(envelope_file).read_text())
    doc["classes"][0]["horizontal_m"] = -1.0
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(doc))
    assert main(BASE + ["--robust", "--envelope", str(bad)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "classes[0]" in err and "horizontal_m" in err, err
    # no class for the wind asked
    assert main(BASE + ["--robust", "--wind", "6,0,0", "--envelope", envelope_file]) == 2
    assert "no wind class covers 6 m/s" in capsys.readouterr().err
