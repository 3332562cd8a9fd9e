"""The comparison API: tidy table, summary, paired Wilcoxon, exports, figures, OMPL database,
random pairs and pairs files."""

from __future__ import annotations

import json
import math
import sqlite3
from typing import ClassVar

import numpy as np
import pandas as pd
import pytest
from scipy.stats import wilcoxon

from tests.plugins.conftest import ensure_plugin
from utm_toolkit.compare import (
    COLUMNS,
    Scenario,
    check_pairs,
    compare,
    load_pairs_file,
    paired_wilcoxon,
    random_pairs,
    rank_biserial,
    scenarios_from_pairs,
    wilcoxon_pair,
)
from utm_toolkit.errors import InputError, PlanningError, UnknownNameError
from utm_toolkit.geometry.grid import OccupancyGrid
from utm_toolkit.geometry.world import World
from utm_toolkit.planners.base import BasePlanner, Option, PlanResult, Problem
from utm_toolkit.planners.registry import make_planner


class Exploding(BasePlanner):
    """A planner whose plan raises (what a broken plugin does)."""

    name: ClassVar[str] = "exploding"
    options: ClassVar[tuple[Option, ...]] = ()

    def plan(self, problem: Problem) -> PlanResult:
        raise RuntimeError("kaboom inside plan")


def _grid() -> OccupancyGrid:
    occ = np.zeros((2, 30, 30), dtype=bool)
    occ[:, 5:25, 14:16] = True  # a wall with gaps at both ends
    return OccupancyGrid(occ, 2.0, (0.0, 0.0), (40.0, 50.0), source="test-wall")


@pytest.fixture(scope="module")
def result():  # type: ignore[no-untyped-def]
    ensure_plugin()
    g = _grid()
    pairs = [((5.0, 20.0, 0.0), (55.0, 40.0, 0.0)), ((4.0, 50.0, 0.0), (56.0, 10.0, 0.0)),
             ((10.0, 30.0, 0.0), (50.0, 30.0, 0.0))]
    sc = scenarios_from_pairs(pairs, grid=g, margin_m=1.0)
    return compare(sc, ["astar2d", ("astar3d", {"heuristic": "octile"}), "thetastar",
                        Exploding], runs=2, seed=7)


def test_tidy_table_has_one_row_per_run(result) -> None:  # type: ignore[no-untyped-def]
    df = result.to_pandas()
    assert tuple(df.columns) == COLUMNS
    assert len(df) == 3 * 4 * 2
    assert set(df["config"]) == {"astar2d", "astar3d[heuristic=octile]", "thetastar",
                                 "exploding"}
    assert sorted(set(df["seed"])) == [7, 8]
    # The raising planner is recorded as failed with its message; nothing else is lost.
    bad = df[df["planner"] == "exploding"]
    assert (bad["status"] == "failed").all()
    assert bad["message"].str.contains("RuntimeError: kaboom inside plan").all()
    good = df[df["planner"] != "exploding"]
    assert (good["status"] == "solved").all()
    assert json.loads(df[df["planner"] == "astar3d"]["options"].iloc[0]) == {"heuristic": "octile"}


def test_rows_match_direct_planner_calls(result) -> None:  # type: ignore[no-untyped-def]
    df = result.to_pandas()
    g = _grid()
    p = Problem((4.0, 50.0, 0.0), (56.0, 10.0, 0.0), grid=g, margin_m=1.0)
    for name, opts, label in (("astar2d", {}, "astar2d"),
                              ("astar3d", {"heuristic": "octile"}, "astar3d[heuristic=octile]"),
                              ("thetastar", {}, "thetastar")):
        direct = make_planner(name, **opts).plan(p)
        row = df[(df["config"] == label) & (df["scenario"] == "pair002")]
        assert row["length_m"].to_numpy() == pytest.approx([direct.length_m] * 2)
        assert list(row["expansions"]) == [direct.expansions] * 2


