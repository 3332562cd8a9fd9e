"""The prepared lattice of a World on disk: built once (rasterising and restricting a city at
1 m takes tens of seconds), reloaded in a fraction of a second, never trusted blindly.

One file per (world, settings): a JSON header (magic, format version, the key fields, each
array's dtype, shape, offset and CRC-32) and the arrays' raw bytes, each at an offset aligned
to :data:`ALIGN` bytes. A reload memory-maps the file: the arrays are read-only views of the
page cache, read only where a consumer looks, not copied. A file whose header does not parse,
whose version or key differs (another world, margin, resolution, levels, protocol, or another
version of the code that prepares lattices), or whose size is not what the header says
(truncated) is not used: the lattice is rebuilt and the file rewritten. Files are written to
a temporary name and renamed (never rewritten in place, which a memory map of the old file
would not survive), so a crash leaves no half file under the real name. A cache directory
that cannot be created or written gives one warning and no cache.

Checksums: a CRC-32 over a memory map is still a read of every byte, so the per-array
checksums are verified once per file version, not at every reload: the first reload of a
file (or of a file changed since, by its inode, size and modification time) verifies every
array's CRC-32 and then writes a stamp beside it (``lattice-*.ok``: those three and the
header's CRC); a reload whose stamp matches the file checks the header and the size only.
A file written by :func:`save` is stamped as it is written (its checksums are of the arrays
in memory). A corrupt payload is therefore found the first time a file is used after it was
written elsewhere or modified, and a file damaged in place later with its modification time
restored would be trusted: the cache guards against crashes, copies, other versions and
accidents, not against tampering.

The directory is the option ``cache_dir`` of the planners and of traffic, else
``$UTM_CACHE_DIR``, else ``$XDG_CACHE_HOME/utm-toolkit`` (``~/.cache/utm-toolkit``); ``off``
disables it. Only lattices of at least :data:`MIN_NODES` nodes are cached: smaller ones are
rebuilt faster than a file is checked.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import mmap
import os
import struct
import tempfile
import warnings
import zlib
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..._version import __version__
from ...errors import ResourceError
from ...io.inputs import open_file, parse_json, shown
from ...io.limits import (
    MAX_COORD_M,
    MAX_LEVELS,
    MAX_MARGIN_M,
    MAX_RESOLUTION_M,
    MIN_RESOLUTION_M,
    check_memory,
)
from ...io.schema import Bool, Int, List, Num, Obj, Str, check_shape

if TYPE_CHECKING:  # pragma: no cover
    from ..world import World

#: Bump when the file layout or what a lattice means changes.
FORMAT_VERSION = 2
MAGIC = b"UTMLAT02"
#: Alignment (bytes) of the header's end and of every array in the file: a mapped array is
#: then as aligned as an allocated one (what compiled kernels expect).
ALIGN = 64
#: Lattices with fewer nodes are not cached.
MIN_NODES = 4_000_000
#: Files kept per cache directory, least recently used first out.
MAX_FILES = 8
_LEN = struct.Struct("<Q")
#: Largest header read back (bytes); a real one is a few kB.
MAX_HEADER_BYTES = 1 << 20
#: What a lattice's meta holds (each key checked when present).
_META = Obj({}, optional={
    "shape": List(Int(1, 1 << 32), size=3), "resolution": Num(MIN_RESOLUTION_M,
                                                              MAX_RESOLUTION_M),
    "origin": List(Num(-MAX_COORD_M, MAX_COORD_M), min_items=2, max_items=3),
    "levels": List(Num(-MAX_COORD_M, MAX_COORD_M), min_items=1, max_items=MAX_LEVELS),
    "source": Str(max_chars=1 << 16), "vertical": Str(max_chars=100),
    "reduce_factor": Int(1, 1 << 20),
    "reduce_padding": List(Int(-(1 << 20), 1 << 20), size=2),
    "certified": Bool(), "margin_m": Num(0.0, MAX_MARGIN_M),
    "paper_inflation": Int(-1, 1 << 20),  # -1: the margin protocol
    "component_margins": List(Num(0.0, MAX_MARGIN_M), min_items=1, max_items=1 << 16)})
#: The header's fields after the version, the code and the key, checked before any is used.
_ARRAYS = Obj({"arrays": List(Obj({"name": Str(max_chars=200), "dtype": Str(max_chars=32),
                                   "shape": List(Int(0, 1 << 48), max_items=8),
                                   "offset": Int(0, 1 << 56), "nbytes": Int(0, 1 << 56),
                                   "crc32": Int(0, (1 << 32) - 1)}), max_items=256),
               "data_bytes": Int(0, 1 << 56)}, optional={"meta": _META})


#: The modules whose code decides what a prepared lattice holds: a change to any of them makes
#: every file written before it stale.
_CODE = ("geometry/raster.py", "geometry/grid.py", "geometry/_edt.py", "geometry/clearance.py",
         "geometry/freespace/lattice.py", "geometry/freespace/cache.py",
         "planners/_jps_core.py", "planners/astar_grid.py")
_CODE_DIGEST: str | None = None


def code_digest() -> str:
    """The package version and a digest of the sources in :data:`_CODE`."""
    global _CODE_DIGEST
    if _CODE_DIGEST is None:
        h = hashlib.sha256(__version__.encode())
        root = Path(__file__).resolve().parent.parent.parent
        for rel in _CODE:
            try:
                h.update((root / rel).read_bytes())
            except OSError:  # pragma: no cover - a zipped or stripped install
                h.update(rel.encode())
        _CODE_DIGEST = f"{__version__}+{h.hexdigest()[:16]}"
    return _CODE_DIGEST


class CacheWarning(UserWarning):
    """The lattice cache could not be used (the planner goes on without it)."""


def cache_dir(option: str = "") -> Path | None:
    """The cache directory (see the module docstring), or None when the cache is off."""
    v = (option or os.environ.get("UTM_CACHE_DIR", "")).strip()
    if v.lower() in ("off", "none", "0", "false"):
        return None
    if v:
        return Path(v).expanduser()
    base = os.environ.get("XDG_CACHE_HOME", "").strip() or str(Path.home() / ".cache")
    return Path(base) / "utm-toolkit"


def world_digest(world: World) -> str:
    """A digest of everything a World's rasters depend on (shapes, heights, kinds, bounds,
    levels, zones), cached on the world. Meshes are hashed only when they are the shape."""
    from ..derived import derived

    def build() -> str:
        h = hashlib.sha256()

        def put(v: Any) -> None:
            if v is None:
                h.update(b"N")
            elif isinstance(v, np.ndarray):
                a = np.ascontiguousarray(v)
                h.update(f"A{a.dtype.str}{a.shape}".encode())
                h.update(a.tobytes())
            else:
                h.update(repr(v).encode())
            h.update(b"|")

        put(tuple(world.bounds))
        put(tuple(world.levels))
        nan3, nan44 = (math.nan,) * 3, np.full((4, 4), math.nan)
        for group in (world.buildings, world.zones):
            put(len(group))
            # the whole group in a few arrays (a city's 35 000 buildings in milliseconds)
            put("\x1f".join(f"{b.kind}\x1e{' '.join(b.also)}" for b in group))
            put(np.array([(bool(b.is_box), *(b.box_extents or nan3),
                           *(b.cylinder or nan3[:2]), b.base_m,
                           math.nan if b._top is None else b._top) for b in group], float))
            put(np.array([nan44 if b.box_transform is None else b.box_transform
                          for b in group], float).reshape(-1, 16))
            put(np.array([nan44 if b.cylinder_transform is None else b.cylinder_transform
                          for b in group], float).reshape(-1, 16))
            for k, b in enumerate(group):
                if b.footprint is not None:
                    put(k)
                    h.update(b.footprint.wkb)
                elif not (b.analytic_box or b.is_cylinder):
                    put(k)
                    m = b.mesh
                    put(np.asarray(m.vertices, float))
                    put(np.asarray(m.faces, np.int64))
        return h.hexdigest()

    return derived(world, "world-digest", (), build)


def key_text(fields: dict[str, Any]) -> str:
    """The key fields as canonical JSON (what the header stores and compares)."""
    return json.dumps(fields, sort_keys=True, separators=(",", ":"), default=repr)


def path_for(directory: Path, fields: dict[str, Any]) -> Path:
    """The cache file of the lattice whose settings are ``fields``, in ``directory``."""
    digest = hashlib.sha256(key_text(fields).encode()).hexdigest()[:24]
    return directory / f"lattice-{digest}.bin"


def _raw(a: np.ndarray) -> memoryview:
    """The bytes of a C-contiguous array, as a writable view (empty arrays too)."""
    return memoryview(a.reshape(-1).view(np.uint8))  # type: ignore[arg-type]


def _pad(n: int) -> int:
    return -n % ALIGN


def save(path: Path, fields: dict[str, Any], arrays: dict[str, np.ndarray],
         meta: dict[str, Any]) -> bool:
    """Write ``arrays`` under the key ``fields`` (and its stamp); False (and a warning) when
    it cannot."""
    entries: list[dict[str, Any]] = []
    offset = 0
    for name, a in arrays.items():
        a = np.ascontiguousarray(a)
        arrays[name] = a
        offset += _pad(offset)
        entries.append({"name": name, "dtype": a.dtype.str, "shape": list(a.shape),
                        "offset": offset, "nbytes": int(a.nbytes),
                        "crc32": zlib.crc32(_raw(a))})
        offset += int(a.nbytes)
    header = json.dumps({"version": FORMAT_VERSION, "code": code_digest(),
                         "key": key_text(fields), "arrays": entries, "meta": meta,
                         "data_bytes": offset}).encode()
    header += b" " * _pad(len(MAGIC) + _LEN.size + len(header))  # JSON ignores the spaces
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=".bin", dir=path.parent)
        with os.fdopen(fd, "wb") as f:
            f.write(MAGIC)
            f.write(_LEN.pack(len(header)))
            f.write(header)
            at = 0
            for a, e in zip(arrays.values(), entries, strict=True):
                f.write(b"\0" * (e["offset"] - at))
                f.write(_raw(a))
                at = e["offset"] + e["nbytes"]
        os.replace(tmp, path)
        _stamp(path, header)
        _evict(path.parent, keep=path)
        return True
    except OSError as e:
        if tmp is not None:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
        warnings.warn(f"lattice cache {path.parent}: cannot write ({e.strerror or e}); "
                      "planning without a cache", CacheWarning, stacklevel=3)
        return False


def _stamp_path(path: Path) -> Path:
    return path.with_suffix(".ok")


def _identity(st: os.stat_result, header: bytes) -> dict[str, int]:
    return {"ino": int(st.st_ino), "size": int(st.st_size), "mtime_ns": int(st.st_mtime_ns),
            "header_crc32": zlib.crc32(header)}


def _stamp(path: Path, header: bytes) -> None:
    """Record that ``path``, as it is now, has had its checksums verified (best effort: no
    stamp means one more verification next time)."""
    with contextlib.suppress(OSError):
        ident = _identity(os.stat(path), header)
        fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=".ok", dir=path.parent)
        with os.fdopen(fd, "w") as f:
            json.dump(ident, f)
        os.replace(tmp, _stamp_path(path))


def _stamped(path: Path, st: os.stat_result, header: bytes) -> bool:
    try:
        with open(_stamp_path(path)) as f:
            return bool(json.load(f) == _identity(st, header))
    except (OSError, ValueError):
        return False


def _used(path: Path) -> float:
    """When a file was last used: its stamp is touched at each reload (the data file is
    left as it is, so its stamp stays valid)."""
    times = [path.stat().st_mtime]
    with contextlib.suppress(OSError):
        times.append(_stamp_path(path).stat().st_mtime)
    return max(times)


def _evict(directory: Path, keep: Path) -> None:
    """Remove the least recently used files beyond :data:`MAX_FILES` (never ``keep``), and
    stamps without a file."""
    try:
        files = sorted(directory.glob("lattice-*.bin"), key=_used, reverse=True)
        for ok in directory.glob("lattice-*.ok"):
            if not ok.with_suffix(".bin").exists():
                with contextlib.suppress(OSError):
                    ok.unlink()
    except OSError:
        return
    extra = [f for f in files if f != keep][max(MAX_FILES - 1, 0):]
    for f in extra:
        with contextlib.suppress(OSError):
            f.unlink()
        with contextlib.suppress(OSError):
            _stamp_path(f).unlink()


def load(path: Path, fields: dict[str, Any]) -> tuple[dict[str, np.ndarray], dict[str, Any]] | None:
    """The arrays (read-only, memory-mapped) and meta stored at ``path`` under exactly the
    key ``fields``; None when there is no such file. A stale, truncated or corrupt file gives
    a warning and None."""
    if not os.path.lexists(path):
        return None
    why = _read_checked(path, fields)
    if isinstance(why, str):
        warnings.warn(f"lattice cache {path.name}: {why}; rebuilding it", CacheWarning,
                      stacklevel=3)
        return None
    with contextlib.suppress(OSError):
        os.utime(_stamp_path(path))  # recently used: evicted last
    return why


class _Unusable(Exception):  # noqa: N818 - internal, becomes a warning
    pass


def _read_checked(path: Path, fields: dict[str, Any]
                  ) -> str | tuple[dict[str, np.ndarray], dict[str, Any]]:
    """:func:`_check` on ``path`` opened through the input layer: a FIFO, a device (a
    link to ``/dev/zero``) or a folder is refused before anything is read, so a cache
    file can neither block the open nor be read without end."""
    try:
        with open_file(path, "lattice cache file", error=_Unusable) as f:
            return _check(f, path, fields)
    except _Unusable as e:
        return str(e).removeprefix(f"lattice cache file {path}: ")
    except OSError as e:
        return f"cannot be read ({e.strerror or e})"


def _layout_problem(header: dict[str, Any], size: int, start: int) -> str | None:
    """Why the arrays the header describes are not the file's bytes, or do not fit the
    memory budget (None when they are and do); checked before anything is allocated."""
    try:
        check_shape(header, _ARRAYS, "header", error=_Unusable)
    except _Unusable as e:
        return f"{e} (corrupt)"
    data_bytes = header["data_bytes"]
    if size != start + data_bytes:
        return f"{size} bytes, expected {start + data_bytes} (truncated)"
    offset = 0
    for entry in header["arrays"]:
        try:
            dt = np.dtype(entry["dtype"])
        except (TypeError, ValueError):
            return f"array {shown(entry['name'])}: unknown dtype (corrupt)"
        if dt.kind not in "biuf" or dt.hasobject:
            return f"array {shown(entry['name'])}: dtype {dt} is not numeric (corrupt)"
        offset += _pad(offset)  # every array starts aligned
        if entry["offset"] != offset or \
                math.prod(entry["shape"]) * dt.itemsize != entry["nbytes"]:
            return "array sizes disagree (corrupt)"
        offset += entry["nbytes"]
    if offset != data_bytes:
        return "array sizes disagree (corrupt)"
    # the grid the meta describes is unpacked from the arrays: its cells count too
    cells = math.prod(header.get("meta", {}).get("shape", ()))
    try:
        check_memory(data_bytes + 2 * cells, "reading the lattice cache file")
    except ResourceError as e:
        return str(e)
    return None


def _check(f: Any, path: Path, fields: dict[str, Any]
           ) -> str | tuple[dict[str, np.ndarray], dict[str, Any]]:
    st = os.fstat(f.fileno())
    size = st.st_size
    head = f.read(len(MAGIC) + _LEN.size)
    if len(head) < len(MAGIC) + _LEN.size or head[:len(MAGIC)] != MAGIC:
        return "not a lattice cache file (corrupt)"
    (n,) = _LEN.unpack(head[len(MAGIC):])
    if n > min(MAX_HEADER_BYTES, size):
        return "header length out of range (corrupt)"
    raw = f.read(n)
    try:
        header = parse_json(raw.decode("utf-8"), "header", error=_Unusable)
    except (_Unusable, UnicodeDecodeError):
        return "unreadable header (corrupt or truncated)"
    if not isinstance(header, dict):
        return "unreadable header (corrupt or truncated)"
    version = header.get("version")
    if type(version) is not int or version != FORMAT_VERSION or \
            header.get("code") != code_digest():
        return (f"written by format {shown(header.get('version'))} / code "
                f"{shown(header.get('code'))} (stale: this is format {FORMAT_VERSION} / "
                f"{code_digest()})")
    if header.get("key") != key_text(fields):
        return "another world or other settings (stale)"
    start = len(MAGIC) + _LEN.size + n
    why = _layout_problem(header, size, start)
    if why is not None:
        return why
    verify = not _stamped(path, st, raw)
    mm = mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ)
    out: dict[str, np.ndarray] = {}
    try:
        for e in header["arrays"]:
            dtype, shape = np.dtype(e["dtype"]), tuple(int(v) for v in e["shape"])
            nbytes, off = int(e["nbytes"]), start + int(e["offset"])
            count = math.prod(shape)
            if count * dtype.itemsize != nbytes or off % ALIGN or off + nbytes > size:
                return "array sizes disagree (corrupt)"
            if not nbytes:
                out[e["name"]] = np.zeros(shape, dtype)
                continue
            if verify and zlib.crc32(memoryview(mm)[off:off + nbytes]) != e["crc32"]:
                return f"checksum of {e['name']} fails (corrupt)"
            out[e["name"]] = np.frombuffer(mm, dtype, count, off).reshape(shape)
    except (KeyError, TypeError, ValueError) as exc:
        return f"bad array entry ({exc}) (corrupt)"
    if verify:
        _stamp(path, raw)
    return out, dict(header.get("meta") or {})
