"""The shape checker: required keys, types, finite numbers within bounds, one line naming the
key; documents of any depth cost no more than the shape's."""

from __future__ import annotations

import json

import pytest

from utm_toolkit.errors import InputError
from utm_toolkit.io.schema import (
    Anything,
    Bool,
    Int,
    List,
    Map,
    Num,
    Obj,
    Opt,
    Str,
    check_shape,
)

LINE = Obj({"scenario": Str(), "run": Int(0, 10), "time_ms": Num(0.0, 1e12),
            "waypoints": List(List(Num(-1e6, 1e6), size=3)), "options": Map()},
           optional={"message": Str(), "length_m": Opt(Num(0.0, 1e12)), "ok": Bool()})
GOOD = {"scenario": "pair001", "run": 3, "time_ms": 1.5, "waypoints": [[0, 0, 0], [1, 2, 3]],
        "options": {"x": [1, {"y": 2}]}, "length_m": None}


def test_a_document_of_the_shape_is_returned_as_it_is() -> None:
    assert check_shape(GOOD, LINE, "f") is GOOD
    assert check_shape(dict(GOOD, extra="newer writers may add keys"), LINE, "f")


@pytest.mark.parametrize(("change", "message"), [
    ({"run": float("inf")}, "f: run: expected an integer from 0 to 10, got inf"),
    ({"run": 11}, "f: run: expected an integer from 0 to 10, got 11"),
    ({"run": True}, "f: run: expected an integer from 0 to 10, got true"),
    ({"run": 2.0}, "f: run: expected an integer from 0 to 10, got 2.0"),
    ({"run": 10**5000}, "f: run: expected an integer from 0 to 10, got <an integer of about"),
    ({"time_ms": float("nan")}, "f: time_ms: expected a finite number from 0 to 1e+12, got nan"),
    ({"time_ms": 10**400}, "f: time_ms: expected a finite number"),
    ({"time_ms": "1.5"}, "f: time_ms: expected a finite number from 0 to 1e+12, got the "
                         "string '1.5'"),
    ({"scenario": 7}, "f: scenario: expected a string, got 7"),
    ({"options": []}, "f: options: expected a mapping, got a list"),
    ({"waypoints": [[0, 0]]}, "f: waypoints[0]: expected a list of 3 (a finite number"),
    ({"waypoints": [[0, 0, 1e300]]}, "f: waypoints[0][2]: expected a finite number from "
                                     "-1e+06 to 1e+06, got 1e+300"),
    ({"waypoints": "abc"}, "f: waypoints: expected a list of"),
    ({"length_m": -1}, "f: length_m: expected a finite number from 0 to 1e+12 or null, got -1"),
    ({"ok": "yes"}, "f: ok: expected true or false, got the string 'yes'"),
])
def test_each_wrong_field_is_one_line_naming_it(change: dict, message: str) -> None:
    with pytest.raises(InputError) as ei:
        check_shape(dict(GOOD, **change), LINE, "f")
    assert str(ei.value).startswith(message), str(ei.value)
    assert "\n" not in str(ei.value) and len(str(ei.value)) < 300


def test_missing_keys_and_other_documents() -> None:
    doc = dict(GOOD)
    del doc["time_ms"]
    with pytest.raises(InputError, match=r"^f: time_ms is missing \(expected a finite number"):
        check_shape(doc, LINE, "f")
    for value, got in ((7, "7"), ([1], "a list"), (None, "null"), ("x" * 10_000, "the string 'xxx")):
        with pytest.raises(InputError, match=f"^f: the document: expected a mapping with "
                                             f"scenario, run.*got {got}"):
            check_shape(value, LINE, "f")


def test_a_deep_document_costs_what_the_shape_costs() -> None:
    deep = json.loads("[" * 50 + "]" * 50)
    for _ in range(2000):  # deeper than any recursion limit, built without recursion
        deep = [deep]
    # the walk follows the shape: a value it does not descend into is never walked
    assert check_shape({"a": deep}, Obj({"a": Anything()}), "f")
    with pytest.raises(InputError, match=r"f: a\[0\]: expected an integer"):
        check_shape({"a": deep}, Obj({"a": List(Int(0, 1))}), "f")


def test_choices_and_lengths() -> None:
    with pytest.raises(InputError, match="status: expected one of 'solved', 'failed'"):
        check_shape({"status": "great"}, Obj({"status": Str(("solved", "failed"))}), "f")
    with pytest.raises(InputError, match="name: expected a string"):
        check_shape({"name": "x" * 11}, Obj({"name": Str(max_chars=10)}), "f")
    with pytest.raises(InputError, match="xs: expected a list"):
        check_shape({"xs": [0] * 11}, Obj({"xs": List(Int(0, 1), max_items=10)}), "f")
    with pytest.raises(InputError, match="xs: expected a list of at least 1"):
        check_shape({"xs": []}, Obj({"xs": List(Int(0, 1), min_items=1)}), "f")
    assert check_shape({"xs": [1]}, Obj({"xs": List(Int(0, 1), min_items=1)}), "f")