def test_summary_matches_the_rows(result) -> None:  # type: ignore[no-untyped-def]
    df = result.to_pandas()
    s = result.summary().set_index("config")
    for label in ("astar2d", "thetastar"):
        sub = df[df["config"] == label]
        lengths = sub["length_m"].to_numpy()
        assert s.loc[label, "success_rate"] == 1.0
        assert s.loc[label, "length_median_m"] == pytest.approx(np.median(lengths))
        q1, q3 = np.percentile(lengths, [25, 75])
        assert s.loc[label, "length_iqr_m"] == pytest.approx(q3 - q1)
        assert s.loc[label, "time_median_ms"] == pytest.approx(np.median(sub["time_ms"]))
    assert s.loc["exploding", "success_rate"] == 0.0
    assert math.isnan(s.loc["exploding", "length_median_m"])


def test_rank_biserial_known_values() -> None:
    assert rank_biserial(np.array([1.0, 2.0, 3.0, -4.0])) == pytest.approx((6 - 4) / 10)
    assert rank_biserial(np.array([1.0, 2.0, 0.0])) == 1.0
    assert math.isnan(rank_biserial(np.zeros(3)))


def test_paired_wilcoxon_against_scipy() -> None:
    rng = np.random.default_rng(0)
    a = rng.normal(100, 10, 12)
    b = a - rng.normal(3, 2, 12)
    rows = []
    for i in range(12):
        for cfg, v in (("A", a[i]), ("B", b[i])):
            rows.append({"scenario": f"s{i}", "run": 0, "config": cfg, "status": "solved",
                         "length_m": v, "time_ms": 1.0})
    # An unsolved run drops its pair.
    rows.append({"scenario": "s99", "run": 0, "config": "A", "status": "no_path",
                 "length_m": np.nan, "time_ms": 1.0})
    rows.append({"scenario": "s99", "run": 0, "config": "B", "status": "solved",
                 "length_m": 1.0, "time_ms": 1.0})
    w = paired_wilcoxon(pd.DataFrame(rows), ["A", "B"], ["length_m", "time_ms"])
    row = w[w["metric"] == "length_m"].iloc[0]
    ref = wilcoxon(a, b)
    assert row["n"] == 12
    assert row["p_value"] == pytest.approx(ref.pvalue)
    assert row["statistic"] == pytest.approx(ref.statistic)
    assert row["rank_biserial"] == pytest.approx(rank_biserial(a - b))
    assert row["median_diff"] == pytest.approx(np.median(a - b))
    tie = w[w["metric"] == "time_ms"].iloc[0]  # all differences zero: undefined
    assert tie["n_nonzero"] == 0 and math.isnan(tie["p_value"])


def test_wilcoxon_pair_against_scipy_and_its_zero_tolerance() -> None:
    rng = np.random.default_rng(3)
    a = rng.normal(50, 5, 9)
    b = a + rng.normal(1, 1, 9)
    ref = wilcoxon(a, b)
    assert wilcoxon_pair(a, b) == pytest.approx((ref.statistic, ref.pvalue))
    # rounding noise below the tolerance is no difference: the test is undefined
    noisy = a + 1e-12 * np.arange(9)
    assert wilcoxon_pair(a, noisy)[1] == pytest.approx(wilcoxon(a, noisy).pvalue)
    assert all(math.isnan(v) for v in wilcoxon_pair(a, noisy, zero_tol=1e-9))
    with pytest.raises(ValueError, match="two 1-D arrays of one length"):
        wilcoxon_pair(a, b[:3])


def test_on_error_raise_propagates_a_planner_exception() -> None:
    sc = scenarios_from_pairs([((5.0, 20.0, 0.0), (55.0, 40.0, 0.0))], grid=_grid())
    with pytest.raises(RuntimeError, match="kaboom inside plan"):
        compare(sc, ["astar2d", Exploding], on_error="raise")
    with pytest.raises(InputError, match="on_error 'ignore'"):
        compare(sc, ["astar2d"], on_error="ignore")  # type: ignore[arg-type]


def test_wilcoxon_on_a_comparison(result) -> None:  # type: ignore[no-untyped-def]
    w = result.wilcoxon()
    pair = w[(w["metric"] == "length_m") & (w["a"] == "astar2d") & (w["b"] == "thetastar")]
    assert int(pair["n"].iloc[0]) == 6
    df = result.to_pandas()
    la = df[df["config"] == "astar2d"].sort_values(["scenario", "run"])["length_m"].to_numpy()
    lt = df[df["config"] == "thetastar"].sort_values(["scenario", "run"])["length_m"].to_numpy()
    assert pair["rank_biserial"].iloc[0] == pytest.approx(rank_biserial(la - lt))
    with_failed = w[(w["a"] == "astar2d") & (w["b"] == "exploding")]
    assert (with_failed["n"] == 0).all()


