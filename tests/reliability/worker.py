"""A corpus worker: one warm Python process that runs many ``utm`` invocations, each in a
forked child with an address-space limit, a timeout and optional faults.

Protocol: one JSON case per line on stdin, one JSON result per line on stdout (see
:func:`run_case`); an empty line or EOF ends the worker. Starting an interpreter that imports
numpy, numba and CasADi costs seconds, a fork costs milliseconds, so the parent process
imports and warms the toolkit once and forks per case.

Run directly: ``python -m tests.reliability.worker`` (the corpus runner does it).
"""

from __future__ import annotations

import contextlib
import json
import os
import resource
import signal
import sys
import time
import traceback
from typing import Any

#: Exit status the child reports when ``main`` let an exception escape.
UNCAUGHT = 99
#: Address-space limit of every case above what the warm worker already maps (bytes).
DEFAULT_AS_HEADROOM = int(2.5e9)


def _vm_size() -> int:
    with open("/proc/self/statm") as fh:
        return int(fh.read().split()[0]) * os.sysconf("SC_PAGE_SIZE")


def warm_up() -> None:
    """Import what the commands import and compile the A* and Theta* kernels once, in this
    process, so that every forked case starts warm."""
    import numpy  # noqa: F401

    from utm_toolkit.cli import main

    devnull = os.open(os.devnull, os.O_WRONLY)
    saved = os.dup(1), os.dup(2)
    try:
        os.dup2(devnull, 1)
        os.dup2(devnull, 2)
        for argv in (["plan", "--world", "city:1", "--start", "-30,-95,0", "--goal",
                      "30,95,0", "--json"],
                     ["plan", "--start", "-95,-95,0", "--goal", "95,95,0", "--planner",
                      "astar2d"],
                     # the Theta* plugin's kernels: compiling them in a case (on a cold
                     # numba cache, ~25 s) would count against its timeout
                     ["plan", "--start", "-95,-95,0", "--goal", "95,95,0", "--planner",
                      "thetastar", "--time-budget", "1"],
                     ["world", "info", "city:2"]):
            with contextlib.suppress(BaseException):
                main(argv)
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot  # noqa: F401
    finally:
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        os.close(devnull)
        for fd in saved:
            os.close(fd)


