"""The study engine: a Dask cluster on the loopback interface, or an existing one.

By default :class:`Engine` starts a ``distributed.LocalCluster`` of worker processes (one
thread each, as many as cores unless ``workers`` says otherwise) whose every socket
(scheduler, nannies, workers, the scheduler's HTTP/dashboard server) listens on 127.0.0.1 and
whose processes end with the engine: closed with it, or, when the study's process is killed,
by the workers themselves (each watches a pipe from its parent and exits the moment the
parent is gone). ``scheduler="tcp://HOST:PORT"`` uses a cluster started elsewhere::

    dask scheduler --host 127.0.0.1 --port 8786 --dashboard-address 127.0.0.1:8787
    DASK_DISTRIBUTED__WORKER__DAEMON=False \\
        dask worker tcp://127.0.0.1:8786 --host 127.0.0.1 --nworkers 2 --nthreads 1 \\
        --no-dashboard

(its workers need this toolkit installed, and ``DASK_DISTRIBUTED__WORKER__DAEMON=False`` so
that OMPL planners run in forked children can fork, as the local cluster's workers can).
An unreachable scheduler fails within ``connect_timeout_s`` with one line.

Settings of the local cluster, and why:

- ``distributed.worker.daemon = False``: multiprocessing refuses children to daemonic
  processes, and AORRTC plans in a forked child;
- ``distributed.scheduler.allowed-failures``: a task whose worker dies is retried on another
  worker that many times, then reported failed (the study records it and goes on);
  ``worker-saturation = 1``: a worker holds only the task it runs, so a task is never
  counted against the death of a worker it was merely queued on;
- worker stderr (Dask's warnings, OMPL's "nanobind: leaked" report at exit) goes to
  ``log_dir/worker-PID.log``, the scheduler's and nannies' logs to ``log_dir/engine.log``:
  the command's own output stays clean.
"""

from __future__ import annotations

import contextlib
import logging
import os
import re
import tempfile
import time
from pathlib import Path
from typing import Any

from ..errors import UTMError

#: Worker deaths a task survives (retried on another worker each time) before it fails.
ALLOWED_FAILURES = 2
DEFAULT_CONNECT_TIMEOUT_S = 5.0
MAX_WORKERS = 512


class EngineError(UTMError):
    """The engine could not start, reach its scheduler, or lost every worker."""


def check_address(address: str) -> str:
    """``tcp://HOST:PORT`` (or ``HOST:PORT``) -> ``tcp://HOST:PORT``.

    Raises
    ------
    EngineError
        Another protocol or a malformed address.
    """
    text = str(address).strip()
    m = re.fullmatch(r"(?:tcp://)?(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.-]+):(\d{1,5})", text)
    if not m or not 0 < int(m.group(2)) < 65536:
        raise EngineError(f"--scheduler {address!r}: expected tcp://HOST:PORT, e.g. "
                          "tcp://127.0.0.1:8786")
    return f"tcp://{m.group(1)}:{int(m.group(2))}"


#: Largest first message (bytes) a scheduler's handshake may be (it is about 60 bytes).
MAX_HANDSHAKE_BYTES = 1 << 16