def test_csv_and_parquet_round_trip(result, tmp_path) -> None:  # type: ignore[no-untyped-def]
    df = result.to_pandas()
    back_csv = pd.read_csv(result.to_csv(tmp_path / "r.csv"))
    back_pq = pd.read_parquet(result.to_parquet(tmp_path / "r.parquet"))
    for back in (back_csv, back_pq):
        assert list(back.columns) == list(COLUMNS)
        assert len(back) == len(df)
        np.testing.assert_allclose(back["length_m"].to_numpy(float),
                                   df["length_m"].to_numpy(float))
        assert list(back["status"]) == list(df["status"])


def test_ompl_benchmark_database(result, tmp_path) -> None:  # type: ignore[no-untyped-def]
    db = result.ompl_database(tmp_path / "benchmark.db", tmp_path / "logs")
    con = sqlite3.connect(db)
    n_runs, = con.execute("SELECT COUNT(*) FROM runs").fetchone()
    assert n_runs == len(result.rows)
    n_exp, = con.execute("SELECT COUNT(*) FROM experiments").fetchone()
    assert n_exp == 3
    names = {r[0] for r in con.execute("SELECT name FROM plannerConfigs")}
    assert "geometric_thetastar" in names and "geometric_exploding" in names
    solved = dict(con.execute(
        "SELECT p.name, SUM(r.solved) FROM runs r JOIN plannerConfigs p ON r.plannerid = p.id "
        "GROUP BY p.name").fetchall())
    assert solved["geometric_exploding"] == 0 and solved["geometric_astar2d"] == 6
    lengths = sorted(r[0] for r in con.execute(
        "SELECT r.solution_length FROM runs r JOIN plannerConfigs p ON r.plannerid = p.id "
        "WHERE p.name = 'geometric_thetastar'"))
    df = result.to_pandas()
    assert lengths == pytest.approx(sorted(df[df["config"] == "thetastar"]["length_m"]))
    crash = con.execute("SELECT description FROM enums WHERE name='status' AND value=7")
    assert crash.fetchone()[0] == "crash"
    # The views ompl_benchmark_statistics computes for Planner Arena exist.
    best = con.execute("SELECT COUNT(*) FROM bestPlannerConfigs").fetchone()[0]
    assert best == 4


def _hue_blobs(img: np.ndarray, color: str, tol: float = 0.03,
               min_px: int = 5) -> list[tuple[float, float]]:
    """Centroids (x, y) in pixels of the connected regions of ``color``'s hue (saturated,
    not dark: alpha over white keeps the hue), regions under ``min_px`` pixels ignored."""
    from matplotlib.colors import rgb_to_hsv, to_rgb
    from scipy import ndimage

    hsv = rgb_to_hsv(np.clip(img[:, :, :3], 0, 1))
    h0 = float(rgb_to_hsv(np.array(to_rgb(color)))[0])
    dh = np.abs(hsv[:, :, 0] - h0)
    mask = (np.minimum(dh, 1 - dh) < tol) & (hsv[:, :, 1] > 0.3) & (hsv[:, :, 2] > 0.3)
    lab, n = ndimage.label(mask, structure=np.ones((3, 3)))
    if n == 0:
        return []
    idx = np.arange(1, n + 1)
    sizes = ndimage.sum_labels(mask, lab, idx)
    centres = ndimage.center_of_mass(mask, lab, idx)
    return sorted((float(x), float(y)) for (y, x), size in zip(centres, sizes, strict=True)
                  if size >= min_px)


