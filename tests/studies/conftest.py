"""Shared pieces of the study tests: a small real LocalCluster on 127.0.0.1 (two workers),
the worlds and scenarios they plan on, and process helpers."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import psutil
import pytest

from utm_toolkit.studies.engine import Engine

UTM = [sys.executable, "-m", "utm_toolkit.cli"]


@pytest.fixture(scope="module")
def engine(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Engine]:
    with Engine(2, log_dir=tmp_path_factory.mktemp("engine-logs")) as e:
        yield e


@pytest.fixture(scope="module")
def city():
    from utm_toolkit.geometry.loaders import load_source

    return load_source("city:7:300")


def scenarios(source, n: int, margin: float = 2.0, seed: int = 0):
    from utm_toolkit.compare import random_pairs, scenarios_from_pairs

    pairs = random_pairs(source.world, n, seed, margin)
    return scenarios_from_pairs(pairs, world=source.world, grid=source.grid, margin_m=margin,
                                time_budget_s=5.0)


def descendants(pid: int) -> list[psutil.Process]:
    try:
        return psutil.Process(pid).children(recursive=True)
    except psutil.NoSuchProcess:
        return []


def wait_gone(procs: list[psutil.Process], timeout_s: float) -> list[psutil.Process]:
    """The processes still alive after ``timeout_s`` (zombies count as gone)."""
    _, alive = psutil.wait_procs(procs, timeout=timeout_s)
    return [p for p in alive if p.is_running() and p.status() != psutil.STATUS_ZOMBIE]


def utm(*args: str, timeout: float = 120.0, cwd: Path | None = None
        ) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*UTM, *args], capture_output=True, text=True, timeout=timeout,
                          cwd=cwd, env=dict(os.environ, COLUMNS="120"))


def wait_for(cond, timeout_s: float, what: str, step_s: float = 0.05):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout_s:
        v = cond()
        if v:
            return v
        time.sleep(step_s)
    raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")
