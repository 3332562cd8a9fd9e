"""The journalled folder: what it reads back goes through the input layer (regular files,
size caps, bounded JSON, the shape checked); a folder that does not validate is refused in
one line and left unchanged; ``overwrite`` removes only our own files."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from utm_toolkit.errors import OutputError
from utm_toolkit.io.journal import (
    FolderKind,
    Journal,
    JournalledFolder,
    read_journal,
    rewrite_journal,
    spec_difference,
)
from utm_toolkit.io.schema import Int, Obj, Str

KIND = FolderKind("thing", "thing.json", "utm-thing/1",
                  {"thing.json": "file", "log.jsonl": "file", "parts": "dir"},
                  Obj({"count": Int(0, 10)}))
LINE = Obj({"k": Int(0, 100), "v": Str()})


def read(p: Path) -> dict:
    return read_journal(p, "thing log", LINE, lambda o, _n: o["k"], line_what="a thing")


def listing(d: Path) -> dict[str, bytes | None]:
    return {str(p.relative_to(d)): p.read_bytes() if p.is_file() else None
            for p in sorted(d.rglob("*"))}


def test_lines_are_appended_flushed_and_read_back_by_key(tmp_path: Path) -> None:
    p = tmp_path / "log.jsonl"
    j = Journal(p, "thing log")
    for k, v in ((1, "first"), (2, "b"), (1, "second")):  # the first line of a key is kept
        j.append({"k": k, "v": v})
        # flushed at once: another reader sees every line before the journal is closed
        assert p.read_text().endswith(f'"v": "{v}"}}\n')
    j.close()
    assert {k: o["v"] for k, o in read(p).items()} == {1: "first", 2: "b"}
    with pytest.raises(OutputError, match="cannot write the thing log"):
        Journal(p, "thing log").append({"k": float("nan")})  # finite JSON only
    assert read(tmp_path / "missing.jsonl") == {}


def test_a_cut_last_line_is_dropped_and_any_other_bad_line_refused(tmp_path: Path) -> None:
    p = tmp_path / "log.jsonl"
    good = json.dumps({"k": 1, "v": "a"}) + "\n"
    p.write_text(good + '{"k": 2, "v"')  # a kill in the middle of a write
    assert list(read(p)) == [1]
    rewrite_journal(p, read(p).values(), "thing log")
    assert p.read_text() == good
    for bad, why in (('{"k": Infinity, "v": "x"}', "k: expected an integer from 0 to 100, "
                                                   "got inf"),
                     ('{"k": 1}', "v is missing"), ("[1, 2]", "expected a mapping"),
                     ("[" * 100_000 + "]" * 100_000, "nested deeper than 64 levels"),
                     ('{"k": 1, "v": "\xe9"}', "is not UTF-8 text"),
                     ("{broken", "not valid JSON")):
        p.write_bytes(good.encode() + bad.encode("latin-1") + b"\n" + good.encode())
        with pytest.raises(OutputError) as ei:
            read(p)
        msg = str(ei.value)
        assert msg.startswith(f"{p} line 2: not a thing (") and why in msg, msg
        assert "\n" not in msg and len(msg) < 400


@pytest.mark.parametrize("make", ["fifo", "devzero", "dir"])
def test_special_files_are_never_opened_for_reading_or_writing(tmp_path: Path, make: str
                                                               ) -> None:
    p = tmp_path / "log.jsonl"
    if make == "fifo":
        os.mkfifo(p)
    elif make == "devzero":
        p.symlink_to("/dev/zero")
    else:
        p.mkdir()
    with pytest.raises(OutputError, match="log.jsonl"):
        read(p)  # neither hangs on the FIFO nor reads /dev/zero forever
    if make != "dir":
        with pytest.raises(OutputError, match="not a regular file"):
            Journal(p, "thing log").append({"k": 1, "v": "x"})


def test_the_manifest_is_read_through_the_input_layer(tmp_path: Path) -> None:
    d = tmp_path / "d"
    f = JournalledFolder(d, KIND)
    assert f.read_manifest() is None
    f.start({"created": "now", "count": 3, "spec": {"a": 1}})
    doc = f.read_manifest()
    assert doc is not None and doc["complete"] is False and doc["format"] == "utm-thing/1"
    m = d / "thing.json"
    for text, why in (('{"format": "utm-other/1"}', "not a thing manifest (expected format "
                                                    "utm-thing/1)"),
                      ('{"format": "utm-thing/1", "complete": false, "created": "x"}',
                       "count is missing"),
                      ('{"format": "utm-thing/1", "complete": "no", "created": "x", '
                       '"count": 1}', "complete: expected true or false"),
                      ('{"format": "utm-thing/1", "complete": false, "created": "x", '
                       '"count": 1e400}', "count: expected an integer"),
                      ("[" * 100_000 + "]" * 100_000, "nested deeper than 64"),
                      ("", "not valid JSON")):
        m.write_text(text)
        with pytest.raises(OutputError) as ei:
            JournalledFolder(d, KIND).read_manifest()
        assert why in str(ei.value) and str(m) in str(ei.value), str(ei.value)
    m.unlink()
    os.mkfifo(m)
    with pytest.raises(OutputError, match="is a FIFO"):
        JournalledFolder(d, KIND).read_manifest()
    m.unlink()
    m.symlink_to("/dev/zero")
    with pytest.raises(OutputError, match="is a character device"):
        JournalledFolder(d, KIND).read_manifest()


def test_the_tree_of_a_folder_must_be_ours(tmp_path: Path) -> None:
    d = tmp_path / "d"
    (d / "parts" / "a").mkdir(parents=True)
    (d / "parts" / "a" / "x.bin").write_bytes(b"1")
    JournalledFolder(d, KIND).check_tree()
    os.mkfifo(d / "parts" / "a" / "fifo")
    with pytest.raises(OutputError, match=r"parts/a/fifo: a FIFO \(named pipe\) in a "
                                          r"thing's folder"):
        JournalledFolder(d, KIND).check_tree()
    os.unlink(d / "parts" / "a" / "fifo")
    (d / "log.jsonl").mkdir()
    with pytest.raises(OutputError, match="log.jsonl: a folder where the thing writes a file"):
        JournalledFolder(d, KIND).check_tree()


def test_overwrite_removes_only_our_own_files(tmp_path: Path) -> None:
    d = tmp_path / "d"
    (d / "parts").mkdir(parents=True)
    (d / "parts" / "p").write_text("x")
    (d / "log.jsonl").write_text("x")
    (d / ".hidden").write_text("kept")
    (d / "mine.txt").write_text("kept")
    f = JournalledFolder(d, KIND)
    assert f.foreign == ["mine.txt"] and f.entries == ["log.jsonl", "mine.txt", "parts"]
    f.remove_owned()
    assert sorted(os.listdir(d)) == [".hidden", "mine.txt"]


def test_a_folder_made_for_a_command_that_never_started_is_removed(tmp_path: Path) -> None:
    f = JournalledFolder(tmp_path / "a" / "b", KIND)
    (tmp_path / "a" / "b" / "engine.log").write_text("the engine wrote here")
    f.discard_unstarted()
    assert os.listdir(tmp_path) == []
    existing = tmp_path / "e"
    existing.mkdir()
    (existing / "x").write_text("y")
    JournalledFolder(existing, KIND).discard_unstarted()  # not ours: left alone
    assert os.listdir(existing) == ["x"]
    g = JournalledFolder(tmp_path / "s", KIND)
    g.start({"created": "now", "count": 1})
    g.discard_unstarted()  # started: kept
    assert os.listdir(tmp_path / "s") == ["thing.json"]
    g.abandon()  # ... unless the start is undone
    assert not (tmp_path / "s").exists()


def test_spec_difference_names_the_first_key() -> None:
    assert spec_difference({"a": 1, "b": 2}, {"a": 1, "b": 3}) == "b"
    assert spec_difference({"a": 1}, {"a": 1}) is None
    assert spec_difference([1, 2], {"a": 1}) == "a"  # a spec that is not a mapping