def test_figures_show_the_data(result, tmp_path) -> None:  # type: ignore[no-untyped-def]
    """Decoded pixels, not header bytes: each series' colour is drawn where the data says."""
    import matplotlib
    from matplotlib.image import imread

    paths = {p.name: p for p in result.figures(tmp_path)}
    assert set(paths) == {"time_vs_length.png", "length_box.png", "time_box.png"}
    imgs = {name: np.asarray(imread(p)) for name, p in paths.items()}
    for name, img in imgs.items():
        assert img.ndim == 3 and img.shape[0] >= 300 and img.shape[1] >= 400, name
        ink = img[:, :, :3].min(axis=2) < 0.9
        assert ink.mean() > 0.01, f"{name} is nearly blank"
    df = result.to_pandas()
    solved = df[df["status"] == "solved"]
    order = list(dict.fromkeys(df["config"]))  # the configurations in run order
    cycle = [c["color"] for c in matplotlib.rcParams["axes.prop_cycle"]]

    # Scatter: one colour of the default cycle per configuration with solved runs, in order;
    # each shows its legend marker plus its points. Theta*, drawn last (nothing covers it),
    # has three route lengths > 4 m apart: at least three separate markers besides the legend.
    plotted = [c for c in order if (solved["config"] == c).any()]
    assert plotted == ["astar2d", "astar3d[heuristic=octile]", "thetastar"]
    scatter = imgs["time_vs_length.png"]
    for i, config in enumerate(plotted):
        assert len(_hue_blobs(scatter, cycle[i])) >= 2, f"{config} ({cycle[i]}) not drawn"
    assert solved[solved["config"] == "thetastar"]["length_m"].nunique() == 3
    assert len(_hue_blobs(scatter, cycle[2])) >= 1 + 3
    # Control: the next colours of the cycle (the failed planner gets no series) are absent.
    assert _hue_blobs(scatter, cycle[3], min_px=1) == []
    assert _hue_blobs(scatter, cycle[4], min_px=1) == []

    # Box plots: one median line (matplotlib's median colour) per configuration with data,
    # ordered left to right as the configurations; a clearly higher median (> 1 m on the
    # linear length axis, > 1.5x on the log time axis) is drawn higher on the image.
    median_color = matplotlib.rcParams["boxplot.medianprops.color"]
    for name, data, col, clearly_above in (
        ("length_box.png", solved, "length_m", lambda a, b: a > b + 1.0),
        ("time_box.png", df, "time_ms", lambda a, b: a > 1.5 * b),
    ):
        medians = [float(data[data["config"] == c][col].median()) for c in order
                   if data[data["config"] == c][col].notna().any()]
        lines = _hue_blobs(imgs[name], median_color)
        assert len(lines) == len(medians), f"{name}: {len(lines)} median lines, {len(medians)} boxes"
        ys = [y for _x, y in lines]  # sorted by x: left to right
        pairs = [(a, b) for a in range(len(medians)) for b in range(len(medians))
                 if clearly_above(medians[a], medians[b])]
        assert pairs, f"{name}: no two medians differ enough to check their order"
        for a, b in pairs:
            assert ys[a] < ys[b] - 2, f"{name}: median of box {a} not above box {b}"
    # Two configurations with the same routes have the same length median, at the same height.
    ys_len = [y for _x, y in _hue_blobs(imgs["length_box.png"], median_color)]
    assert abs(ys_len[0] - ys_len[1]) <= 1.0 and ys_len[2] > ys_len[0] + 10


def test_bad_input_is_reported_before_running() -> None:
    g = _grid()
    sc = scenarios_from_pairs([((5.0, 20.0, 0.0), (55.0, 40.0, 0.0))], grid=g)
    with pytest.raises(UnknownNameError, match="astar2d"):
        compare(sc, ["astar2d", "nosuchplanner"])
    with pytest.raises(UnknownNameError, match="heuristic"):
        compare(sc, [("astar2d", {"heurstic": "euclidean"})])
    with pytest.raises(InputError, match="reduce"):
        compare(sc, [("astar2d", {"reduce": -1})])
    with pytest.raises(InputError, match="runs"):
        compare(sc, ["astar2d"], runs=0)
    with pytest.raises(InputError, match="time budget"):
        Scenario("x", (5.0, 20.0, 0.0), (55.0, 40.0, 0.0), grid=g, time_budget_s=0)
    with pytest.raises(InputError, match="unique"):
        compare(sc + sc, ["astar2d"])


# ---------------------------------------------------------------- pairs
def _distance_to_occupied(grid: OccupancyGrid, x: float, y: float) -> float:
    iy, ix = np.nonzero(grid.data.any(axis=0))
    x0 = grid.origin[0] + ix * grid.resolution
    y0 = grid.origin[1] + iy * grid.resolution
    dx = np.maximum(np.maximum(x0 - x, x - x0 - grid.resolution), 0)
    dy = np.maximum(np.maximum(y0 - y, y - y0 - grid.resolution), 0)
    return float(np.hypot(dx, dy).min())


