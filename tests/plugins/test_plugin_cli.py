"""After installation the plugin is listed by `utm planners` and usable by `utm plan`."""

from __future__ import annotations

import json

from utm_toolkit.cli import main

from .conftest import ensure_plugin

MAPS = "utm_toolkit/data/paper/maps"


def test_listed_by_utm_planners(capsys) -> None:  # type: ignore[no-untyped-def]
    ensure_plugin()
    assert main(["planners"]) == 0
    out = capsys.readouterr().out
    assert "thetastar" in out and "lazythetastar" in out and "utm-thetastar" in out


def test_utm_plan_with_thetastar(capsys) -> None:  # type: ignore[no-untyped-def]
    ensure_plugin()
    status = main(["plan", "--world", MAPS, "--planner", "thetastar", "--start", "-97.5,97.5,0",
                   "--goal", "97.5,-97.5,0", "--margin", "1", "--json"])
    out = capsys.readouterr().out
    assert status == 0
    r = json.loads(out)
    assert r["planner"] == "thetastar" and r["status"] == "solved"
    wps = r["waypoints"]
    assert wps[0] == [-97.5, 97.5, 0.0] and wps[-1] == [97.5, -97.5, 0.0]
    length = sum(sum((a - b) ** 2 for a, b in zip(p, q, strict=True)) ** 0.5
                 for p, q in zip(wps[:-1], wps[1:], strict=True))
    assert r["length_m"] == length or abs(r["length_m"] - length) < 1e-9
    if r["min_clearance_m"] is not None:
        assert r["min_clearance_m"] >= 1.0 - 1e-9
