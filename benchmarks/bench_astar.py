"""Grid A* speed against the peers a user would pick instead, same queries, one process.

Suites: the paper's reduced 7x40x40 grid, its 7x200x200 original, the 200x200 map tiled to
2000x2000, and a 20x1000x1000 3D grid. Peers: scipy.sparse.csgraph.dijkstra (explicit graph;
construction time reported apart), scikit-image graph.MCP_Geometric, networkx astar_path,
the `pathfinding` package (2D only). Every peer gets the same blocked cells and move rules
(8/26-connected, corner cutting, Euclidean step lengths). Times are medians per query.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from utm_toolkit.geometry.freespace.lattice import pad_flat
from utm_toolkit.geometry.loaders.occupancy import load_map_stack
from utm_toolkit.paper import PAPER_GOALS, paper_maps_dir
from utm_toolkit.planners._astar_core import HEURISTICS, Workspace, warm_up

Query = tuple[int, int]  # flat start, flat goal


@dataclass
class Suite:
    name: str
    blocked: np.ndarray  # [L, iy, ix] bool
    res: float
    levels: np.ndarray
    three_d: bool
    queries: list[Query]
    peers: tuple[str, ...]
    notes: list[str] = field(default_factory=list)


def _paper_blocked(reduce: int) -> tuple[np.ndarray, float]:
    g = load_map_stack(paper_maps_dir()).inflate_paper(5).reduce(reduce)
    return g.data.copy(), g.resolution


def _flat(shape: tuple[int, int, int], L: int, iy: int, ix: int) -> int:
    return (L * shape[1] + iy) * shape[2] + ix


def _random_queries(blocked: np.ndarray, n: int, seed: int, min_sep: float,
                    level: int | None = 0) -> list[Query]:
    rng = np.random.default_rng(seed)
    nl, ny, nx = blocked.shape
    out: list[Query] = []
    while len(out) < n:
        L0 = level if level is not None else int(rng.integers(nl))
        L1 = level if level is not None else int(rng.integers(nl))
        a = (int(rng.integers(ny)), int(rng.integers(nx)))
        b = (int(rng.integers(ny)), int(rng.integers(nx)))
        if blocked[L0][a] or blocked[L1][b] or math.dist(a, b) < min_sep:
            continue
        out.append((_flat(blocked.shape, L0, *a), _flat(blocked.shape, L1, *b)))
    return out


def _levels_chosen_by_astar2d(reduce: int) -> list[int]:
    """The level the paper's 2D planner picks for each paper goal (index into 55..115)."""
    from utm_toolkit.planners.astar_grid import AStar2D
    from utm_toolkit.planners.base import Problem

    grid = load_map_stack(paper_maps_dir())
    cell = grid.resolution * reduce
    planner = AStar2D(paper_inflation=5, reduce=reduce)
    out = []
    for a, b in PAPER_GOALS:
        ra, rb = (a, b) if reduce > 1 else (5 * a + 2, 5 * b + 2)
        start = (-100 + 0.5 * cell, 100 - 0.5 * cell, 0.0)
        goal = (-100 + (rb + 0.5) * cell, 100 - (ra + 0.5) * cell, 0.0)
        r = planner.plan(Problem(start, goal, grid=grid))
        out.append(grid.levels.index(r.info["level_m"]))
    return out


