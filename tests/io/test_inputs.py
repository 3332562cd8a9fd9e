"""The input layer: regular files only, size caps, UTF-8, safe bounded YAML and JSON,
numbers within limits, confined paths; every error one line naming the input."""

from __future__ import annotations

import os
import time
from pathlib import Path

import pytest

from utm_toolkit.errors import InputError, ResourceError, WorldError
from utm_toolkit.io import (
    check_memory,
    check_number,
    confine,
    load_json,
    load_yaml,
    memory_budget,
    open_file,
    parse_json,
    parse_yaml,
    read_bytes,
    read_csv,
    read_text,
    shown,
)

BOMB = "\n".join(["a0: &l0 [lol, lol, lol, lol, lol, lol, lol, lol, lol]"]
                 + [f"a{i}: &l{i} [" + ", ".join([f"*l{i - 1}"] * 9) + "]"
                    for i in range(1, 9)])


def one_line(exc: pytest.ExceptionInfo[BaseException]) -> str:
    text = str(exc.value)
    assert "\n" not in text and len(text) < 400, text
    return text


def test_regular_file_bytes_and_text(tmp_path: Path) -> None:
    p = tmp_path / "a.txt"
    p.write_bytes("caf\u00e9\n".encode())
    assert read_bytes(p, "test file") == "caf\u00e9\n".encode()
    assert read_text(p, "test file") == "caf\u00e9\n"
    p.write_bytes(b"\xef\xbb\xbfhi")  # a UTF-8 byte-order mark is dropped
    assert read_text(p, "test file") == "hi"
    with open_file(p, "test file") as fh:
        assert fh.read(2) == b"\xef\xbb"


def test_special_files_are_refused_without_blocking_or_reading(tmp_path: Path) -> None:
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    t0 = time.monotonic()
    with pytest.raises(InputError, match="is a FIFO") as e:
        read_bytes(fifo, "routes file")
    assert time.monotonic() - t0 < 5  # a FIFO with no writer would block a plain open()
    assert one_line(e).startswith(f"routes file {fifo}:")
    with pytest.raises(InputError, match="is a character device"):
        read_bytes("/dev/zero", "routes file")
    with pytest.raises(InputError, match="is a directory; expected a file"):
        read_text(tmp_path, "flight file")
    with pytest.raises(InputError, match="does not exist"):
        read_text(tmp_path / "nope", "flight file")
    with pytest.raises(WorldError, match="the file name is empty"):
        read_text("", "SDF world", error=WorldError)


def test_size_cap_per_kind_and_explicit(tmp_path: Path) -> None:
    p = tmp_path / "big.yaml"
    with open(p, "wb") as fh:  # a sparse 3 MB file: the cap is checked before reading
        fh.truncate(3 << 20)
    with pytest.raises(InputError, match=r"is 3.0 MB, more than the 1.0 MB limit of a map file"):
        read_bytes(p, "map file")
    with pytest.raises(InputError, match="more than the 1.0 kB limit"):
        read_bytes(p, "anything", max_bytes=1024)
    assert len(read_bytes(p, "anything", max_bytes=4 << 20)) == 3 << 20


@pytest.mark.parametrize(("data", "match"), [
    ("levels: [55]".encode("utf-16"), "is UTF-16 text; expected UTF-8"),
    ("# caf\u00e9".encode("latin-1"), r"is not UTF-8 text \(byte 0xe9 at offset 5\)"),
    (b"ab\x00cd", "contains NUL bytes"),
])
def test_text_must_be_utf8(tmp_path: Path, data: bytes, match: str) -> None:
    p = tmp_path / "x.yaml"
    p.write_bytes(data)
    with pytest.raises(InputError, match=match) as e:
        read_text(p, "levels file")
    assert one_line(e).startswith(f"levels file {p}:")


