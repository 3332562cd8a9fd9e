"""Study files: what validates, what each bad input says (one line naming file and key)."""

from __future__ import annotations

import os
import textwrap
from pathlib import Path

import pytest

from utm_toolkit.errors import InputError, UnknownNameError
from utm_toolkit.planners._template import DirectRoute
from utm_toolkit.planners.base import PlannerSpecs
from utm_toolkit.planners.registry import registry
from utm_toolkit.studies.spec import (
    PlannerStudy,
    StudyFileError,
    TrafficStudy,
    load_study,
    parse_study,
)

EXAMPLES = Path(__file__).parents[2] / "utm_toolkit" / "studies" / "examples"


def write(tmp_path: Path, text: str, name: str = "study.yaml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


PLANNERS = textwrap.dedent("""\
    study: s
    kind: planners
    worlds: [city:7:300]
    planners: [astar3d, {name: astar2d, options: {heuristic: manhattan}}]
    grid: {margin_m: [0, 2], airspace: [levels, "band:40,100"]}
    pairs: 3
    runs: 2
    seed: 5
    """)

TRAFFIC = textwrap.dedent("""\
    study: t
    kind: traffic
    worlds: [city:1:600]
    strategies: [none, {name: deconflict, options: {hover: false}}]
    grid: {flights: [10, 20], separation: [[30, 10], "50,15"], margin_m: 2}
    demand: {window_s: 300, vertiports: 8}
    runs: 3
    """)


def test_the_shipped_examples_validate() -> None:
    kinds = {load_study(p).kind for p in sorted(EXAMPLES.glob("*.yaml"))}
    assert kinds == {"planners", "traffic"}


def test_a_planner_study_reads_into_typed_values(tmp_path: Path) -> None:
    st = load_study(write(tmp_path, PLANNERS))
    assert isinstance(st, PlannerStudy)
    assert [c.label for c in st.planners] == ["astar3d", "astar2d[heuristic=manhattan]"]
    assert st.margins_m == (0.0, 2.0)
    assert st.airspaces == ("levels", "band:40,100")
    assert st.regulations == (None,)
    assert (st.pairs, st.runs, st.seed, st.batch, st.smooth) == (3, 2, 5, None, True)


def test_a_traffic_study_reads_into_typed_values(tmp_path: Path) -> None:
    st = load_study(write(tmp_path, TRAFFIC))
    assert isinstance(st, TrafficStudy)
    assert [s.label for s in st.strategies] == ["none", "deconflict[hover=False]"]
    assert st.flights == (10, 20)
    assert st.separations == ((30.0, 10.0), (50.0, 15.0))
    assert st.margins_m == (2.0,)
    assert (st.demand.window_s, st.demand.vertiports) == (300.0, 8)


def test_one_separation_pair_alone_is_one_value(tmp_path: Path) -> None:
    st = load_study(write(tmp_path, TRAFFIC.replace('[[30, 10], "50,15"]', "[40, 12]")))
    assert st.separations == ((40.0, 12.0),)


def test_the_fingerprint_follows_the_runs_not_the_batching(tmp_path: Path) -> None:
    base = load_study(write(tmp_path, PLANNERS, "a.yaml"))
    batched = load_study(write(tmp_path, PLANNERS + "batch: 7\n", "b.yaml"))
    more = load_study(write(tmp_path, PLANNERS.replace("runs: 2", "runs: 3"), "c.yaml"))
    assert base.fingerprint == batched.fingerprint
    assert base.fingerprint != more.fingerprint


def test_files_are_named_relative_to_the_study(tmp_path: Path) -> None:
    sub = tmp_path / "studies"
    sub.mkdir()
    (sub / "pairs.json").write_text("[[[0, 0, 0], [10, 10, 0]]]")
    text = PLANNERS.replace("pairs: 3", "pairs_file: pairs.json")
    st = load_study(write(sub, text))
    assert st.pairs_file == str((sub / "pairs.json").resolve()) and st.pairs is None


@pytest.mark.parametrize("change, message", [
    (("runs: 2", "runs: 2\nplnners: [x]"), "top level: unknown key 'plnners'"),
    (("grid: {margin_m: [0, 2]", "grid: {margn: [1], margin_m: [0, 2]"),
     "grid: unknown key 'margn'"),
    (("margin_m: [0, 2]", "margin_m: []"), "grid.margin_m: is empty"),
    (("airspace: [levels, \"band:40,100\"]", "airspace: []"), "grid.airspace: is empty"),
    (("margin_m: [0, 2]", "margin_m: [0, -1]"), "grid.margin_m: -1"),
    (("margin_m: [0, 2]", "margin_m: [2, 2]"), "grid.margin_m: 2.0 is listed twice"),
    (("runs: 2", "runs: 0"), "runs: 0 is out of range"),
    (("runs: 2", "runs: two"), "runs: expected an integer, got 'two'"),
    (("pairs: 3", "pairs: 3\npairs_file: p.json"), "pairs: give pairs or pairs_file"),
    (("kind: planners", "kind: plans"), "kind: 'plans': expected one of: planners, traffic"),
    (("worlds: [city:7:300]", "worlds: []"), "worlds: expected a non-empty list"),
    (("worlds: [city:7:300]", "worlds: [{src: city:7:300}]"),
     "worlds[0]: unknown key 'src'"),
    (("planners: [astar3d, ", "planners: [astra3d, "), "unknown planner 'astra3d'"),
    (("heuristic: manhattan", "heuristik: manhattan"), "heuristik"),
    (("airspace: [levels, \"band:40,100\"]", "airspace: [\"band:100,40\"]"), "grid.airspace"),
    (("seed: 5", "seed: 5\nseed: 6"), "duplicate key 'seed'"),
    (("study: s", "study: ''"), "study: expected a non-empty string"),
])
def test_bad_planner_studies_fail_with_one_line_naming_file_and_key(
        tmp_path: Path, change: tuple[str, str], message: str) -> None:
    p = write(tmp_path, PLANNERS.replace(*change))
    with pytest.raises(InputError) as ei:
        load_study(p)
    text = str(ei.value)
    assert "\n" not in text
    assert str(p) in text and message in text


@pytest.mark.parametrize("change, message", [
    (("strategies: [none, ", "strategies: [nonsense, "), "unknown traffic strategy 'nonsense'"),
    (("hover: false", "hovr: false"), "hovr"),
    (("flights: [10, 20]", "flights: []"), "grid.flights: is empty"),
    (("flights: [10, 20]", "flights: [10, 0]"), "grid.flights: 0 is out of range"),
    (("grid: {flights: [10, 20], ", "grid: {"), "missing key 'flights'"),
    (('"50,15"', '"50,-1"'), "vertical separation V"),
    (("window_s: 300", "window: 300"), "demand: unknown key 'window'"),
    (("vertiports: 8", "vertiports: 1"), "demand.vertiports: 1 is out of range"),
    (("runs: 3", "runs: 3\nplanners: [astar3d]"), "top level: unknown key 'planners'"),
])
def test_bad_traffic_studies_fail_with_one_line(tmp_path: Path, change: tuple[str, str],
                                                message: str) -> None:
    p = write(tmp_path, TRAFFIC.replace(*change))
    with pytest.raises(InputError) as ei:
        load_study(p)
    assert "\n" not in str(ei.value) and message in str(ei.value) and str(p) in str(ei.value)


def test_unregistered_names_keep_their_kind_and_list_the_valid_ones(tmp_path: Path) -> None:
    with pytest.raises(UnknownNameError, match="expected one of: .*astar3d"):
        load_study(write(tmp_path, PLANNERS.replace("planners: [astar3d, ", "planners: [x, ")))


def test_unreadable_and_non_yaml_files(tmp_path: Path) -> None:
    with pytest.raises(StudyFileError, match="missing.yaml: does not exist"):
        load_study(tmp_path / "missing.yaml")
    with pytest.raises(StudyFileError, match=r"not valid YAML at line 2"):
        load_study(write(tmp_path, "study: s\n  kind: [planners\n"))
    with pytest.raises(StudyFileError, match="expected a mapping"):
        load_study(write(tmp_path, "- a\n- b\n"))


class LevelsOnly(DirectRoute):
    name = "levelsonly-test"
    specs = PlannerSpecs(deterministic=True, airspaces=frozenset({"levels"}),
                         needs_world=True)


def test_a_planner_that_cannot_honour_an_airspace_of_the_grid_is_refused() -> None:
    registry.register(LevelsOnly)
    try:
        doc = {"study": "s", "kind": "planners", "worlds": ["city:7:300"],
               "planners": ["levelsonly-test"],
               "grid": {"airspace": ["levels", "band:40,100"]}}
        with pytest.raises(StudyFileError, match="'levelsonly-test' cannot honour airspace "
                                                 "band:40,100 of grid.airspace"):
            parse_study(doc, "s.yaml")
        doc["grid"] = {"airspace": "levels"}
        assert parse_study(doc, "s.yaml").airspaces == ("levels",)
    finally:
        registry.unregister("levelsonly-test")


@pytest.mark.parametrize("content, message", [
    (b"study: s\nkind: planners\nworlds: [caf\xe9]\n", r"is not UTF-8 text \(byte 0xe9"),
    ("a: &a [x, x, x, x, x, x, x, x, x, x]\n" + "".join(
        f"{chr(98 + i)}: &{chr(98 + i)} [" + ", ".join([f"*{chr(97 + i)}"] * 10) + "]\n"
        for i in range(8)), "YAML expands to more than"),
    ("a: " + "[" * 5000 + "]" * 5000 + "\n", "YAML nested deeper than|not valid YAML at line 1"),
])
def test_hostile_study_files_are_one_line_errors(tmp_path: Path, content: str | bytes,
                                                 message: str) -> None:
    f = tmp_path / "s.yaml"
    f.write_bytes(content if isinstance(content, bytes) else content.encode())
    with pytest.raises(StudyFileError, match=message) as info:
        load_study(f)
    assert "\n" not in str(info.value) and str(f) in str(info.value)


def test_a_fifo_or_device_is_not_read(tmp_path: Path) -> None:
    fifo = tmp_path / "s.yaml"
    os.mkfifo(fifo)
    with pytest.raises(StudyFileError, match="FIFO"):
        load_study(fifo)
    with pytest.raises(StudyFileError, match="expected a regular file|not a regular file"):
        load_study("/dev/zero")


FLIGHTS_1000 = "[" + ", ".join(str(i) for i in range(1, 1001)) + "]"


@pytest.mark.parametrize("change, message", [
    # a 1e6-cell grid is refused from the axes' lengths, before any cell or value is made
    (("grid: {flights: [10, 20], separation: [[30, 10], \"50,15\"], margin_m: 2}",
      f"grid: {{flights: {FLIGHTS_1000}, margin_m: {FLIGHTS_1000}}}"),
     "grid: 1 worlds x 1000 margins x 1 regulations x 1 separations x 1000 flights = 1000000 "
     "cells; a study "
     "may have at most 10000"),
    ((("flights: [10, 20]", f"flights: {FLIGHTS_1000}"), ("runs: 3", "runs: 300")),
     "top level: 2000 cells x 2 strategies x 300 runs = 1200000 runs; a study may have at "
     "most 1000000"),
    (("vertiports: 8", "vertiports: 8, priorities: {.inf: 0.5}"),
     "demand.priorities: priority inf: expected an integer >= 0 and <= 1000"),
    (("vertiports: 8", "vertiports: 8, priorities: {0: 1.0e+308, 1: 1.0e+308}"),
     "demand.priorities.0: 1e+308: expected a finite number >= 0 and <= 1e+12"),
    (("vertiports: 8", "vertiports: 8, priorities: {1: 0.5, '1': 0.5}"),
     "priority 1 is listed twice"),
    (("window_s: 300", "window_s: 1.0e+300"), "demand.window_s: 1e+300: expected a finite "
                                              "number > 0 and <= 1e+07 s"),
    (("runs: 3", "runs: 3\nmax_delay_s: 1.0e+300"), "max_delay_s: 1e+300"),
    (("runs: 3", "runs: 3\ncruise_speed_m_s: 1.0e-300"), "cruise_speed_m_s: 1e-300"),
    (("runs: 3", "runs: 3\nresolution_m: 1.0e-6"), "resolution_m: 1e-06: expected 0 "
                                                   "(automatic)"),
    (("margin_m: 2", "margin_m: 1.0e+300"), "grid.margin_m: 1e+300: expected a finite number"),
    (("strategies: [none, ", "strategies: [" + "none, " * 1001), "strategies: 1002 traffic "
                                                                 "strategies; at most 1000"),
])
def test_caps_before_work_on_traffic_studies(tmp_path: Path, change: tuple, message: str
                                             ) -> None:
    text = TRAFFIC
    for a, b in (change if isinstance(change[0], tuple) else (change,)):
        text = text.replace(a, b)
    p = write(tmp_path, text)
    with pytest.raises(InputError) as ei:
        load_study(p)
    assert "\n" not in str(ei.value) and message in str(ei.value), str(ei.value)
    assert len(str(ei.value)) < 500


@pytest.mark.parametrize("change, message", [
    # the worker's bound (86 400 s), checked by the study file now, not by a worker later
    (("seed: 5", "seed: 5\ntime_budget_s: 86401"), "time_budget_s: 86401: expected a finite "
                                                   "number > 0 and <= 86400 s"),
    (("pairs: 3", "pairs: 100000"), "top level: 4 cells x 100000 pairs x 2 planners x 2 "
                                    "runs = 1600000 runs; a study may have at most 1000000"),
    (("margin_m: [0, 2]", "margin_m: [0, 1.0e+300]"), "grid.margin_m: 1e+300"),
    (("worlds: [city:7:300]", "worlds: [{source: city:7:300, resolution_m: 1.0e+300}]"),
     "worlds[0].resolution_m: 1e+300"),
    (("worlds: [city:7:300]", "worlds: [{source: city:7:300, origin: [1.0e+300, 0]}]"),
     "worlds[0].origin: 1e+300"),
    (("worlds: [city:7:300]", "worlds: [{source: city:7:300, levels: [55, 1.0e+300]}]"),
     "worlds[0].levels: 1e+300"),
])
def test_caps_before_work_on_planner_studies(tmp_path: Path, change: tuple[str, str],
                                             message: str) -> None:
    p = write(tmp_path, PLANNERS.replace(*change))
    with pytest.raises(InputError) as ei:
        load_study(p)
    assert "\n" not in str(ei.value) and message in str(ei.value), str(ei.value)
