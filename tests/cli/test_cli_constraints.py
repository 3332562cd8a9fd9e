"""`utm constraints info`, and `utm plan` / `utm view` / `utm simulate` with --constraints,
through the real console script."""

from __future__ import annotations

import base64
import json
import math
import re
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import umsgpack

from utm_toolkit.paper import paper_world_path

UTM = [sys.executable, "-m", "utm_toolkit.cli"]
SAMPLE = Path(__file__).parents[1] / "geometry" / "constraint_files" / "ed269_sample.json"
DEMO = Path(__file__).parents[2] / "utm_toolkit" / "data" / "constraints" / "demo.json"


def utm(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*UTM, *args], capture_output=True, text=True, timeout=300)


def test_info_json_contract() -> None:
    r = utm("constraints", "info", str(SAMPLE), "--at", "2026-01-01T08:00:00Z", "--json")
    assert r.returncode == 0, r.stderr
    obj = json.loads(r.stdout)
    assert [c["id"] for c in obj["constraints"]] == ["AIRP1", "HOSP2", "STAD3", "PARK4",
                                                     "NIGHT5"]
    for c in obj["constraints"]:
        assert {"id", "name", "restriction", "active", "volumes"} <= set(c)
        for v in c["volumes"]:
            assert {"lower_m", "upper_m", "lower_reference", "upper_reference"} <= set(v)
            assert ("circle" in v) != ("polygon" in v)
    by = {c["id"]: c for c in obj["constraints"]}
    assert {k: c["active"] for k, c in by.items()} == {
        "AIRP1": True, "HOSP2": True, "STAD3": False, "PARK4": False, "NIGHT5": False}
    assert by["AIRP1"]["volumes"][0]["upper_m"] == pytest.approx(121.92)
    assert set(by["AIRP1"]["volumes"][0]["circle"]) == {"lon", "lat", "radius_m"}
    assert by["HOSP2"]["restriction"] == "authorisation"
    assert by["HOSP2"]["volumes"][0]["polygon"][0] == [24.945, 60.169]
    # seconds work as well as RFC3339; no --at: null
    r2 = utm("constraints", "info", str(SAMPLE), "--at", "28800", "--json")
    assert json.loads(r2.stdout)["constraints"] == obj["constraints"]
    r3 = utm("constraints", "info", str(SAMPLE), "--json")
    assert all(c["active"] is None for c in json.loads(r3.stdout)["constraints"])


def test_info_world_frame_file_and_table() -> None:
    r = utm("constraints", "info", str(DEMO), "--world", str(paper_world_path()), "--at",
            "700", "--json")
    assert r.returncode == 0, r.stderr
    obj = json.loads(r.stdout)
    fire = obj["constraints"][0]
    assert fire["id"] == "fire" and fire["active"] is True
    assert fire["volumes"][0]["circle"] == {"x": -37.0, "y": 12.0, "radius_m": 12.0}
    assert obj["constraints"][1]["volumes"][0]["polygon"][0] == [25, -55]
    assert not any(c["outside_world"] for c in obj["constraints"])
    t = utm("constraints", "info", str(DEMO), "--at", "2026-01-01T00:11:40Z")
    assert t.returncode == 0, t.stderr
    lines = t.stdout.splitlines()
    assert lines[1].split()[:3] == ["id", "restriction", "active"]
    assert re.search(r"^fire\s+prohibited\s+yes\s+300 s\s+1\s+0 AGL \.\. 150 AGL", t.stdout,
                     re.M)
    assert re.search(r"^market\s+none\s+no\s", t.stdout, re.M)


def _write(tmp_path: Path, doc: Any, name: str = "zones.json") -> str:
    p = tmp_path / name
    p.write_text(json.dumps(doc))
    return str(p)


def _sample_with(mutate: Any) -> dict[str, Any]:
    doc = json.loads(SAMPLE.read_text())
    mutate(doc["features"][2])
    return doc