def test_random_pairs_are_seeded_and_keep_the_margin() -> None:
    g = _grid()
    a = random_pairs(g, 20, seed=3, margin_m=2.0)
    assert a == random_pairs(g, 20, seed=3, margin_m=2.0)
    assert a != random_pairs(g, 20, seed=4, margin_m=2.0)
    xmin, ymin, xmax, ymax = g.extent
    for s, t in a:
        assert s[2] == 0.0 and t[2] == 0.0
        assert math.dist(s, t) >= 0.25 * math.hypot(xmax - xmin, ymax - ymin)
        for p in (s, t):
            assert xmin <= p[0] < xmax and ymin <= p[1] < ymax
            # The wall fills every altitude up to the top level's band, so its horizontal
            # distance is the 3D clearance of the take-off column.
            assert _distance_to_occupied(g, p[0], p[1]) >= 2.0
    with pytest.raises(InputError, match="pairs"):
        random_pairs(g, 0, seed=1)
    with pytest.raises(InputError, match="valid start/goal pairs"):
        random_pairs(g, 3, seed=1, margin_m=100.0, max_tries=200)


def test_pairs_files(tmp_path) -> None:  # type: ignore[no-untyped-def]
    j = tmp_path / "p.json"
    j.write_text(json.dumps([[[1, 2, 0], [3, 4, 0]], {"start": [5, 6, 0], "goal": [7, 8, 0]}]))
    assert load_pairs_file(j) == [((1.0, 2.0, 0.0), (3.0, 4.0, 0.0)),
                                  ((5.0, 6.0, 0.0), (7.0, 8.0, 0.0))]
    c = tmp_path / "p.csv"
    c.write_text("sx,sy,sz,gx,gy,gz\n1,2,0,3,4,0  # comment\n\n5 6 0 7 8 0\n")
    assert len(load_pairs_file(c)) == 2
    c.write_text("1,2,0,3,4\n")
    with pytest.raises(InputError, match="line 1: expected 6 numbers"):
        load_pairs_file(c)
    j.write_text("[[[1, 2, 0]]]")
    with pytest.raises(InputError, match="entry 1"):
        load_pairs_file(j)
    with pytest.raises(InputError, match="cannot read"):
        load_pairs_file(tmp_path / "missing.csv")


def test_check_pairs_names_the_bad_endpoint() -> None:
    g = _grid()
    check_pairs(g, [((5.0, 20.0, 0.0), (55.0, 40.0, 0.0))], 1.0)
    with pytest.raises(PlanningError, match=r"pair 2: goal \(29, 20, 0\) is inside the 1 m"):
        check_pairs(g, [((5.0, 20.0, 0.0), (55.0, 40.0, 0.0)),
                        ((5.0, 20.0, 0.0), (29.0, 20.0, 0.0))], 1.0)
    with pytest.raises(PlanningError, match="outside the world"):
        check_pairs(g, [((-5.0, 20.0, 0.0), (55.0, 40.0, 0.0))], 1.0)


def test_random_pairs_on_a_world_keep_the_margin_by_exact_column_clearance() -> None:
    """On a World the pairs' take-off columns are checked exactly (plus an extra), so points
    the conservative grid mask would refuse are drawn, and every one keeps the margin."""
    w = World.from_boxes([(40, 0, 0, 60, 70, 50), (20, 80, 0, 30, 90, 30)],
                         bounds=(0, 0, 0, 100, 100, 120), levels=(55.0, 65.0))
    pairs = random_pairs(w, 30, seed=2, margin_m=3.0, column_extra_m=1.0, min_distance_m=20)
    assert pairs == random_pairs(w, 30, seed=2, margin_m=3.0, column_extra_m=1.0,
                                 min_distance_m=20)
    for pair in pairs:
        for p in pair:
            d = w.segment_clearance((p[0], p[1], 0.0), (p[0], p[1], 55.0))
            assert d >= 4.0 - 1e-9
    # the exact test admits points the grid's conservative mask (cell slack) refuses
    near = [p for pair in pairs for p in pair
            if w.segment_clearance((p[0], p[1], 0.0), (p[0], p[1], 55.0)) < 4.0 + 0.7]
    assert near