def check_handshake(address: str, timeout_s: float) -> None:
    """Connect to ``tcp://HOST:PORT`` and read the Dask handshake its server sends first,
    all within ``timeout_s`` (a refused connection is tried again until then, as for a
    scheduler still starting).

    Raises
    ------
    EngineError
        One line: nothing listens there, the server sent nothing (or too little) in time,
        closed the connection, or sent something that is not a Dask handshake.
    """
    import socket
    import struct

    m = re.fullmatch(r"tcp://\[?([^\]]*)\]?:(\d+)", address)
    if m is None:
        raise EngineError(f"--scheduler {address!r}: expected tcp://HOST:PORT")
    host, port = m.group(1), int(m.group(2))
    deadline = time.monotonic() + timeout_s
    where = f"--scheduler {address}"

    def left() -> float:
        r = deadline - time.monotonic()
        if r <= 0:
            raise TimeoutError
        return r

    def recv(sock: socket.socket, n: int) -> bytes:
        got = bytearray()
        while len(got) < n:
            sock.settimeout(left())
            chunk = sock.recv(n - len(got))
            if not chunk:
                raise EngineError(f"{where}: the server closed the connection before its "
                                  "Dask handshake; is it a Dask scheduler?")
            got += chunk
        return bytes(got)

    delay = 0.01
    while True:
        try:
            sock = socket.create_connection((host, port), timeout=left())
            break
        except (TimeoutError, ConnectionRefusedError) as exc:
            if time.monotonic() + delay >= deadline:
                why = "connection refused" if isinstance(exc, ConnectionRefusedError) \
                    else "timed out"
                raise EngineError(f"{where}: no Dask scheduler answered within "
                                  f"{timeout_s:g} s ({why}); start one with `dask scheduler "
                                  "--host 127.0.0.1` or leave out --scheduler") from None
            time.sleep(delay)
            delay = min(0.5, delay * 2)
        except OSError as exc:
            raise EngineError(f"{where}: cannot connect ({exc.strerror or exc}); start a "
                              "scheduler with `dask scheduler --host 127.0.0.1` or leave out "
                              "--scheduler") from None
    try:
        with sock:
            (n,) = struct.unpack("Q", recv(sock, 8))
            if not 0 < n <= MAX_HANDSHAKE_BYTES:
                raise ValueError(f"a first message of {n} bytes")
            from distributed.protocol.core import loads
            from distributed.protocol.utils import unpack_frames

            frames, buffers = unpack_frames(recv(sock, n), partial=True)
            msg = loads(frames, deserialize=False) if not buffers else None
            if not isinstance(msg, dict) or "pickle-protocol" not in msg:
                raise ValueError("not a handshake")
    except TimeoutError:
        raise EngineError(f"{where}: the server accepted the connection but sent no Dask "
                          f"handshake within {timeout_s:g} s; is it a Dask scheduler?"
                          ) from None
    except EngineError:
        raise
    except Exception as exc:  # whatever the garbage made the decoder raise
        why = str(exc).splitlines()[0][:80] if str(exc) else type(exc).__name__
        raise EngineError(f"{where}: the server answered, but not with a Dask handshake "
                          f"({why}); is it a Dask scheduler?") from None


def check_workers(workers: Any) -> int | None:
    """``workers`` checked: None, or an integer from 1 to :data:`MAX_WORKERS`."""
    if workers is None:
        return None
    if isinstance(workers, bool) or not isinstance(workers, int) or \
            not 1 <= workers <= MAX_WORKERS:
        raise EngineError(f"--workers {workers!r}: expected an integer from 1 to {MAX_WORKERS}")
    return workers


def _probe() -> dict[str, Any]:
    """Run on each worker: what the study needs to know of it."""
    import multiprocessing

    version: str | None
    try:
        from utm_toolkit import __version__ as version
    except ImportError:  # pragma: no cover - a worker of another environment
        version = None
    return {"pid": os.getpid(), "version": version,
            "daemon": bool(multiprocessing.current_process().daemon)}


