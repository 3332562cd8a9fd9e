"""`--world`/`--grid`/`SRC` of every command load through the world-loader registry."""

from __future__ import annotations

import json

import pytest

from utm_toolkit.cli import main
from utm_toolkit.paper import paper_maps_dir


def test_plan_on_a_single_map_given_by_its_pgm(capsys: pytest.CaptureFixture) -> None:
    # map55.pgm is read through map55.yaml: one level at 55 m; (0, 10) of the paper, unreduced
    args = ["plan", "--world", str(paper_maps_dir() / "map55.pgm"), "--planner", "astar2d",
            "--start", "-97.5,97.5,0", "--goal", "-47.5,97.5,0", "--json"]
    assert main(args) == 0
    obj = json.loads(capsys.readouterr().out)
    assert obj["status"] == "solved"
    assert obj["length_m"] == pytest.approx(50.0 + 2 * 55.0)


@pytest.mark.parametrize("argv,message", [
    (["world", "info", "README.md"], "world source 'README.md': not understood; expected "
                                     "city:SEED[:SIZE_M]"),
    (["plan", "--world", "nowhere.sdf", "--start", "0,0,0", "--goal", "1,1,0"],
     "nowhere.sdf: SDF world file does not exist"),
    (["compare", "--world", "/no/such/maps", "--planners", "astar2d", "--out", "/tmp/x"],
     "world source '/no/such/maps': no such file or directory"),
    (["view", "--grid", "city:1"], "--grid 'city:1': not an occupancy grid"),
])
def test_bad_sources_are_one_line_exit_2(argv: list[str], message: str,
                                         capsys: pytest.CaptureFixture) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1


def test_compare_resolution_is_the_grid_planners_cell_size(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    """`utm compare --resolution` sets every grid planner's cell size (recorded in its
    config), an OMPL planner's lattice cell size (not its motion-check spacing), equals the
    planner option, and a map stack keeps its own cells."""
    base = ["compare", "--world", "city:7:300", "--pairs", "2", "--margin", "2",
            "--no-figures", "--no-progress"]
    assert main([*base, "--planners", "astar3d,rrtconnect", "--resolution", "2",
                 "--out", str(tmp_path / "a")]) == 0
    assert main([*base, "--planners", "astar3d:resolution_m=2", "--out",
                 str(tmp_path / "b")]) == 0
    capsys.readouterr()
    a = [json.loads(ln) for ln in (tmp_path / "a" / "routes.jsonl").read_text().splitlines()]
    b = [json.loads(ln) for ln in (tmp_path / "b" / "routes.jsonl").read_text().splitlines()]
    grid = [r for r in a if r["planner"] == "astar3d"]
    assert {r["options"].get("resolution_m") for r in grid} == {2.0}
    assert all("resolution_m" not in r["options"] for r in a if r["planner"] == "rrtconnect")
    assert {r["options"].get("lattice_resolution_m") for r in a
            if r["planner"] == "rrtconnect"} == {2.0}
    assert [r["length_m"] for r in grid] == [r["length_m"] for r in b]
    assert all(r["status"] == "solved" for r in grid)
    assert main(["compare", "--world", str(paper_maps_dir()), "--planners", "astar3d",
                 "--resolution", "2", "--out", str(tmp_path / "c")]) == 2
    err = capsys.readouterr().err
    assert "--resolution 2: " in err and "is a grid of 1 m cells" in err
    assert main([*base, "--planners", "astar3d", "--resolution", "0", "--out",
                 str(tmp_path / "d")]) == 2
    assert "--resolution 0.0: expected a number of m >= 0.001" in capsys.readouterr().err
