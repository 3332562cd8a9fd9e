"""No silent coarsening: grid planners rasterise a World at the resolution asked (default 1 m,
``--resolution`` for every world source) or refuse in one line with the estimated memory and
the resolution that would fit."""

from __future__ import annotations

import json

import numpy as np
import pytest

from utm_toolkit.cli import main
from utm_toolkit.errors import ResourceError
from utm_toolkit.geometry.freespace import (
    DEFAULT_RESOLUTION_M,
    check_planning_fits,
    planning_bytes,
)
from utm_toolkit.geometry.world import World
from utm_toolkit.planners.base import Problem
from utm_toolkit.planners.registry import make_planner


def _wide_world(size: float) -> World:
    return World.from_boxes([(10, 10, 0, 30, 40, 80)], bounds=(0, 0, 0, size, size, 150),
                            levels=(60.0, 70.0))


def test_the_default_resolution_is_one_metre_whatever_the_size() -> None:
    assert DEFAULT_RESOLUTION_M == 1.0
    w = _wide_world(1200.0)  # the old automatic rule chose 1.5 m here
    p = Problem((5, 5, 0), (1190, 1190, 0), world=w, margin_m=2.0)
    planner = make_planner("astar2d")
    assert planner.prepare(p).resolution == 1.0
    r = planner.plan(p)
    assert r.solved and r.info["cell_m"] == 1.0 and r.info["grid_shape"] == [2, 1200, 1200]
    r2 = make_planner("astar2d", resolution_m=2.5).plan(p)
    assert r2.solved and r2.info["cell_m"] == 2.5 and r2.info["grid_shape"] == [2, 480, 480]


def test_a_request_that_does_not_fit_names_the_estimate_and_the_resolution_that_fits(
        monkeypatch: pytest.MonkeyPatch) -> None:
    w = _wide_world(5000.0)
    monkeypatch.setenv("UTM_MEMORY_LIMIT", "1.5G")
    need = planning_bytes(w, 1.0, 7)
    assert need == pytest.approx(25e6 * (7 * 13.0 + 24.0))  # 2.9 GB
    with pytest.raises(ResourceError) as e:
        check_planning_fits(w, 1.0, 7)
    msg = str(e.value)
    assert "\n" not in msg
    assert "needs about 2.9 GB" in msg and "1.5 GB" in msg
    fit = float(msg.split("--resolution ")[1].split()[0])
    assert planning_bytes(w, fit, 7) <= 1.5e9 < planning_bytes(w, fit - 0.1, 7)
    check_planning_fits(w, fit, 7)  # the suggestion fits
    # the planner refuses before rasterising anything (2 levels: 1.25 GB)
    monkeypatch.setenv("UTM_MEMORY_LIMIT", "1G")
    p = Problem((5, 5, 0), (4990, 4990, 0), world=w, margin_m=3.0)
    with pytest.raises(ResourceError, match=r"--resolution \d"):
        make_planner("astar3d").plan(p)


def test_cli_resolution_applies_to_world_sources(monkeypatch: pytest.MonkeyPatch,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    base = ["plan", "--world", "city:3:300", "--start", "-140,-140,0", "--goal", "140,140,0",
            "--margin", "3", "--planner", "astar3d", "--json"]
    assert main([*base, "--resolution", "2"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["status"] == "solved"
    assert main([*base, "--resolution", "2", "--planner", "astar2d"]) == 0
    assert json.loads(capsys.readouterr().out)["status"] == "solved"
    monkeypatch.setenv("UTM_MEMORY_LIMIT", "0.01G")
    assert main([*base, "--resolution", "0.25"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "GB" in err and "--resolution" in err
    assert main([*base, "--resolution", "-1"]) == 2
    assert "--resolution -1" in capsys.readouterr().err


def test_cli_resolution_against_a_grid_with_its_own_cell_size(
        tmp_path, capsys: pytest.CaptureFixture[str]) -> None:
    occ = np.zeros((2, 40, 40), bool)
    np.save(tmp_path / "g.npy", occ)
    base = ["plan", "--world", str(tmp_path / "g.npy"), "--levels", "60,70", "--origin",
            "0,0", "--start",
            "2,2,0", "--goal", "70,70,0", "--json"]
    assert main([*base, "--resolution", "2"]) == 0  # .npy: the cell size itself
    assert json.loads(capsys.readouterr().out)["status"] == "solved"
    # a map_server stack has its own cell size (its YAML): another one is refused
    paper = ["plan", "--start", "-97.5,97.5,0", "--goal", "-47.5,97.5,0", "--json"]
    assert main([*paper, "--resolution", "3"]) == 2
    err = capsys.readouterr().err
    assert "--resolution 3" in err and "1 m cells" in err
    assert main([*paper, "--resolution", "1"]) == 0