def build_suites(quick: bool) -> list[Suite]:
    red, rres = _paper_blocked(5)
    orig, ores = _paper_blocked(1)
    lv7 = np.arange(55.0, 116.0, 10.0)
    ny = red.shape[1]
    paper3d = [(_flat(red.shape, 0, ny - 1, 0), _flat(red.shape, 0, ny - 1 - a, b))
               for a, b in PAPER_GOALS]
    lv2d = _levels_chosen_by_astar2d(5)
    paper2d = [(_flat(red.shape, L, ny - 1, 0), _flat(red.shape, L, ny - 1 - a, b))
               for (a, b), L in zip(PAPER_GOALS, lv2d, strict=True)]
    oy = orig.shape[1]
    orig3d = [(_flat(orig.shape, 0, oy - 1, 0), _flat(orig.shape, 0, oy - 1 - (5 * a + 2), 5 * b + 2))
              for a, b in PAPER_GOALS]
    lvo = _levels_chosen_by_astar2d(1)
    orig2d = [(_flat(orig.shape, L, oy - 1, 0), _flat(orig.shape, L, oy - 1 - (5 * a + 2), 5 * b + 2))
              for (a, b), L in zip(PAPER_GOALS, lvo, strict=True)]
    tiled = np.tile(orig[:1], (1, 10, 10))
    lv20 = 55.0 + 5.0 * np.arange(20)
    big = np.tile(orig[np.minimum((np.arange(20) * 7) // 20, 6)], (1, 5, 5))
    all_peers = ("scipy", "skimage", "networkx", "pathfinding")
    suites = [
        Suite("paper 7x40x40, 3D (12 paper goals)", red, rres, lv7, True, paper3d,
              ("scipy", "skimage", "networkx")),
        Suite("paper 7x40x40, 2D on each goal's best level", red, rres, lv7, False, paper2d,
              all_peers),
        Suite("paper 7x200x200 original, 3D", orig, ores, lv7, True, orig3d[:6 if quick else 12],
              ("scipy", "skimage", "networkx")),
        Suite("paper 7x200x200 original, 2D on each goal's best level", orig, ores, lv7, False,
              orig2d, all_peers),
        Suite("200x200 tiled to 2000x2000, 2D", tiled, ores, lv7[:1], False,
              _random_queries(tiled, 3 if quick else 6, 1, 1200.0), ("scipy", "skimage")),
        Suite("20x1000x1000, 3D", big, ores, lv20, True,
              _random_queries(big, 2, 2, 600.0, level=None), ("skimage",)),
    ]
    suites[4].notes.append("networkx/pathfinding skipped: a 4M-node Python graph needs >10 GB "
                           "and minutes per query")
    suites[5].notes.append("scipy skipped: the explicit 26-connected graph has 520M edges "
                           "(~12 GB); networkx/pathfinding likewise")
    return suites


# ----------------------------------------------------------------------------- ours
def run_ours(s: Suite, heuristic: str, repeats: int, clock: Callable[[], float] = time.perf_counter
             ) -> tuple[list[float], list[float], list[int]]:
    nl, ny, nx = s.blocked.shape
    ws = Workspace((nl, ny, nx))
    b = pad_flat(s.blocked)
    empty = np.zeros(0, np.uint8)

    def cell(n: int) -> tuple[int, int, int]:
        L, r = divmod(n, ny * nx)
        return (L, *divmod(r, nx))

    costs, times, exps = [], [], []
    for q in s.queries:
        ts = []
        for _ in range(repeats):
            t0 = clock()
            c, e, *_ = ws.search(b, empty, s.res, s.levels, [(cell(q[0]), 0.0)],
                                 [(cell(q[1]), 0.0)], HEURISTICS[heuristic], 1.0, True,
                                 s.three_d)
            ts.append(clock() - t0)
        costs.append(c)
        times.append(float(np.median(ts)))
        exps.append(e)
    return costs, times, exps


# ----------------------------------------------------------------------------- C++ reference
CPP_SRC = Path(__file__).resolve().parent / "cpp" / "astar_ref.cpp"


def build_cpp() -> Path | None:
    """Compile the C++ reference A* (g++ -O3) into a temporary directory; None without g++."""
    import shutil
    import subprocess
    import tempfile

    gxx = shutil.which("g++")
    if gxx is None:
        return None
    exe = Path(tempfile.mkdtemp(prefix="utm-bench-")) / "astar_ref"
    subprocess.run([gxx, "-O3", "-std=c++17", "-o", str(exe), str(CPP_SRC)], check=True,
                   capture_output=True)
    return exe


def run_cpp(exe: Path, s: Suite, repeats: int) -> tuple[list[float], list[float], list[int]]:
    """The same queries through the compiled reference (octile heuristic, same step costs)."""
    import subprocess
    import tempfile

    nl, ny, nx = s.blocked.shape
    with tempfile.NamedTemporaryFile(suffix=".bin", delete=False) as fh:
        fh.write(np.array([nl, ny, nx, int(s.three_d), len(s.queries), repeats],
                          np.int64).tobytes())
        fh.write(np.array([s.res], np.float64).tobytes())
        fh.write(np.asarray(s.levels, np.float64).tobytes())
        fh.write(np.ascontiguousarray(s.blocked, np.uint8).tobytes())
        fh.write(np.asarray(s.queries, np.int64).reshape(-1).tobytes())
        path = fh.name
    out = subprocess.run([str(exe), path], check=True, capture_output=True, text=True).stdout
    Path(path).unlink()
    rows = [ln.split() for ln in out.strip().splitlines()]
    return ([float(r[0]) for r in rows], [float(r[2]) for r in rows], [int(r[1]) for r in rows])


# ----------------------------------------------------------------------------- peers
def explicit_graph(s: Suite):
    from scipy.sparse import coo_matrix

    nl, ny, nx = s.blocked.shape
    idx = np.arange(nl * ny * nx).reshape(nl, ny, nx)
    rows, cols, w = [], [], []
    dzs = (-1, 0, 1) if s.three_d else (0,)
    for dz, dy, dx in itertools.product(dzs, (-1, 0, 1), (-1, 0, 1)):
        if (dz, dy, dx) == (0, 0, 0):
            continue
        sl0 = tuple(slice(max(0, -d), n - max(0, d)) for d, n in zip((dz, dy, dx), (nl, ny, nx),
                                                                      strict=True))
        sl1 = tuple(slice(max(0, d), n - max(0, -d)) for d, n in zip((dz, dy, dx), (nl, ny, nx),
                                                                      strict=True))
        ok = ~s.blocked[sl0] & ~s.blocked[sl1]
        a, b = idx[sl0][ok], idx[sl1][ok]
        L0, L1 = a // (ny * nx), b // (ny * nx)
        vz = s.levels[L1] - s.levels[L0]
        rows.append(a)
        cols.append(b)
        w.append(np.sqrt((dx * s.res) ** 2 + (dy * s.res) ** 2 + vz**2))
    n = nl * ny * nx
    return coo_matrix((np.concatenate(w), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(n, n)).tocsr()


def peer_scipy(s: Suite) -> tuple[Callable[[Query], float], float]:
    from scipy.sparse.csgraph import dijkstra

    t0 = time.perf_counter()
    G = explicit_graph(s)
    build = time.perf_counter() - t0
    return (lambda q: float(dijkstra(G, indices=q[0], min_only=True)[q[1]])), build


def peer_skimage(s: Suite) -> tuple[Callable[[Query], float], float]:
    from skimage.graph import MCP_Geometric

    nl, ny, nx = s.blocked.shape
    if s.three_d:
        if not np.allclose(np.diff(s.levels), s.levels[1] - s.levels[0]):
            raise ValueError("uneven levels")
        costs = np.where(s.blocked, np.inf, 1.0)
        sampling: tuple[float, ...] = (float(s.levels[1] - s.levels[0]), s.res, s.res)
    else:
        sampling = (s.res, s.res)

    def unflat(n: int) -> tuple[int, ...]:
        L, r = divmod(n, ny * nx)
        iy, ix = divmod(r, nx)
        return (L, iy, ix) if s.three_d else (iy, ix)

    def query(q: Query) -> float:
        c = costs if s.three_d else np.where(s.blocked[q[0] // (ny * nx)], np.inf, 1.0)
        m = MCP_Geometric(c, fully_connected=True, sampling=sampling)
        cum, _ = m.find_costs([unflat(q[0])], [unflat(q[1])])
        # MCP charges a step by the mean of both node costs times the step length: with
        # unit costs that is the step length, the same metric as ours
        return float(cum[unflat(q[1])])

    return query, 0.0


def peer_networkx(s: Suite) -> tuple[Callable[[Query], float], float]:
    import networkx as nx_

    t0 = time.perf_counter()
    G = nx_.from_scipy_sparse_array(explicit_graph(s), create_using=nx_.DiGraph)
    build = time.perf_counter() - t0
    nl, ny, nx = s.blocked.shape

    def coord(n: int) -> np.ndarray:
        L, r = divmod(n, ny * nx)
        iy, ix = divmod(r, nx)
        return np.array([ix * s.res, iy * s.res, s.levels[L]])

    def query(q: Query) -> float:
        g = coord(q[1])
        path = nx_.astar_path(G, q[0], q[1], heuristic=lambda u, v: float(np.linalg.norm(
            coord(u) - g)), weight="weight")
        return float(sum(G[a][b]["weight"] for a, b in zip(path, path[1:], strict=False)))

    return query, build


def peer_pathfinding(s: Suite) -> tuple[Callable[[Query], float], float]:
    from pathfinding.core.diagonal_movement import DiagonalMovement
    from pathfinding.core.grid import Grid
    from pathfinding.finder.a_star import AStarFinder

    if s.three_d:
        raise ValueError("2D only")
    ny, nx = s.blocked.shape[1:]

    def query(q: Query) -> float:
        L = q[0] // (ny * nx)
        grid = Grid(matrix=np.where(s.blocked[L], 0, 1).tolist())
        sy, sx = divmod(q[0] % (ny * nx), nx)
        gy, gx = divmod(q[1] % (ny * nx), nx)
        finder = AStarFinder(diagonal_movement=DiagonalMovement.always)
        path, _ = finder.find_path(grid.node(sx, sy), grid.node(gx, gy), grid)
        pts = [(p.x, p.y) for p in path]
        if not pts:
            return math.inf
        return float(sum(math.dist(a, b) for a, b in zip(pts, pts[1:], strict=False)) * s.res)

    return query, 0.0


PEERS: dict[str, Callable[[Suite], tuple[Callable[[Query], float], float]]] = {
    "scipy": peer_scipy, "skimage": peer_skimage, "networkx": peer_networkx,
    "pathfinding": peer_pathfinding,
}


def run(quick: bool = False) -> str:
    warm_up()
    repeats = 3 if quick else 7
    lines = ["# grid A* vs peers (median s per query; cost = summed cost over the suite's "
             "queries; ok = equal to our optimal cost to 1e-6)"]
    targets: list[str] = []
    for s in build_suites(quick):
        nq = len(s.queries)
        lines.append(f"\n## {s.name}: {s.blocked.shape}, {nq} queries")
        for n in s.notes:
            lines.append(f"   note: {n}")
        ours: dict[str, tuple[list[float], list[float], list[int]]] = {}
        for h in ("euclidean", "octile", "manhattan"):
            ours[h] = run_ours(s, h, repeats)
        opt_costs = ours["octile"][0]
        lines.append(f"   {'solver':<22}{'median ms':>11}{'max ms':>10}{'sum cost m':>14}"
                     f"{'optimal':>9}{'Mexp/s':>9}{'speed-up':>10}")
        base = float(np.median(ours["octile"][1]))
        for h, (c, t, e) in ours.items():
            ok = all(abs(a - b) < 1e-6 for a, b in zip(c, opt_costs, strict=True))
            rate = sum(e) / sum(t) / 1e6
            lines.append(f"   {'ours/' + h:<22}{np.median(t) * 1e3:11.3f}{max(t) * 1e3:10.3f}"
                         f"{sum(c):14.2f}{'yes' if ok else 'no':>9}{rate:9.2f}{'':>10}")
            if h in ("euclidean", "manhattan") and s.name.startswith("paper 7x40x40"):
                kind = "3D" if s.three_d else "2D"
                slow = sum(1 for v in t if v >= 1e-3)
                targets.append(f"paper reduced grid, {kind} {h}: median {np.median(t) * 1e3:.3f}"
                               f" ms, max {max(t) * 1e3:.3f} ms, {slow} of {len(t)} queries "
                               f">= 1 ms (target: every query < 1 ms)")
            if h == "octile":
                kind = "3D" if s.three_d else "2D"
                targets.append(f"{s.name}: {rate:.2f} M expansions/s with octile "
                               f"(target {'1.5' if s.three_d else '4'} M/s in {kind})")
        for peer in s.peers:
            try:
                fn, build = PEERS[peer](s)
                ts, cs = [], []
                for q in s.queries:
                    reps = 1 if peer in ("networkx", "pathfinding") or s.blocked.size > 1e6 \
                        else min(repeats, 3)
                    tq = []
                    for _ in range(reps):
                        t0 = time.perf_counter()
                        c = fn(q)
                        tq.append(time.perf_counter() - t0)
                    ts.append(float(np.median(tq)))
                    cs.append(c)
                ok = all(abs(a - b) < 1e-6 for a, b in zip(cs, opt_costs, strict=True))
                su = float(np.median(ts)) / base
                extra = f"  (graph build {build:.2f} s, not counted)" if build else ""
                lines.append(f"   {peer:<22}{np.median(ts) * 1e3:11.3f}{max(ts) * 1e3:10.3f}"
                             f"{sum(cs):14.2f}{'yes' if ok else 'no':>9}{'':>9}"
                             f"{su:9.1f}x{extra}")
            except Exception as exc:  # a peer that cannot run this suite is reported, not fatal
                lines.append(f"   {peer:<22} skipped: {type(exc).__name__}: {exc}")
    lines += _cpp_section(build_suites(quick)[4:], targets)
    lines.append("\n## targets")
    lines += [f"   {t}" for t in targets]
    return "\n".join(lines)


def _cpp_section(suites: list[Suite], targets: list[str]) -> list[str]:
    """Ours against the compiled C++ reference (benchmarks/cpp/astar_ref.cpp) on the raw
    grids (no inflation), octile heuristic, same queries: thread CPU time on both sides (a
    shared machine's other processes disturb it least), per query the best of 5 rounds of
    3 runs each (interleaved), then the median ratio."""
    lines = ["\n## against a compiled A* (C++ -O3, binary heap; same grids, queries, costs)"]
    exe = build_cpp()
    if exe is None:
        return [*lines, "   skipped: g++ not found"]
    for s in suites:
        best_o: list[float] | None = None
        best_c: list[float] | None = None
        costs_ok = True
        for _ in range(5):
            co, to, _eo = run_ours(s, "octile", 3, clock=time.thread_time)
            cc, tc, _ec = run_cpp(exe, s, 3)
            costs_ok &= all(abs(a - b) < 1e-6 for a, b in zip(co, cc, strict=True))
            best_o = to if best_o is None else [min(a, b) for a, b in zip(best_o, to, strict=True)]
            best_c = tc if best_c is None else [min(a, b) for a, b in zip(best_c, tc, strict=True)]
        assert best_o is not None and best_c is not None
        ratios = [a / b for a, b in zip(best_o, best_c, strict=True)]
        med = float(np.median(ratios))
        lines.append(f"   {s.name}: ours/C++ time per query {', '.join(f'{r:.2f}' for r in ratios)}"
                     f"; median {med:.2f}; costs equal: {'yes' if costs_ok else 'NO'}")
        targets.append(f"{s.name}: ours/compiled C++ median {med:.2f} (target <= 1.2) "
                       f"{'MET' if med <= 1.2 else 'NOT MET'}")
    return lines


if __name__ == "__main__":
    print(run())
