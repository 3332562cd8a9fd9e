"""Numba settings the toolkit's compiled kernels share.

The parallel kernels (rasters, distance transforms, the traffic fleet's flight) run on
Numba's ``workqueue`` threading layer unless ``NUMBA_THREADING_LAYER`` says otherwise. Numba
would otherwise pick GNU OpenMP where it is installed, and GNU OpenMP is not fork-safe: a
process that forks after a parallel kernel ran (``multiprocessing`` with fork, a planner
that forks a child, a test runner) has every child that launches one killed with "fork()
called from a process already using GNU OpenMP" and SIGTERM. ``workqueue`` is always
present and fork-safe; it is not safe for parallel kernels launched from two threads at
once, which the toolkit never does (each Dask worker runs one task thread).
"""

from __future__ import annotations

import os


def fork_safe_threading() -> None:
    """Select the fork-safe ``workqueue`` layer unless the user chose one (call before the
    first parallel kernel runs; later calls are no-ops)."""
    import numba

    if os.environ.get("NUMBA_THREADING_LAYER"):
        return
    config = numba.config
    if getattr(config, "THREADING_LAYER", "default") == "default":
        config.THREADING_LAYER = "workqueue"  # type: ignore[attr-defined]
