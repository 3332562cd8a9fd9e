"""Nothing lost, nothing twice: a study killed with SIGKILL midway and resumed gives the
final tables of an uninterrupted run, its workers end with it; a worker killed during a
task has the task retried on another worker, the loss recorded."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import threading
import time
from pathlib import Path

import pandas as pd
import psutil
import pytest

from tests.studies.conftest import UTM, descendants, utm, wait_for, wait_gone
from utm_toolkit.studies.store import JOURNAL, PART, read_task_journal

STUDY = """\
study: durable
kind: planners
worlds: [city:7:300]
planners: [astar3d, {name: astar2d, options: {heuristic: manhattan}}]
grid: {margin_m: [1, 3]}
pairs: 3
runs: 2
batch: 3
"""
TIME_COLUMNS = ("time_ms", "time_median_ms", "time_q1_ms", "time_q3_ms", "time_iqr_ms")


def journals(out: Path) -> dict[Path, dict[int, dict]]:
    return {p: read_task_journal(p, "planners")
            for p in (out / "runs").glob(f"task=*/{JOURNAL}")}


def parts(out: Path) -> dict[Path, tuple[int, int]]:
    return {p: (p.stat().st_ino, p.stat().st_mtime_ns)
            for p in (out / "runs").glob(f"task=*/{PART}")}


def tables(out: Path) -> dict[str, pd.DataFrame]:
    """The final tables without the measured times (the only thing a rerun changes)."""
    res = pd.read_csv(out / "results.csv").drop(columns=["time_ms"])
    summ = pd.read_csv(out / "summary.csv").drop(columns=list(TIME_COLUMNS[1:]))
    wil = pd.read_csv(out / "wilcoxon.csv")
    wil = wil[wil["metric"] == "length_m"].reset_index(drop=True)
    routes = pd.DataFrame([{k: v for k, v in json.loads(line).items() if k != "time_ms"}
                           for line in (out / "routes.jsonl").read_text().splitlines()])
    routes["waypoints"] = routes["waypoints"].map(json.dumps)
    return {"results": res, "summary": summ, "wilcoxon": wil, "routes": routes}


@pytest.mark.slow
def test_a_study_killed_midway_and_resumed_equals_an_uninterrupted_one(tmp_path: Path,
                                                                       engine) -> None:
    from utm_toolkit.studies.run import run_study
    from utm_toolkit.studies.spec import load_study

    study = tmp_path / "study.yaml"
    study.write_text(STUDY)
    # the uninterrupted run: what `utm sweep` calls, on this module's cluster
    assert run_study(load_study(study), tmp_path / "ref", engine=engine, figures=False).complete
    out = tmp_path / "killed"
    proc = subprocess.Popen([*UTM, "sweep", str(study), "--out", str(out), "--workers", "1",
                             "--no-progress", "--no-figures"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        # midway: some tasks folded into parts and one task part-way through its runs. Runs
        # take milliseconds, so the state is frozen before it is judged: the study's processes
        # are stopped (SIGSTOP), the driver gets a moment for messages already in flight, and
        # only a state that holds then is killed (else they go on and we look again).
        started: list = []

        def frozen_midway() -> bool:
            wait_for(lambda: len(parts(out)) >= 1 and any(journals(out).values()), 90.0,
                     "finished tasks and a task in progress", step_s=0.01)
            started[:] = descendants(proc.pid)
            for p in started:
                with contextlib.suppress(psutil.Error):
                    p.suspend()
            time.sleep(0.5)  # the driver (not stopped) folds whatever already arrived
            if len(parts(out)) >= 1 and any(journals(out).values()):
                return True
            for p in started:
                with contextlib.suppress(psutil.Error):
                    p.resume()
            return False

        wait_for(frozen_midway, 120.0, "a frozen study with a task in progress", step_s=0.0)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(10)
        for p in started:  # let the stopped workers see that their parent is gone
            with contextlib.suppress(psutil.Error):
                p.resume()
    finally:
        if proc.poll() is None:
            proc.kill()
    assert len(started) >= 2  # the worker and multiprocessing's resource tracker
    # every process the study started ends with it (the workers watch their parent)
    assert wait_gone(started, 15.0) == []
    kept_parts = parts(out)
    kept_runs = {i: r for j in journals(out).values() for i, r in j.items()}
    manifest = json.loads((out / "study.json").read_text())
    assert manifest["complete"] is False and 0 < len(kept_parts) < manifest["plan"]["tasks"]
    assert kept_runs

    res = utm("sweep", str(study), "--out", str(out), "--resume", "--workers", "1",
              "--no-progress", "--no-figures")
    assert res.returncode == 0, res.stderr
    assert json.loads((out / "study.json").read_text())["complete"] is True
    # the finished tasks were not run again (their parts untouched) ...
    assert {p: v for p, v in parts(out).items() if p in kept_parts} == kept_parts
    # ... nor the runs their unfinished tasks had journalled (their measured times kept)
    final = pd.read_csv(out / "results.csv")
    assert len(final) == manifest["plan"]["runs"] == 2 * 3 * 2 * 2
    assert not final.duplicated(["cell", "scenario", "config", "run"]).any()
    line = pd.read_json(out / "routes.jsonl", lines=True)
    for i, r in kept_runs.items():
        assert line.loc[i, "time_ms"] == pytest.approx(r["line"]["time_ms"], rel=1e-12)
    # and the final tables are those of the uninterrupted run
    want, got = tables(tmp_path / "ref"), tables(out)
    for name in want:
        pd.testing.assert_frame_equal(got[name], want[name], check_exact=False, rtol=1e-12)


@pytest.mark.slow
def test_a_worker_killed_during_a_task_has_it_retried_on_another(tmp_path: Path,
                                                                  engine) -> None:
    import yaml

    from utm_toolkit.compare import compare, scenarios_from_pairs
    from utm_toolkit.studies.run import run_study
    from utm_toolkit.studies.spec import parse_study

    st = parse_study(yaml.safe_load(STUDY.replace("batch: 3", "batch: 6")))
    out = tmp_path / "out"
    box: dict = {}
    eng = engine  # the module's cluster: one of its workers dies here (its nanny restarts it)
    pids = eng.worker_pids()

    def run() -> None:
        try:
            box["res"] = run_study(st, out, engine=eng)
        except BaseException as exc:  # pragma: no cover - reported below
            box["exc"] = exc

    t = threading.Thread(target=run)
    t.start()
    # a worker part-way through a task: a journal (the task is not finished) has a run of
    # its attempt
    victim = wait_for(lambda: next((r["worker"] for j in journals(out).values()
                                    for r in j.values() if r.get("worker") in pids), None),
                      90.0, "a task part-way through on a worker")
    os.kill(pids[victim], signal.SIGKILL)
    t.join(120)
    assert not t.is_alive() and "exc" not in box, box.get("exc")
    res = box["res"]
    assert res.complete and res.runs_done == res.runs_total == 24
    lost = [f for f in res.failures if f["kind"] == "lost_attempt"]
    assert [(f["worker"], f["pid"]) for f in lost] == [(victim, pids[victim])]
    assert lost[0]["retried_on"] != victim  # another worker (the dead one's replacement has
    # a new address)
    assert (out / "failures.jsonl").read_text().count("lost_attempt") == 1
    # nothing lost, nothing twice: each cell equals compare() in this process
    df = res.results
    assert not df.duplicated(["cell", "scenario", "config", "run"]).any()
    world = st.worlds[0].load().world
    for cell in res.plan.cells:
        scs = scenarios_from_pairs(cell.pairs, world=world, margin_m=cell.margin_m,
                                   time_budget_s=st.time_budget_s)
        ref = compare(scs, [(c.name, dict(c.options)) for c in st.planners], runs=st.runs,
                      seed=st.seed)
        got = res.comparison(cell.index)
        strip = [{k: v for k, v in r.__dict__.items() if k != "time_ms"} for r in ref.rows]
        mine = [{k: v for k, v in r.__dict__.items() if k != "time_ms"} for r in got.rows]
        assert json.dumps(mine, default=str) == json.dumps(strip, default=str)


def _deadly_class(target: tuple[float, float, float]) -> type:
    """A planner that takes its worker process down with it on one pair, every time."""
    from utm_toolkit.planners._template import DirectRoute

    class DeadlyRoute(DirectRoute):
        name = "deadly-test"

        def plan(self, problem):
            if problem.start == target:
                os._exit(3)  # like a segfault in native code: no exception, no cleanup
            return super().plan(problem)

    return DeadlyRoute


@pytest.mark.slow
def test_a_task_whose_worker_always_dies_fails_after_bounded_retries(tmp_path: Path,
                                                                     city) -> None:
    from tests.studies.conftest import scenarios
    from utm_toolkit.studies.engine import Engine, EngineError
    from utm_toolkit.studies.run import run_comparison_on_engine

    scs = scenarios(city, 3)
    got: list[dict] = []
    with Engine(1, log_dir=tmp_path, allowed_failures=1) as eng:
        with pytest.raises(EngineError) as ei:
            run_comparison_on_engine(scs, [_deadly_class(scs[1].start)], runs=1, engine=eng, batch=1,
                                     on_run=got.append)
        # the cluster is still usable: the nanny restarted the worker each time
        wait_for(lambda: eng.n_workers == 1, 30.0, "the restarted worker")
    assert str(ei.value) == ("1 of 3 tasks failed (task 1: its worker died 2 times while "
                             "running it (Dask KilledWorker)); the runs finished before "
                             "are kept")
    assert sorted(r["scenario"] for r in got) == ["pair001", "pair003"]
