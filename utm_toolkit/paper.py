"""The paper's protocol and tables (``utm reproduce-paper``).

Protocol (the "paper's protocol" contract): maps map55..map115, safety distance 5 cells
inflated in x and y (and 5 // 10 = 0 levels upward), 5x5 block reduction to 7x40x40, cells
of 5 m, levels 10 m apart. 2D: every level separately, cost = min over levels of (route + 2
x altitude). 3D: start and goal on level 0 (55 m), cost + 2 x 55. Goals are the paper's (row
from the top, column) on the reduced grid; start (0, 0). The unreduced run uses 1 m cells
and goal (5a+2, 5b+2).
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from .errors import InputError, PlanningError
from .io.inputs import shown
from .io.outputs import atomic_path, check_output_dir

PAPER_GOALS: tuple[tuple[int, int], ...] = (
    (0, 10), (0, 30), (10, 30), (20, 10), (20, 20), (20, 30),
    (30, 10), (30, 30), (30, 39), (39, 10), (39, 30), (39, 39),
)
SAFETY_CELLS = 5
REDUCE = 5
SETTINGS = ("2d", "3d", "2d_original")
HEURISTICS = ("euclidean", "manhattan", "octile")


def paper_data_dir() -> Path:
    """The paper's data shipped inside the package (MIT, see LICENSE-data.txt)."""
    return Path(str(resources.files("utm_toolkit") / "data" / "paper"))


def paper_maps_dir() -> Path:
    """Directory of the paper's seven map_server maps (map55..map115)."""
    return paper_data_dir() / "maps"


def paper_world_path() -> Path:
    """The paper's Gazebo world, city2.world."""
    return paper_data_dir() / "worlds" / "city2.world"


@dataclass(frozen=True)
class PaperRow:
    """One query of the paper's tables, ours beside the published value."""

    goal: tuple[int, int]
    setting: str
    heuristic: str
    length_m: float
    time_ms: float
    expansions: int
    published_length_m: float | None
    published_time_ms: float | None

    def to_json(self) -> dict[str, Any]:
        """The row as JSON."""
        d = asdict(self)
        d["goal"] = list(self.goal)
        return d


def published_results(path: str | Path | None = None) -> dict[tuple[str, str], dict]:
    """Parse the paper's runtime_results.txt: {(setting, heuristic): {goal: (cost, ms)}}."""
    p = Path(path) if path else paper_data_dir() / "runtime_results.txt"
    out: dict[tuple[str, str], dict] = {}
    key: tuple[str, str] | None = None
    heads = {
        "2D ALGORITHM WITH EUCLIDEAN": ("2d", "euclidean"),
        "2D ALGORITHM WITH MANHATTAN": ("2d", "manhattan"),
        "3D ALGORITHM WITH EUCLIDEAN": ("3d", "euclidean"),
        "3D ALGORITHM WITH MANHATTAN": ("3d", "manhattan"),
        "2D ALGORITHM WITHOUT MAP REDUCTION": ("2d_original", "euclidean"),
    }
    num = r"([-+0-9.eE]+)"
    pat = re.compile(r"\(([\d, ]+)\):?\s.*?cost:\s*" + num + r".*?time:\s*" + num)
    for line in p.read_text().splitlines():
        for h, k in heads.items():
            if line.startswith(h):
                key = k
                out[key] = {}
        m = pat.search(line)
        if m and key is not None:
            idx = tuple(int(v) for v in m.group(1).split(","))
            goal = (idx[-2], idx[-1])
            out[key][goal] = (float(m.group(2)), float(m.group(3)) * 1e3)
        if line.startswith("Route Length LaTeX"):
            key = None
    return out


