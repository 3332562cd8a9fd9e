"""Fast where users wait: every row of the issue's table beside its measured figure, each
against its reference measured in the same run (medians).

1. **loading** the 5 km Gazebo SDF city (``utm world export city:7:5000 --sdf``): the
   streaming reader, against the generated city it was exported from and the element-tree
   reader on the same file;
2. **``utm plan`` astar3d** on that city in a fresh process with the lattice cache warm:
   wall time and ``time_ms``, against the compiled C++ plain A* (``benchmarks/cpp``) on the
   same lattice between the same terminal nodes;
3. **``utm plan`` rrtconnect**, same city, fresh process: wall time;
4. **route shortening** on the paper's map tiled to 2000x2000 (astar2d) and on the 20x1000x1000
   3D grid (astar3d), both raw grids with their worlds of boxes: ``time_ms`` with and without
   shortening, and the lengths against the exact-checks-only shortening of the same routes;
5. **the paper's plain A*** (``-o search=plain --no-smooth``) through ``plan()`` on those two
   grids against the C++ plain A* (thread CPU time both, the same queries and costs), and
   its ``time_ms`` against the kernel's own time.

Quick mode: ``city:7:2000`` and fewer repeats.
"""

from __future__ import annotations

import gc
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

MARGIN = 3.0


def _utm() -> list[str]:
    """The ``utm`` command a user runs (its console script beside this interpreter)."""
    script = Path(sys.executable).with_name("utm")
    return [str(script)] if script.exists() else [sys.executable, "-m", "utm_toolkit.cli"]


def _mark(ok: bool) -> str:
    return "MET" if ok else "NOT MET"


def _med(v: list[float]) -> float:
    return float(statistics.median(v)) if v else float("nan")


# ----------------------------------------------------------------------------- 1. loading
def loading(sdf: Path, spec: str, repeat: int) -> tuple[list[str], list[str]]:
    from utm_toolkit.geometry.loaders import load_world
    from utm_toolkit.geometry.loaders.sdf import PAPER_LEVELS, _parse_xml, _SdfReader

    def timed(fn: Any, k: int = repeat) -> tuple[float, float]:
        """Median wall and CPU (this process) seconds: on a shared machine the CPU time is
        the steadier of the two."""
        wall, cpu = [], []
        for _ in range(k):
            gc.collect()
            c, t = time.process_time(), time.perf_counter()
            w = fn()
            wall.append(time.perf_counter() - t)
            cpu.append(time.process_time() - c)
            del w
        return _med(wall), _med(cpu)

    load_world(str(sdf))  # imports, page cache
    n = len(load_world(str(sdf)).buildings)
    t_sdf, c_sdf = timed(lambda: load_world(str(sdf)))
    t_gen, c_gen = timed(lambda: load_world(spec))
    data = sdf.read_bytes()
    t_tree, c_tree = timed(lambda: _SdfReader(str(sdf), str(sdf.parent)).load(
        _parse_xml(data, str(sdf)), PAPER_LEVELS), 1)
    rate, rate_cpu = n / t_sdf, n / c_sdf
    lines = [f"## 1. loading {sdf.name} ({n} boxes, {len(data) / 1e6:.1f} MB), median of "
             f"{repeat}, wall (CPU)",
             f"   streaming reader {t_sdf:.3f} s ({c_sdf:.3f}): {rate:,.0f} ({rate_cpu:,.0f}) "
             f"boxes/s; element-tree reader {t_tree:.2f} s ({c_tree:.2f}), "
             f"{c_tree / c_sdf:.1f}x; the generated city {spec} {t_gen:.3f} s ({c_gen:.3f})"]
    targets = [f"load the SDF city >= 100k boxes/s (< 0.25 s for the issue's 23,976 boxes): "
               f"{rate:,.0f} boxes/s wall, {rate_cpu:,.0f} CPU ({23976 / rate_cpu:.3f} s CPU "
               f"for 23,976) {_mark(rate_cpu >= 100_000)} (judged on CPU time)"]
    return lines, targets


# ----------------------------------------------------------------------------- 2-3. cold plans
def _plan_cli(sdf: Path, planner: str, a: Any, b: Any, cache: str) -> tuple[float, dict]:
    env = dict(os.environ, UTM_CACHE_DIR=cache)
    cmd = [*_utm(), "plan", "--world", str(sdf), "--planner", planner, "--margin", str(MARGIN),
           "--start", ",".join(f"{v:.3f}" for v in a), "--goal", ",".join(f"{v:.3f}" for v in b),
           "--time-budget", "60", "--json"]
    import resource

    def children_cpu() -> float:
        u = resource.getrusage(resource.RUSAGE_CHILDREN)
        return u.ru_utime + u.ru_stime

    c, t = children_cpu(), time.perf_counter()
    r = subprocess.run(cmd, capture_output=True, text=True, env=env, check=False)
    wall = time.perf_counter() - t
    if r.returncode != 0:
        raise RuntimeError(f"utm plan {planner} failed: {r.stderr.strip()[-300:]}")
    out = json.loads(r.stdout)
    out["cpu_s"] = children_cpu() - c
    return wall, out


