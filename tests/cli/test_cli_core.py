"""`utm plan`, `utm planners`, `utm reproduce-paper` through the real console script."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

UTM = [sys.executable, "-m", "utm_toolkit.cli"]


def utm(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*UTM, *args], capture_output=True, text=True, timeout=300)


def test_plan_json_contract() -> None:
    r = utm("plan", "--start", "-97.5,97.5,0", "--goal", "-47.5,97.5,0", "--planner", "astar3d",
            "--paper-inflation", "5", "--reduce", "5", "--json")
    assert r.returncode == 0, r.stderr
    obj = json.loads(r.stdout)
    for key in ("planner", "status", "length_m", "time_ms", "expansions", "waypoints",
                "margin_m", "min_clearance_m"):
        assert key in obj
    assert obj["planner"] == "astar3d" and obj["status"] == "solved"
    # the paper's (0, 10) goal: 10 cells of 5 m at 55 m plus take-off and landing
    assert obj["length_m"] == pytest.approx(160.0, abs=1e-9)
    wp = np.array(obj["waypoints"])
    assert wp.shape[1] == 3 and tuple(wp[0]) == (-97.5, 97.5, 0.0)
    assert np.linalg.norm(np.diff(wp, axis=0), axis=1).sum() == pytest.approx(160.0)
    assert "nanobind" not in r.stderr


def test_plan_text_summary() -> None:
    r = utm("plan", "--start", "-97.5,97.5,0", "--goal", "-47.5,97.5,0", "--margin", "2")
    assert r.returncode == 0, r.stderr
    assert "status    solved" in r.stdout and "length" in r.stdout


def test_npy_source_with_command_line_metadata(tmp_path: Path) -> None:
    data = np.zeros((2, 30, 30), bool)
    data[:, 10:20, 14:16] = True  # a wall
    np.save(tmp_path / "g.npy", data)
    r = utm("plan", "--world", str(tmp_path / "g.npy"), "--resolution", "1", "--origin", "0,0",
            "--levels", "50:60:10", "--start", "15,5,0", "--goal", "15,25,0", "--planner",
            "astar2d", "--json")
    assert r.returncode == 0, r.stderr
    obj = json.loads(r.stdout)
    assert obj["status"] == "solved" and obj["length_m"] > 100 + 20


@pytest.mark.parametrize("args,message", [
    (("--start", "1,2", "--goal", "0,0,0"), "has 2 coordinates"),
    (("--start", "nan,0,0", "--goal", "0,0,0"), "NaN"),
    (("--start", "x,0,0", "--goal", "0,0,0"), "is not numeric"),
    (("--start", "500,0,0", "--goal", "0,0,0"), "outside the grid"),
    (("--start", "0,0,0", "--goal", "0,0,0", "--planner", "nope"), "unknown planner 'nope'"),
    (("--start", "0,0,0", "--goal", "0,0,0", "--heuristic", "fast"), "is not one of euclidean"),
    (("--start", "0,0,0", "--goal", "0,0,0", "-o", "colour=red"), "unknown option"),
    (("--start", "0,0,0", "--goal", "0,0,0", "--world", "/nonexistent/maps"), "no such file"),
    (("--start", "0,0,0", "--goal", "0,0,0", "--reduce", "0"), "below the minimum 1"),
])
def test_bad_input_is_one_line_exit_2(args: tuple[str, ...], message: str) -> None:
    r = utm("plan", *args)
    assert r.returncode == 2, (r.stdout, r.stderr)
    assert message in r.stderr
    assert "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_start_inside_an_obstacle_and_inside_the_margin() -> None:
    from utm_toolkit.geometry.loaders.occupancy import load_map_stack
    from utm_toolkit.paper import paper_maps_dir

    g = load_map_stack(paper_maps_dir())
    iy, ix = np.argwhere(g.data[0] & ~np.roll(g.data[0], 3, axis=1))[0]
    x, y = g.cell_center(iy, ix)
    r = utm("plan", "--start", f"{x},{y},0", "--goal", "-97.5,97.5,0")
    assert r.returncode == 2 and "is inside an obstacle at 55 m" in r.stderr
    assert "nearest free cell is" in r.stderr
    # a free cell next to a building, inside a 10 m margin
    free = np.argwhere(~g.data[0] & np.roll(g.data[0], 1, axis=1))[0]
    x, y = g.cell_center(*free)
    r = utm("plan", "--start", f"{x},{y},0", "--goal", "-97.5,97.5,0", "--margin", "10")
    # the exact check against the world says how far inside the margin its column is
    assert r.returncode == 2 and "m inside the margin" in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_unreachable_goal_reports_no_path(tmp_path: Path) -> None:
    data = np.zeros((1, 20, 20), bool)
    data[0, 5:15, 5:15] = True
    data[0, 10, 10] = False
    np.save(tmp_path / "w.npy", data)
    r = utm("plan", "--world", str(tmp_path / "w.npy"), "--resolution", "1", "--origin", "0,0",
            "--levels", "60", "--start", "0.5,0.5,0", "--goal", "10.5,10.5,0", "--json",
            "--paper-inflation", "0")
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["status"] == "no_path"


def test_planners_lists_builtins_with_distribution() -> None:
    r = utm("planners")
    assert r.returncode == 0, r.stderr
    lines = {ln.split()[0]: ln for ln in r.stdout.splitlines() if ln and not ln.startswith("(")}
    assert "utm-toolkit" in lines["astar2d"] and "utm-toolkit" in lines["astar3d"]


def test_reproduce_paper_json_rows_for_given_goals() -> None:
    r = utm("reproduce-paper", "--goals", "0,10;39,39", "--json", "--repeats", "1")
    assert r.returncode == 0, r.stderr
    rows = json.loads(r.stdout)
    got = {(tuple(x["goal"]), x["setting"], x["heuristic"]): x for x in rows}
    assert got[((39, 39), "3d", "euclidean")]["length_m"] == pytest.approx(444.553286717, abs=1e-6)
    assert got[((0, 10), "2d_original", "euclidean")]["length_m"] == pytest.approx(162.828427125,
                                                                                  abs=1e-6)
    for x in rows:
        assert {"goal", "setting", "heuristic", "length_m", "time_ms", "expansions"} <= set(x)


def test_reproduce_paper_bad_goals() -> None:
    r = utm("reproduce-paper", "--goals", "0,10;99,1")
    assert r.returncode == 2 and "must be in 0..39" in r.stderr


def test_reduction_that_does_not_divide_the_grid_is_padded_and_said(tmp_path: Path) -> None:
    np.save(tmp_path / "g.npy", np.zeros((1, 22, 23), bool))
    r = utm("plan", "--world", str(tmp_path / "g.npy"), "--resolution", "1", "--origin", "0,0",
            "--levels", "60", "--start", "0.5,0.5,0", "--goal", "7.5,7.5,0", "--reduce", "5",
            "--json")
    assert r.returncode == 0, r.stderr
    obj = json.loads(r.stdout)
    assert obj["status"] == "solved"
    assert "2 column(s) on the east and 3 row(s) on the north edge were padded" in obj["message"]


def test_grid_too_large_for_memory_is_refused_before_allocating(tmp_path: Path) -> None:
    # a .npy header announcing 100 x 100000 x 100000 cells (1 TB), with no data behind it
    p = tmp_path / "huge.npy"
    with open(p, "wb") as fh:
        np.lib.format.write_array_header_1_0(
            fh, {"descr": "|b1", "fortran_order": False, "shape": (100, 100000, 100000)})
    r = utm("plan", "--world", str(p), "--resolution", "1", "--origin", "0,0", "--levels",
            "55:1045:10", "--start", "0.5,0.5,0", "--goal", "7.5,7.5,0")
    assert r.returncode == 2
    assert "needs about 1000.0 GB" in r.stderr and "Traceback" not in r.stderr
