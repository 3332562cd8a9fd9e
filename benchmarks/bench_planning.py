"""Planning a comparison can trust (issue 10), on the paper's world city2.world.

1. Route shortening per planner, in one airspace at a time (levels, and a 30-110 m band):
   median length and time with and without it over 20 seeded pairs at margin 3 m, and the
   median ratio of each planner's length to the best any-angle route of the same pair
   (the shorter of Theta* and BIT* as they plan, unshortened). Target: shortened grid routes
   within 1 % of it.
2. Take-off and landing points: 20 seeded pairs at margins 3 and 5 m whose columns keep
   margin + 1 m; every grid planner plans every pair (certified by exact clearance), and
   every route is flown with the quadrotor model (quick mode: 4 flights per margin).
"""

from __future__ import annotations

import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

PLANNERS = ["astar3d", "astar2d", "thetastar", "lazythetastar", "rrtconnect", "bitstar"]
GRID = ["astar3d", "astar2d", "thetastar", "lazythetastar"]
ANY_ANGLE = ["thetastar", "bitstar"]


def _world():  # type: ignore[no-untyped-def]
    from utm_toolkit.geometry.loaders import load_world
    from utm_toolkit.paper import paper_world_path

    return load_world(str(paper_world_path()))


def _ensure_plugin() -> None:
    from tests.plugins.conftest import ensure_plugin

    ensure_plugin()


def shortening(quick: bool) -> tuple[list[str], list[str]]:
    from utm_toolkit.compare import random_pairs
    from utm_toolkit.planners.base import Problem
    from utm_toolkit.planners.run import plan

    w = _world()
    n = 8 if quick else 20
    lines = [f"## route shortening, {n} pairs on city2.world, margin 3 m (median over pairs)"]
    targets = []
    for air in ("levels", "band:30,110"):
        pairs = random_pairs(w, n, seed=1, margin_m=3.0, airspace=air)
        res: dict[tuple[str, bool], tuple[np.ndarray, np.ndarray]] = {}
        for name in PLANNERS:
            for smooth in (False, True):
                lengths, times = [], []
                for s, g in pairs:
                    r = plan(Problem(s, g, world=w, margin_m=3.0, airspace=air, seed=1), name,
                             smooth=smooth)
                    lengths.append(r.length_m if r.solved else np.nan)
                    times.append(r.time_ms)
                res[(name, smooth)] = (np.array(lengths), np.array(times))
        best = np.nanmin(np.vstack([res[(a, False)][0] for a in ANY_ANGLE]), axis=0)
        lines.append(f"\n   airspace {air}")
        lines.append(f"   {'planner':<15}{'raw m':>9}{'short m':>9}{'gain %':>8}{'raw ms':>9}"
                     f"{'short ms':>10}{'raw/best':>10}{'short/best':>11}")
        for name in PLANNERS:
            (lr, tr), (ls, ts) = res[(name, False)], res[(name, True)]
            gain = 100 * (1 - np.nanmedian(ls / lr))
            rr, rs = np.nanmedian(lr / best), np.nanmedian(ls / best)
            lines.append(f"   {name:<15}{np.nanmedian(lr):9.1f}{np.nanmedian(ls):9.1f}"
                         f"{gain:8.2f}{np.median(tr):9.1f}{np.median(ts):10.1f}{rr:10.4f}"
                         f"{rs:11.4f}")
            if name in ("astar3d", "astar2d"):
                targets.append(f"{air}: shortened {name} / best any-angle = {rs:.4f} "
                               f"(target <= 1.01) {'MET' if rs <= 1.01 else 'NOT MET'}")
    return lines, targets


def _fly(job: tuple) -> tuple[str, float, bool, float, float]:
    from utm_toolkit.planners.base import Problem
    from utm_toolkit.planners.run import plan
    from utm_toolkit.sim import fly

    name, margin, s, g = job
    w = _world()
    r = plan(Problem(s, g, world=w, margin_m=margin), name)
    f = fly(r, "ardrone2", world=w, margin_m=margin)
    clear = f.min_clearance_m if f.min_clearance_m is not None else float("nan")
    return name, margin, f.status == "landed", f.landing_error_m, clear


def endpoints(quick: bool) -> tuple[list[str], list[str]]:
    from utm_toolkit.compare import random_pairs
    from utm_toolkit.planners.base import Problem
    from utm_toolkit.planners.run import plan

    w = _world()
    lines = ["\n## take-off and landing points: 20 pairs whose columns keep margin + 1 m"]
    targets = []
    jobs = []
    for margin in (3.0, 5.0):
        pairs = random_pairs(w, 20, seed=11, margin_m=margin, column_extra_m=1.0)
        for name in GRID:
            ok = 0
            worst = np.inf
            t0 = time.perf_counter()
            for s, g in pairs:
                r = plan(Problem(s, g, world=w, margin_m=margin), name)
                if r.solved and r.min_clearance_m is not None:
                    ok += r.min_clearance_m >= margin - 1e-7
                    worst = min(worst, r.min_clearance_m)
            lines.append(f"   margin {margin:g} m, {name:<14} solved and certified {ok}/20, "
                         f"min clearance {worst:.2f} m, {time.perf_counter() - t0:.1f} s")
            targets.append(f"margin {margin:g}: {name} solves {ok}/20 (target 20/20) "
                           f"{'MET' if ok == 20 else 'NOT MET'}")
            chosen = pairs[:1] if quick else pairs
            jobs += [(name, margin, s, g) for s, g in chosen]
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=2) as ex:
        flights = list(ex.map(_fly, jobs))
    landed = sum(f[2] for f in flights)
    lines.append(f"   flown with the quadrotor (ardrone2, RK4, PID): {landed}/{len(flights)} "
                 f"landed, max landing error {max(f[3] for f in flights):.3f} m, min flown "
                 f"clearance {min(f[4] for f in flights):.2f} m "
                 f"({time.perf_counter() - t0:.0f} s on 2 processes)")
    targets.append(f"every planned route flown and landed: {landed}/{len(flights)} "
                   f"{'MET' if landed == len(flights) else 'NOT MET'}")
    return lines, targets


def run(quick: bool = False) -> str:
    _ensure_plugin()
    a, ta = shortening(quick)
    b, tb = endpoints(quick)
    return "\n".join(["# planning for honest comparisons (issue 10)", *a, *b,
                      "\n## targets", *[f"   {t}" for t in ta + tb]])


if __name__ == "__main__":
    print(run())
