"""Reading what users give: files (regular files only, size caps), UTF-8 text, YAML and JSON
(bounded nesting, no alias bombs), numbers (finite, within documented limits), paths
confined to a folder. Every error is one line naming the file or value and what was expected.

See ``README.md`` beside this file for the API and the limits.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import reprlib
import stat
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any

from ..errors import InputError
from .limits import MAX_DEPTH, MAX_FIELD_CHARS, MAX_SHOWN_CHARS, MAX_YAML_NODES

KB, MB, GB = 1 << 10, 1 << 20, 1 << 30

#: Size caps (bytes) per kind of file; the kind is also the file's name in messages. A kind
#: not listed here gets :data:`DEFAULT_MAX_BYTES`; callers may pass their own ``max_bytes``.
MAX_BYTES: dict[str, int] = {
    "map file": 1 * MB,           # map_server YAML
    "levels file": 1 * MB,        # levels.yaml of a maps folder
    "grid sidecar": 1 * MB,       # grid.yaml beside grid.npy
    "vehicle file": 1 * MB,
    "regulation file": 8 * MB,
    "map image": 2 * GB,          # PGM; its pixels are also estimated against the memory budget
    "npy grid": 64 * GB,          # checked against the memory budget from its header instead
    "lattice cache file": 64 * GB,  # likewise (geometry/freespace/cache.py)
    "SDF world": 64 * MB,
    "mesh file": 512 * MB,
    "routes file": 256 * MB,
    "flight file": 512 * MB,
    "pairs file": 64 * MB,
    "goals file": 1 * MB,
    "demand file": 256 * MB,      # utm traffic --demand CSV
    "vertiport file": 16 * MB,    # utm traffic --vertiports CSV
    "study file": 1 * MB,         # utm sweep STUDY.yaml
    "constraints file": 64 * MB,  # ED-269, F3548, GeoJSON or utm-constraints/1 (JSON)
    # read back from our own folders (io/journal.py): a comparison of MAX_RUNS runs, a task
    "run log": 2 * GB,            # utm compare --out DIR/routes.jsonl
    "study journal": 256 * MB,    # a task's runs/task=N/_journal.jsonl
    "Parquet part": 256 * MB,     # a task's runs/task=N/part-0.parquet
    # geodata (geometry/loaders/_input.py): a file this large already needs many GB to load
    "OpenStreetMap file": 2 * GB,
    "GeoJSON file": 1 * GB,
    "GeoParquet file": 2 * GB,
}
DEFAULT_MAX_BYTES = 64 * MB

ErrorType = Callable[[str], Exception]

_repr = reprlib.Repr()
_repr.maxstring = MAX_SHOWN_CHARS
_repr.maxother = MAX_SHOWN_CHARS
_repr.maxlist = _repr.maxtuple = _repr.maxdict = _repr.maxset = 6
_repr.maxlevel = 3
_repr.maxlong = 40


def shown(value: Any, max_chars: int = MAX_SHOWN_CHARS) -> str:
    """A short ``repr`` of ``value`` for an error message: never more than ``max_chars``
    characters (plus an ellipsis), whatever the value's size."""
    if isinstance(value, str) and len(value) > max_chars:
        return repr(value[:max_chars]) + "..."
    if isinstance(value, int) and not isinstance(value, bool) and value.bit_length() > 128:
        return f"<an integer of about {int(value.bit_length() * 0.30103)} digits>"
    text = _repr.repr(value)
    return text if len(text) <= max_chars else text[:max_chars] + "..."


def human_bytes(n: float) -> str:
    """``1536`` -> ``"1.5 kB"`` (powers of 1024)."""
    for unit, size in (("GB", GB), ("MB", MB), ("kB", KB)):
        if n >= size:
            return f"{n / size:.1f} {unit}"
    return f"{int(n)} bytes"


def _kind_of_mode(mode: int) -> str:
    if stat.S_ISFIFO(mode):
        return "a FIFO (named pipe)"
    if stat.S_ISCHR(mode):
        return "a character device"
    if stat.S_ISBLK(mode):
        return "a block device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def _label(path: str, kind: str) -> str:
    return f"{kind} {shown(path) if len(path) > 200 else path}"


