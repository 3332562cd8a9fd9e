"""The engine on a real LocalCluster: loopback only, nothing left running, a fast clear
error for an unreachable scheduler, worlds shipped once, and runs equal to compare()."""

from __future__ import annotations

import math
import os
import socket
import time
from pathlib import Path

import psutil
import pytest

from tests.studies.conftest import scenarios, utm, wait_gone
from utm_toolkit.compare import compare
from utm_toolkit.planners._template import DirectRoute
from utm_toolkit.studies.engine import Engine, EngineError, check_address
from utm_toolkit.studies.run import run_comparison_on_engine


def listening(procs: list[psutil.Process]) -> list[tuple[int, str, int]]:
    out = []
    for p in procs:
        for c in p.net_connections(kind="inet"):
            if c.status == psutil.CONN_LISTEN:
                out.append((p.pid, c.laddr.ip, c.laddr.port))
    return out


def test_every_socket_is_on_loopback_and_every_process_ends(tmp_path: Path) -> None:
    me = psutil.Process()
    before_children = {p.pid for p in me.children(recursive=True)}
    before_ports = {port for _, _, port in listening([me])}
    with Engine(2, log_dir=tmp_path) as e:
        started = [p for p in me.children(recursive=True) if p.pid not in before_children]
        # multiprocessing's resource tracker lives as long as this process (it is the test
        # process's, not the study's; test_durability sees it go with the study's process)
        ours = [p for p in started if "resource_tracker" not in " ".join(p.cmdline())]
        workers = set(e.worker_pids().values())
        assert workers <= {p.pid for p in started} and len(workers) == 2
        socks = [s for s in listening([me]) if s[2] not in before_ports] + listening(started)
        # scheduler, two nannies, the scheduler's HTTP server (here), two workers and their
        # HTTP servers (there): every one bound to 127.0.0.1
        assert len(socks) >= 6, socks
        assert {ip for _, ip, _ in socks} == {"127.0.0.1"}, socks
        assert e.client.scheduler.address.startswith("tcp://127.0.0.1:")
    assert wait_gone(ours, 10.0) == []


def test_worker_stderr_goes_to_the_log_folder(engine: Engine) -> None:
    """What a worker writes on fd 2 (Dask's warnings, a native library's report at exit)
    lands in log_dir/worker-PID.log, not in the command's output."""
    mark = f"written-on-fd-2-by-{os.getpid()}"
    engine.client.run(lambda: os.write(2, (mark + "\n").encode()))
    pids = engine.worker_pids().values()
    assert engine.log_dir is not None
    for pid in pids:
        assert mark in (engine.log_dir / f"worker-{pid}.log").read_text()


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_an_unreachable_scheduler_fails_fast_with_one_line(tmp_path: Path) -> None:
    addr = f"tcp://127.0.0.1:{free_port()}"  # nothing listens there
    t0 = time.monotonic()
    with pytest.raises(EngineError) as ei:
        Engine(scheduler=addr, connect_timeout_s=2.0).start()
    assert time.monotonic() - t0 < 6.0
    assert str(ei.value).startswith(f"--scheduler {addr}: no Dask scheduler answered within "
                                    "2 s") and "\n" not in str(ei.value)
    study = tmp_path / "s.yaml"
    study.write_text("study: s\nkind: planners\nworlds: [city:7:300]\nplanners: [astar3d]\n"
                     "pairs: 1\n")
    t0 = time.monotonic()
    r = utm("sweep", str(study), "--out", str(tmp_path / "out"), "--scheduler", addr,
            "--connect-timeout", "2")
    assert time.monotonic() - t0 < 15.0  # interpreter and world load included
    assert r.returncode == 2 and r.stdout == ""
    assert r.stderr.count("\n") == 1 and r.stderr.startswith(
        f"utm sweep: error: --scheduler {addr}: no Dask scheduler answered"), r.stderr
    assert not (tmp_path / "out").exists()  # nothing written by a study that never ran


@pytest.mark.parametrize("bad", ["tls://127.0.0.1:8786", "127.0.0.1", "tcp://h:0",
                                 "tcp://h:99999", "tcp://:8786"])
def test_scheduler_addresses_other_than_tcp_host_port_are_refused(bad: str) -> None:
    with pytest.raises(EngineError, match="expected tcp://HOST:PORT"):
        check_address(bad)
    assert check_address("127.0.0.1:8786") == "tcp://127.0.0.1:8786"


def _without_time(rows) -> list[dict]:
    out = []
    for r in rows:
        d = dict(r.__dict__)
        d.pop("time_ms")
        d["length_m"] = None if math.isnan(d["length_m"]) else d["length_m"]
        out.append(d)
    return out