def test_yaml_is_safe_and_bounded() -> None:
    assert parse_yaml("a: [1, 2]\nb: &x {c: 1}\nd: *x\n", "f") == {
        "a": [1, 2], "b": {"c": 1}, "d": {"c": 1}}
    t0 = time.monotonic()
    with pytest.raises(InputError, match="expands to more than 1000000 nodes") as e:
        parse_yaml(BOMB + "\nimage: *l8\n", "maps/map55.yaml")
    assert time.monotonic() - t0 < 5
    assert one_line(e).startswith("maps/map55.yaml: ")
    with pytest.raises(InputError, match="nested deeper than 64 levels"):
        parse_yaml("[" * 70 + "]" * 70, "f")
    with pytest.raises(InputError, match="f: (YAML nested deeper|not valid YAML)"):
        parse_yaml("[" * 100_000 + "]" * 100_000, "f")  # libyaml's own limit may come first
    with pytest.raises(InputError, match="nested deeper than 64 levels"):
        parse_yaml("a:\n" + "".join("  " * i + "- \n" for i in range(1, 80)), "f")
    with pytest.raises(InputError, match="recursive"):
        parse_yaml("a: &r [*r]", "f")
    with pytest.raises(InputError, match="not valid YAML"):
        parse_yaml("x: " + "1" * 5000, "f")  # more digits than Python converts
    with pytest.raises(InputError, match="not valid YAML"):
        parse_yaml("!!python/object/apply:os.system ['echo no']", "f")
    with pytest.raises(InputError, match=r"not valid YAML at line 2"):
        parse_yaml("a: 1\n b: : 2\n", "f")
    # the limits are parameters: a small document within them passes
    assert parse_yaml("[[1]]", "f", max_depth=2) == [[1]]
    with pytest.raises(InputError, match="deeper than 1"):
        parse_yaml("[[1]]", "f", max_depth=1)
    with pytest.raises(InputError, match="more than 3 nodes"):
        parse_yaml("a: &a [1, 2]\nb: *a", "f", max_nodes=3)


def test_json_is_bounded() -> None:
    assert parse_json('{"a": [1, 2.5, null]}', "f") == {"a": [1, 2.5, None]}
    with pytest.raises(InputError, match="nested deeper than 64 levels"):
        parse_json("[" * 100_000 + "]" * 100_000, "routes.json")
    with pytest.raises(InputError, match="nested deeper than 64 levels"):
        parse_json("[" * 70 + "]" * 70, "routes.json")  # deep, but within the recursion limit
    with pytest.raises(InputError, match="not valid JSON"):
        parse_json("[" + "1" * 5000 + "]", "f")
    with pytest.raises(InputError, match=r"not valid JSON \(Expecting value at line 1 column 2"):
        parse_json("[,]", "f")


def test_load_yaml_and_json_name_the_file(tmp_path: Path) -> None:
    y, j = tmp_path / "v.yaml", tmp_path / "r.json"
    y.write_text("mass_kg: 1\n")
    j.write_text("[1]")
    assert load_yaml(y, "vehicle file") == {"mass_kg": 1}
    assert load_json(j, "routes file") == [1]
    j.write_text("[")
    with pytest.raises(InputError, match=f"routes file {j}: not valid JSON"):
        load_json(j, "routes file")


@pytest.mark.parametrize(("value", "ok"), [
    (1.5, 1.5), ("2.5", 2.5), (" 3 ", 3.0), (0.001, 0.001), (10_000, 10000.0),
    ("1e-310", None), (0.0, None), (float("nan"), None), ("inf", None), (True, None),
    ("abc", None), ("", None), (None, None), ("1" * 5000, None), (10**400, None), ([1], None),
])
def test_check_number(value: object, ok: float | None) -> None:
    if ok is not None:
        assert check_number(value, "--resolution", 1e-3, 1e4, unit="m") == ok
        return
    with pytest.raises(InputError, match=r"^--resolution .*: expected a number of m >= 0.001 "
                                         r"and <= 10000$") as e:
        check_number(value, "--resolution", 1e-3, 1e4, unit="m")
    one_line(e)


def test_check_number_integers_and_open_bounds() -> None:
    assert check_number("7", "--runs", 1, 10, integer=True) == 7
    assert check_number(7.0, "--runs", 1, 10, integer=True) == 7
    assert isinstance(check_number(7.0, "--runs", 1, 10, integer=True), int)
    for bad in ("7.5", 7.5, "1e3", 0, 11):
        with pytest.raises(InputError, match="expected an integer >= 1 and <= 10"):
            check_number(bad, "--runs", 1, 10, integer=True)
    with pytest.raises(InputError, match="> 0"):
        check_number(0.0, "--time-budget", 0.0, lo_open=True, unit="s")
    assert check_number(1e-300, "--time-budget", 0.0, lo_open=True) == 1e-300
    with pytest.raises(InputError, match="expected a number <= 5"):
        check_number(10**400, "x", hi=5)  # an int beyond float range is still compared


