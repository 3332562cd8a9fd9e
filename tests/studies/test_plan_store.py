"""The plan (runs in compare's order, tasks that partition them) and the result store
(the folder's refusals, journals, atomic parts), without a cluster."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pyarrow as pa
import pytest

from utm_toolkit.errors import OutputError
from utm_toolkit.geometry.loaders import load_source
from utm_toolkit.io.outputs import TMP_MARK, atomic_path
from utm_toolkit.studies.plan import (
    auto_batch,
    plan_planner_study,
    plan_traffic_study,
    planner_cells,
    traffic_cells,
)
from utm_toolkit.studies.spec import parse_study
from utm_toolkit.studies.store import (
    JOURNAL,
    MANIFEST,
    ResultStore,
    StudyFolderError,
    read_task_journal,
)

DOC = {"study": "p", "kind": "planners", "worlds": ["city:7:300"],
       "planners": ["astar3d", "astar2d"], "grid": {"margin_m": [1, 3]}, "pairs": 3,
       "runs": 2, "seed": 4}


@pytest.fixture(scope="module")
def source():
    return load_source("city:7:300")


def test_runs_follow_compare_order_and_tasks_partition_them(source) -> None:
    st = parse_study(DOC)
    cells = planner_cells(st, [source])
    plan = plan_planner_study(st, cells, batch=4)
    assert len(plan.cells) == 2 and len(plan.runs) == 2 * 3 * 2 * 2
    assert [r.i for r in plan.runs] == list(range(len(plan.runs)))
    # within a cell: pair, then configuration, then run; run r has seed seed + r
    first = [(r.scenario, r.config, r.run, r.seed) for r in plan.runs if r.cell == 0]
    assert first == [(s, c, r, 4 + r) for s in range(3) for c in range(2) for r in range(2)]
    # every run in exactly one task, each task one cell and configuration, <= batch runs
    seen = sorted(i for t in plan.tasks for i in t.runs)
    assert seen == list(range(len(plan.runs)))
    for t in plan.tasks:
        runs = [plan.runs[i] for i in t.runs]
        assert 1 <= len(runs) <= 4
        assert len({(r.cell, r.config) for r in runs}) == 1
    # pairs are the ones utm compare draws for the cell's margin
    from utm_toolkit.compare import random_pairs

    assert list(cells[1].pairs) == random_pairs(source.world, 3, 4, 3.0)


def test_the_digest_changes_with_the_runs_not_with_repeated_planning(source) -> None:
    st = parse_study(DOC)
    a = plan_planner_study(st, planner_cells(st, [source]), 4)
    b = plan_planner_study(st, planner_cells(st, [source]), 4)
    assert a.digest == b.digest
    st2 = parse_study(dict(DOC, seed=5))
    assert plan_planner_study(st2, planner_cells(st2, [source]), 4).digest != a.digest
    assert plan_planner_study(st, planner_cells(st, [source]), 3).digest != a.digest


def test_traffic_runs_put_every_strategy_on_one_demand_in_a_row() -> None:
    st = parse_study({"study": "t", "kind": "traffic", "worlds": ["city:1:600"],
                      "strategies": ["none", "deconflict"],
                      "grid": {"flights": [5, 10], "margin_m": [1, 2]}, "runs": 2})
    plan = plan_traffic_study(st, traffic_cells(st), batch=3)
    assert len(plan.runs) == 2 * 2 * 2 * 2
    assert [(r.run, r.strategy) for r in plan.runs[:4]] == [(0, 0), (0, 1), (1, 0), (1, 1)]
    for t in plan.tasks:  # one traffic lattice (world, margin) per task
        assert len({plan.cells[plan.runs[i].cell].margin_m for i in t.runs}) == 1


def test_auto_batch_aims_at_eight_tasks_per_worker_within_bounds() -> None:
    assert auto_batch("planners", 1600, 2) == 50  # capped
    assert auto_batch("planners", 160, 2) == 10
    assert auto_batch("planners", 3, 2) == 1
    assert auto_batch("traffic", 1000, 1) == 8


# ----------------------------------------------------------------------------- store
class FakeStudy:
    """What the store reads of a study: name, kind, path, fingerprint and spec."""

    kind = "planners"
    path = None

    def __init__(self, name: str, runs: int) -> None:
        self.name = name
        self.runs = runs

    def spec(self) -> dict:
        return {"study": self.name, "runs": self.runs}

    @property
    def fingerprint(self) -> str:
        return json.dumps(self.spec(), sort_keys=True)


class FakePlan:
    digest = "d1"
    batch = 2
    runs = (0, 1, 2)
    tasks = (0, 1)


def started(out: Path, study: FakeStudy) -> ResultStore:
    store = ResultStore.open(out, study, resume=False)
    store.start(study, FakePlan(), {"workers": 1})
    store.close()
    return store


def test_the_folder_refuses_what_it_must(tmp_path: Path) -> None:
    a = FakeStudy("a", 2)
    out = tmp_path / "out"
    with pytest.raises(StudyFolderError, match="holds no study to resume"):
        ResultStore.open(out, a, resume=True)
    started(out, a)
    with pytest.raises(StudyFolderError, match="holds an unfinished run of this study; pass "
                                               "--resume"):
        ResultStore.open(out, a, resume=False)
    with pytest.raises(StudyFolderError, match=r"holds another study's results \(study 'a'; "
                                               "runs differs\\)"):
        ResultStore.open(out, FakeStudy("a", 3), resume=True)
    store = ResultStore.open(out, a, resume=True)
    assert store.resuming and store.batch == 2
    store.mark_complete([])
    with pytest.raises(StudyFolderError, match="holds the finished results of this study"):
        ResultStore.open(out, a, resume=False)
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    with pytest.raises(StudyFolderError, match="is not empty and holds no study"):
        ResultStore.open(other, a, resume=False)
    (tmp_path / "file").write_text("x")
    with pytest.raises(StudyFolderError, match="exists and is not a folder"):
        ResultStore.open(tmp_path / "file", a, resume=False)
    (other / MANIFEST).write_text('{"format": "something else"}')
    with pytest.raises(StudyFolderError, match="not a study manifest"):
        ResultStore.open(other, a, resume=True)


def test_resuming_with_other_runs_is_refused(tmp_path: Path) -> None:
    a = FakeStudy("a", 2)
    started(tmp_path, a)
    store = ResultStore.open(tmp_path, a, resume=True)

    class Changed(FakePlan):
        digest = "d2"

    with pytest.raises(StudyFolderError, match="cannot resume: the study's runs differ"):
        store.start(a, Changed(), {})


def line(run: int, time_ms: float) -> dict:
    """A planner run's line (routes.jsonl fields)."""
    return {"scenario": "pair001", "planner": "astar3d", "config": "astar3d", "run": run,
            "seed": run, "options": {}, "status": "solved", "length_m": 12.0,
            "time_ms": time_ms, "waypoints": [[0, 0, 0], [12, 0, 0]], "margin_m": 0.0,
            "min_clearance_m": None, "expansions": 4, "message": "", "airspace": "levels"}