class Engine:
    """A Dask client on a local loopback cluster or an existing scheduler.

    Parameters
    ----------
    workers
        Local worker processes (default: the machine's cores); with ``scheduler`` ignored.
    scheduler
        ``tcp://HOST:PORT`` of an existing scheduler, instead of a local cluster.
    connect_timeout_s
        How long (s) to wait for the scheduler, and for it to have a worker.
    log_dir
        Where worker stderr and the engine log go (default: a temporary folder, removed
        when the engine closes).
    allowed_failures
        Worker deaths a task survives before it fails (local cluster only; an existing
        scheduler has its own setting).

    Use it as a context manager; :attr:`client` is the ``distributed.Client``.
    """

    def __init__(self, workers: int | None = None, scheduler: str | None = None, *,
                 connect_timeout_s: float = DEFAULT_CONNECT_TIMEOUT_S,
                 log_dir: str | os.PathLike[str] | None = None,
                 allowed_failures: int = ALLOWED_FAILURES) -> None:
        self.workers = check_workers(workers)
        self.scheduler = check_address(scheduler) if scheduler is not None else None
        self.connect_timeout_s = float(connect_timeout_s)
        self.allowed_failures = int(allowed_failures)
        self._log_dir_given = log_dir
        self.log_dir: Path | None = None
        self.client: Any = None
        self.cluster: Any = None
        self._stack: contextlib.ExitStack | None = None
        self.worker_info: dict[str, dict[str, Any]] = {}

    # ---------------------------------------------------------------- lifetime
    def __enter__(self) -> Engine:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def start(self) -> None:
        """Start (or connect to) the cluster.

        Raises
        ------
        EngineError
            The scheduler did not answer within the timeout, has no workers, or its workers
            cannot import this toolkit; the local cluster could not start.
        """
        import dask
        import distributed  # noqa: F401  (first: it installs the defaults set() overrides,
        # which set() would otherwise delete on exit along with its own keys)

        stack = contextlib.ExitStack()
        self._stack = stack
        try:
            if self._log_dir_given is None:
                self.log_dir = Path(stack.enter_context(
                    tempfile.TemporaryDirectory(prefix="utm-engine-")))
            else:
                self.log_dir = Path(self._log_dir_given)
                self.log_dir.mkdir(parents=True, exist_ok=True)
            stack.enter_context(dask.config.set({
                "distributed.worker.daemon": False,
                "distributed.scheduler.allowed-failures": self.allowed_failures,
                # one task per worker thread at a time: a task queued behind one that kills
                # its worker is not blamed (and retried) for that death
                "distributed.scheduler.worker-saturation": 1.0,
                # the study tracks its tasks itself; no "large graph" chatter
                "distributed.admin.large-graph-warning-threshold": "1GB",
            }))
            stack.enter_context(_logs_to(self.log_dir / "engine.log"))
            if self.scheduler is not None:
                self._connect()
            else:
                self._start_local()
            self.worker_info = self.client.run(_probe)
            bad = [a for a, i in self.worker_info.items() if i.get("version") is None]
            if bad:
                raise EngineError(f"worker {bad[0]} cannot import utm_toolkit; install this "
                                  "toolkit in the workers' environment")
        except BaseException:
            self.close()
            raise

    def _connect(self) -> None:
        from distributed import Client

        t = self.connect_timeout_s
        assert self.scheduler is not None
        deadline = time.monotonic() + t
        # distributed's own connect waits for the peer's handshake without a timeout (a
        # server that accepts and says nothing hangs it; one that sends garbage ends in a
        # traceback): the handshake is read here first, within the timeout.
        check_handshake(self.scheduler, t)
        try:
            self.client = Client(self.scheduler, set_as_default=False,
                                 timeout=max(0.5, deadline - time.monotonic()))
        except Exception as exc:
            why = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise EngineError(f"--scheduler {self.scheduler}: no Dask scheduler answered "
                              f"within {t:g} s ({why[:120]}); start one with `dask scheduler "
                              "--host 127.0.0.1` or leave out --scheduler") from None
        assert self._stack is not None
        self._stack.callback(self.client.close)
        try:
            self.client.wait_for_workers(1, timeout=t)
        except (OSError, TimeoutError):
            raise EngineError(f"--scheduler {self.scheduler}: the scheduler has no workers "
                              f"(none joined within {t:g} s); start some with `dask worker "
                              f"{self.scheduler}`") from None

    def _start_local(self) -> None:
        from distributed import Client, LocalCluster

        n = self.workers or os.cpu_count() or 1
        try:
            self.cluster = LocalCluster(
                n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                protocol="tcp://", scheduler_port=0, dashboard_address="127.0.0.1:0",
                worker_dashboard_address=None, silence_logs=logging.WARNING)
        except Exception as exc:
            raise EngineError(f"the local Dask cluster did not start ({type(exc).__name__}: "
                              f"{str(exc).splitlines()[0] if str(exc) else ''})") from None
        assert self._stack is not None
        self._stack.callback(self.cluster.close)
        self.client = Client(self.cluster, set_as_default=False)
        self._stack.callback(self.client.close)
        from ._worker import WorkerStderr

        self.client.register_plugin(WorkerStderr(str(self.log_dir)), name=WorkerStderr.name)

    def close(self) -> None:
        """Close the client and the local cluster (its processes end). Idempotent."""
        stack, self._stack = self._stack, None
        if stack is not None:
            stack.close()
        self.client = None
        self.cluster = None

    # ---------------------------------------------------------------- use
    @property
    def local(self) -> bool:
        """Whether the engine runs its own local cluster (no ``--scheduler``)."""
        return self.scheduler is None

    @property
    def n_workers(self) -> int:
        """Workers connected now."""
        if self.client is None:
            return 0
        return len(self.client.scheduler_info(n_workers=-1).get("workers", {}))

    def describe(self) -> dict[str, Any]:
        """What the manifest records of the engine."""
        addr = self.client.scheduler.address if self.client is not None else None
        return {"scheduler": addr, "local": self.local, "workers": self.n_workers,
                "allowed_failures": self.allowed_failures if self.local else None}

    def ship(self, obj: Any) -> Any:
        """Send ``obj`` (a World or a grid) to every worker once: a future that tasks take
        as an argument and find in their worker's memory; None stays None. The copy sent
        carries none of the object's derived data (each worker derives its own).

        The object travels as the result of a task that unpickles it (not as scattered
        data): a worker that joins later fetches it from a peer, and should every worker
        holding it die, Dask rebuilds it from the task instead of losing it (scattered data
        would be lost, and every task needing it cancelled).
        """
        if obj is None:
            return None
        import pickle
        import uuid

        from ..geometry.derived import detached

        data = pickle.dumps(detached(obj), protocol=pickle.HIGHEST_PROTOCOL)
        fut = self.client.submit(pickle.loads, data, pure=False,
                                 key=f"{type(obj).__name__}-{uuid.uuid4().hex}")
        fut.result()  # loaded once (a broken object fails here, not in every task)
        self.client.replicate([fut])
        return fut

    def worker_pids(self) -> dict[str, int]:
        """The workers' process ids, by address."""
        return {a: int(i["pid"]) for a, i in self.client.run(_probe).items()}


#: The loggers Dask configures with a handler of their own on stderr.
_DASK_LOGGERS = ("distributed", "tornado", "bokeh")


@contextlib.contextmanager
def _logs_to(path: Path) -> Any:
    """Dask's loggers of this process into ``path`` instead of stderr, while it lasts."""
    import distributed  # noqa: F401  (its import installs the handlers replaced here)

    fh = logging.FileHandler(path, encoding="utf-8")
    fh.setFormatter(logging.Formatter("%(asctime)s %(name)s %(levelname)s %(message)s"))
    swapped: list[tuple[logging.Logger, logging.Handler]] = []
    for name in sorted(logging.root.manager.loggerDict):
        if not name.startswith(_DASK_LOGGERS):
            continue
        log = logging.getLogger(name)
        for h in list(log.handlers):
            if type(h) is logging.StreamHandler:
                log.removeHandler(h)
                swapped.append((log, h))
                if fh not in log.handlers:
                    log.addHandler(fh)
    try:
        yield
    finally:
        for log, h in swapped:
            log.removeHandler(fh)
            log.addHandler(h)
        fh.close()
