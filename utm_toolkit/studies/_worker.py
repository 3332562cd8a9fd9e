"""What the engine installs on the workers of its local cluster (imports Dask: load it only
where the engine runs)."""

from __future__ import annotations

import os
from typing import Any

from distributed.diagnostics.plugin import WorkerPlugin


class WorkerStderr(WorkerPlugin):
    """The worker process's stderr (fd 2, so C-level writes too: OMPL's "nanobind: leaked"
    report at exit) into ``log_dir/worker-PID.log``, out of the study command's output."""

    name = "utm-worker-stderr"

    def __init__(self, log_dir: str) -> None:
        self.log_dir = log_dir

    def setup(self, worker: Any) -> None:
        path = os.path.join(self.log_dir, f"worker-{os.getpid()}.log")
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
        os.dup2(fd, 2)
        os.close(fd)
