"""`utm compare --workers N / --scheduler / --resume`: the comparison on the study engine
gives the rows of the serial comparison (deterministic planners), keeps compare's durable
folder, resumes it, and fails fast on bad engine options."""

from __future__ import annotations

import json
import time
from pathlib import Path

import pandas as pd
import pytest

from tests.studies.conftest import utm

BASE = ["compare", "--world", "city:7:300", "--planners", "astar3d,astar2d", "--pairs", "3",
        "--margin", "2", "--no-figures", "--no-progress"]
COLS = ["scenario", "planner", "run", "status", "length_m", "min_clearance_m"]


def _rows(out: Path) -> pd.DataFrame:
    df = pd.read_csv(out / "results.csv")
    return df[COLS].sort_values(["scenario", "planner", "run"]).reset_index(drop=True)


def test_engine_rows_equal_serial_and_resume_runs_nothing_twice(tmp_path: Path) -> None:
    serial, engine = tmp_path / "serial", tmp_path / "engine"
    r = utm(*BASE, "--out", str(serial))
    assert r.returncode == 0, r.stderr
    r = utm(*BASE, "--out", str(engine), "--workers", "2", timeout=240)
    assert r.returncode == 0, r.stderr
    # no engine noise on the terminal: Dask's logging goes to the log files
    assert "distributed" not in r.stderr and "nanobind" not in r.stderr + r.stdout
    a, b = _rows(serial), _rows(engine)
    assert len(a) == 6 and (a["status"] == "solved").all()
    pd.testing.assert_frame_equal(a, b)
    manifest = json.loads((engine / "manifest.json").read_text())
    assert manifest["complete"] is True and manifest["runs_done"] == 6
    lines = (engine / "routes.jsonl").read_text().splitlines()
    assert len(lines) == 6

    # An interrupted folder (its manifest says incomplete, 4 of 6 runs kept) is resumed on
    # the engine: the 4 kept runs are read back, only 2 are planned, the table is the same.
    keep = lines[:4]
    (engine / "routes.jsonl").write_text("\n".join(keep) + "\n")
    manifest.update(complete=False, runs_done=4)
    (engine / "manifest.json").write_text(json.dumps(manifest))
    r = utm(*BASE, "--out", str(engine), "--workers", "1", "--resume", timeout=240)
    assert r.returncode == 0, r.stderr
    after = (engine / "routes.jsonl").read_text().splitlines()
    assert after[:4] == keep and len(after) == 6
    pd.testing.assert_frame_equal(a, _rows(engine))


@pytest.mark.parametrize("args, message", [
    (["--workers", "0"], "--workers 0: expected an integer from 1 to"),
    (["--scheduler", "udp://127.0.0.1:1"], "expected tcp://HOST:PORT"),
    (["--scheduler", "tcp://127.0.0.1:1", "--connect-timeout", "0"], "--connect-timeout 0"),
])
def test_bad_engine_options_exit_2_before_any_work(tmp_path: Path, args: list[str],
                                                   message: str) -> None:
    r = utm(*BASE, "--out", str(tmp_path / "o"), *args)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and message in r.stderr, r.stderr
    assert not (tmp_path / "o").exists()


def test_unreachable_scheduler_fails_fast_with_one_line(tmp_path: Path) -> None:
    t0 = time.monotonic()
    r = utm(*BASE, "--out", str(tmp_path / "o"), "--scheduler", "tcp://127.0.0.1:9",
            "--connect-timeout", "2", timeout=60)
    took = time.monotonic() - t0
    assert r.returncode == 2, r.stderr
    assert r.stderr.startswith("utm compare: error: ") and r.stderr.count("\n") == 1
    assert "127.0.0.1:9" in r.stderr
    assert took < 45  # generous: a hang would hit the subprocess timeout