def test_confine(tmp_path: Path) -> None:
    maps = tmp_path / "maps"
    (maps / "sub").mkdir(parents=True)
    assert confine("map55.pgm", maps, "image") == (maps / "map55.pgm").resolve()
    assert confine("sub/x.pgm", maps, "image") == (maps / "sub" / "x.pgm").resolve()
    for bad in ("../../etc/passwd", "/etc/passwd", "../maps2/x.pgm"):
        with pytest.raises(InputError, match="points outside"):
            confine(bad, maps, "image")
    (maps / "link.pgm").symlink_to("/etc/passwd")  # a link out is followed, and refused
    with pytest.raises(InputError, match="points outside"):
        confine("link.pgm", maps, "image")
    (maps / "loop.pgm").symlink_to(maps / "loop.pgm")
    with pytest.raises(InputError, match="image 'loop.pgm': cannot be resolved"):
        confine("loop.pgm", maps, "image")


def test_shown_is_bounded() -> None:
    assert shown("abc") == "'abc'"
    assert len(shown("x" * 10**6)) < 80
    assert len(shown([[list(range(1000))] * 1000])) < 80
    assert shown(int("9" * 4000)) == "<an integer of about 4000 digits>"


def test_memory_budget_and_check(monkeypatch: pytest.MonkeyPatch) -> None:
    assert 0 < memory_budget() <= 8e9
    check_memory(1e6, "a small array")
    with pytest.raises(ResourceError, match=r"^a raster needs about 20.0 GB, more than the "):
        check_memory(2e10, "a raster")
    with pytest.raises(ResourceError, match="more than 1e6 GB"):
        check_memory(10**400, "a raster")
    with pytest.raises(ResourceError, match="needs about"):
        check_memory(float("nan"), "a raster")
    monkeypatch.setenv("UTM_MEMORY_LIMIT", "1M")
    assert memory_budget() == 1e6
    with pytest.raises(ResourceError, match="more than the 0.0 GB limit; use less"):
        check_memory(2e6, "x", hint="use less")


def test_csv_rows_by_column(tmp_path: Path) -> None:
    p = tmp_path / "t.csv"
    p.write_text(" b ,a\n1, x \n\n\"q,\"\"r\",2\n")
    rows = read_csv(p, "demand file", ["a", "b"], max_rows=10)
    assert rows == [(1, {"b": "1", "a": "x"}), (3, {"b": 'q,"r', "a": "2"})]
    p.write_text("a\n1\n")
    assert read_csv(p, "demand file", ["a"], ["w"], max_rows=1) == [(1, {"a": "1"})]


@pytest.mark.parametrize(("text", "match"), [
    ("", "is empty; expected a header a,b"),
    ("a,c\n", "unknown column 'c'; expected a, b"),
    ("a\n", "missing column 'b'"),
    ("a,b,a\n", "column 'a' appears twice"),
    ("a,b\n1\n", "row 1: 1 fields; expected 2"),
    ("a,b\n1,2,3\n", "row 1: 3 fields; expected 2"),
    ("a,b\n1,2\n" + "x" * 11 + ",2\n", "row 2: a is 11 characters long; at most 10"),
    ("a,b\n" + "1,2\n" * 4, "more than 3 rows"),
    # a field past the csv module's own limit (131072 characters), and a line of a million
    # commas: refused before the csv module builds the row
    ("a,b\n\"" + "1" * 200_000 + "\",2\n", "row 1: longer than 28 characters"),
    ("," * 1_000_000 + "\n", "header: longer than 28 characters"),
])
def test_csv_shape_and_caps_are_one_line(tmp_path: Path, text: str, match: str) -> None:
    p = tmp_path / "t.csv"
    p.write_text(text)
    with pytest.raises(InputError, match=match) as exc:
        read_csv(p, "demand file", ["a", "b"], max_rows=3, max_field_chars=10)
    assert one_line(exc).startswith(f"demand file {p}")