def test_journals_keep_every_whole_line_and_drop_a_cut_one(tmp_path: Path) -> None:
    store = started(tmp_path, FakeStudy("a", 2))
    store = ResultStore.open(tmp_path, FakeStudy("a", 2), resume=True)
    store.append(3, {"i": 7, "line": line(0, 1.5)})
    store.append(3, {"i": 8, "line": line(1, 2.5)})
    store.append(3, {"i": 7, "line": line(0, 99)})  # a retried run: the first arrival stays
    path = store.task_dir(3) / JOURNAL
    with open(path, "a") as fh:  # what a SIGKILL in the middle of a write leaves
        fh.write('{"i": 9, "line": {"x"')
    store.close()
    got = read_task_journal(path, "planners")
    assert sorted(got) == [7, 8] and got[7]["line"]["time_ms"] == 1.5
    again = ResultStore.open(tmp_path, FakeStudy("a", 2), resume=True)
    assert sorted(again.reopen_journal(3)) == [7, 8]
    again.append(3, {"i": 9, "line": line(0, 2)})  # on a line of its own after the cut one
    again.close()
    assert sorted(read_task_journal(path, "planners")) == [7, 8, 9]
    # a whole line of the wrong shape is not a cut one: the folder is refused, unchanged
    with open(path, "a") as fh:
        fh.write('{"i": 10, "line": {"run": Infinity}}\n')
    before = path.read_bytes()
    with pytest.raises(StudyFolderError, match=r"_journal.jsonl line 4: not a run of a "
                                               r"planners study \(line.scenario is missing"):
        ResultStore.open(tmp_path, FakeStudy("a", 2), resume=True)
    assert path.read_bytes() == before


def test_a_part_replaces_its_journal_atomically(tmp_path: Path) -> None:
    import pyarrow.parquet as pq

    store = started(tmp_path, FakeStudy("a", 2))
    store.append(0, {"i": 0, "line": line(0, 1.0)})
    store.finish_task(0, pa.table({"i": [0]}))
    d = store.task_dir(0)
    assert store.task_done(0) and not (d / JOURNAL).exists()
    assert pq.read_table(d / "part-0.parquet").column("i").to_pylist() == [0]
    assert not [n for n in os.listdir(d) if TMP_MARK in n]


def test_an_atomic_write_that_fails_leaves_the_old_file(tmp_path: Path) -> None:
    target = tmp_path / "t.csv"
    target.write_text("old")
    with pytest.raises(OutputError, match="study output .*t.csv: cannot write .*disk full"), \
            atomic_path(target, "study output") as tmp:
        tmp.write_text("half")
        raise OSError(28, "disk full")
    assert target.read_text() == "old" and os.listdir(tmp_path) == ["t.csv"]


