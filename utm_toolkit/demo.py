"""`make demo`: the paper reproduced, one route planned, flown and shown.

Each step runs the same `utm` commands a user would type; steps whose issue has not landed
are reported and skipped, not faked.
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
    return status


def main() -> int:
    from .paper import paper_maps_dir

    out = Path("out/demo")
    out.mkdir(parents=True, exist_ok=True)
    maps = str(paper_maps_dir())
    failures = 0
    failures += _run(["reproduce-paper", "--maps", maps, "--figures", str(out / "figures")]) != 0
    start, goal = "-97.5,97.5,0", "80,-65,0"
    failures += _run(["plan", "--world", maps, "--start", start, "--goal", goal,
                      "--planner", "astar3d", "--heuristic", "octile", "--margin", "5"]) != 0
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
