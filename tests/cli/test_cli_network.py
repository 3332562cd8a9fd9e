"""`utm network build|info`, `utm view --network`, `utm plan --planner network` and `utm
traffic --strategy corridors` through the real console script; bad input is one line, exit 2."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

UTM = [sys.executable, "-m", "utm_toolkit.cli"]


def utm(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*UTM, *args], capture_output=True, text=True, timeout=300)


@pytest.fixture(scope="module")
def built(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("net") / "grid.geojson"
    r = utm("network", "build", "city:1:400", "--out", str(out), "--vertiports", "4",
            "--json")
    assert r.returncode == 0, r.stderr
    s = json.loads(r.stdout)
    assert s["style"] == "grid" and s["edges"] > 100 and s["pads"] == 4
    assert s["largest_scc_share"] >= 0.9
    return out


def test_info_and_view(built: Path, tmp_path: Path) -> None:
    r = utm("network", "info", str(built), "--world", "city:1:400")
    assert r.returncode == 0, r.stderr
    assert "strongly connected" in r.stdout
    png = tmp_path / "n.png"
    r = utm("view", "--world", "city:1:400", "--network", str(built), "--png", str(png))
    assert r.returncode == 0, r.stderr
    assert png.stat().st_size > 10_000


def test_plan_and_traffic_on_the_file(built: Path) -> None:
    r = utm("plan", "--world", "city:1:400", "--planner", "network", "-o",
            f"network={built}", "--start=-34.5,-98.5,0", "--goal", "135.5,173.5,0",
            "--margin", "2")
    assert r.returncode == 0, r.stderr
    assert "solved" in r.stdout
    r = utm("traffic", "--world", "city:1:400", "--flights", "12", "--vertiports", "4",
            "--strategy", "corridors", "-o", f"network={built}", "--json")
    assert r.returncode == 0, r.stderr
    m = json.loads(r.stdout)
    assert m["los_events"] == 0 and m["network_edges_over_capacity"] == 0
    assert m["flights_accepted"] >= 9


def _one_line_exit_2(r: subprocess.CompletedProcess[str], *needles: str) -> None:
    assert r.returncode == 2, (r.stdout, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    for n in needles:
        assert n in lines[0], lines[0]


def _edit(src: Path, dst: Path, change: object) -> Path:
    doc = json.loads(src.read_text())
    change(doc)  # type: ignore[operator]
    dst.write_text(json.dumps(doc))
    return dst


def test_bad_input(built: Path, tmp_path: Path) -> None:
    def dangle(doc: dict) -> None:
        end = doc["features"][0]["properties"]["to"]
        doc["features"] = [f for f in doc["features"] if f["properties"]["from"] != end]

    def negative(doc: dict) -> None:
        doc["features"][5]["properties"]["capacity"] = -4

    def through(doc: dict) -> None:  # two edges at 1 m across the middle of the city
        a, b = [-150.0, 5.0, 1.0], [150.0, 5.0, 1.0]
        for eid, p, q, s, t in (("x1", a, b, "X", "Y"), ("x2", b, a, "Y", "X")):
            doc["features"].append({"type": "Feature", "geometry": {
                "type": "LineString", "coordinates": [p, q]}, "properties": {
                "id": eid, "from": s, "to": t, "kind": "cruise", "capacity": 1,
                "width_m": 2.0}})

    f = _edit(built, tmp_path / "dangling.geojson", dangle)
    _one_line_exit_2(utm("network", "info", str(f)), str(f), "dangling")
    f = _edit(built, tmp_path / "negative.geojson", negative)
    _one_line_exit_2(utm("network", "info", str(f)), "capacity -4", "expected an integer >= 1")
    f = _edit(built, tmp_path / "through.geojson", through)
    _one_line_exit_2(utm("network", "info", str(f), "--world", "city:1:400"),
                     "'x1' passes through building")
    _one_line_exit_2(utm("traffic", "--world", "city:1:400", "--flights", "4",
                         "--vertiports", "4", "--strategy", "corridors", "-o",
                         f"network={f}"), "passes through building")
    _one_line_exit_2(utm("network", "build", "city:1:400", "--style", "streets", "--out",
                         str(tmp_path / "s.geojson")), "has no streets", "--style grid")
