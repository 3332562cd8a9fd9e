"""`make demo`: the paper reproduced, routes planned and certified, one flown, all shown; then
the same over a real city (the shipped OpenStreetMap extract of central Helsinki).

Each step is the `utm` command a user would type, printed before it runs. Outputs go to
``out/demo/``; the last line names the HTML scene to open in a browser.
"""

from __future__ import annotations

import shlex
import sys
from pathlib import Path

from .cli import main as utm


def _run(args: list[str]) -> int:
    print(f"\n$ utm {shlex.join(args)}", flush=True)
    status = utm(args)
    sys.stdout.flush()
    sys.stderr.flush()
    if status != 0:
        print(f"(exit status {status})", flush=True)
    return status


def main() -> int:
    """Run the whole toolkit once into ``out/demo`` (``make demo``); returns the exit status."""
    from .paper import paper_maps_dir, paper_world_path

    out = Path("out/demo").resolve()
    out.mkdir(parents=True, exist_ok=True)
    maps, world = str(paper_maps_dir()), str(paper_world_path())
    # Two of the paper's landing sites: its start corner, and a court in the south-east.
    # (The example goal (80, -65) lies inside a 40 m building of city2.world that
    # the 55..115 m maps cannot show; certification against the world rejects it.)
    start, goal = "-97.5,97.5,0", "65,-75,0"
    steps = [
        ["reproduce-paper", "--maps", maps, "--figures", str(out / "figures")],
        ["plan", "--world", maps, "--start", start, "--goal", goal, "--planner", "astar3d",
         "--paper-inflation", "5", "--reduce", "5"],
        ["plan", "--world", world, "--start", start, "--goal", goal, "--planner", "astar3d",
         "--heuristic", "octile", "--margin", "3"],
        ["world", "info", world],
        ["simulate", "--world", world, "--start", start, "--goal", goal, "--planner",
         "astar3d", "--heuristic", "octile", "--margin", "3", "--out", str(out / "flight")],
        ["compare", "--world", world, "--planners", "astar2d,astar3d:heuristic=octile,"
         "thetastar,rrtconnect,bitstar", "--pairs", "4", "--runs", "2", "--seed", "1",
         "--margin", "3", "--time-budget", "1", "--out", str(out / "compare"),
         "--overwrite", "--no-progress"],  # the demo owns out/demo: a rerun replaces it
        ["view", "--world", world, "--routes", str(out / "flight" / "route.json"),
         "--flight", str(out / "flight" / "trajectory.csv"), "--margin", "3",
         "--html", str(out / "scene.html"), "--png", str(out / "scene.png")],
    ]
    steps += _helsinki_steps(out / "helsinki")
    failures = sum(_run(s) != 0 for s in steps)
    print(f"\nscene: {out / 'scene.html'}  (open it in a browser; no server needed)")
    print(f"figures: {out / 'figures'}, comparison: {out / 'compare'}, flight: {out / 'flight'}")
    print(f"Helsinki: {out / 'helsinki' / 'scene.html'}, route {out / 'helsinki' / 'route.geojson'}"
          " (map data (c) OpenStreetMap contributors, ODbL)")
    return 1 if failures else 0


#: The demo's real-city route: Rautatientori (the railway station square) to Senaatintori
#: (the Senate square), ground to ground, WGS84 (lat, lon).
HELSINKI_START = (60.17085, 24.94420)
HELSINKI_GOAL = (60.16950, 24.95210)


def _helsinki_steps(out: Path) -> list[list[str]]:
    """Plan, export, fly and render a route across the shipped Helsinki extract."""
    from .geometry.loaders import load_world

    out.mkdir(parents=True, exist_ok=True)
    georef = load_world("helsinki").georef
    assert georef is not None

    def xy(latlon: tuple[float, float]) -> str:
        x, y = georef.to_local(latlon[1], latlon[0])
        return f"{float(x):.1f},{float(y):.1f},0"

    start, goal = xy(HELSINKI_START), xy(HELSINKI_GOAL)
    print(f"\nHelsinki: start {HELSINKI_START} -> {start}, goal {HELSINKI_GOAL} -> {goal} "
          "(world frame, m)")
    route = ["--world", "helsinki", "--start", start, "--goal", goal, "--planner", "astar3d",
             "--margin", "5"]
    return [
        ["world", "info", "helsinki"],
        ["plan", *route, "--geojson", str(out / "route.geojson")],
        ["world", "export", "helsinki", "--sdf", str(out / "helsinki.world"), "--geojson",
         str(out / "footprints.geojson")],
        ["simulate", *route, "--out", str(out / "flight")],
        ["view", "--world", "helsinki", "--routes", str(out / "flight" / "route.json"),
         "--flight", str(out / "flight" / "trajectory.csv"), "--margin", "5",
         "--html", str(out / "scene.html"), "--png", str(out / "scene.png")],
    ]


if __name__ == "__main__":
    status = main()
    sys.stdout.flush()
    sys.stderr.flush()
    import os

    os._exit(status)  # skip OMPL's nanobind leak report at interpreter exit