def cold(sdf: Path, cache: str, size: float, repeat: int) -> tuple[list[str], list[str]]:
    from utm_toolkit.compare import random_pairs
    from utm_toolkit.geometry.loaders import load_world

    w = load_world(str(sdf))
    ((a, b),) = random_pairs(w, 1, 0, MARGIN, min_distance_m=size)
    lines = [f"\n## 2-3. `utm plan` on {sdf.name} in fresh processes, lattice cache warm "
             f"(median of {repeat}); pair {tuple(round(v) for v in a)} -> "
             f"{tuple(round(v) for v in b)}"]
    targets = []
    out: dict[str, tuple[list[float], list[float], list[float]]] = {}
    for name in ("astar3d", "rrtconnect"):
        t0 = time.perf_counter()
        _plan_cli(sdf, name, a, b, cache)  # fills the cache (its first use)
        first = time.perf_counter() - t0
        walls, cpus, tms = [], [], []
        res: dict = {}
        for _ in range(repeat):
            wall, res = _plan_cli(sdf, name, a, b, cache)
            walls.append(wall)
            cpus.append(res["cpu_s"])
            tms.append(res["time_ms"] / 1e3)
        out[name] = (walls, cpus, tms)
        info = res.get("info", {})
        extra = (f"search {info.get('search_ms', float('nan')) / 1e3:.2f} s"
                 if name == "astar3d" else f"validity {info.get('validity')}")
        lines.append(f"   {name:<10} wall {_med(walls):.2f} s (runs "
                     f"{', '.join(f'{v:.2f}' for v in walls)}), CPU {_med(cpus):.2f} s, "
                     f"time_ms {_med(tms):.2f} s, {extra}, {res['status']} "
                     f"{res['length_m']:.1f} m; first use (cache filled) {first:.1f} s")
    cpp = _cpp_on_city(sdf, cache, a, b)
    walls, cpus, tms = out["astar3d"]
    targets.append(f"astar3d fresh-process wall < 1.5 s: {_med(walls):.2f} s wall, "
                   f"{_med(cpus):.2f} s CPU {_mark(_med(walls) < 1.5)}")
    if cpp is None:
        lines.append("   compiled plain A* on the same lattice: skipped (no g++)")
    else:
        lines.append(f"   compiled C++ plain A* on the same lattice, same terminal nodes: "
                     f"{cpp['cpp_s']:.2f} s CPU ({cpp['cpp_exp']} expansions, lattice cost "
                     f"{cpp['cpp_cost']:.1f} m); astar3d's plan() there {cpp['ours_s']:.2f} s "
                     f"CPU (time_ms {cpp['ours_ms'] / 1e3:.2f} s wall)")
        ratio = cpp["ours_s"] / cpp["cpp_s"]
        targets.append(f"astar3d query <= 0.1x the compiled plain A* on the same lattice: "
                       f"{cpp['ours_s']:.2f} s / {cpp['cpp_s']:.2f} s CPU = {ratio:.3f}x "
                       f"(CLI time_ms {_med(tms):.2f} s wall) {_mark(ratio <= 0.1)}")
    rw, rc, _ = out["rrtconnect"]
    targets.append(f"rrtconnect fresh-process wall < 2.5 s: {_med(rw):.2f} s wall, "
                   f"{_med(rc):.2f} s CPU {_mark(_med(rw) < 2.5)}")
    return lines, targets


def _cpp_on_city(sdf: Path, cache: str, a: Any, b: Any) -> dict[str, float] | None:
    r = subprocess.run([sys.executable, "-m", "benchmarks.bench_speed", "cpp-city", str(sdf),
                        cache, json.dumps([list(a), list(b)])], capture_output=True,
                       text=True, check=False, env=dict(os.environ, UTM_CACHE_DIR=cache))
    if r.returncode != 0:
        raise RuntimeError(f"C++ reference failed: {r.stderr.strip()[-300:]}")
    return json.loads(r.stdout.strip().splitlines()[-1])  # type: ignore[no-any-return]


