"""Regulation profiles: every row of the paper's tables, lookups, user files, errors."""

from __future__ import annotations

import math
import re
from pathlib import Path

import pytest

from utm_toolkit.errors import InputError, UnknownNameError
from utm_toolkit.geometry.regulations import (
    get_profile,
    list_profiles,
    load_regulations,
    margin_for,
)

TABLE = Path(__file__).resolve().parents[2] / "utm_toolkit/data/paper/regulations.md"
UNIT = {"m": 1.0, "km": 1000.0}
FT = 0.3048


def table_rows() -> list[tuple[str, str, str, str]]:
    """(section, first column, distance, element) for every row of the markdown tables."""
    rows, section = [], ""
    for line in TABLE.read_text().splitlines():
        if line.startswith("## "):
            section = line[3:]
        m = re.match(r"^\| (?!altitude|country|---)(.+?) \| (.+?) \| (.+?) \|$", line)
        if m:
            rows.append((section, m.group(1), m.group(2), m.group(3)))
    return rows


def test_every_row_is_in_the_data_file() -> None:
    rows = table_rows()
    assert len(rows) == 10 + 10 + 25
    for section, first, dist, element in rows:
        if section.startswith("Brazil"):
            prof = get_profile("brazil")
            lo, hi = (float(v) * FT for v in first.replace(" ft", "").split(" to "))
        else:
            prof = get_profile(first.lower().replace(" ", "_").replace("uae", "uae"))
            lo, hi = 0.0, 400 * FT
        rule = [r for r in prof.rules if r.element == element
                and abs(r.alt_from_m - lo) < 1e-9 and abs(r.alt_to_m - hi) < 1e-9]
        assert len(rule) == 1, (first, element)
        r = rule[0]
        if dist == "no-fly zone":
            assert r.no_fly and r.distance is None
            for k in r.kinds:
                assert prof.is_no_fly(k, (lo + hi) / 2)
        else:
            value, unit = dist.split()
            assert r.distance is not None
            assert (r.distance.value, r.distance.unit) == (float(value), unit)
            assert r.distance_m == pytest.approx(float(value) * UNIT[unit])
            # The lookup at the band's middle returns at least this row's distance, and
            # exactly the largest of the rows covering that kind there.
            mid = (lo + hi) / 2
            for k in r.kinds:
                got = margin_for(prof.name, k, mid)
                assert got >= r.distance_m
                assert got == max(x.distance_m for x in prof.rules if x.applies(k, mid))


def test_brazil_bands() -> None:
    assert margin_for("brazil", "building", 55.0) == 30.0
    assert margin_for("Brazil", "airport", 30.0) == 1900.0  # alias of aerodrome, 0-131 ft
    assert margin_for("brazil", "aerodrome_approach", 30.0) == 5600.0
    assert margin_for("brazil", "aerodrome", 50.0) == 9300.0  # 131-400 ft
    assert margin_for("brazil", "helipad_elevated", 10.0) == 600.0
    assert margin_for("brazil", "helipad", 100.0) == 3000.0
    assert margin_for("brazil", "crowd", 50.0) == 0.0 and get_profile("brazil").is_no_fly("crowd")
    assert get_profile("brazil").ceiling.metres == pytest.approx(121.92)
    assert margin_for("poland", "building", 50.0) == 0.0  # no rule for buildings
    with pytest.raises(InputError, match="ceiling"):
        margin_for("brazil", "building", 130.0)


def test_list_and_unknown_names() -> None:
    names = list_profiles()
    assert {"brazil", "uk", "germany", "japan", "china", "australia"} <= set(names)
    with pytest.raises(UnknownNameError, match="brazil.*") as e:
        get_profile("atlantis")
    assert "uk" in str(e.value)
    with pytest.raises(UnknownNameError, match="element kind") as e:
        margin_for("brazil", "spaceship", 10)
    assert "building" in str(e.value) and "helipad" in str(e.value)


def test_user_file(tmp_path: Path) -> None:
    f = tmp_path / "mine.yaml"
    f.write_text("profiles:\n  strict:\n    rules:\n"
                 "      - {element: towers, kinds: [tower], distance: {value: 0.5, unit: km}}\n"
                 "      - {element: houses, kinds: [building], distance: {value: 100, unit: ft}}\n")
    p = get_profile(str(f))
    assert p.name == "strict"
    assert p.margin_for("building", 50) == pytest.approx(30.48)
    assert margin_for(str(f), "tower", 10) == 500.0
    assert math.isclose(get_profile(f"{f}#strict").margin_for("tower", 1), 500.0)


@pytest.mark.parametrize("rule, match", [
    ("{element: a, kinds: [building]}", "missing distance"),
    ("{element: a, kinds: [building], distance: {value: 5}}", "missing unit"),
    ("{element: a, kinds: [building], distance: {unit: m}}", "missing distance value"),
    ("{element: a, kinds: [building], distance: {value: 5, unit: parsec}}", "unknown unit"),
    ("{element: a, kinds: [building], distance: {value: 5, unit: km}, distance_m: 50}",
     "does not equal"),
    ("{element: a, distance: {value: 5, unit: m}}", "kinds"),
])
def test_bad_user_files(tmp_path: Path, rule: str, match: str) -> None:
    f = tmp_path / "bad.yaml"
    f.write_text(f"profiles:\n  p:\n    rules:\n      - {rule}\n")
    with pytest.raises(InputError, match=match) as e:
        load_regulations(str(f))
    assert str(f) in str(e.value) and "rule 1" in str(e.value)


def test_cli(capsys: pytest.CaptureFixture) -> None:
    from utm_toolkit.cli import main

    assert main(["regulations"]) == 0
    assert "brazil" in capsys.readouterr().out
    assert main(["regulations", "brazil", "--json"]) == 0
    assert '"distance_m": 5600.0' in capsys.readouterr().out
    assert main(["regulations", "atlantis"]) == 2
    assert "expected one of" in capsys.readouterr().err
