"""A process that ran the toolkit's parallel kernels can fork, and its children can run them
again (GNU OpenMP, which Numba would pick where it is installed, kills such a child with
SIGTERM: "fork() called from a process already using GNU OpenMP")."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

CHILD = r"""
import contextlib, io, os
import numba
from utm_toolkit.cli import main

ARGS = ["plan", "--world", "city:{seed}:300", "--start", "-120,-120,0", "--goal", "120,120,0",
        "--margin", "2", "--json"]
with contextlib.redirect_stdout(io.StringIO()):
    first = main([a.format(seed=1) for a in ARGS])  # rasters and distance transforms
print(numba.threading_layer(), first, flush=True)
pid = os.fork()
if pid == 0:
    with contextlib.redirect_stdout(io.StringIO()):
        code = main([a.format(seed=2) for a in ARGS])  # a new world: the kernels run again
    os._exit(code)
_, status = os.waitpid(pid, 0)
print(os.waitstatus_to_exitcode(status), flush=True)
"""


@pytest.mark.skipif(not hasattr(os, "fork"), reason="needs fork")
def test_a_forked_child_runs_the_parallel_kernels() -> None:
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_THREADING_LAYER"}
    r = subprocess.run([sys.executable, "-c", CHILD], capture_output=True, text=True,
                       timeout=300, env=env)
    assert r.returncode == 0, r.stderr[-2000:]
    layer, parent_status, child_status = r.stdout.split()
    assert layer == "workqueue" and parent_status == "0"
    assert child_status == "0", r.stderr[-2000:]
    assert "GNU OpenMP" not in r.stderr