def cpp_city(sdf: str, cache: str, pair: str) -> dict[str, float] | None:
    """(In a process of its own.) The C++ plain A* on astar3d's lattice of the city between
    the first start and goal terminal nodes astar3d uses, and astar3d's own query there,
    both in thread CPU time (the machine's other work disturbs it least)."""
    from benchmarks.bench_astar import Suite, build_cpp, run_cpp
    from utm_toolkit.geometry.loaders import load_world
    from utm_toolkit.planners.base import Problem
    from utm_toolkit.planners.registry import make_planner
    from utm_toolkit.planners.run import plan

    exe = build_cpp()
    if exe is None:
        return None
    a, b = json.loads(pair)
    w = load_world(sdf)
    p = Problem(tuple(a), tuple(b), world=w, margin_m=MARGIN)
    pl: Any = make_planner("astar3d", cache_dir=cache)
    lat = pl.prepare(p)
    q = pl._query_3d(lat, p, pl.termination(p, None))
    nl, ny, nx = lat.shape
    flat = [(L * ny + iy) * nx + ix for L, iy, ix in (q.starts[0].node, q.goals[0].node)]
    suite = Suite("city", lat.blocked, lat.resolution, np.asarray(lat.levels), True,
                  [(flat[0], flat[1])], ())
    plan(p, pl)  # kernels loaded, index built: the query alone below
    t = time.thread_time()
    r = plan(p, pl)
    ours = time.thread_time() - t
    costs, times, exps = run_cpp(exe, suite, 1)
    return {"cpp_s": times[0], "cpp_cost": costs[0], "cpp_exp": exps[0], "ours_s": ours,
            "ours_ms": r.time_ms}


# ----------------------------------------------------------------------------- 4. shortening
def _grids(quick: bool) -> list[tuple[str, Any, str, list[tuple[tuple, tuple]]]]:
    """The raw 2D 2000x2000 and 3D 20x1000x1000 grids of bench_astar as planning problems
    (grid and its world of boxes), with their queries as points."""
    from benchmarks.bench_astar import build_suites
    from utm_toolkit.geometry.grid import OccupancyGrid

    out = []
    for s, planner in zip(build_suites(quick)[4:], ("astar2d", "astar3d"), strict=True):
        g = OccupancyGrid(s.blocked, s.res, (0.0, 0.0), tuple(float(v) for v in s.levels),
                          source=s.name)
        nl, ny, nx = s.blocked.shape
        pts = []
        for q in s.queries:
            ends = []
            for node in q:
                L, r = divmod(node, ny * nx)
                iy, ix = divmod(r, nx)
                ends.append(((ix + 0.5) * s.res, (iy + 0.5) * s.res, float(s.levels[L])))
            pts.append((ends[0], ends[1]))
        out.append((s.name, g, planner, pts))
    return out


def shortening(quick: bool, repeat: int) -> tuple[list[str], list[str]]:
    from utm_toolkit.geometry.world import world_from_grid
    from utm_toolkit.planners.base import Problem
    from utm_toolkit.planners.certify import route_points
    from utm_toolkit.planners.registry import make_planner
    from utm_toolkit.planners.run import plan
    from utm_toolkit.planners.smooth import shorten

    lines = ["\n## 4. route shortening on raw grids (margin 0, the grid's world of boxes): "
             f"time_ms medians of {repeat} per query"]
    targets = []
    for name, g, planner, pairs in _grids(quick):
        w = world_from_grid(g)
        pl = make_planner(planner, heuristic="octile")
        raw_ms, short_ms, exact_ms, search_ms, gains, worse = [], [], [], [], [], 0
        for a, b in pairs:
            p = Problem(a, b, grid=g, world=w, margin_m=0.0, time_budget_s=60)
            plan(p, pl, smooth=True)  # warm: lattice, index, kernels
            r0 = [plan(p, pl, smooth=False) for _ in range(repeat)]
            r1 = [plan(p, pl, smooth=True) for _ in range(repeat)]
            raw_ms.append(_med([r.time_ms for r in r0]))
            short_ms.append(_med([r.time_ms for r in r1]))
            search_ms.append(_med([r.info["search_ms"] for r in r0]))
            model = p.clearance
            assert model is not None
            pts = route_points(r0[0], p)
            te = []
            for _ in range(repeat):
                t = time.perf_counter()
                ref, _ = shorten(pts, model, p.space, float("inf"))
                te.append((time.perf_counter() - t) * 1e3)
            exact_ms.append(raw_ms[-1] + _med(te))
            ref_len = float(np.linalg.norm(np.diff(ref, axis=0), axis=1).sum())
            gains.append(r1[0].length_m - ref_len)
            worse += r1[0].length_m > ref_len + 1e-9
        ratio = _med(short_ms) / _med(raw_ms)
        ref_ratio = _med(exact_ms) / _med(raw_ms)
        lines.append(f"   {name} ({planner}, {len(pairs)} queries): without {_med(raw_ms):.1f} ms"
                     f" (search {_med(search_ms):.1f} ms), with {_med(short_ms):.1f} ms "
                     f"({ratio:.2f}x); exact checks only {_med(exact_ms):.1f} ms "
                     f"({ref_ratio:.2f}x); length - exact-only length: "
                     f"{', '.join(f'{v:+.2e}' for v in gains)} m")
        targets.append(f"shortening, {name}: with <= 1.5x without, same or shorter routes: "
                       f"{ratio:.2f}x, {len(pairs) - worse}/{len(pairs)} same or shorter "
                       f"{_mark(ratio <= 1.5 and worse == 0)}")
    return lines, targets