def _snapshot(d: Path) -> dict[str, object]:
    return {str(p): (p.read_bytes() if p.is_file() and not p.is_symlink() else p.lstat().st_mode)
            for p in sorted(d.rglob("*"))}


@pytest.mark.parametrize("damage, needle", [
    ("plan_string", "study.json: plan: expected a mapping with digest"),
    ("spec_list", "study.json: spec: expected a mapping, got a list"),
    ("manifest_fifo", "study.json: is a FIFO"),
    ("manifest_devzero", "study.json: is a character device"),
    ("manifest_deep", "JSON nested deeper than 64 levels"),
    ("part_truncated", "runs/task=000000/part-0.parquet: not a Parquet part of a planners "
                       "study (ArrowInvalid"),
    ("part_other_columns", "part-0.parquet: not a Parquet part of a planners study"),
    ("part_fifo", "runs/task=000000/part-0.parquet: a FIFO (named pipe) in a study's folder"),
    ("journal_fifo", "runs/task=000001/_journal.jsonl: a FIFO (named pipe) in a study's folder"),
    ("journal_inf", "_journal.jsonl line 1: not a run of a planners study (i: expected an "
                    "integer from 0 to 1000000, got inf)"),
    ("stray_dir", "runs/other: not a task's folder of a study"),
    ("log_fifo", "logs/engine.log: a FIFO (named pipe) in a study's folder"),
    ("failures_bad", "failures.jsonl line 1: not a failure record of a study (task is missing"),
    ("runs_file", "runs: a file where the study writes a folder"),
])
def test_a_study_folder_that_does_not_validate_is_refused_unchanged(
        tmp_path: Path, damage: str, needle: str) -> None:
    import pyarrow.parquet as pq

    from utm_toolkit.studies.tables import schema

    a = FakeStudy("a", 2)
    store = started(tmp_path, a)
    store.finish_task(0, schema("planners").empty_table())
    store.append(1, {"i": 1, "line": line(0, 1.0)})
    store.record_failure({"kind": "lost_attempt", "task": 1})
    store.close()
    (tmp_path / "logs").mkdir()
    ResultStore.open(tmp_path, a, resume=True)  # the undamaged folder resumes
    m, part = tmp_path / MANIFEST, store.task_dir(0) / "part-0.parquet"
    journal = store.task_dir(1) / JOURNAL
    doc = json.loads(m.read_text())
    if damage in ("plan_string", "spec_list"):
        doc["plan" if damage == "plan_string" else "spec"] = "x" if damage == "plan_string" \
            else [1]
        m.write_text(json.dumps(doc))
    elif damage == "manifest_fifo":
        m.unlink()
        os.mkfifo(m)
    elif damage == "manifest_devzero":
        m.unlink()
        m.symlink_to("/dev/zero")
    elif damage == "manifest_deep":
        m.write_text('{"format": "utm-study/1", "x": ' + "[" * 100_000 + "]" * 100_000 + "}")
    elif damage == "part_truncated":
        part.write_bytes(part.read_bytes()[:-40])
    elif damage == "part_other_columns":
        pq.write_table(pa.table({"i": [0], "x": ["y"]}), part)
    elif damage == "part_fifo":
        part.unlink()
        os.mkfifo(part)
    elif damage == "journal_fifo":
        journal.unlink()
        os.mkfifo(journal)
    elif damage == "journal_inf":
        journal.write_text('{"i": Infinity, "line": {}}\n')
    elif damage == "stray_dir":
        (tmp_path / "runs" / "other").mkdir()
    elif damage == "log_fifo":
        os.mkfifo(tmp_path / "logs" / "engine.log")
    elif damage == "failures_bad":
        (tmp_path / "failures.jsonl").write_text('{"kind": "lost_attempt"}\n')
    else:
        import shutil

        shutil.rmtree(tmp_path / "runs")
        (tmp_path / "runs").write_text("x")
    before = _snapshot(tmp_path)
    with pytest.raises(StudyFolderError) as ei:
        ResultStore.open(tmp_path, a, resume=True)
    assert needle in str(ei.value) and "\n" not in str(ei.value), str(ei.value)
    assert _snapshot(tmp_path) == before
    # --overwrite removes the study's own files (and nothing else) and starts again
    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(StudyFolderError, match=r"holds files that are not a study's "
                                               r"\(notes.txt\)"):
        ResultStore.open(tmp_path, a, resume=False, overwrite=True)
    os.unlink(tmp_path / "notes.txt")
    fresh = ResultStore.open(tmp_path, a, resume=False, overwrite=True)
    assert not fresh.resuming and os.listdir(tmp_path) == []
