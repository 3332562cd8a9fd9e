"""Writing what users ask for, durably: every file goes to a temporary name in its own
folder and is renamed over the target only once complete, so a full disk, a signal or a
crash never leaves a truncated file beside complete-looking ones; output paths are checked
before any work, and write failures are one-line :class:`~utm_toolkit.errors.OutputError`\\ s.

See ``README.md`` beside this file.
"""

from __future__ import annotations

import contextlib
import math
import os
import secrets
import shutil
import stat
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any

import numpy as np

from ..errors import OutputError
from .inputs import _kind_of_mode, shown

#: Name pattern of temporary files (``.<stem>.tmp-<pid>-<hex><suffix>``), so a reader can
#: ignore them and a cleanup can find them.
TMP_MARK = ".tmp-"


def _why(exc: BaseException) -> str:
    return getattr(exc, "strerror", None) or str(exc).splitlines()[0][:80] or \
        type(exc).__name__


def _name(path: str) -> str:
    return path if len(path) <= 200 else shown(path, 200)


def check_output_file(path: str | os.PathLike[str], what: str,
                      create_parent: bool = False) -> Path:
    """Check that ``path`` can be written as a file: a non-empty name, not a folder, not
    an existing special file (a device like ``/dev/full``, a FIFO), in an existing (or with
    ``create_parent``, created) writable folder. Returns the path. Call it before the work
    whose result goes there.

    Raises
    ------
    OutputError
        ``"<what> <path>: ..."`` saying what is wrong.
    """
    p = os.fspath(path)
    if not p.strip():
        raise OutputError(f"{what}: the file name is empty")
    P = Path(p)
    if p.endswith(("/", os.sep)) or P.name in ("", ".", ".."):
        raise OutputError(f"{what} {_name(p)}: names a folder; expected a file name")
    try:
        st = os.stat(P)
    except FileNotFoundError:
        st = None
    except OSError as exc:
        raise OutputError(f"{what} {_name(p)}: cannot be written ({_why(exc)})") from None
    if st is not None:
        if stat.S_ISDIR(st.st_mode):
            raise OutputError(f"{what} {_name(p)}: is a folder; expected a file name")
        if not stat.S_ISREG(st.st_mode):
            raise OutputError(f"{what} {_name(p)}: is {_kind_of_mode(st.st_mode)}; expected "
                              "a regular file to write")
    parent = P.parent if str(P.parent) else Path(".")
    if create_parent and not parent.exists():
        check_output_dir(parent, f"{what} folder")
    if not parent.is_dir():
        raise OutputError(f"{what} {_name(p)}: folder {_name(str(parent))} does not exist")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputError(f"{what} {_name(p)}: folder {_name(str(parent))} is not writable")
    return P


def check_output_dir(path: str | os.PathLike[str], what: str, create: bool = True) -> Path:
    """Check (and with ``create`` make) a folder to write into: not a file, creatable,
    writable (a probe file is created and removed, which catches read-only file systems
    even for root). Returns the path.

    Raises
    ------
    OutputError
        ``"<what> <path>: ..."`` saying what is wrong.
    """
    p = os.fspath(path)
    if not p.strip():
        raise OutputError(f"{what}: the folder name is empty")
    P = Path(p)
    if P.exists() and not P.is_dir():
        raise OutputError(f"{what} {_name(p)}: exists and is not a folder")
    if create:
        try:
            P.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(f"{what} {_name(p)}: cannot create the folder ({_why(exc)})"
                              ) from None
    elif not P.is_dir():
        raise OutputError(f"{what} {_name(p)}: folder does not exist")
    probe = P / f".probe{TMP_MARK}{os.getpid()}-{secrets.token_hex(4)}"
    try:
        fd = os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise OutputError(f"{what} {_name(p)}: folder is not writable ({_why(exc)})") from None
    return P