# ----------------------------------------------------------------------------- 5. plain A*
def plain_vs_cpp(quick: bool, rounds: int) -> tuple[list[str], list[str]]:
    from benchmarks.bench_astar import build_cpp, build_suites, run_cpp
    from utm_toolkit.planners.base import Problem
    from utm_toolkit.planners.registry import make_planner
    from utm_toolkit.planners.run import plan

    lines = ["\n## 5. the paper's plain A* (search=plain, no shortening, paper protocol without "
             "inflation) through plan() against the compiled C++ plain A*: thread CPU time, "
             f"best of {rounds} rounds per query"]
    targets: list[str] = []
    exe = build_cpp()
    if exe is None:
        return [*lines, "   skipped: g++ not found"], targets
    suites = build_suites(quick)[4:]
    for s, (name, g, planner, pairs) in zip(suites, _grids(quick), strict=True):
        pl = make_planner(planner, search="plain", heuristic="octile", paper_inflation=0)
        probs = [Problem(a, b, grid=g, time_budget_s=60) for a, b in pairs]
        for p in probs:
            plan(p, pl, smooth=False)  # warm
        ours: list[float] = [float("inf")] * len(probs)
        cpp: list[float] = [float("inf")] * len(probs)
        within: list[float] = []
        ok = True
        for _ in range(rounds):
            for k, p in enumerate(probs):
                t = time.thread_time()
                r = plan(p, pl, smooth=False)
                ours[k] = min(ours[k], time.thread_time() - t)
                within.append(r.time_ms / r.info["search_ms"])
                cc, tc, _ = run_cpp(exe, type(s)(s.name, s.blocked, s.res, s.levels,
                                                  s.three_d, [s.queries[k]], ()), 3)
                cpp[k] = min(cpp[k], tc[0])
                ok &= abs(r.info["grid_cost_m"] - cc[0]) < 1e-6
        ratios = [a / b for a, b in zip(ours, cpp, strict=True)]
        lines.append(f"   {name}: plan()/C++ per query {', '.join(f'{v:.2f}' for v in ratios)}, "
                     f"median {_med(ratios):.2f}; time_ms / kernel time median "
                     f"{_med(within):.3f}; costs equal: {'yes' if ok else 'NO'}")
        targets.append(f"plain A*, {name}: plan() <= 1.2x compiled C++: {_med(ratios):.2f}x "
                       f"{_mark(_med(ratios) <= 1.2 and ok)}")
        targets.append(f"plain A*, {name}: time_ms <= 1.1x the kernel's time: "
                       f"{_med(within):.3f}x {_mark(_med(within) <= 1.1)}")
    return lines, targets


# ----------------------------------------------------------------------------- run
def run(quick: bool = False) -> str:
    spec, size = ("city:7:2000", 2000.0) if quick else ("city:7:5000", 5000.0)
    lines = ["# fast where users wait (medians; references measured in this run)"]
    targets: list[str] = []
    with tempfile.TemporaryDirectory(prefix="utm-bench-speed-") as tmp:
        sdf = Path(tmp) / f"{spec.replace(':', '_')}.world"
        subprocess.run([*_utm(), "world", "export", spec, "--sdf", str(sdf)], check=True,
                       capture_output=True)
        for part in (lambda: loading(sdf, spec, 3 if quick else 5),
                     lambda: cold(sdf, str(Path(tmp) / "cache"), size, 2 if quick else 3)):
            more, tg = part()
            lines += more
            targets += tg
    for part in (lambda: shortening(quick, 3 if quick else 5),
                 lambda: plain_vs_cpp(quick, 2 if quick else 5)):
        more, tg = part()
        lines += more
        targets += tg
    return "\n".join([*lines, "\n## targets", *[f"   {t}" for t in targets]])


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "cpp-city":
        print(json.dumps(cpp_city(*sys.argv[2:5])))
    else:
        print(run(quick="--quick" in sys.argv))
