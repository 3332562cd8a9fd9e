"""City scale (issue 12): certified cross-city routes on ``city:7:5000`` (35,574 buildings,
5 km x 5 km) at 1 m cells, the world's 7 flight levels, margin 3 m, in one run.

Each phase runs in a fresh process of its own, so its wall times and peak memory (the
process's maximum resident set) are its own:

1. **prep**: rasterise and restrict the lattice of astar3d and of astar2d and write them to
   an empty disk cache (what a first use of the city costs);
2. **reload + queries**: a new process loads the world, reloads both lattices from the cache,
   then plans cross-city ground-to-ground pairs (``random_pairs``, at least 5 km apart,
   seed 0) with astar3d and astar2d (jump-point search, exact on the lattice), each route
   certified by exact clearance; per-query wall time of ``plan()`` and lengths;
3. **exact reference**: the same first pairs with the plain A* (``search=plain``) on the same
   lattice, where it fits: the route lengths must be equal (the jump-point search is exact,
   not bounded). Grid routes are timed and compared unshortened (``smooth=False``: the
   lattice route, certified);
4. **rrtconnect**: the first 3 pairs at the same margin (lattice validity on astar2d's
   reloaded lattice, prepared once; exact final certification).

Targets (issue 12): astar3d and astar2d < 2 s wall per query, preparation < 60 s, reload
< 5 s, peak memory < 6 GB; rrtconnect < 2 s median. Quick mode: ``city:7:2000``, 3 pairs.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

MARGIN = 3.0


def _peak_gb() -> float:
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e6  # KB on Linux


def _pairs(world: Any, n: int, size: float) -> list[tuple[Any, Any]]:
    from utm_toolkit.compare import random_pairs

    return random_pairs(world, n, 0, MARGIN, min_distance_m=size)


# ----------------------------------------------------------------------------- phases
def phase_prep(spec: str, cache: str) -> dict[str, Any]:
    from utm_toolkit.geometry.loaders import load_world
    from utm_toolkit.planners.base import Problem
    from utm_toolkit.planners.registry import make_planner

    t0 = time.perf_counter()
    w = load_world(spec)
    load_s = time.perf_counter() - t0
    out: dict[str, Any] = {"load_s": load_s, "buildings": len(w.buildings)}
    (xmin, ymin, _, xmax, ymax, _) = w.bounds
    p = Problem((xmin + 1, ymin + 1, 0.0), (xmax - 1, ymax - 1, 0.0), world=w, margin_m=MARGIN)
    for name in ("astar3d", "astar2d"):
        pl = make_planner(name, cache_dir=cache)
        t = time.perf_counter()
        lat = pl.prepare(p)
        out[f"{name}_prep_s"] = time.perf_counter() - t
        out["shape"] = list(lat.shape)
    out["cache_bytes"] = sum(f.stat().st_size for f in Path(cache).glob("lattice-*.bin"))
    out["peak_gb"] = _peak_gb()
    return out


def phase_queries(spec: str, cache: str, n: int, size: float, planners: list[str],
                  search: str) -> dict[str, Any]:
    from utm_toolkit.geometry.loaders import load_world
    from utm_toolkit.planners.base import Problem
    from utm_toolkit.planners.registry import make_planner
    from utm_toolkit.planners.run import plan

    w = load_world(spec)
    pairs = _pairs(w, n, size)
    out: dict[str, Any] = {"pairs": [[list(a), list(b)] for a, b in pairs]}
    for name in planners:
        opts: dict[str, Any] = {}
        if name.startswith("astar"):
            opts = {"cache_dir": cache, "heuristic": "octile", "search": search}
        else:  # OMPL's lattice validity reloads astar2d's lattice from the same cache
            opts = {"cache_dir": cache}
        pl = make_planner(name, **opts)
        t = time.perf_counter()
        pl.prepare(Problem(*pairs[0], world=w, margin_m=MARGIN))
        out[f"{name}_reload_s"] = time.perf_counter() - t
        if name.startswith("astar"):
            pl.warm_up()
        rows = []
        for a, b in pairs:
            t = time.perf_counter()
            # grid routes unshortened: the lattice route is what exactness is about
            r = plan(Problem(a, b, world=w, margin_m=MARGIN, seed=0, time_budget_s=120.0), pl,
                     smooth=not name.startswith("astar"))
            rows.append({"wall_s": time.perf_counter() - t, "status": r.status.value,
                         "length_m": r.length_m if r.solved else None,
                         "search_s": float(r.info.get("search_ms", 0.0)) / 1e3,
                         "expansions": r.expansions, "clearance_m": r.min_clearance_m})
        out[name] = rows
    out["peak_gb"] = _peak_gb()
    return out


def _child(args: list[str]) -> dict[str, Any]:
    r = subprocess.run([sys.executable, "-m", "benchmarks.bench_cityscale", *args],
                       capture_output=True, text=True, check=False)
    if r.returncode != 0:
        raise RuntimeError(f"phase {args[0]} failed: {r.stderr.strip().splitlines()[-1:]}")
    return json.loads(r.stdout.strip().splitlines()[-1])  # type: ignore[no-any-return]


# ----------------------------------------------------------------------------- report
def _med(v: list[float]) -> float:
    return float(np.median(v)) if v else float("nan")


def _rows(name: str, rows: list[dict[str, Any]]) -> list[str]:
    walls = [r["wall_s"] for r in rows if r["status"] == "solved"]
    out = [f"   {name:<11} " + "  ".join(
        f"{r['wall_s']:.2f}s/{(r['length_m'] or float('nan')):.0f}m" for r in rows)
        + "   (wall s / m)"]
    if any(r["search_s"] for r in rows):
        out.append(f"   {'':<11} search " + "  ".join(
            f"{r['search_s']:.2f}s/{r['expansions']}" for r in rows) + "   (s / expansions)")
    if walls:
        out.append(f"   {'':<11} median {_med(walls):.2f} s, max {max(walls):.2f} s over "
                   f"{len(walls)} solved of {len(rows)}; min clearance "
                   f"{min(r['clearance_m'] for r in rows if r['clearance_m'] is not None):.3f} m")
    return out


def run(quick: bool = False) -> str:
    spec, n, size = ("city:7:2000", 3, 2000.0) if quick else ("city:7:5000", 5, 5000.0)
    n_ref = 1 if quick else 2
    lines = [f"# city scale (issue 12): {spec} at 1 m, 7 levels, margin {MARGIN:g} m"]
    targets = []
    with tempfile.TemporaryDirectory(prefix="utm-bench-cache-") as cache:
        prep = _child(["prep", spec, cache])
        lines.append(f"\n## preparation (fresh process, empty cache): grid {prep['shape']}, "
                     f"{prep['buildings']} buildings")
        lines.append(f"   load {prep['load_s']:.1f} s; astar3d {prep['astar3d_prep_s']:.1f} s, "
                     f"astar2d {prep['astar2d_prep_s']:.1f} s; cache "
                     f"{prep['cache_bytes'] / 1e9:.2f} GB; peak {prep['peak_gb']:.2f} GB")
        q = _child(["queries", spec, cache, str(n), str(size), "astar3d,astar2d", "jps"])
        lines.append(f"\n## reload + {n} cross-city queries (fresh process; wall per plan(), "
                     "certification included)")
        lines.append(f"   reload astar3d {q['astar3d_reload_s']:.2f} s, astar2d "
                     f"{q['astar2d_reload_s']:.2f} s; peak {q['peak_gb']:.2f} GB")
        for name in ("astar3d", "astar2d"):
            lines += _rows(name, q[name])
        ref = _child(["queries", spec, cache, str(n_ref), str(size), "astar3d,astar2d",
                      "plain"])
        lines.append(f"\n## exact 1 m lattice A* (search=plain) on the first {n_ref} pairs "
                     f"(peak {ref['peak_gb']:.2f} GB)")
        equal = True
        for name in ("astar3d", "astar2d"):
            lines += _rows(name, ref[name])
            for a, b in zip(q[name][:n_ref], ref[name], strict=True):
                if a["length_m"] is not None and b["length_m"] is not None:
                    ratio = a["length_m"] / b["length_m"]
                    equal &= abs(ratio - 1.0) < 1e-9
                    lines.append(f"   {name} jps/plain length ratio {ratio:.12f}")
        n_rrt = min(n, 3)  # a query takes minutes at 5 km
        rrt = _child(["queries", spec, cache, str(n_rrt), str(size), "rrtconnect", "jps"])
        lines.append(f"\n## rrtconnect, the first {n_rrt} pairs, time budget 120 s "
                     f"(preparation: lattice reload and components "
                     f"{rrt['rrtconnect_reload_s']:.2f} s; peak {rrt['peak_gb']:.2f} GB)")
        lines += _rows("rrtconnect", rrt["rrtconnect"])
    for name in ("astar3d", "astar2d"):
        walls = [r["wall_s"] for r in q[name]]
        targets.append(f"{name} wall per query < 2 s: max {max(walls):.2f} s, median "
                       f"{_med(walls):.2f} s of {len(walls)} "
                       f"{'MET' if max(walls) < 2 else 'NOT MET'}")
    prep_s = prep["astar3d_prep_s"] + prep["astar2d_prep_s"]
    targets.append(f"preparation < 60 s: {prep_s:.1f} s {'MET' if prep_s < 60 else 'NOT MET'}")
    rl = max(q["astar3d_reload_s"], q["astar2d_reload_s"])
    targets.append(f"cache reload < 5 s: {rl:.2f} s {'MET' if rl < 5 else 'NOT MET'}")
    peak = max(prep["peak_gb"], q["peak_gb"])
    targets.append(f"peak memory < 6 GB (prep, queries): {peak:.2f} GB "
                   f"{'MET' if peak < 6 else 'NOT MET'}")
    targets.append(f"routes equal to the exact 1 m lattice A*: {'MET' if equal else 'NOT MET'}")
    rw = [r["wall_s"] for r in rrt["rrtconnect"]]
    targets.append(f"rrtconnect median < 2 s: {_med(rw):.2f} s "
                   f"{'MET' if _med(rw) < 2 else 'NOT MET'}")
    return "\n".join([*lines, "\n## targets", *[f"   {t}" for t in targets]])


def _main(argv: list[str]) -> None:
    if argv and argv[0] == "prep":
        print(json.dumps(phase_prep(argv[1], argv[2])))
    elif argv and argv[0] == "queries":
        print(json.dumps(phase_queries(argv[1], argv[2], int(argv[3]), float(argv[4]),
                                       argv[5].split(","), argv[6])))
    else:
        print(run(quick="--quick" in argv))


if __name__ == "__main__":
    _main(sys.argv[1:])