def _routes_without_time(routes, like=None) -> list[dict]:
    """Lines without their time; with ``like``, only the keys ``like``'s lines have."""
    keys = [None] * len(routes) if like is None else [set(r) for r in like]
    return [{k: v for k, v in r.items() if k != "time_ms" and (ks is None or k in ks)}
            for r, ks in zip(routes, keys, strict=True)]


def test_runs_on_the_engine_equal_compare_in_process(engine: Engine, city) -> None:
    """Deterministic planners: every field but the time is the same as compare()'s, row
    for row, in compare's order; an unregistered planner class travels to the workers."""
    scs = scenarios(city, 3)
    planners = ["astar3d", ("astar2d", {"heuristic": "manhattan"}), DirectRoute]
    ref = compare(scs, planners, runs=2, seed=3)
    got = run_comparison_on_engine(scs, planners, runs=2, seed=3, engine=engine, batch=3)
    assert _without_time(got.rows) == _without_time(ref.rows)
    assert _routes_without_time(got.routes, ref.routes) == _routes_without_time(ref.routes)
    # and each line also names its seed and options (the run log's format of issue 15)
    assert [(r["seed"], r["options"]) for r in got.routes[:2]] == [(3, {}), (4, {})]
    assert got.labels == ref.labels and got.scenarios == ref.scenarios
    assert {r.status for r in got.rows} >= {"solved"}
    # the summary and the paired tests of the compare module, on the same numbers
    cols = ["config", "runs", "solved", "length_median_m", "length_iqr_m"]
    assert got.summary()[cols].equals(ref.summary()[cols])


def test_worlds_are_shipped_once_not_with_each_task(engine: Engine, city) -> None:
    def incoming() -> dict[str, list[str]]:
        logs = engine.client.run(lambda dask_worker: list(dask_worker.transfer_incoming_log))
        return {a: [str(k) for e in log for k in e["keys"]] for a, log in logs.items()}

    before = incoming()
    scs = scenarios(city, 2)
    run_comparison_on_engine(scs, [DirectRoute], runs=4, engine=engine, batch=1)
    # 8 tasks over 2 workers; the only data a worker received from a peer is the world,
    # once (the broadcast may replicate it worker to worker), never a task's own copy
    for addr, keys in incoming().items():
        new = keys[len(before.get(addr, [])):]
        assert len(new) <= 1 and all(k.startswith("World-") for k in new), (addr, new)
    # and every task on a worker gets the one object that worker holds (never a copy made
    # for the task: its derived data, rasters and lattices, is reused from task to task)
    fut = engine.ship(city.world)
    seen = engine.client.gather([engine.client.submit(_identity, fut, k, pure=False)
                                 for k in range(12)])
    by_pid: dict[int, set[int]] = {}
    for pid, oid in seen:
        by_pid.setdefault(pid, set()).add(oid)
    assert len(by_pid) == 2 and all(len(ids) == 1 for ids in by_pid.values()), by_pid


def _identity(world, k: int) -> tuple[int, int]:
    import time

    time.sleep(0.05)  # let both workers take tasks
    return os.getpid(), id(world)


def test_done_runs_are_skipped_and_new_ones_handed_over_as_they_finish(engine: Engine,
                                                                       city) -> None:
    scs = scenarios(city, 3)
    full = run_comparison_on_engine(scs, ["astar3d", DirectRoute], runs=2, engine=engine)
    lines = {(r["scenario"], r["config"], r["run"]): r for r in full.routes}
    done = dict(list(lines.items())[::2])
    seen: list[dict] = []
    again = run_comparison_on_engine(scs, ["astar3d", DirectRoute], runs=2, engine=engine,
                                     done=done, on_run=seen.append)
    assert sorted((r["scenario"], r["config"], r["run"]) for r in seen) == \
        sorted(set(lines) - set(done))
    assert _without_time(again.rows) == _without_time(full.rows)
    # the done runs' rows come from their lines, times and all
    kept = [r for r in again.rows if (r.scenario, r.config, r.run) in done]
    assert [r.time_ms for r in kept] == [done[(r.scenario, r.config, r.run)]["time_ms"]
                                         for r in kept]


def test_ompl_planners_fork_their_child_inside_a_worker(engine: Engine) -> None:
    """AORRTC plans in a forked child (so that a crash of OMPL's is a failed row); a
    daemonic worker could not fork one. Pairs on which it solves in-process."""
    from utm_toolkit.compare import random_pairs, scenarios_from_pairs
    from utm_toolkit.geometry.loaders import load_source

    src = load_source("city:3:200")
    scs = scenarios_from_pairs(random_pairs(src.world, 2, 1, 1.0), world=src.world,
                               margin_m=1.0, time_budget_s=2.0)
    got = run_comparison_on_engine(scs, ["aorrtc"], runs=1, engine=engine)
    assert [r.status for r in got.rows] == ["solved"] * 2, [r.message for r in got.rows]
    assert all(r.min_clearance_m >= 1.0 - 1e-9 for r in got.rows)
    daemons = engine.client.run(lambda: __import__("multiprocessing").current_process().daemon)
    assert set(daemons.values()) == {False}


