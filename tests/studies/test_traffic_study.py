"""A traffic study on the engine: its runs equal plan_traffic in this process on the same
generated demand, and it draws the capacity curve."""

from __future__ import annotations

from pathlib import Path

import pytest

from utm_toolkit.studies.run import run_study
from utm_toolkit.studies.spec import parse_study

DOC = {"study": "capacity", "kind": "traffic", "worlds": ["city:1:600"],
       "strategies": ["none", {"name": "deconflict", "options": {"hover": False}}],
       "grid": {"flights": [5, 12], "separation": [30, 10], "margin_m": 2},
       "demand": {"window_s": 240, "vertiports": 8}, "runs": 2, "seed": 3}


def test_a_traffic_study_equals_plan_traffic_and_draws_the_capacity_curve(
        tmp_path: Path, engine) -> None:
    from utm_toolkit.geometry.loaders import load_world
    from utm_toolkit.traffic import build_lattice, generate_demand, place_vertiports, plan_traffic

    st = parse_study(DOC)
    res = run_study(st, tmp_path / "out", engine=engine)
    assert res.complete and res.runs_total == 2 * 2 * 2
    df = res.results
    assert (df["status"] == "ok").all()
    # one run again, independently: vertiports placed with the study's seed, departures
    # drawn with seed + run, as the study file's format says
    world = load_world("city:1:600")
    ports = place_vertiports(build_lattice(world, 2.0), 8, 3, 60.0)
    demand = generate_demand(ports, 12, 240.0, 3 + 1, "uniform", {0: 0.8, 1: 0.15, 2: 0.05})
    for label, name, opts in (("none", "none", {}),
                              ("deconflict[hover=False]", "deconflict", {"hover": False})):
        ref = plan_traffic(world, demand, name, (30.0, 10.0), margin_m=2.0,
                           strategy_options=opts).metrics
        row = df[(df["flights"] == 12) & (df["config"] == label) & (df["run"] == 1)].iloc[0]
        for k in ("flights_requested", "flights_accepted", "conflict_pairs", "los_events",
                  "unmanaged_conflict_pairs", "intent_conflict_pairs"):
            assert row[k] == ref[k], (label, k)
        assert row["delay_mean_s"] == pytest.approx(ref["delay_mean_s"] or float("nan"),
                                                    nan_ok=True)
    # strategic deconfliction removes every conflict; unmanaged traffic has more at the
    # higher demand
    dec = df[df["strategy"] == "deconflict"]
    assert (dec["conflict_pairs"] == 0).all()
    s = res.summary.set_index(["flights", "config"])
    assert s.loc[(12, "none"), "conflict_pairs_median"] >= s.loc[(5, "none"),
                                                                 "conflict_pairs_median"]
    assert len(res.summary) == 2 * 2 and set(res.summary["runs"]) == {2}
    # paired tests between the strategies on the same demands (4 pairs: 2 levels x 2 runs)
    w = res.wilcoxon[res.wilcoxon["metric"] == "conflict_pairs"].iloc[0]
    assert (w["a"], w["b"], w["n"]) == ("none", "deconflict[hover=False]", 4)
    figs = list((tmp_path / "out" / "figures").glob("*capacity*.png"))
    assert len(figs) == 1 and figs[0].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_regulation_is_a_traffic_grid_key(tmp_path: Path, engine) -> None:
    """Traffic under a regulation profile in a study equals plan_traffic under it: its own
    cells, the same metrics, every building's margin kept."""
    from utm_toolkit.geometry.loaders import load_world
    from utm_toolkit.traffic import build_lattice, generate_demand, place_vertiports, plan_traffic

    regs = tmp_path / "regs.yaml"
    regs.write_text("""format: utm-regulations/1
ceiling: {value: 400, unit: ft}
profiles:
  wide:
    title: buildings 5 m
    rules:
      - {element: "buildings", kinds: [building], distance: {value: 5, unit: m}, distance_m: 5}
""")
    doc = {**DOC, "strategies": ["deconflict"], "runs": 1,
           "grid": {"flights": [6], "separation": [30, 10], "margin_m": 2,
                    "regulation": [None, str(regs)]}}
    st = parse_study(doc)
    assert st.regulations == (None, str(regs))
    res = run_study(st, tmp_path / "out", engine=engine)
    df = res.results
    assert res.complete and len(df) == 2 and (df["status"] == "ok").all()
    assert sorted(df["regulation"].fillna("-")) == sorted(["-", str(regs)])
    world = load_world("city:1:600")
    ports = place_vertiports(build_lattice(world, 2.0, regulation=str(regs)), 8, 3, 60.0)
    demand = generate_demand(ports, 6, 240.0, 3, "uniform", {0: 0.8, 1: 0.15, 2: 0.05})
    ref = plan_traffic(world, demand, "deconflict", (30.0, 10.0), margin_m=2.0,
                       regulation=str(regs)).metrics
    row = df[df["regulation"] == str(regs)].iloc[0]
    for k in ("flights_requested", "flights_accepted", "conflict_pairs", "delay_mean_s"):
        assert row[k] == pytest.approx(ref[k], nan_ok=True), k
    assert ref["regulation"] == "wide" and ref["margin_max_m"] == 5.0
    assert ref["min_excess_m"] >= 0
