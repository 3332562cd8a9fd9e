"""Signals for the ``utm`` command: SIGINT and SIGTERM end any command cleanly.

SIGINT raises KeyboardInterrupt (Python's own behaviour) and SIGTERM / SIGHUP raise
:class:`~utm_toolkit.errors.Terminated`, each once, in the main thread: ``finally`` blocks
close run logs and remove temporary files, so what was finished stays on disk, and
:func:`stop_children` ends child processes (OMPL's forked solver) before the command exits
with 128 + the signal number (130, 143).
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading
from collections.abc import Iterator
from types import FrameType

from ..errors import Terminated

#: The signals handled, and what they raise.
SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


def exit_status(exc: BaseException) -> int:
    """128 + the signal number of an interruption (130 for KeyboardInterrupt)."""
    if isinstance(exc, Terminated):
        return 128 + exc.signum
    return 128 + int(signal.SIGINT)


def signal_name(exc: BaseException) -> str:
    signum = exc.signum if isinstance(exc, Terminated) else int(signal.SIGINT)
    try:
        return signal.Signals(signum).name
    except ValueError:
        return f"signal {signum}"


#: While an interruption is pending and not being handled, it is raised again this often
#: (s): some libraries catch BaseException around imports (trimesh) and would swallow it.
REDELIVER_S = 0.5

_pending: list[BaseException] = []


def acknowledge() -> None:
    """The command is handling the interruption: stop raising it again."""
    with contextlib.suppress(ValueError, OSError, AttributeError):
        signal.setitimer(signal.ITIMER_REAL, 0)
    _pending.clear()


def _being_handled(exc: BaseException) -> bool:
    """Whether an ``except``/``finally`` block of the interrupted code is handling ``exc``
    (or an exception it caused) right now."""
    cur: BaseException | None = sys.exc_info()[1]
    for _ in range(50):
        if cur is None:
            return False
        if cur is exc:
            return True
        cur = cur.__cause__ or cur.__context__
    return False


@contextlib.contextmanager
def handled() -> Iterator[None]:
    """Within the block (main thread only), the first SIGINT/SIGTERM/SIGHUP raises; later
    ones are ignored while the command cleans up. An interruption that some library
    swallowed is raised again every :data:`REDELIVER_S` until it is being handled."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    _pending.clear()

    def on_signal(signum: int, frame: FrameType | None) -> None:
        if _pending:
            return  # cleaning up after the first one
        exc: BaseException = KeyboardInterrupt() if signum == signal.SIGINT else \
            Terminated(signum)
        _pending.append(exc)
        with contextlib.suppress(ValueError, OSError):
            signal.setitimer(signal.ITIMER_REAL, REDELIVER_S, REDELIVER_S)
        raise exc

    def on_alarm(signum: int, frame: FrameType | None) -> None:
        if _pending and not _being_handled(_pending[0]):
            raise _pending[0]

    old = {}
    for sig in (*SIGNALS, signal.SIGALRM):
        with contextlib.suppress(ValueError, OSError):
            old[sig] = signal.signal(sig, on_alarm if sig == signal.SIGALRM else on_signal)
    try:
        yield
    finally:
        acknowledge()
        for sig, handler in old.items():
            with contextlib.suppress(ValueError, OSError, TypeError):
                signal.signal(sig, handler)


def stop_children(timeout_s: float = 2.0) -> None:
    """Kill the child processes this process started through multiprocessing (OMPL's
    isolated solver) and wait for them, so none outlives an interrupted command."""
    mp = sys.modules.get("multiprocessing")
    if mp is None:
        return
    with contextlib.suppress(Exception):
        for child in mp.active_children():
            child.kill()
            child.join(timeout_s)