BAD = {
    "unknown unit": (lambda f: f["geometry"][0].update(uomDimensions="NM"),
                     "geometry[0].uomDimensions 'NM': expected M or FT"),
    "not a time": (lambda f: f["applicability"][0]["schedule"][0].update(endTime="noon"),
                   "applicability[0].schedule[0].endTime 'noon': not a time"),
    "two vertices": (lambda f: f["geometry"][0]["horizontalProjection"].update(
        coordinates=[[[24.95, 60.172], [24.954, 60.172]]]),
        "2 distinct vertices; a polygon needs at least 3"),
    "1200 vertices": (lambda f: f["geometry"][0]["horizontalProjection"].update(coordinates=[[
        [24.95 + 0.002 * math.cos(a), 60.173 + 0.001 * math.sin(a)]
        for a in np.linspace(0, 2 * math.pi, 1200, endpoint=False)]]),
        "1200 vertices; expected at most 1000"),
    "over 24 h": (lambda f: f.update(applicability=[{
        "permanent": "NO", "startDateTime": "2026-01-03T00:00:00Z",
        "endDateTime": "2026-01-04T06:00:00Z"}]), "a duration of 30 h; expected at most 24 h"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_feature_is_one_line_naming_it_exit_2(tmp_path: Path, case: str) -> None:
    mutate, message = BAD[case]
    path = _write(tmp_path, _sample_with(mutate))
    r = utm("constraints", "info", path, "--json")
    assert r.returncode == 2, (r.stdout, r.stderr)
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert f"{path}: feature 2 ('STAD3'): " in r.stderr and message in r.stderr
    kept = utm("constraints", "info", path, "--skip-bad", "--json")
    assert kept.returncode == 0, kept.stderr
    obj = json.loads(kept.stdout)
    assert [c["id"] for c in obj["constraints"]] == ["AIRP1", "HOSP2", "PARK4", "NIGHT5"]
    assert len(obj["skipped"]) == 1 and obj["skipped"][0].startswith("feature 2 ('STAD3')")


@pytest.mark.parametrize("args,message", [
    (("--at", "yesterday"), "--at 'yesterday': expected seconds from the epoch or an "
     "ISO-8601/RFC3339 date-time"),
    (("--epoch", "2026-01-01"), "--epoch '2026-01-01': expected an RFC3339 date-time with a "
     "zone"),
    (("--world", "city:1:300"), "need a georeferenced world"),
])
def test_bad_options_are_one_line(args: tuple[str, ...], message: str) -> None:
    r = utm("constraints", "info", str(SAMPLE), *args)
    assert r.returncode == 2 and message in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr


def test_not_json_and_missing_files(tmp_path: Path) -> None:
    p = tmp_path / "z.json"
    p.write_text("{")
    for path in (str(p), str(tmp_path / "none.json"), "/dev/zero"):
        r = utm("constraints", "info", path)
        assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr


def test_outside_the_world_is_reported(tmp_path: Path) -> None:
    doc = json.loads(DEMO.read_text())
    doc["constraints"][4]["volumes"][0]["outline_polygon"] = [[300, 300], [330, 300],
                                                              [330, 330]]
    r = utm("constraints", "info", _write(tmp_path, doc), "--world", str(paper_world_path()),
            "--json")
    assert r.returncode == 0, r.stderr
    obj = json.loads(r.stdout)
    assert [c["id"] for c in obj["constraints"] if c["outside_world"]] == ["market"]
    assert any("'market' lies outside the world" in w for w in obj["warnings"])


def test_plan_with_constraints_json(tmp_path: Path) -> None:
    base = ["plan", "--world", str(paper_world_path()), "--start=-97.5,97.5,0", "--goal",
            "65,-75,0", "--margin", "3", "--json"]
    r = utm(*base, "--constraints", str(DEMO), "--depart", "700")
    assert r.returncode == 0, r.stderr
    obj = json.loads(r.stdout)
    assert obj["status"] == "solved"
    assert list(obj)[list(obj).index("waypoints") + 1] == "times_s"
    assert len(obj["times_s"]) == len(obj["waypoints"]) and obj["times_s"][0] >= 700
    assert all(b >= a for a, b in zip(obj["times_s"], obj["times_s"][1:], strict=False))
    c = obj["info"]["constraints"]
    assert c["intrusions"] == 0 and c["mode"] in ("detour", "level", "wait", "hover")
    assert "crane" in c["avoided"] and "hospital" in c["avoided"]
    assert obj["min_clearance_m"] >= 3.0 - 1e-9
    # the fire is on at 700 s: the chosen candidate arrives first
    arrivals = [e["arrival_s"] for e in c["candidates"] if "arrival_s" in e]
    assert obj["info"]["timing"]["arrival_s"] == pytest.approx(min(arrivals))
    auth = utm(*base, "--constraints", str(DEMO), "--depart", "0", "--authorised", "hospital")
    assert "hospital" not in json.loads(auth.stdout)["info"]["constraints"]["considered"]
    plain = utm(*base)
    assert "times_s" not in json.loads(plain.stdout)
    bad = utm(*base, "--constraints", str(DEMO), "--depart", "soon")
    assert bad.returncode == 2 and "--depart 'soon'" in bad.stderr
    assert len(bad.stderr.strip().splitlines()) == 1


def test_view_html_draws_the_constraints(tmp_path: Path) -> None:
    out = tmp_path / "scene.html"
    r = utm("view", "--world", str(paper_world_path()), "--constraints", str(DEMO), "--html",
            str(out))
    assert r.returncode == 0, r.stderr
    blobs = re.findall(r'"([A-Za-z0-9+/=]{40,})"', out.read_text())
    paths = {c.get("path") for c in (umsgpack.unpackb(base64.b64decode(b)) for b in blobs)
             if c.get("type") == "set_object"}
    assert {"/constraints/fire/0", "/constraints/crane/0", "/constraints/hospital/0",
            "/constraints/park/0", "/constraints/market/0"} <= paths
    bad = utm("view", "--world", "city:1:300", "--at", "5")
    assert bad.returncode == 2 and "--at needs --constraints" in bad.stderr


@pytest.mark.slow  # ~5-15 s: plans around the fire and flies two minutes
def test_simulate_flies_the_timed_route(tmp_path: Path) -> None:
    r = utm("simulate", "--world", str(paper_world_path()), "--start=-97.5,97.5,0", "--goal",
            "65,-75,0", "--margin", "3", "--constraints", str(DEMO), "--depart", "560",
            "--out", str(tmp_path), "--json")
    assert r.returncode == 0, r.stderr
    obj = json.loads(r.stdout)
    assert obj["status"] == "landed"
    route = json.loads((tmp_path / "route.json").read_text())
    assert obj["start_s"] == pytest.approx(route["times_s"][0] - 0.5)
    assert obj["constraints"]["intrusions"] == [] and obj["constraints"]["checked_volumes"] == 3
    assert obj["flight_time_s"] >= route["times_s"][-1] - route["times_s"][0]