def parse_goals(spec: str) -> tuple[tuple[int, int], ...]:
    """``"a,b;a,b"`` -> goals (row from the top, column) on the reduced 40x40 grid."""
    goals = []
    for part in spec.split(";"):
        part = part.strip()
        if not part:
            continue
        try:
            a, b = (int(v) for v in part.split(","))
        except ValueError:
            raise InputError(f"goal {shown(part)}: expected ROW,COLUMN integers, e.g. 20,30"
                             ) from None
        if not (0 <= a < 40 and 0 <= b < 40):
            raise InputError(f"goal {shown(part)}: row and column must be in 0..39 (the 40x40 "
                             "grid)")
        goals.append((a, b))
    if not goals:
        raise InputError(f"goals {shown(spec)}: expected at least one ROW,COLUMN pair")
    return tuple(goals)


def _planner_configs(setting: str, heuristics: Sequence[str]) -> list[tuple[str, dict]]:
    """The registered grid A* with the paper's options, one configuration per heuristic."""
    if setting == "2d_original":  # the unreduced map; the paper ran it with euclidean only
        return [("astar2d", {"heuristic": h, "paper_inflation": SAFETY_CELLS})
                for h in heuristics if h in ("euclidean", "octile")]
    name = "astar3d" if setting == "3d" else "astar2d"
    return [(name, {"heuristic": h, "paper_inflation": SAFETY_CELLS, "reduce": REDUCE})
            for h in heuristics]


def reproduce_paper(maps_dir: str | Path | None = None,
                    goals: Sequence[tuple[int, int]] = PAPER_GOALS,
                    heuristics: Sequence[str] = HEURISTICS, repeats: int = 5) -> list[PaperRow]:
    """Run the paper's protocol; one row per goal, setting and heuristic.

    Each setting is one :func:`utm_toolkit.compare.compare` of the grid A* configurations
    (one per heuristic) over the goals as scenarios, ``repeats`` runs each; ``time_ms`` is
    the median search time over those runs (compilation excluded by compare's warm-up).

    Raises
    ------
    InputError
        ``repeats`` < 1, or maps that are not 200 x 200.
    PlanningError
        A goal inside an obstacle (or its inflation).
    """
    from .compare import Scenario, compare
    from .geometry.loaders.occupancy import load_map_stack

    if isinstance(repeats, bool) or not isinstance(repeats, int) or repeats < 1:
        raise InputError(f"repeats {repeats!r}: expected an integer >= 1 (timing runs per query)")
    grid = load_map_stack(maps_dir or paper_maps_dir())
    if grid.shape[1] % REDUCE or grid.shape[2] % REDUCE:
        raise InputError(f"{grid.source}: the paper's maps are 200x200; got "
                         f"{grid.shape[2]}x{grid.shape[1]}")
    pub = published_results()
    ox, oy = grid.origin
    top = oy + grid.shape[1] * grid.resolution

    def centre(row: int, col: int, cell: float) -> tuple[float, float, float]:
        return (ox + (col + 0.5) * cell, top - (row + 0.5) * cell, 0.0)

    def scenario(a: int, b: int, setting: str) -> Scenario:
        if setting == "2d_original":
            start = centre(0, 0, grid.resolution)
            goal = centre(REDUCE * a + 2, REDUCE * b + 2, grid.resolution)
        else:
            cell_r = grid.resolution * REDUCE
            start, goal = centre(0, 0, cell_r), centre(a, b, cell_r)
        return Scenario(f"goal_{a}_{b}", start, goal, grid=grid)

    unique_goals = list(dict.fromkeys((int(a), int(b)) for a, b in goals))
    rows: list[PaperRow] = []
    for setting in SETTINGS:
        configs = _planner_configs(setting, heuristics)
        if not configs:
            continue
        result = compare([scenario(a, b, setting) for a, b in unique_goals], configs,
                         runs=repeats, on_error="raise")
        runs: dict[tuple[str, str], list[Any]] = {}
        for rec in result.rows:
            if rec.status in ("invalid_start", "invalid_goal"):
                raise PlanningError(rec.message)
            runs.setdefault((rec.scenario, rec.config), []).append(rec)
        for cfg in result.configs:
            h = str(cfg.options["heuristic"])
            table = pub.get((setting, h), {})
            for a, b in goals:
                recs = sorted(runs[(f"goal_{a}_{b}", cfg.label)], key=lambda r: r.run)
                first = recs[0]
                ms = float(np.median([r.time_ms for r in recs]))
                p = table.get((a, b))
                length = first.length_m if first.status == "solved" else math.inf
                rows.append(PaperRow((a, b), setting, h, length, ms,
                                     int(first.expansions or 0),
                                     p[0] if p else None, p[1] if p else None))
    return rows


