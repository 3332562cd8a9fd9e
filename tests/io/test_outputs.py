"""Durable outputs: checked before the work, written to a temporary name and renamed, a
failed write (full disk, read-only, not a file) is one line and leaves nothing behind."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from utm_toolkit.errors import OutputError
from utm_toolkit.io import (
    atomic_open,
    atomic_path,
    atomic_write,
    check_output_dir,
    check_output_file,
    remove_temp_files,
)


def listing(d: Path) -> list[str]:
    return sorted(os.listdir(d))


def test_atomic_write_replaces_only_when_complete(tmp_path: Path) -> None:
    p = tmp_path / "a.json"
    atomic_write(p, "old", "--out")
    assert p.read_text() == "old"
    with pytest.raises(RuntimeError), atomic_open(p, "--out") as fh:
        fh.write("new, half")
        raise RuntimeError("the writer failed midway")
    assert p.read_text() == "old" and listing(tmp_path) == ["a.json"]
    with atomic_path(p, "--out") as tmp:
        assert tmp.parent == tmp_path and tmp.suffix == ".json" and tmp.name.startswith(".")
        tmp.write_text("new")
        assert p.read_text() == "old"  # not yet renamed
    assert p.read_text() == "new" and listing(tmp_path) == ["a.json"]
    with atomic_open(tmp_path / "b.bin", "--out", "wb") as fh:
        fh.write(b"\x00\x01")
    assert (tmp_path / "b.bin").read_bytes() == b"\x00\x01"


def test_full_disk_is_one_line_and_leaves_no_file(tmp_path: Path) -> None:
    """RLIMIT_FSIZE makes writes past 1000 bytes fail with EFBIG, as a full disk would."""
    code = (
        "import resource, signal, sys\n"
        "from utm_toolkit.io import atomic_write\n"
        "from utm_toolkit.errors import OutputError\n"
        "signal.signal(signal.SIGXFSZ, signal.SIG_IGN)\n"
        "resource.setrlimit(resource.RLIMIT_FSIZE, (1000, 1000))\n"
        "try:\n"
        f"    atomic_write({str(tmp_path / 'big.csv')!r}, 'x' * 5000, '--out')\n"
        "except OutputError as exc:\n"
        "    print(exc)\n"
        "    sys.exit(2)\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2, r.stderr
    assert r.stdout.strip() == f"--out {tmp_path / 'big.csv'}: cannot write (File too large)"
    assert listing(tmp_path) == []


@pytest.mark.parametrize(("target", "match"), [
    ("/dev/full", "is a character device; expected a regular file"),
    ("", "the file name is empty"),
    ("   ", "the file name is empty"),
    ("DIR", "is a folder; expected a file name"),
    ("DIR/", "names a folder"),
    ("DIR/missing/x.png", "folder .* does not exist"),
    ("/proc/utm-x/y.png", "does not exist"),
])
def test_bad_output_files_are_refused_before_the_work(tmp_path: Path, target: str,
                                                      match: str) -> None:
    target = target.replace("DIR", str(tmp_path))
    with pytest.raises(OutputError, match=match) as e:
        check_output_file(target, "--png")
    assert "\n" not in str(e.value)
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    with pytest.raises(OutputError, match="is a FIFO"):
        atomic_write(fifo, "x", "--html")


def test_output_dirs(tmp_path: Path) -> None:
    d = check_output_dir(tmp_path / "a" / "b", "--out")
    assert d.is_dir() and listing(d) == []  # the probe file is gone
    f = tmp_path / "file"
    f.write_text("x")
    with pytest.raises(OutputError, match="exists and is not a folder"):
        check_output_dir(f, "--out")
    with pytest.raises(OutputError, match="cannot create the folder"):
        check_output_dir("/sys/utm-out", "--out")  # a read-only file system, even for root
    with pytest.raises(OutputError, match="the folder name is empty"):
        check_output_dir("", "--out")


def test_signal_mid_write_leaves_the_old_file(tmp_path: Path) -> None:
    p = tmp_path / "r.csv"
    p.write_text("old")
    code = (
        "import os, signal, time\n"
        "from utm_toolkit.io import atomic_open\n"
        f"with atomic_open({str(p)!r}, '--out') as fh:\n"
        "    fh.write('half')\n"
        "    fh.flush()\n"
        "    print('writing', flush=True)\n"
        "    time.sleep(30)\n"
    )
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    assert proc.stdout is not None and proc.stdout.readline().strip() == "writing"
    proc.send_signal(signal.SIGINT)  # KeyboardInterrupt inside the block
    proc.wait(30)
    assert p.read_text() == "old" and listing(tmp_path) == ["r.csv"]
    # SIGKILL cannot be caught: the temporary file stays, and is recognised as one
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    assert proc.stdout is not None and proc.stdout.readline().strip() == "writing"
    proc.kill()
    proc.wait(30)
    assert p.read_text() == "old" and len(listing(tmp_path)) == 2
    assert remove_temp_files(tmp_path) == 1 and listing(tmp_path) == ["r.csv"]