def fsync_dir(folder: Path) -> None:
    """Sync a folder so a rename inside it is durable (best effort)."""
    # Makes the rename itself durable; some file systems do not support it (best effort).
    with contextlib.suppress(OSError):
        fd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def temp_path(target: Path) -> Path:
    """A fresh temporary name beside ``target`` keeping its suffix (libraries pick the
    format from it, e.g. matplotlib's ``.png``)."""
    stem = target.name[: -len(target.suffix)] if target.suffix else target.name
    return target.with_name(f".{stem}{TMP_MARK}{os.getpid()}-{secrets.token_hex(4)}"
                            f"{target.suffix}")


@contextmanager
def atomic_path(path: str | os.PathLike[str], what: str) -> Iterator[Path]:
    """A temporary path to write ``path``'s content to; on leaving the block it is synced
    and renamed over ``path``. On any error (or a signal) the temporary file is removed and
    ``path`` is left as it was; ``OSError``\\ s become one-line :class:`OutputError`\\ s.

    >>> with atomic_path("fig.png", "--png") as tmp:   # doctest: +SKIP
    ...     fig.savefig(tmp)
    """
    target = check_output_file(path, what)
    tmp = temp_path(target)
    try:
        yield tmp
        fd = os.open(tmp, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, target)
    except OutputError:
        raise
    except OSError as exc:
        raise OutputError(f"{what} {_name(os.fspath(target))}: cannot write ({_why(exc)})"
                          ) from None
    finally:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
    fsync_dir(target.parent if str(target.parent) else Path("."))


@contextmanager
def atomic_open(path: str | os.PathLike[str], what: str, mode: str = "w",
                encoding: str | None = "utf-8") -> Iterator[IO]:
    """``open()`` on a temporary file renamed over ``path`` when the block ends without an
    error (see :func:`atomic_path`). ``mode`` is ``"w"`` or ``"wb"``."""
    if mode not in ("w", "wb"):
        raise ValueError(f"atomic_open mode {mode!r}: expected 'w' or 'wb'")
    with atomic_path(path, what) as tmp, \
            open(tmp, mode, encoding=None if "b" in mode else encoding) as fh:
        yield fh


def atomic_write(path: str | os.PathLike[str], data: bytes | str, what: str) -> Path:
    """Write ``data`` (text as UTF-8) to ``path`` through a temporary file; returns the
    path."""
    raw = data.encode("utf-8") if isinstance(data, str) else data
    with atomic_path(path, what) as tmp, open(tmp, "wb") as fh:
        fh.write(raw)
    return Path(path)


def atomic_dir(path: str | os.PathLike[str], fill: Callable[[Path], Any], what: str) -> Path:
    """Fill a fresh temporary folder beside ``path`` with ``fill(tmp)``, then put it in
    place of ``path`` (a folder of figures: a reader sees the old one or the whole new one);
    on any error the temporary folder is removed and ``path`` left as it was."""
    target = Path(path)
    tmp = temp_path(target)
    try:
        tmp.mkdir()
        fill(tmp)
        if target.is_dir() and not target.is_symlink():
            shutil.rmtree(target)
        os.replace(tmp, target)
    except OSError as exc:
        raise OutputError(f"{what} {_name(os.fspath(target))}: cannot write ({_why(exc)})"
                          ) from None
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    fsync_dir(target.parent if str(target.parent) else Path("."))
    return target


def remove_temp_files(folder: str | os.PathLike[str]) -> int:
    """Delete temporary files this module left in ``folder`` (by a process killed with
    SIGKILL mid-write); returns how many."""
    n = 0
    with contextlib.suppress(OSError):
        for e in os.scandir(folder):
            if e.name.startswith(".") and TMP_MARK in e.name and e.is_file():
                with contextlib.suppress(OSError):
                    os.unlink(e.path)
                    n += 1
    return n


def jsonable(obj: Any) -> Any:
    """``obj`` with numpy scalars as Python numbers, tuples as lists, keys as strings and
    non-finite floats as None: what ``json.dumps(..., allow_nan=False)`` writes."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [jsonable(v) for v in obj]
    if isinstance(obj, float | np.floating):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, np.integer):
        return int(obj)
    return obj