@dataclass(frozen=True)
class Comparison:
    """One of the paper's comparisons, as a paired Wilcoxon signed-rank test on our data."""

    name: str
    quantity: str
    a: str
    b: str
    ratio_ours: float
    ratio_paper: float | None
    p_value: float | None
    n: int


def _series(rows: Sequence[PaperRow], setting: str, h: str, field: str,
            published: bool = False) -> dict[tuple[int, int], float]:
    out = {}
    for r in rows:
        if r.setting == setting and r.heuristic == h:
            v = getattr(r, ("published_" + field) if published else field)
            if v is not None:
                out[r.goal] = float(v)
    return out


def comparisons(rows: Sequence[PaperRow]) -> list[Comparison]:
    """The paper's comparisons: ratios of totals (ours and the paper's, in %) and Wilcoxon
    signed-rank p-values on our paired values (None where all differences are zero)."""
    from .compare.stats import wilcoxon_pair

    specs = [
        ("2D: euclidean vs manhattan", "time_ms", ("2d", "euclidean"), ("2d", "manhattan")),
        ("3D: euclidean vs manhattan", "time_ms", ("3d", "euclidean"), ("3d", "manhattan")),
        ("3D: manhattan vs euclidean", "length_m", ("3d", "manhattan"), ("3d", "euclidean")),
        ("2D vs 3D (euclidean)", "length_m", ("2d", "euclidean"), ("3d", "euclidean")),
        ("original vs reduced 2D map", "time_ms", ("2d_original", "euclidean"),
         ("2d", "euclidean")),
        ("reduced vs original 2D map", "length_m", ("2d", "euclidean"),
         ("2d_original", "euclidean")),
    ]
    out = []
    for name, q, sa, sb in specs:
        A, B = _series(rows, *sa, q), _series(rows, *sb, q)
        keys = sorted(set(A) & set(B))
        if not keys:
            continue
        x = np.array([A[k] for k in keys])
        y = np.array([B[k] for k in keys])
        ratio = float(x.sum() / y.sum() * 100.0)
        PA, PB = _series(rows, *sa, q, True), _series(rows, *sb, q, True)
        pk = sorted(set(PA) & set(PB))
        rp = float(sum(PA[k] for k in pk) / sum(PB[k] for k in pk) * 100.0) if pk else None
        p: float | None = None
        if len(keys) >= 2:
            # Differences below 1e-9 (ms or m) are rounding, not a difference.
            p = wilcoxon_pair(x, y, zero_tol=1e-9)[1]
            p = None if math.isnan(p) else p
        out.append(Comparison(name, q, f"{sa[0]}/{sa[1]}", f"{sb[0]}/{sb[1]}", ratio, rp, p,
                              len(keys)))
    return out