# ---------------------------------------------------------------------------- files
def check_file(path: str | os.PathLike[str], kind: str, max_bytes: int | None = None,
               error: ErrorType = InputError) -> int:
    """Check that ``path`` names a regular file of at most ``max_bytes`` (default the
    kind's cap, :data:`MAX_BYTES`) without opening it; returns its size in bytes.

    For a file a library opens itself (a mesh given to trimesh); prefer :func:`open_file`,
    which checks the file it actually opened.

    Raises
    ------
    InputError (or ``error``)
        ``"<kind> <path>: does not exist"``, ``"... is a directory; expected a file"``,
        ``"... is a FIFO (named pipe), not a regular file"``, ``"... is 3.0 GB, more than
        the 256.0 MB limit of a routes file"``.
    """
    p = os.fspath(path)
    if not p:
        raise error(f"{kind}: the file name is empty")
    try:
        st = os.stat(p)
    except FileNotFoundError:
        raise error(f"{_label(p, kind)}: does not exist") from None
    except (OSError, ValueError) as exc:
        raise error(f"{_label(p, kind)}: cannot be read ({_why(exc)})") from None
    return _check_stat(st, p, kind, max_bytes, error)


def _check_stat(st: os.stat_result, p: str, kind: str, max_bytes: int | None,
                error: ErrorType) -> int:
    if stat.S_ISDIR(st.st_mode):
        raise error(f"{_label(p, kind)}: is a directory; expected a file")
    if not stat.S_ISREG(st.st_mode):
        raise error(f"{_label(p, kind)}: is {_kind_of_mode(st.st_mode)}, not a regular file")
    cap = MAX_BYTES.get(kind, DEFAULT_MAX_BYTES) if max_bytes is None else int(max_bytes)
    if st.st_size > cap:
        raise error(f"{_label(p, kind)}: is {human_bytes(st.st_size)}, more than the "
                    f"{human_bytes(cap)} limit of a {kind}")
    return int(st.st_size)


def _why(exc: BaseException) -> str:
    return getattr(exc, "strerror", None) or str(exc).splitlines()[0][:MAX_SHOWN_CHARS]


@contextmanager
def open_file(path: str | os.PathLike[str], kind: str, max_bytes: int | None = None,
              error: ErrorType = InputError) -> Iterator[IO[bytes]]:
    """Open ``path`` for binary reading if it is a regular file within the size cap.

    The file is opened without blocking (a FIFO with no writer cannot hang the open) and
    the checks are made on the opened descriptor, so what is read is what was checked.
    Use as ``with open_file(p, "npy grid") as fh: ...``.
    """
    p = os.fspath(path)
    if not p:
        raise error(f"{kind}: the file name is empty")
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0)
    try:
        fd = os.open(p, flags)
    except FileNotFoundError:
        raise error(f"{_label(p, kind)}: does not exist") from None
    except IsADirectoryError:
        raise error(f"{_label(p, kind)}: is a directory; expected a file") from None
    except (OSError, ValueError) as exc:
        raise error(f"{_label(p, kind)}: cannot be read ({_why(exc)})") from None
    try:
        _check_stat(os.fstat(fd), p, kind, max_bytes, error)
        os.set_blocking(fd, True)
        fh = os.fdopen(fd, "rb")
    except BaseException:
        os.close(fd)
        raise
    with fh:
        yield fh


def read_bytes(path: str | os.PathLike[str], kind: str, max_bytes: int | None = None,
               error: ErrorType = InputError) -> bytes:
    """The bytes of a regular file of at most ``max_bytes`` (default the kind's cap)."""
    cap = MAX_BYTES.get(kind, DEFAULT_MAX_BYTES) if max_bytes is None else int(max_bytes)
    p = os.fspath(path)
    with open_file(p, kind, cap, error) as fh:
        # Read what the file holds, never a buffer of the cap's size; a file can grow after
        # the check (or report size 0, like /proc files), so stop past the cap.
        size = os.fstat(fh.fileno()).st_size
        parts: list[bytes] = []
        got = 0
        try:
            while got <= cap:
                chunk = fh.read(min(cap + 1 - got, max(size + 1 - got, 1 << 16)))
                if not chunk:
                    break
                parts.append(chunk)
                got += len(chunk)
        except OSError as exc:
            raise error(f"{_label(p, kind)}: cannot be read ({_why(exc)})") from None
        data = b"".join(parts)
    if len(data) > cap:  # it grew after the check
        raise error(f"{_label(p, kind)}: is more than the {human_bytes(cap)} limit of a {kind}")
    return data


