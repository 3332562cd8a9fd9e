"""`utm sweep`: bad input is one line and exit 2 before any work; a study's output has no
engine noise; an existing cluster (`dask scheduler` / `dask worker` on 127.0.0.1) runs it."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from tests.studies.conftest import utm, wait_for

STUDY = """\
study: cli
kind: planners
worlds: [city:7:300]
planners: [astar3d, rrtconnect]
grid: {margin_m: [2]}
pairs: 2
time_budget_s: 2
"""


@pytest.mark.parametrize("text, message", [
    (STUDY + "plners: [x]\n", "unknown key 'plners'"),
    (STUDY.replace("margin_m: [2]", "margin_m: []"), "grid.margin_m: is empty"),
    (STUDY.replace("astar3d, rrtconnect", "astar3d, rrtconect"), "unknown planner 'rrtconect'"),
    ("study: t\nkind: traffic\nworlds: [city:1:600]\nstrategies: [deconflikt]\n"
     "grid: {flights: [5]}\n", "unknown traffic strategy 'deconflikt'"),
])
def test_bad_study_files_exit_2_with_one_line(tmp_path: Path, text: str, message: str) -> None:
    study = tmp_path / "s.yaml"
    study.write_text(text)
    r = utm("sweep", str(study), "--out", str(tmp_path / "out"))
    assert r.returncode == 2 and r.stdout == ""
    assert r.stderr.count("\n") == 1 and r.stderr.startswith(f"utm sweep: error: {study}: ")
    assert message in r.stderr
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("args, message", [
    (["--workers", "0"], "--workers 0: expected an integer from 1 to"),
    (["--scheduler", "udp://127.0.0.1:1"], "expected tcp://HOST:PORT"),
    (["--connect-timeout", "0"], "--connect-timeout 0"),
])
def test_bad_engine_options_exit_2_with_one_line(tmp_path: Path, args: list[str],
                                                 message: str) -> None:
    study = tmp_path / "s.yaml"
    study.write_text(STUDY)
    r = utm("sweep", str(study), "--out", str(tmp_path / "out"), *args)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and message in r.stderr, r.stderr


def test_an_out_holding_another_study_is_refused_even_with_resume(tmp_path: Path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (out / "study.json").write_text(json.dumps({
        "format": "utm-study/1", "study": "older", "kind": "planners",
        "fingerprint": "0" * 64, "spec": {"study": "older"}, "created": "2026-01-01",
        "plan": {"digest": "0" * 64, "batch": 1, "runs": 1, "tasks": 1}, "complete": True}))
    study = tmp_path / "s.yaml"
    study.write_text(STUDY)
    for extra in ([], ["--resume"]):
        r = utm("sweep", str(study), "--out", str(out), *extra)
        assert r.returncode == 2 and r.stderr == (
            f"utm sweep: error: --out {out}: holds another study's results (study 'older'; "
            "format differs); choose another folder\n")
    (tmp_path / "busy").mkdir()
    (tmp_path / "busy" / "notes.txt").write_text("mine")
    r = utm("sweep", str(study), "--out", str(tmp_path / "busy"))
    assert r.returncode == 2 and "is not empty and holds no study" in r.stderr
    assert sorted(os.listdir(tmp_path / "busy")) == ["notes.txt"]


@pytest.mark.slow
def test_a_study_with_ompl_prints_its_tables_and_no_engine_noise(tmp_path: Path) -> None:
    study = tmp_path / "s.yaml"
    study.write_text(STUDY.replace("pairs: 2", "pairs: 1"))
    out = tmp_path / "out"
    r = utm("sweep", str(study), "--out", str(out), "--workers", "1", "--no-progress",
            "--no-figures")
    assert r.returncode == 0, r.stderr
    # the workers imported OMPL; their stderr goes to logs/worker-PID.log, Dask's own
    # logging to logs/engine.log
    assert r.stderr == ""
    assert "nanobind" not in r.stdout and "distributed" not in r.stdout
    assert "cell 000: city:7:300 margin=2 airspace=levels" in r.stdout
    assert r.stdout.splitlines()[-1].startswith(f"wrote {out}/: results.parquet results.csv")
    assert len(list((out / "logs").glob("worker-*.log"))) == 1
    df = pd.read_parquet(out / "results.parquet")
    assert len(df) == 2 and set(df["config"]) == {"astar3d", "rrtconnect"}
    # --resume on a finished study has nothing left to run: exit 0, the folder unchanged
    before = {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file()}
    again = utm("sweep", str(study), "--out", str(out), "--resume", "--no-progress",
                "--workers", "1", "--no-figures")
    assert again.returncode == 0, again.stderr
    assert again.stdout.splitlines()[-1] == (f"nothing left to run: the 2 runs in {out}/ were "
                                             "all finished before; its files are unchanged")
    assert "cell 000: city:7:300 margin=2 airspace=levels" in again.stdout
    assert {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file()} == before


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.mark.slow
def test_an_existing_cluster_on_loopback_runs_the_study(tmp_path: Path) -> None:
    dask = str(Path(sys.executable).parent / "dask")
    port = free_port()
    addr = f"tcp://127.0.0.1:{port}"
    env = dict(os.environ, DASK_DISTRIBUTED__WORKER__DAEMON="False")
    log = open(tmp_path / "cluster.log", "w")  # noqa: SIM115
    sched = subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", str(port),
                              "--no-dashboard"], stdout=log, stderr=log, env=env)
    worker = subprocess.Popen([dask, "worker", addr, "--host", "127.0.0.1", "--nworkers", "1",
                               "--nthreads", "1", "--no-dashboard"], stdout=log, stderr=log,
                              env=env)
    try:
        wait_for(lambda: "Starting established connection" in (tmp_path / "cluster.log")
                 .read_text() or "Register worker" in (tmp_path / "cluster.log").read_text(),
                 60.0, "the cluster", step_s=0.2)
        study = tmp_path / "s.yaml"
        study.write_text(STUDY.replace("rrtconnect", "thetastar"))
        out = tmp_path / "out"
        r = utm("sweep", str(study), "--out", str(out), "--scheduler", addr, "--no-progress",
                "--no-figures", timeout=180)
        assert r.returncode == 0, r.stderr
        manifest = json.loads((out / "study.json").read_text())
        assert manifest["complete"] and manifest["engine"]["scheduler"] == addr
        assert manifest["engine"]["local"] is False and manifest["engine"]["workers"] == 1
        assert len(pd.read_csv(out / "results.csv")) == 4
        # the cluster is not the study's: it is still there
        assert sched.poll() is None and worker.poll() is None
    finally:
        for p in (worker, sched):
            p.send_signal(signal.SIGTERM)
        for p in (worker, sched):
            try:
                p.wait(20)
            except subprocess.TimeoutExpired:
                p.kill()
        log.close()