def _child(case: dict[str, Any], out_path: str, err_path: str, as_limit: int) -> None:
    """In the forked child: limits, faults, redirections, then ``main(argv)``."""
    code = UNCAUGHT
    try:
        os.setpgid(0, 0)  # its own process group: the parent can kill every descendant
        signal.signal(signal.SIGINT, signal.default_int_handler)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        resource.setrlimit(resource.RLIMIT_AS, (as_limit, as_limit))
        if case.get("fsize") is not None:
            # A full disk, reproducibly: writes past the limit fail with EFBIG.
            signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
            resource.setrlimit(resource.RLIMIT_FSIZE, (case["fsize"], case["fsize"]))
        os.chdir(case["cwd"])
        fd_in = os.open(os.devnull, os.O_RDONLY)
        os.dup2(fd_in, 0)
        fd_out = os.open(out_path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        fd_err = os.open(err_path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        os.dup2(fd_out, 1)
        os.dup2(fd_err, 2)
        sys.stdout = os.fdopen(1, "w", buffering=1, closefd=False)
        sys.stderr = os.fdopen(2, "w", buffering=1, closefd=False)
        for k, v in case.get("env", {}).items():
            os.environ[k] = v
        from utm_toolkit.cli import main

        try:
            code = int(main(case["argv"]) or 0)
        except SystemExit as exc:  # argparse
            code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    except BaseException:
        with contextlib.suppress(BaseException):
            traceback.print_exc()
        code = UNCAUGHT
    finally:
        with contextlib.suppress(BaseException):
            sys.stdout.flush()
            sys.stderr.flush()
        os._exit(code)


def _lines(path: str) -> int:
    try:
        with open(path, "rb") as fh:
            return fh.read().count(b"\n")
    except OSError:
        return -1


def _group_alive(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def run_case(case: dict[str, Any], as_headroom: int = DEFAULT_AS_HEADROOM) -> dict[str, Any]:
    """Run one case; returns ``status`` (exit status, or ``-signal`` when killed), ``timed_out``,
    ``wall_s``, ``maxrss_kb``, ``signalled`` (what we sent), ``orphans`` (descendants still
    alive after the command ended), the tails of stdout and stderr."""
    scratch = case["scratch"]
    os.makedirs(scratch, exist_ok=True)
    out_path, err_path = os.path.join(scratch, "stdout"), os.path.join(scratch, "stderr")
    as_limit = _vm_size() + int(case.get("as_headroom", as_headroom))
    t0 = time.monotonic()
    sys.stdout.flush()
    pid = os.fork()
    if pid == 0:
        _child(case, out_path, err_path, as_limit)
    timeout = float(case.get("timeout_s", 30.0))
    sig = case.get("signal")  # {"signum": int, "delay_s": float, "when_lines": [file, n]}
    sent: int | None = None
    lines_at_signal: int | None = None  # lines of the watched file when the signal went
    status: int | None = None
    rss = 0
    timed_out = False
    while True:
        wpid, wstatus, usage = os.wait4(pid, os.WNOHANG)
        if wpid == pid:
            rss = usage.ru_maxrss
            status = os.waitstatus_to_exitcode(wstatus)
            break
        now = time.monotonic() - t0
        if sig is not None and sent is None:
            ready = now >= float(sig.get("delay_s", 0.0))
            when = sig.get("when_lines")
            if when is not None:
                ready = ready and _lines(os.path.join(case["cwd"], when[0])) >= int(when[1])
                ready = ready or now >= float(sig.get("max_delay_s", timeout / 2))
            if ready:
                if when is not None:
                    lines_at_signal = _lines(os.path.join(case["cwd"], when[0]))
                with contextlib.suppress(ProcessLookupError):
                    os.kill(pid, int(sig["signum"]))
                sent = int(sig["signum"])
        if now > timeout:
            timed_out = True
            with contextlib.suppress(ProcessLookupError):
                os.killpg(pid, signal.SIGKILL)
            _, wstatus, usage = os.wait4(pid, 0)
            rss = usage.ru_maxrss
            status = os.waitstatus_to_exitcode(wstatus)
            break
        time.sleep(0.005 if now < 1 else 0.02)
    wall = time.monotonic() - t0
    orphans = False
    deadline = time.monotonic() + 2.0
    while _group_alive(pid):
        if time.monotonic() > deadline:
            orphans = True
            with contextlib.suppress(ProcessLookupError):
                os.killpg(pid, signal.SIGKILL)
            break
        time.sleep(0.02)

    def tail(p: str, n: int = 6000) -> str:
        try:
            with open(p, "rb") as fh:
                fh.seek(0, 2)
                size = fh.tell()
                fh.seek(max(0, size - n))
                return fh.read().decode("utf-8", "replace")
        except OSError:
            return ""

    return {"id": case["id"], "status": status, "timed_out": timed_out, "wall_s": wall,
            "maxrss_kb": rss, "signalled": sent, "orphans": orphans,
            "lines_at_signal": lines_at_signal,
            "stdout": tail(out_path, 2000), "stderr": tail(err_path)}


def main() -> None:
    warm_up()
    print(json.dumps({"ready": True, "vm_size": _vm_size()}), flush=True)
    for line in sys.stdin:
        if not line.strip():
            break
        case = json.loads(line)
        try:
            res = run_case(case)
        except Exception as exc:  # the worker itself must survive any case
            res = {"id": case.get("id"), "status": None, "worker_error": repr(exc)}
        print(json.dumps(res), flush=True)


if __name__ == "__main__":
    main()
