"""A journalled folder: the output folder of a long command that must survive being killed.

A command that runs for hours writes into one folder, as it runs::

    DIR/
      <manifest>.json   {"format", "complete": false|true, "created", "updated", "spec",
                         ...}: written (atomically) before any work, rewritten last with
                         "complete": true once every final file is in place
      <journals>.jsonl  one JSON object per finished unit of work, appended and flushed as
                        each one ends (a SIGKILL loses at most the line being written;
                        synced to disk every SYNC_EVERY_S s for power loss)
      ...               the command's other files, each written atomically

:class:`JournalledFolder` is that folder. It is checked before any work: the folder must be
missing or empty (a new run), hold an unfinished run of the same ``spec`` (``resume``), or
only files of ours (``overwrite`` removes them, and only them: a file that is not ours is
never deleted). Everything read back goes through the input layer: the manifest and every
journal line are regular files within a size cap, bounded JSON, and of the right shape
(:mod:`.schema`) before any field is used; a folder that does not validate is refused in
one line naming the file and what is wrong, and nothing in it is changed.

``compare.folder.RunFolder`` (``utm compare --out``) and ``studies.store.ResultStore``
(``utm sweep --out``) are the two kinds of journalled folder.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import json
import os
import shutil
import stat
import time
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any, Literal

from ..errors import InputError, OutputError
from .inputs import ErrorType, decode_text, open_file, parse_json, shown
from .limits import check_memory
from .outputs import TMP_MARK, atomic_write, check_output_dir, remove_temp_files
from .schema import Anything, Bool, List, Obj, Shape, Str, check_shape

#: Journals are synced to disk at least this often (s); each line is flushed at once,
#: which is what survives SIGKILL (fsync is for power loss).
SYNC_EVERY_S = 2.0
#: Most entries a folder of ours may hold (checked before anything is read).
MAX_ENTRIES = 1_000_000
#: Longest line of a journal (bytes): a run's route of 300 000 waypoints fits.
MAX_LINE_BYTES = 64 << 20

Mode = Literal["new", "resume", "overwrite"]

#: What every manifest has.
MANIFEST_SHAPE = Obj({"format": Str(), "complete": Bool(), "created": Str()},
                     optional={"updated": Str(), "finished": Str(), "files": List(Str()),
                               "spec": Anything()})


def now() -> str:
    """The local time, ISO 8601 with its offset, to the second."""
    return _dt.datetime.now().astimezone().isoformat(timespec="seconds")


@dataclass(frozen=True)
class FolderKind:
    """What one kind of journalled folder is called, holds and writes."""

    #: The thing a folder holds, in messages ("comparison", "study").
    what: str
    #: The manifest's file name and ``format``.
    manifest: str
    format: str
    #: Every name the command writes at the top of the folder: ``"file"`` or ``"dir"``
    #: (all that ``overwrite`` removes).
    owned: Mapping[str, Literal["file", "dir"]]
    #: The manifest's own keys (beyond :data:`MANIFEST_SHAPE`'s).
    manifest_shape: Obj = field(default_factory=lambda: Obj({}))
    #: The exception for a folder that cannot be used.
    error: ErrorType = OutputError
    #: The option naming the folder, in messages.
    flag: str = "--out"


def spec_difference(old: Any, new: Mapping[str, Any]) -> str | None:
    """The first key (sorted) whose value differs between two specs, or None."""
    old = old if isinstance(old, dict) else {}
    return next((k for k in sorted(set(old) | set(new)) if old.get(k) != new.get(k)), None)


def read_journal(path: Path, what: str, shape: Shape, key: Callable[[dict[str, Any], int], Any],
                 *, line_what: str, max_bytes: int | None = None,
                 error: ErrorType = OutputError) -> dict[Any, dict[str, Any]]:
    """The objects a journal holds, by ``key(obj, line_number)`` (the first of two lines with
    one key is kept); ``{}`` without the file.

    A last line cut short by a kill (no newline at its end) is not a finished unit and is
    ignored; any other line that is not UTF-8, bounded JSON of ``shape`` is an error naming
    the file and the line, ``"<path> line N: not <line_what> (<why>)"``.

    Raises
    ------
    OutputError (or ``error``)
        The journal is not a regular file, is over ``max_bytes``, or has a bad line.
    """
    if not os.path.lexists(path):
        return {}
    out: dict[Any, dict[str, Any]] = {}
    with open_file(path, what, max_bytes, error) as fh:
        check_memory(4 * os.fstat(fh.fileno()).st_size, f"reading {what} {path}",
                     hint="the folder's journal is larger than this machine can read back")
        n = 0
        for raw in fh:
            n += 1
            if not raw.strip():
                continue
            whole = raw.endswith(b"\n")
            try:
                if len(raw) > MAX_LINE_BYTES:
                    raise InputError(f"a line of more than {MAX_LINE_BYTES >> 20} MB")
                obj = parse_json(decode_text(raw, ""), "")
                check_shape(obj, shape, "")
                k = key(obj, n)
            except InputError as exc:
                if not whole:
                    break  # the unit being written when the process died
                why = str(exc).removeprefix(": ")
                raise error(f"{path} line {n}: not {line_what} ({why})") from None
            out.setdefault(k, obj)
    return out


class Journal:
    """One journal file, appended to and flushed line by line (opened on the first line)."""

    def __init__(self, path: Path, what: str, error: ErrorType = OutputError) -> None:
        self.path = path
        self.what = what
        self.error = error
        self._fh: IO[str] | None = None
        self._synced = time.monotonic()

    def _open(self) -> IO[str]:
        # Without blocking: a FIFO put in the journal's place must not hang the command.
        flags = os.O_WRONLY | os.O_APPEND | os.O_CREAT | os.O_NONBLOCK | os.O_CLOEXEC
        try:
            if os.path.exists(self.path) and not os.path.isfile(self.path):
                raise self.error(f"{self.path}: is not a regular file; cannot write the "
                                 f"{self.what} there")
            fd = os.open(self.path, flags, 0o644)
        except OSError as exc:
            raise self.error(f"{self.path}: cannot write the {self.what} "
                             f"({exc.strerror})") from None
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            os.close(fd)
            raise self.error(f"{self.path}: is not a regular file; cannot write the "
                             f"{self.what} there")
        os.set_blocking(fd, True)
        return os.fdopen(fd, "a", encoding="utf-8")

    def append(self, obj: Mapping[str, Any], default: Callable[[Any], Any] | None = None
               ) -> None:
        """Write one line and flush it (it survives SIGKILL); sync now and then."""
        try:
            if self._fh is None:
                self._fh = self._open()
            self._fh.write(json.dumps(obj, allow_nan=False, default=default) + "\n")
            self._fh.flush()
            if time.monotonic() - self._synced > SYNC_EVERY_S:
                self.sync()
        except (OSError, ValueError) as exc:  # ValueError: NaN or infinity in ``obj``
            why = getattr(exc, "strerror", None) or str(exc).splitlines()[0]
            raise self.error(f"{self.path}: cannot write the {self.what} ({why})") from None

    def sync(self) -> None:
        """Flush the journal to disk (fsync; a failure is ignored)."""
        if self._fh is not None:
            with contextlib.suppress(OSError):
                os.fsync(self._fh.fileno())
        self._synced = time.monotonic()

    def close(self) -> None:
        """Sync and close (idempotent)."""
        if self._fh is not None:
            with contextlib.suppress(OSError):
                self._fh.flush()
                os.fsync(self._fh.fileno())
            with contextlib.suppress(OSError):
                self._fh.close()
            self._fh = None


def rewrite_journal(path: Path, objs: Iterable[Mapping[str, Any]], what: str) -> None:
    """Replace a journal by ``objs`` (atomically): drops a line cut short by a kill, so the
    lines appended next start on a line of their own."""
    atomic_write(path, "".join(json.dumps(o, allow_nan=False) + "\n" for o in objs), what)


class JournalledFolder:
    """A folder of one :class:`FolderKind`, checked (not yet changed) when made.

    Parameters
    ----------
    path
        The folder; created when missing (and removed again by :meth:`discard_unstarted`
        if the command never starts).

    Attributes
    ----------
    entries
        The names in the folder (hidden names and our temporary files aside).
    foreign
        Those that are not the kind's own.

    Raises
    ------
    kind.error
        ``path`` is not a folder, cannot be created or is not writable.
    """

    def __init__(self, path: str | os.PathLike[str], kind: FolderKind) -> None:
        self.kind = kind
        text = os.fspath(path)
        self.where = f"{kind.flag} {text if len(text) <= 200 else shown(text, 200)}"
        p = Path(path)
        missing = [a for a in (p, *p.parents) if str(a) not in ("", ".")
                   and not os.path.lexists(a)]
        try:
            self.path = check_output_dir(path, kind.flag)
        except OutputError as exc:
            raise kind.error(str(exc)) from None
        self._made_dirs = missing  # removed, deepest first, if the command never starts
        self.started = False
        self._journals: dict[Path, Journal] = {}
        remove_temp_files(self.path)
        with os.scandir(self.path) as it:
            names = []
            for e in it:
                if not e.name.startswith(".") and TMP_MARK not in e.name:
                    names.append(e.name)
                if len(names) > MAX_ENTRIES:
                    raise self.fail(f"holds more than {MAX_ENTRIES} entries")
        self.entries = sorted(names)
        self.foreign = [e for e in self.entries if e not in kind.owned]

    # ---------------------------------------------------------------- checks
    def fail(self, msg: str) -> Exception:
        """The kind's error, ``"--out DIR: <msg>"``."""
        return self.kind.error(f"{self.where}: {msg}")

    @property
    def manifest_path(self) -> Path:
        """The folder's manifest file."""
        return self.path / self.kind.manifest

    def read_manifest(self) -> dict[str, Any] | None:
        """The manifest, validated (a regular file within 64 MB, bounded JSON, the shape of
        the kind's manifest); None without one.

        Raises
        ------
        kind.error
            A manifest that is not a readable manifest of this kind, in one line.
        """
        p = self.manifest_path
        if not os.path.lexists(p):
            return None
        what = f"{self.kind.what} manifest"
        from .inputs import read_text

        doc = parse_json(read_text(p, what, error=self.kind.error), f"{what} {p}",
                         error=self.kind.error)
        if not isinstance(doc, dict) or doc.get("format") != self.kind.format:
            raise self.kind.error(f"{p}: not a {what} (expected format {self.kind.format})")
        check_shape(doc, MANIFEST_SHAPE.extend(self.kind.manifest_shape.required,
                                               self.kind.manifest_shape.optional),
                    f"{what} {p}", self.kind.error)
        return doc

    def check_tree(self) -> None:
        """Every entry of ours has its kind (a file where a file is written, a folder where
        a folder is) and every entry below our folders is a regular file or a folder, not a
        link, a FIFO or a device (which a later read or write would follow or block on).

        Raises
        ------
        kind.error
            Naming the first entry that is not.
        """
        count = 0
        for name in self.entries:
            want = self.kind.owned.get(name)
            if want is None:
                continue
            p = self.path / name
            st = os.lstat(p)
            if want == "file" and not stat.S_ISREG(st.st_mode):
                raise self.fail(f"{name}: {_kind_of(st)} where the {self.kind.what} writes "
                                "a file; choose another folder (or --overwrite)")
            if want == "dir":
                if not stat.S_ISDIR(st.st_mode):
                    raise self.fail(f"{name}: {_kind_of(st)} where the {self.kind.what} "
                                    "writes a folder; choose another folder (or --overwrite)")
                for root, dirs, files in os.walk(p):
                    for n in dirs + files:
                        count += 1
                        if count > MAX_ENTRIES:
                            raise self.fail(f"{name}/ holds more than {MAX_ENTRIES} entries")
                        q = Path(root) / n
                        s = os.lstat(q)
                        if not (stat.S_ISREG(s.st_mode) or stat.S_ISDIR(s.st_mode)):
                            raise self.fail(f"{q.relative_to(self.path)}: {_kind_of(s)} in "
                                            f"a {self.kind.what}'s folder; choose another "
                                            "folder (or --overwrite)")
                    remove_temp_files(root)

    def remove_owned(self) -> None:
        """Remove the kind's own files and folders (``overwrite``); a folder holding anything
        else must have been refused before."""
        for name in self.entries:
            if name not in self.kind.owned:
                continue
            target = self.path / name
            if target.is_dir() and not target.is_symlink():
                shutil.rmtree(target)
            else:
                target.unlink()
        self.entries = [e for e in self.entries if e not in self.kind.owned]

    # ---------------------------------------------------------------- writing
    def write_manifest(self, doc: Mapping[str, Any]) -> None:
        """Write the manifest atomically (``updated`` set to now)."""
        body = dict(doc, format=self.kind.format, updated=now())
        atomic_write(self.manifest_path,
                     json.dumps(body, indent=1, allow_nan=False, default=str) + "\n",
                     f"{self.kind.what} manifest")

    def start(self, doc: Mapping[str, Any]) -> None:
        """Write the (incomplete) manifest: the command has started."""
        self.write_manifest(dict(doc, complete=False))
        self.started = True

    def journal(self, path: Path, what: str) -> Journal:
        """The appender of the journal at ``path`` (one per file, opened on first use)."""
        j = self._journals.get(path)
        if j is None:
            j = self._journals[path] = Journal(path, what, self.kind.error)
        return j

    def close_journal(self, path: Path) -> None:
        """Close the journal at ``path`` if it is open."""
        j = self._journals.pop(path, None)
        if j is not None:
            j.close()

    def sync(self) -> None:
        """Flush every open journal to disk."""
        for j in self._journals.values():
            j.sync()

    def close(self) -> None:
        """Sync and close every journal (idempotent)."""
        for j in self._journals.values():
            j.close()
        self._journals.clear()

    def abandon(self) -> None:
        """Undo a start after which nothing was done (the engine did not come up, say), in
        a folder that held nothing of ours before (``new`` or ``overwrite``): our files go,
        then the folders :meth:`discard_unstarted` removes."""
        self.close()
        with os.scandir(self.path) as it:
            self.entries = sorted(e.name for e in it if e.name in self.kind.owned)
        self.remove_owned()
        self.started = False
        self.discard_unstarted()

    def discard_unstarted(self) -> None:
        """Remove the folders this command created if it never started (a world that did
        not load, an engine that did not come up): nothing half-made for the next try to
        refuse."""
        if self.started:
            return
        if self._made_dirs and self._made_dirs[0] == Path(self.path):
            # made by this command, so all in it is its own (an engine's log, say)
            shutil.rmtree(self.path, ignore_errors=True)
        for a in self._made_dirs:  # then the parents it made, deepest first, while empty
            with contextlib.suppress(OSError):
                a.rmdir()
        self._made_dirs = []


def _kind_of(st: os.stat_result) -> str:
    if stat.S_ISLNK(st.st_mode):
        return "a link"
    if stat.S_ISDIR(st.st_mode):
        return "a folder"
    if stat.S_ISREG(st.st_mode):
        return "a file"
    from .inputs import _kind_of_mode

    return _kind_of_mode(st.st_mode)