def decode_text(data: bytes, where: str, error: ErrorType = InputError) -> str:
    """Strict UTF-8 (a leading byte-order mark is dropped); one line naming ``where``
    otherwise."""
    if data.startswith((b"\xff\xfe", b"\xfe\xff")):
        raise error(f"{where}: is UTF-16 text; expected UTF-8 (save it as UTF-8)")
    if data.startswith(b"\xef\xbb\xbf"):
        data = data[3:]
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(f"{where}: is not UTF-8 text (byte 0x{data[exc.start]:02x} at offset "
                    f"{exc.start}); expected UTF-8") from None
    if "\x00" in text:
        raise error(f"{where}: contains NUL bytes (a binary file?); expected UTF-8 text")
    return text


def read_text(path: str | os.PathLike[str], kind: str, max_bytes: int | None = None,
              error: ErrorType = InputError) -> str:
    """A regular file's text, strictly UTF-8, at most ``max_bytes`` bytes."""
    p = os.fspath(path)
    return decode_text(read_bytes(p, kind, max_bytes, error), _label(p, kind), error)


def confine(path: str | os.PathLike[str], root: str | os.PathLike[str], what: str,
            error: ErrorType = InputError) -> Path:
    """``path`` (relative paths are taken relative to ``root``) resolved, if it lies inside
    ``root`` (symbolic links followed); else an error naming ``what``.

    For formats whose references are relative to their own folder (a map YAML's ``image``).
    """
    p = Path(path)
    try:
        base = Path(root).resolve()
        target = (p if p.is_absolute() else base / p).resolve()
    except (OSError, RuntimeError) as exc:  # a symbolic-link loop (RuntimeError before 3.13)
        raise error(f"{what} {shown(os.fspath(path))}: cannot be resolved "
                    f"({_why(exc)})") from None
    if target != base and base not in target.parents:
        raise error(f"{what} {shown(os.fspath(path))}: points outside {base}; expected a "
                    "file inside that folder")
    return target


# ---------------------------------------------------------------------------- YAML
def _yaml_loader() -> Any:
    import yaml

    return getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def _check_yaml_events(text: str, where: str, max_depth: int, max_nodes: int,
                       error: ErrorType) -> None:
    """Walk the parser's events (no recursion, nothing built): nesting depth and the node
    count with every alias expanded, before the document is composed."""
    import yaml

    stack: list[str | None] = []  # anchors of the open collections
    sizes: dict[str, int] = {}  # anchor -> expanded node count
    counts: list[int] = [0]  # expanded nodes in each open collection (index 0: root)
    total = 0
    for ev in yaml.parse(text, Loader=_yaml_loader()):
        if isinstance(ev, yaml.ScalarEvent):
            n = 1
            if ev.anchor:
                sizes[ev.anchor] = 1
        elif isinstance(ev, yaml.AliasEvent):
            if ev.anchor in stack:
                raise error(f"{where}: YAML alias *{shown(ev.anchor)} refers to a node that "
                            "contains it (a recursive document)")
            n = sizes.get(ev.anchor or "", 1)
        elif isinstance(ev, yaml.CollectionStartEvent):
            stack.append(ev.anchor)
            counts.append(1)
            total += 1
            if len(stack) > max_depth:
                raise error(f"{where}: YAML nested deeper than {max_depth} levels")
            continue
        elif isinstance(ev, yaml.CollectionEndEvent):
            anchor = stack.pop()
            n = counts.pop()
            if anchor:
                sizes[anchor] = n
            counts[-1] += n
            continue
        else:
            continue
        counts[-1] += n
        total += n
        if total > max_nodes:
            raise error(f"{where}: YAML expands to more than {max_nodes} nodes (aliases "
                        "counted each time they are used); expected a small document")


def parse_yaml(text: str, where: str, *, max_depth: int = MAX_DEPTH,
               max_nodes: int = MAX_YAML_NODES, error: ErrorType = InputError,
               loader: Any = None) -> Any:
    """Parse YAML safely (``SafeLoader``: plain data only, or ``loader``, a subclass of it)
    after checking its nesting (``max_depth``) and its size with aliases expanded
    (``max_nodes``)."""
    import yaml

    def invalid(exc: BaseException) -> Exception:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        mark = getattr(exc, "problem_mark", None)
        at = f" at line {mark.line + 1}" if mark is not None else ""
        return error(f"{where}: not valid YAML{at} ({first[:120]})")

    try:
        _check_yaml_events(text, where, max_depth, max_nodes, error)
    except yaml.YAMLError as exc:
        raise invalid(exc) from None
    try:
        return yaml.load(text, Loader=loader or _yaml_loader())  # noqa: S506 - a safe loader
    except (yaml.YAMLError, ValueError, TypeError, OverflowError, RecursionError) as exc:
        raise invalid(exc) from None