class Exploding(DirectRoute):
    name = "exploding-test"

    def plan(self, problem):
        raise RuntimeError(f"boom at x={problem.start[0]:.3f}\nsecond line")


def test_a_planners_exception_is_a_failed_row_not_a_failed_task(engine: Engine, city) -> None:
    scs = scenarios(city, 2)
    got = run_comparison_on_engine(scs, [Exploding], runs=1, engine=engine)
    assert [r.status for r in got.rows] == ["failed", "failed"]
    assert [r.message for r in got.rows] == [f"RuntimeError: boom at x={s.start[0]:.3f}"
                                             for s in scs]
    assert got.routes[0]["waypoints"] == [] and got.routes[0]["status"] == "failed"


def test_worker_count_is_checked() -> None:
    for bad in (0, -1, True, 1.5, 10_000):
        with pytest.raises(EngineError, match="--workers"):
            Engine(bad)  # type: ignore[arg-type]
    assert os.cpu_count()


class _Server:
    """A real loopback TCP server that accepts connections and then says nothing, or sends
    ``garbage`` bytes to each (what a port used by another program might do)."""

    def __init__(self, garbage: bytes | None = None) -> None:
        import threading

        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(16)
        self.address = f"tcp://127.0.0.1:{self.sock.getsockname()[1]}"
        self.garbage = garbage
        self.accepted: list[socket.socket] = []
        self.thread = threading.Thread(target=self._serve, daemon=True)
        self.thread.start()

    def _serve(self) -> None:
        while True:
            try:
                conn, _ = self.sock.accept()
            except OSError:
                return
            self.accepted.append(conn)
            if self.garbage is not None:
                with __import__("contextlib").suppress(OSError):
                    conn.sendall(self.garbage)

    def close(self) -> None:
        self.sock.close()
        for c in self.accepted:
            c.close()


@pytest.mark.parametrize("garbage, message", [
    (None, "the server accepted the connection but sent no Dask handshake within 2 s"),
    (bytes(range(256)) * 16, "the server answered, but not with a Dask handshake"),
    ((1 << 40).to_bytes(8, "little"), "the server answered, but not with a Dask handshake "
                                      "(a first message of 1099511627776 bytes)"),
    ((40).to_bytes(8, "little") + b"\x00" * 40, "the server answered, but not with a Dask "
                                                "handshake"),
    (b"\x01\x00", "the server accepted the connection but sent no Dask handshake"),  # cut
])
def test_a_server_that_is_not_a_scheduler_fails_within_the_timeout(
        tmp_path: Path, garbage: bytes | None, message: str) -> None:
    srv = _Server(garbage)
    try:
        t0 = time.monotonic()
        with pytest.raises(EngineError) as ei:
            Engine(scheduler=srv.address, connect_timeout_s=2.0).start()
        assert time.monotonic() - t0 < 4.0
        assert str(ei.value).startswith(f"--scheduler {srv.address}: {message}"), ei.value
        assert "\n" not in str(ei.value)
        # and through the command: one line, exit 2, no traceback, nothing left behind
        r = utm("compare", "--world", "city:7:300", "--planners", "astar3d", "--pairs", "1",
                "--out", str(tmp_path / "o"), "--scheduler", srv.address,
                "--connect-timeout", "2", "--no-progress", timeout=60)
        assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr
        assert r.stderr.startswith(f"utm compare: error: --scheduler {srv.address}: {message}")
        assert not (tmp_path / "o").exists()
    finally:
        srv.close()


def test_the_engine_path_validates_as_compare_does(city) -> None:
    """The one validation: no engine is started for a comparison compare() refuses."""
    from utm_toolkit.errors import InputError

    scs = scenarios(city, 1)
    for kw, needle in (({"seed": -1}, "seed -1 must be an integer from 0"),
                       ({"runs": 0}, "runs 0 must be an integer from 1"),
                       ({"runs": 2_000_000}, "runs 2000000 must be an integer from 1 to "
                                             "1000000"),
                       ({"seed": 2**32 - 1, "runs": 2}, "seed 4294967295 must be an integer "
                                                        "from 0 to 4294967294")):
        for fn in (compare, run_comparison_on_engine):
            with pytest.raises(InputError, match=needle):
                fn(scs, ["astar3d"], **kw)
