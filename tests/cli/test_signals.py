"""SIGINT/SIGTERM end a command with one line and 130/143, even when a library swallows the
first interruption (trimesh catches BaseException around its optional imports)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

from utm_toolkit.cli import _signals
from utm_toolkit.errors import Terminated, interruption

SWALLOWING = """
import time
from utm_toolkit.cli import _signals
from utm_toolkit.errors import Terminated
swallowed = 0
try:
    with _signals.handled():
        try:  # what trimesh does around `import networkx`: the signal lands here
            time.sleep(3.0)
        except BaseException:
            swallowed += 1
        t_swallow = time.monotonic()
        for _ in range(200):  # ordinary code after it
            time.sleep(0.05)
        print("not interrupted", flush=True)
except Terminated as exc:
    print(f"Terminated {exc.signum} {swallowed} {time.monotonic() - t_swallow:.2f}", flush=True)
"""


def test_a_swallowed_interruption_is_raised_again() -> None:
    proc = subprocess.Popen([sys.executable, "-c", SWALLOWING], stdout=subprocess.PIPE,
                            text=True)
    time.sleep(1.5)  # inside the swallowing block
    proc.send_signal(signal.SIGTERM)
    out, _ = proc.communicate(timeout=30)
    word, signum, swallowed, after = out.split()
    assert (word, signum, swallowed) == ("Terminated", "15", "1"), out
    assert float(after) < 2 * _signals.REDELIVER_S  # raised again at the next tick


def test_an_interruption_being_handled_is_not_raised_again() -> None:
    code = (
        "import os, signal, time\n"
        "from utm_toolkit.cli import _signals\n"
        "from utm_toolkit.errors import Terminated\n"
        "try:\n"
        "    with _signals.handled():\n"
        "        try:\n"
        "            os.kill(os.getpid(), signal.SIGTERM)\n"
        "            time.sleep(5)\n"
        "        except Terminated:\n"
        "            time.sleep(1.5)  # cleaning up: three re-delivery periods pass\n"
        "            print('cleaned up', flush=True)\n"
        "except Terminated:\n"
        "    print('raised again during the clean-up')\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       timeout=60)
    assert r.stdout.strip() == "cleaned up", r.stdout + r.stderr


def test_interruption_finds_a_wrapped_signal() -> None:
    t = Terminated(15)
    try:
        try:
            raise t
        except Terminated:
            raise SystemError("returned a result with an exception set")  # noqa: B904
    except SystemError as exc:
        assert interruption(exc) is t
    assert interruption(ValueError("x")) is None
    assert _signals.exit_status(t) == 143 and _signals.exit_status(KeyboardInterrupt()) == 130
    assert _signals.signal_name(t) == "SIGTERM"


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_cli_interrupted_is_one_line_and_128_plus_n(sig: signal.Signals) -> None:
    proc = subprocess.Popen([sys.executable, "-m", "utm_toolkit.cli", "plan", "--world",
                             "city:1", "--planner", "rrtstar", "--start", "-96,-96,0",
                             "--goal", "96,96,0", "--time-budget", "30",
                             # the time budget only: the default work budget can end the run
                             # before the signal on a fast machine
                             "-o", "max_checks=0"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(4.0)
    os.kill(proc.pid, sig)
    t0 = time.monotonic()
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + sig, err
    assert err.strip().splitlines() == [f"utm plan: interrupted by {sig.name}"]
    # OMPL's solve returns at its budget at the latest; this one was cut short
    assert time.monotonic() - t0 < 30