def load_yaml(path: str | os.PathLike[str], kind: str, max_bytes: int | None = None, *,
              max_depth: int = MAX_DEPTH, max_nodes: int = MAX_YAML_NODES,
              error: ErrorType = InputError) -> Any:
    """:func:`read_text` then :func:`parse_yaml`; messages name ``<kind> <path>``."""
    p = os.fspath(path)
    return parse_yaml(read_text(p, kind, max_bytes, error), _label(p, kind),
                      max_depth=max_depth, max_nodes=max_nodes, error=error)


# ---------------------------------------------------------------------------- JSON
def _depth(doc: Any, limit: int) -> int:
    """Nesting depth of a parsed document, without recursion; stops past ``limit``."""
    deepest = 0
    todo: list[tuple[Any, int]] = [(doc, 1)]
    while todo:
        obj, d = todo.pop()
        if isinstance(obj, dict):
            items: Any = obj.values()
        elif isinstance(obj, list):
            items = obj
        else:
            continue
        deepest = max(deepest, d)
        if deepest > limit:
            return deepest
        todo.extend((v, d + 1) for v in items if isinstance(v, dict | list))
    return deepest


def parse_json(text: str, where: str, *, max_depth: int = MAX_DEPTH,
               error: ErrorType = InputError) -> Any:
    """Parse JSON with bounded nesting; integers of more than 4300 digits, deep nesting and
    syntax errors are one-line errors naming ``where``."""
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise error(f"{where}: not valid JSON ({exc.msg} at line {exc.lineno} column "
                    f"{exc.colno})") from None
    except RecursionError:
        raise error(f"{where}: JSON nested deeper than {max_depth} levels") from None
    except (ValueError, OverflowError) as exc:
        raise error(f"{where}: not valid JSON ({_why(exc)[:120]})") from None
    if _depth(doc, max_depth) > max_depth:
        raise error(f"{where}: JSON nested deeper than {max_depth} levels")
    return doc


def load_json(path: str | os.PathLike[str], kind: str, max_bytes: int | None = None, *,
              max_depth: int = MAX_DEPTH, error: ErrorType = InputError) -> Any:
    """:func:`read_text` then :func:`parse_json`; messages name ``<kind> <path>``."""
    p = os.fspath(path)
    return parse_json(read_text(p, kind, max_bytes, error), _label(p, kind),
                      max_depth=max_depth, error=error)


# ---------------------------------------------------------------------------- CSV
class _RecordTooLong(Exception):  # noqa: N818 - internal, never escapes read_csv
    pass


def read_csv(path: str | os.PathLike[str], kind: str, columns: Sequence[str],
             optional: Sequence[str] = (), *, max_rows: int,
             max_field_chars: int = MAX_FIELD_CHARS, max_bytes: int | None = None,
             error: ErrorType = InputError) -> list[tuple[int, dict[str, str]]]:
    """The data rows of a CSV file whose header names every one of ``columns`` and any of
    ``optional`` (in any order, each once): ``(row, {column: stripped text})`` per row,
    ``row`` counting from 1 after the header; blank rows are skipped.

    The file is read with :func:`read_text`. A record longer than the widest row these
    columns allow is refused before the ``csv`` module builds it, so a line of millions of
    commas costs nothing; so is a field of more than ``max_field_chars`` characters, a
    row with another number of fields than the header, and more than ``max_rows`` rows.

    Raises
    ------
    InputError (or ``error``)
        ``"<kind> <path>: unknown column 'colour'; expected ..."``, ``"... row 3: 2
        fields; expected 7"``, ``"... row 3: flight_id is 5000 characters long; at most
        256"``, ``"... more than 100000 rows"``.
    """
    p = os.fspath(path)
    label = _label(p, kind)
    text = read_text(p, kind, max_bytes, error)
    allowed = (*columns, *optional)
    expected = ", ".join(columns) + (f" (and optionally {', '.join(optional)})"
                                     if optional else "")
    max_chars = len(allowed) * (max_field_chars + 3) + 2
    fed = 0

    def lines() -> Iterator[str]:
        nonlocal fed
        for line in io.StringIO(text, newline=""):
            fed += len(line)
            if fed > max_chars:
                raise _RecordTooLong
            yield line

    reader = csv.reader(lines())
    row = 0
    out: list[tuple[int, dict[str, str]]] = []
    header: list[str] | None = None
    try:
        for record in reader:
            fed = 0
            if header is None:
                header = [h.strip() for h in record]
                _check_header(header, columns, allowed, expected, label, error)
                continue
            row += 1
            if not any(c.strip() for c in record):
                continue
            if len(record) != len(header):
                raise error(f"{label} row {row}: {len(record)} fields; expected "
                            f"{len(header)} ({', '.join(header)})")
            fields = {}
            for name, value in zip(header, record, strict=True):
                value = value.strip()
                if len(value) > max_field_chars:
                    raise error(f"{label} row {row}: {name} is {len(value)} characters "
                                f"long; at most {max_field_chars}")
                fields[name] = value
            if len(out) >= max_rows:
                raise error(f"{label}: more than {max_rows} rows, the most it may have")
            out.append((row, fields))
    except _RecordTooLong:
        where = f"row {row + 1}" if header is not None else "header"
        raise error(f"{label} {where}: longer than {max_chars} characters, the widest row "
                    f"of {len(allowed)} fields of at most {max_field_chars} characters"
                    ) from None
    except csv.Error as exc:
        where = f"row {row + 1}" if header is not None else "header"
        raise error(f"{label} {where}: not valid CSV ({_why(exc)})") from None
    if header is None:
        raise error(f"{label}: is empty; expected a header {','.join(columns)}")
    return out


