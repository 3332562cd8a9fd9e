"""Traffic studies over a changing day: constraints files and publication shifts as grid
keys, validated in one line, each run planned against its cell's constraints."""

from __future__ import annotations

import json
import textwrap
from pathlib import Path

import pytest

from utm_toolkit.errors import InputError
from utm_toolkit.studies import load_study
from utm_toolkit.studies.plan import traffic_cells
from utm_toolkit.studies.spec import DemandSpec
from utm_toolkit.studies.tasks import TrafficBatch, TrafficItem, run_traffic

STUDY = textwrap.dedent("""\
    study: day
    kind: traffic
    worlds: [city:1:400]
    strategies: [deconflict]
    grid: {flights: [30], constraints: [null, day.json], publish_shift_s: [0, -60]}
    demand: {window_s: 200, vertiports: 8}
    runs: 1
    """)

DAY = {"format": "utm-constraints/1", "constraints": [
    {"id": "c1", "restriction": "prohibited", "published_s": 60.0,
     "volumes": [{"outline_circle": {"center": [0.0, 0.0], "radius": 80.0},
                  "altitude_lower": 0.0, "altitude_upper": 300.0,
                  "time_start": 120.0, "time_end": 600.0}]}]}


def _files(tmp_path: Path, text: str = STUDY) -> Path:
    (tmp_path / "day.json").write_text(json.dumps(DAY))
    p = tmp_path / "study.yaml"
    p.write_text(text)
    return p


def test_constraints_and_shifts_are_grid_axes(tmp_path: Path) -> None:
    st = load_study(_files(tmp_path))
    assert st.constraints == (None, str(tmp_path / "day.json"))
    assert st.publish_shifts_s == (0.0, -60.0)
    cells = traffic_cells(st)
    assert len(cells) == 4
    assert [c.constraints is None for c in cells] == [True, True, False, False]
    assert "constraints=day.json shift=-60" in cells[3].label
    assert st.spec()["constraints"] == list(st.constraints)


def test_a_study_without_them_keeps_its_spec(tmp_path: Path) -> None:
    st = load_study(_files(tmp_path, STUDY.replace(
        ", constraints: [null, day.json], publish_shift_s: [0, -60]", "")))
    assert "constraints" not in st.spec() and "publish_shift_s" not in st.spec()
    assert len(traffic_cells(st)) == 1


@pytest.mark.parametrize("change, message", [
    ("constraints: [null, day.json]", "grid.constraints"),
    ("publish_shift_s: [0, -60]", "grid.publish_shift_s"),
])
def test_bad_values_are_one_line(tmp_path: Path, change: str, message: str) -> None:
    bad = {"constraints: [null, day.json]": "constraints: [missing.json]",
           "publish_shift_s: [0, -60]": "publish_shift_s: [0, 1.0e+300]"}[change]
    with pytest.raises(InputError) as ei:
        load_study(_files(tmp_path, STUDY.replace(change, bad)))
    assert "\n" not in str(ei.value) and message in str(ei.value)


def test_a_bad_constraints_file_names_its_feature(tmp_path: Path) -> None:
    p = _files(tmp_path)
    doc = json.loads((tmp_path / "day.json").read_text())
    doc["constraints"][0]["volumes"][0]["outline_polygon"] = [[0, 0], [1, 1]]
    del doc["constraints"][0]["volumes"][0]["outline_circle"]
    (tmp_path / "day.json").write_text(json.dumps(doc))
    with pytest.raises(InputError) as ei:
        load_study(p)
    assert "\n" not in str(ei.value) and "day.json" in str(ei.value)


def test_shift_without_constraints_is_refused(tmp_path: Path) -> None:
    with pytest.raises(InputError) as ei:
        load_study(_files(tmp_path, STUDY.replace("[null, day.json]", "[null]")))
    assert "grid.publish_shift_s" in str(ei.value)


def test_a_run_plans_against_its_cell_constraints(tmp_path: Path) -> None:
    from utm_toolkit.geometry.loaders import load_world

    _files(tmp_path)
    world = load_world("city:1:400")
    b = TrafficBatch(0, 2.0, None, 0, DemandSpec(window_s=200.0, vertiports=8), 600.0,
                     "ardrone2", None, 0.0, ())
    plain = run_traffic(world, b, TrafficItem(0, "deconflict", {}, "deconflict", (30.0, 10.0),
                                              30, 0, 0))
    day = run_traffic(world, b, TrafficItem(1, "deconflict", {}, "deconflict", (30.0, 10.0),
                                            30, 0, 0, str(tmp_path / "day.json"), -30.0))
    assert plain["status"] == day["status"] == "ok"
    assert plain["flights_affected"] is None and day["flights_affected"] >= 1
    assert day["constraint_intrusions"] == 0 and day["conflict_pairs"] == 0
    pubs = json.loads(day["metrics_json"])["publications"]
    assert pubs[0]["t_s"] == pytest.approx(60.0 - 30.0 + 5.0)
