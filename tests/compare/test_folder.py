"""A comparison's folder: every finished run on disk as it ends, marked complete only at the
end, never mixed with another run, resumable after SIGKILL."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from utm_toolkit.cli import main
from utm_toolkit.compare.folder import MANIFEST, RUN_LOG, RunFolder, read_run_log
from utm_toolkit.errors import OutputError
from utm_toolkit.paper import paper_maps_dir

MAPS = str(paper_maps_dir())
#: ~40 runs of ~0.1 s: long enough to be killed midway.
SLOW = ["compare", "--world", MAPS, "--planners", "astar2d", "--pairs", "4", "--runs", "10",
        "--no-figures", "--no-progress", "--seed", "3"]


def _start(out: Path, *extra: str) -> subprocess.Popen[str]:
    return subprocess.Popen([sys.executable, "-m", "utm_toolkit.cli", *SLOW, "--out", str(out),
                             *extra], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait_lines(p: Path, n: int, proc: subprocess.Popen[str], timeout: float = 120) -> None:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if p.exists() and p.read_text().count("\n") >= n:
            return
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.05)
    raise AssertionError(f"{p} did not reach {n} lines")


def _manifest(out: Path) -> dict:  # type: ignore[type-arg]
    return json.loads((out / MANIFEST).read_text())


def _lines(out: Path) -> list[dict]:  # type: ignore[type-arg]
    return [json.loads(x) for x in (out / RUN_LOG).read_text().splitlines()]


@pytest.mark.slow
def test_sigkill_keeps_every_finished_run_and_resume_completes(tmp_path: Path) -> None:
    out = tmp_path / "cmp"
    proc = _start(out)
    _wait_lines(out / RUN_LOG, 3, proc)
    proc.kill()
    proc.communicate(timeout=30)
    man = _manifest(out)
    assert man["complete"] is False and man["runs_total"] == 40
    kept = _lines(out)  # every line a whole run: SIGKILL lands between two flushed lines
    assert 3 <= len(kept) < 40
    keys = [(x["scenario"], x["config"], x["run"]) for x in kept]
    assert len(set(keys)) == len(keys)
    assert not (out / "results.csv").exists()  # the tables come only at the end
    # the interrupted folder is refused, unless resumed (or overwritten)
    assert main([*SLOW, "--out", str(out)]) == 2
    assert main([*SLOW, "--out", str(out), "--resume"]) == 0
    assert _manifest(out)["complete"] is True and _manifest(out)["runs_done"] == 40
    final = _lines(out)
    assert len(final) == 40
    by_key = {(x["scenario"], x["config"], x["run"]): x for x in final}
    for old in kept:  # the finished runs were kept, not planned again
        assert by_key[(old["scenario"], old["config"], old["run"])] == old
    df = pd.read_csv(out / "results.csv")
    assert len(df) == 40 and set(zip(df["scenario"], df["run"], strict=True)) == {
        (f"pair00{i}", r) for i in range(1, 5) for r in range(10)}
    # resuming the finished comparison has nothing left to do: exit 0, every file as it was
    before = {p.name: p.stat().st_mtime_ns for p in out.iterdir()}
    assert main([*SLOW, "--out", str(out), "--resume"]) == 0
    assert {p.name: p.stat().st_mtime_ns for p in out.iterdir()} == before
    # ... unless it asks for another comparison; a new one is refused; --overwrite replaces
    assert main([*SLOW, "--out", str(out), "--resume", "--runs", "9"]) == 2
    assert main([*SLOW, "--out", str(out)]) == 2


def test_sigterm_ends_cleanly_with_143_and_an_incomplete_folder(tmp_path: Path) -> None:
    out = tmp_path / "cmp"
    proc = _start(out)
    _wait_lines(out / RUN_LOG, 2, proc)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, err
    lines = err.strip().splitlines()
    n = len(_lines(out))
    assert lines == [f"utm compare: interrupted by SIGTERM; {n} of 40 runs kept in "
                     f"{out / RUN_LOG}; the folder is marked incomplete (--resume continues "
                     "it)"]
    assert _manifest(out)["complete"] is False and _manifest(out)["runs_done"] == n
    assert not [p for p in os.listdir(out) if ".tmp-" in p]


def test_resume_must_ask_for_the_same_comparison(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "cmp"
    args = ["compare", "--world", MAPS, "--planners", "astar3d", "--pairs", "2",
            "--no-figures", "--no-progress", "--out", str(out)]
    assert main(args) == 0
    man = _manifest(out)
    man["complete"] = False  # as if it had been interrupted
    (out / MANIFEST).write_text(json.dumps(man))
    capsys.readouterr()
    assert main([*args, "--resume", "--runs", "2"]) == 2
    err = capsys.readouterr().err
    assert "cannot resume: runs differs from the interrupted comparison's (1 there, 2 now)" \
        in err and len(err.strip().splitlines()) == 1
    assert main([*args, "--resume"]) == 0  # the same: nothing left to run, files rewritten
    assert _manifest(out)["complete"] is True and len(_lines(out)) == 2


def test_run_folder_refuses_what_is_not_its_own(tmp_path: Path) -> None:
    d = tmp_path / "d"
    RunFolder(d)  # a new folder is created
    (d / "notes.txt").write_text("mine")
    for mode in ("new", "overwrite"):
        with pytest.raises(OutputError, match=r"holds files that are not a comparison's "
                                              r"\('notes.txt'\)"):
            RunFolder(d, mode)  # type: ignore[arg-type]
    os.unlink(d / "notes.txt")
    (d / "results.csv").write_text("old")  # an earlier version's comparison, no manifest
    with pytest.raises(OutputError, match="holds the files of an earlier comparison; pass "
                                          "--overwrite"):
        RunFolder(d)
    with pytest.raises(OutputError, match="holds no comparison to resume"):
        RunFolder(d, "resume")
    (d / "figures").mkdir()
    (d / "figures" / "old.png").write_bytes(b"x")
    RunFolder(d, "overwrite")
    assert os.listdir(d) == []
    f = tmp_path / "file"
    f.write_text("x")
    with pytest.raises(OutputError, match="exists and is not a folder"):
        RunFolder(f)


def test_a_cut_last_line_is_not_a_run(tmp_path: Path) -> None:
    d = tmp_path / "d"
    d.mkdir()
    good = {"scenario": "pair001", "planner": "astar3d", "config": "astar3d", "run": 0,
            "seed": 0, "options": {}, "status": "solved", "length_m": 12.0, "time_ms": 1.5,
            "waypoints": [[0, 0, 0], [0, 0, 5], [12, 0, 5], [12, 0, 0]]}
    (d / RUN_LOG).write_text(json.dumps(good) + "\n" + '{"scenario": "pair001", "con')
    assert list(read_run_log(d)) == [("pair001", "astar3d", 0)]
    (d / RUN_LOG).write_text('{"broken\n' + json.dumps(good) + "\n")
    with pytest.raises(OutputError, match="line 1: not a run of a comparison"):
        read_run_log(d)


def test_bad_out_is_found_before_any_planning(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    f = tmp_path / "file"
    f.write_text("x")
    t0 = time.monotonic()
    for out, needle in ((f, "exists and is not a folder"), ("/sys/utm", "cannot create"),
                        ("", "the folder name is empty")):
        assert main(["compare", "--world", MAPS, "--planners", "astar3d", "--pairs", "50",
                     "--runs", "20", "--out", str(out)]) == 2
        assert needle in capsys.readouterr().err
    assert time.monotonic() - t0 < 20  # refused, not planned (1000 runs would take minutes)


def _snapshot(d: Path) -> dict[str, bytes | str]:
    out: dict[str, bytes | str] = {}
    for p in sorted(d.rglob("*")):
        if p.is_symlink():
            out[str(p)] = f"-> {os.readlink(p)}"
        elif p.is_fifo():
            out[str(p)] = "fifo"
        elif p.is_file():
            out[str(p)] = p.read_bytes()
    return out


def _interrupted(out: Path, args: list[str]) -> dict:  # type: ignore[type-arg]
    assert main(args) == 0
    man = _manifest(out)
    man["complete"] = False
    (out / MANIFEST).write_text(json.dumps(man))
    return man


@pytest.mark.parametrize("damage, needle", [
    ("manifest_fifo", "comparison manifest {out}/manifest.json: is a FIFO"),
    ("manifest_devzero", "comparison manifest {out}/manifest.json: is a character device"),
    ("manifest_dir", "manifest.json: is a directory"),
    ("spec_number", "manifest.json: spec: expected a mapping or null, got 7"),
    ("spec_list", "manifest.json: spec: expected a mapping or null, got a list"),
    ("key_missing", "manifest.json: runs_total is missing"),
    ("deep", "manifest.json: JSON nested deeper than 64 levels"),
    ("runs_inf", "manifest.json: runs_done: expected an integer from 0 to 1000000, got inf"),
    ("line_run_inf", "{out}/routes.jsonl line 1: not a run of a comparison (run: expected an "
                     "integer from 0 to 1000000, got inf)"),
    ("line_spec_list", "{out}/routes.jsonl line 2: not a run of a comparison (the document: "
                       "expected a mapping"),
    ("line_time_string", "routes.jsonl line 1: not a run of a comparison (time_ms: expected a "
                         "finite number"),
    ("log_fifo", "--out {out}: routes.jsonl: a FIFO (named pipe) where the comparison writes "
                 "a file"),
    ("log_devzero", "--out {out}: routes.jsonl: a link where the comparison writes a file"),
    ("figures_file", "figures: a file where the comparison writes a folder"),
])
def test_a_folder_that_does_not_validate_is_refused_and_left_unchanged(
        tmp_path: Path, capsys, damage: str, needle: str) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "cmp"
    args = ["compare", "--world", MAPS, "--planners", "astar3d", "--pairs", "2",
            "--no-figures", "--no-progress", "--out", str(out)]
    man = _interrupted(out, args)
    m, log = out / MANIFEST, out / RUN_LOG
    lines = log.read_text().splitlines()
    if damage.startswith("manifest_"):
        m.unlink()
        {"manifest_fifo": lambda: os.mkfifo(m), "manifest_devzero":
         lambda: m.symlink_to("/dev/zero"), "manifest_dir": m.mkdir}[damage]()
    elif damage in ("spec_number", "spec_list", "key_missing", "runs_inf"):
        doc = dict(man)
        if damage == "key_missing":
            del doc["runs_total"]
        elif damage == "runs_inf":
            doc["runs_done"] = float("inf")
        else:
            doc["spec"] = 7 if damage == "spec_number" else [1, 2]
        m.write_text(json.dumps(doc))
    elif damage == "deep":
        m.write_text('{"format": "utm-compare/1", "spec": ' + "[" * 100_000 + "]" * 100_000
                     + "}")
    elif damage.startswith("line_"):
        first = json.loads(lines[0])
        if damage == "line_run_inf":
            lines[0] = json.dumps(dict(first, run=float("inf")))
        elif damage == "line_time_string":
            lines[0] = json.dumps(dict(first, time_ms="fast"))
        else:
            lines[1] = "[1, 2]"
        log.write_text("\n".join(lines) + "\n")
    elif damage.startswith("log_"):
        log.unlink()
        os.mkfifo(log) if damage == "log_fifo" else log.symlink_to("/dev/zero")
    else:
        (out / "figures").write_text("x")
    before = _snapshot(out)
    capsys.readouterr()
    t0 = time.monotonic()
    assert main([*args, "--resume"]) == 2
    assert time.monotonic() - t0 < 30  # no hang on a FIFO, no endless read of /dev/zero
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    assert needle.format(out=out) in err, err
    assert _snapshot(out) == before  # nothing in it was touched
    # --overwrite starts again, removing only the comparison's own files
    (out / "notes.txt").write_text("mine")
    assert main([*args[:-2], "--out", str(out), "--overwrite"]) == 2  # not ours to delete
    os.unlink(out / "notes.txt")
    if not (out / MANIFEST).is_dir():
        assert main([*args, "--overwrite"]) == 0
        assert _manifest(out)["complete"] is True


def test_a_complete_folder_missing_runs_is_refused(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "cmp"
    args = ["compare", "--world", MAPS, "--planners", "astar3d", "--pairs", "2",
            "--no-figures", "--no-progress", "--out", str(out)]
    assert main(args) == 0
    lines = (out / RUN_LOG).read_text().splitlines()
    (out / RUN_LOG).write_text(lines[0] + "\n")
    capsys.readouterr()
    assert main([*args, "--resume"]) == 2
    assert "holds 1 runs but" in capsys.readouterr().err