def _check_header(header: list[str], columns: Sequence[str], allowed: Sequence[str],
                  expected: str, label: str, error: ErrorType) -> None:
    for h in header:
        if h not in allowed:
            raise error(f"{label}: unknown column {shown(h)}; expected {expected}")
    for c in columns:
        if c not in header:
            raise error(f"{label}: missing column {c!r}; expected {expected}")
    if len(set(header)) != len(header):
        dup = next(h for h in header if header.count(h) > 1)
        raise error(f"{label}: column {dup!r} appears twice")


# ---------------------------------------------------------------------------- numbers
def _fmt(v: float) -> str:
    return f"{v:g}"


def check_number(value: Any, what: str, lo: float | None = None, hi: float | None = None,
                 *, integer: bool = False, lo_open: bool = False, hi_open: bool = False,
                 unit: str = "", error: ErrorType = InputError) -> Any:
    """``value`` (a number or numeric text) as a finite float (an int with ``integer``)
    within ``[lo, hi]`` (``lo_open``/``hi_open`` exclude the bound).

    Booleans, NaN, infinities, text that is not a number, integers of thousands of digits
    and values out of range are one-line errors: ``"<what> <value>: expected <a number of
    m> in [lo, hi]"``.
    """
    kind = "an integer" if integer else "a number"
    if unit:
        kind += f" of {unit}"
    bounds = ""
    if lo is not None and hi is not None:
        bounds = (f" {'>' if lo_open else '>='} {_fmt(lo)} and "
                  f"{'<' if hi_open else '<='} {_fmt(hi)}")
    elif lo is not None:
        bounds = f" {'>' if lo_open else '>='} {_fmt(lo)}"
    elif hi is not None:
        bounds = f" {'<' if hi_open else '<='} {_fmt(hi)}"

    def bad() -> Exception:
        return error(f"{what} {shown(value)}: expected {kind}{bounds}")

    if isinstance(value, bool) or value is None:
        raise bad()
    num: float | int
    if isinstance(value, str):
        text = value.strip()
        if len(text) > 400:
            raise bad()
        try:
            num = int(text) if integer else float(text)
        except ValueError:
            if not integer:
                raise bad() from None
            try:
                num = float(text)
            except ValueError:
                raise bad() from None
    elif isinstance(value, int | float):
        num = value
    else:
        try:
            num = float(value) if not integer or not hasattr(value, "__index__") \
                else int(value)
        except (TypeError, ValueError, OverflowError):
            raise bad() from None
    if isinstance(num, float):
        if not math.isfinite(num):
            raise bad()
        if integer:
            if num != math.floor(num):
                raise bad()
            num = int(num)
    if lo is not None and (num < lo or (lo_open and num == lo)):
        raise bad()
    if hi is not None and (num > hi or (hi_open and num == hi)):
        raise bad()
    if integer:
        return int(num)
    try:
        return float(num)
    except OverflowError:  # an integer beyond float range with no upper bound given
        raise bad() from None