def format_tables(rows: Sequence[PaperRow]) -> str:
    """The paper's tables with our values beside the published ones."""
    lines: list[str] = []
    labels = {"2d": "2D, reduced 40x40 grid (5 m cells)", "3d": "3D, reduced 7x40x40 grid",
              "2d_original": "2D, original 200x200 grid (1 m cells)"}
    for setting in SETTINGS:
        hs = sorted({r.heuristic for r in rows if r.setting == setting},
                    key=lambda h: HEURISTICS.index(h) if h in HEURISTICS else 9)
        if not hs:
            continue
        lines.append(f"== {labels[setting]} ==")
        head = f"{'goal':>9}"
        for h in hs:
            head += f" | {h[:9]:>9} len  paper len   ms ours  ms paper  speed-up"
        lines.append(head)
        goals = [r.goal for r in rows if r.setting == setting and r.heuristic == hs[0]]
        for gl in goals:
            line = f"{str(gl):>9}"
            for h in hs:
                r = next(x for x in rows if x.setting == setting and x.heuristic == h
                         and x.goal == gl)
                pl = f"{r.published_length_m:9.2f}" if r.published_length_m is not None else " " * 9
                pt = f"{r.published_time_ms:9.2f}" if r.published_time_ms is not None else " " * 9
                su = (f"{r.published_time_ms / r.time_ms:8.0f}x"
                      if r.published_time_ms and r.time_ms > 0 else " " * 9)
                mark = ""
                if r.published_length_m is not None:
                    mark = "=" if abs(r.length_m - r.published_length_m) < 1e-6 else "*"
                line += f" | {r.length_m:12.2f}{mark} {pl} {r.time_ms:9.3f} {pt} {su}"
            lines.append(line)
        lines.append("")
    lines.append("'=' equals the published cost to 1e-6 m; '*' differs (the paper's inadmissible "
                 "manhattan search depends on its tie-breaking).")
    lines.append("")
    lines.append("== comparisons (ratio of totals, %; Wilcoxon signed-rank on our values) ==")
    for c in comparisons(rows):
        rp = f"{c.ratio_paper:8.2f}" if c.ratio_paper is not None else "       -"
        p = f"{c.p_value:.3g}" if c.p_value is not None else "n/a (identical)"
        lines.append(f"{c.name:<30} {c.quantity:<9} ours {c.ratio_ours:8.2f}  paper {rp}  "
                     f"p = {p}  (n = {c.n})")
    return "\n".join(lines)


def write_figures(rows: Sequence[PaperRow], out_dir: str | Path) -> list[Path]:
    """The paper's three figures (time vs route length scatter) as PNG files."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    d = check_output_dir(out_dir, "figures folder")
    figs = [
        ("fig_2d_heuristics.png", "2D: euclidean vs manhattan",
         [("2d", "euclidean"), ("2d", "manhattan"), ("2d", "octile")]),
        ("fig_3d_heuristics.png", "3D: euclidean vs manhattan",
         [("3d", "euclidean"), ("3d", "manhattan"), ("3d", "octile")]),
        ("fig_reduction.png", "2D: reduced vs original map",
         [("2d", "euclidean"), ("2d_original", "euclidean")]),
    ]
    paths = []
    for fname, title, series in figs:
        fig, ax = plt.subplots(figsize=(6, 4.5), dpi=110)
        for setting, h in series:
            pts = [(r.length_m, r.time_ms) for r in rows if r.setting == setting
                   and r.heuristic == h and math.isfinite(r.length_m)]
            if pts:
                xs, ys = zip(*pts, strict=True)
                ax.scatter(xs, ys, label=f"{setting} {h} (ours)", s=22)
            pub = [(r.published_length_m, r.published_time_ms) for r in rows
                   if r.setting == setting and r.heuristic == h and r.published_time_ms]
            if pub:
                xs, ys = zip(*pub, strict=True)
                ax.scatter(xs, ys, marker="x", label=f"{setting} {h} (paper)", s=22)
        ax.set_yscale("log")
        ax.set_xlabel("route length (m)")
        ax.set_ylabel("planning time (ms, log)")
        ax.set_title(title)
        ax.legend(fontsize=7)
        ax.grid(True, alpha=0.3)
        fig.tight_layout()
        p = d / fname
        try:
            with atomic_path(p, "figure") as tmp:
                fig.savefig(tmp)
        finally:
            plt.close(fig)
        paths.append(p)
    return paths
