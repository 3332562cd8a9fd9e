"""Forked solves: crash isolation and flight levels in parallel processes.

``os.fork`` itself, not ``multiprocessing.Process``: a daemonic process (a Dask worker of a
study) may fork, while multiprocessing refuses it children. A child ends with its parent
(``PR_SET_PDEATHSIG`` on Linux), never returns into the parent's code (``os._exit``, no
interpreter teardown) and reports a crash through its parent in one line: its pipe closes
without an answer.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable
from typing import Any


class Forked:
    """``target(*args, conn)`` run in a forked child process, ``conn`` the sending end of a
    pipe whose receiving end is :attr:`conn` here. ``os.fork`` itself, not
    ``multiprocessing.Process``: a daemonic process (a Dask worker of ``utm sweep`` or
    ``utm compare --workers``) may fork, while multiprocessing refuses it children. The
    child ends with the parent (``PR_SET_PDEATHSIG`` on Linux) and never returns from
    ``target`` into the parent's code (``os._exit``)."""

    def __init__(self, target: Callable[..., None], args: tuple[Any, ...]) -> None:
        import multiprocessing as mp
        import os

        self.conn, send = mp.Pipe(duplex=False)
        pid = os.fork()
        if pid == 0:  # the child
            try:
                self.conn.close()
                _die_with_parent()
                target(*args, send)
            finally:
                os._exit(0)
        send.close()
        self.pid = pid
        self.exitcode: int | None = None

    def poll_exit(self) -> bool:
        """Whether the child has ended (reaped; :attr:`exitcode` set, negative: a signal)."""
        import os

        if self.exitcode is not None:
            return True
        try:
            pid, status = os.waitpid(self.pid, os.WNOHANG)
        except ChildProcessError:  # reaped elsewhere
            self.exitcode = -1
            return True
        if pid == 0:
            return False
        self.exitcode = os.waitstatus_to_exitcode(status)
        return True

    def join(self, timeout: float) -> None:
        """Wait at most ``timeout`` (s) for the child to exit."""
        end = time.monotonic() + timeout
        while not self.poll_exit() and time.monotonic() < end:
            time.sleep(0.005)

    def kill(self) -> None:
        """Kill the child (SIGKILL) unless it has exited."""
        import os
        import signal

        if not self.poll_exit():
            with contextlib.suppress(ProcessLookupError):
                os.kill(self.pid, signal.SIGKILL)

    def close(self) -> None:
        """Kill the child if it still runs, reap it, close the pipe."""
        self.join(5.0)
        if not self.poll_exit():
            self.kill()
            self.join(5.0)
        self.conn.close()


def _die_with_parent() -> None:
    """In a forked child: be killed when the parent dies (Linux prctl; elsewhere nothing)."""
    import ctypes
    import signal
    import sys

    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError, AttributeError):  # no prctl: nothing
            ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGKILL))  # PR_SET_PDEATHSIG


def run_isolated(target: Callable[[], Any], timeout_s: float
                 ) -> tuple[Any | None, str]:
    """``target()``'s pickled result from a forked child given up to ``timeout_s`` s: the
    result and ``""``, or None and why the child ended without one (a signal or exit
    status). Interrupts kill the child and propagate."""
    child = Forked(_answer, (target,))
    result: Any | None = None
    try:
        if child.conn.poll(max(timeout_s, 0.0)):
            result = child.conn.recv()
    except (EOFError, OSError):
        result = None
    except BaseException:  # interrupted (SIGINT/SIGTERM): end the child now, not later
        child.kill()
        raise
    finally:
        child.close()
    if result is not None:
        return result, ""
    code = child.exitcode
    return None, (f"signal {-code}" if code is not None and code < 0 else f"exit status {code}")


def _answer(target: Callable[[], Any], conn: Any) -> None:
    import faulthandler
    import os

    faulthandler.disable()  # a crash is reported by the parent, in one line
    try:
        conn.send(target())
    except BaseException:  # pragma: no cover - reported as "no answer" by the parent
        pass
    finally:
        conn.close()
        os._exit(0)  # no interpreter teardown in the child (nanobind leak report, atexit)


def map_forked(solve: Callable[[int], Any], n: int, workers: int, timeout_s: float
               ) -> dict[int, Any]:
    """``solve(i)`` for ``i`` in ``range(n)`` in ``workers`` forked processes that take the
    next unsolved index in turn; the results by index. An index whose process died without
    an answer is missing; an exception ``solve`` raised is its result (raised by the
    caller in order). Interrupts kill the children and propagate."""
    import multiprocessing as mp
    from multiprocessing.connection import wait

    nxt = mp.get_context("fork").Value("i", 0)
    kids = [Forked(_take_turns, (solve, n, nxt)) for _ in range(workers)]
    out: dict[int, Any] = {}
    try:
        live: list[Any] = [k.conn for k in kids]
        while live and len(out) < n:
            ready: list[Any] = wait(live, timeout=max(timeout_s, 0.0))
            if not ready:
                break
            for c in ready:
                try:
                    i, item = c.recv()
                except (EOFError, OSError):
                    live.remove(c)  # its process ended
                    continue
                out[i] = item
    except BaseException:  # interrupted: end the children now
        for k in kids:
            k.kill()
        raise
    finally:
        for k in kids:
            k.close()
    return out


def _take_turns(solve: Callable[[int], Any], n: int, nxt: Any, conn: Any) -> None:
    import faulthandler
    import os

    faulthandler.disable()  # a crash is reported by the parent, in one line
    try:
        while True:
            with nxt.get_lock():
                i = int(nxt.value)
                nxt.value = i + 1
            if i >= n:
                break
            try:
                item: Any = solve(i)
            except Exception as exc:  # sent to the parent, raised there in order
                item = exc
            conn.send((i, item))
    except BaseException:  # pragma: no cover - interrupted: the parent reports it
        pass
    finally:
        conn.close()
        os._exit(0)  # no interpreter teardown in the child (nanobind leak report, atexit)
