"""ROS map_server maps (YAML + PGM), map stacks, and ``.npy`` occupancy arrays.

A directory of map_server maps is a stack of flight levels; each level's altitude comes from
a ``levels:`` list in an optional ``levels.yaml`` or from the number in the file name
(``map55.yaml`` -> 55 m). PGM row 0 is the image's top (north) edge, so loaders flip it to
``[iy, ix]`` with ``iy`` growing north; the YAML ``origin`` is the lower-left pixel's corner.
"""

from __future__ import annotations

import os
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ...errors import MapFormatError, WorldError
from ...io.inputs import check_number, confine, load_yaml, open_file, read_bytes, shown
from ...io.limits import (
    MAX_ALTITUDE_M,
    MAX_COORD_M,
    MAX_LEVELS,
    MAX_RESOLUTION_M,
    MIN_RESOLUTION_M,
)
from ...io.outputs import atomic_write, check_output_dir
from ..grid import OccupancyGrid, check_allocation
from ..world import world_from_grid
from . import LoadOptions, Source

_REQUIRED = ("image", "resolution", "origin", "occupied_thresh", "free_thresh")


@dataclass(frozen=True)
class MapInfo:
    """One map_server YAML, validated."""

    path: Path
    image: Path
    resolution: float
    origin: tuple[float, float, float]
    negate: bool
    occupied_thresh: float
    free_thresh: float
    mode: str


def _yaml_load(path: Path, kind: str = "map file") -> Any:
    return load_yaml(path, kind, error=MapFormatError)


def _num(path: Path, doc: dict[str, Any], key: str, lo: float, hi: float,
         lo_open: bool = False) -> float:
    v = doc[key]
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise MapFormatError(f"{path}: field {key!r} must be a number, got {shown(v)}")
    return float(check_number(v, f"{path}: field {key!r}", lo, hi, lo_open=lo_open,
                              error=MapFormatError))


def read_map_yaml(path: str | os.PathLike[str]) -> MapInfo:
    """Read and validate a map_server YAML file (its ``image`` must lie in its folder)."""
    p = Path(path)
    doc = _yaml_load(p)
    if not isinstance(doc, dict):
        raise MapFormatError(f"{p}: expected a YAML mapping with {', '.join(_REQUIRED)}")
    missing = [k for k in _REQUIRED if k not in doc]
    if missing:
        raise MapFormatError(f"{p}: missing field {missing[0]!r} (a map_server YAML needs "
                             f"{', '.join(_REQUIRED)})")
    if not isinstance(doc["image"], str) or not doc["image"].strip():
        raise MapFormatError(f"{p}: field 'image' must be a file name, got {shown(doc['image'])}")
    res = _num(p, doc, "resolution", MIN_RESOLUTION_M, MAX_RESOLUTION_M)
    origin = doc["origin"]
    if (not isinstance(origin, list | tuple) or len(origin) not in (2, 3)
            or any(isinstance(v, bool) or not isinstance(v, int | float) for v in origin)):
        raise MapFormatError(f"{p}: field 'origin' must be [x, y, yaw] numbers, got "
                             f"{shown(origin)}")
    o = [check_number(v, f"{p}: field 'origin'", -MAX_COORD_M, MAX_COORD_M, unit="m",
                      error=MapFormatError) for v in origin] + [0.0] * (3 - len(origin))
    if abs(o[2]) > 1e-9:
        raise MapFormatError(f"{p}: field 'origin' yaw {o[2]:g} is not supported (expected 0)")
    occ = _num(p, doc, "occupied_thresh", 0.0, 1.0)
    free = _num(p, doc, "free_thresh", 0.0, 1.0)
    if not (free <= occ):
        raise MapFormatError(f"{p}: thresholds must satisfy 0 <= free_thresh ({free}) <= "
                             f"occupied_thresh ({occ}) <= 1")
    negate = doc.get("negate", 0)
    if isinstance(negate, bool):
        negate = int(negate)
    if not isinstance(negate, int) or negate not in (0, 1):
        raise MapFormatError(f"{p}: field 'negate' must be 0 or 1, got {shown(negate)}")
    mode = doc.get("mode", "trinary")
    if not isinstance(mode, str) or mode not in ("trinary", "scale", "raw"):
        raise MapFormatError(f"{p}: field 'mode' must be trinary, scale or raw, got "
                             f"{shown(mode)}")
    # map_server resolves the image relative to the YAML; it must stay in the maps folder.
    image = confine(doc["image"], p.parent, f"{p}: field 'image'", error=MapFormatError)
    return MapInfo(p, image, res, (o[0], o[1], o[2]), bool(negate), occ, free, str(mode))


def _tokens(buf: bytes, pos: int, n: int, path: Path) -> tuple[list[bytes], int]:
    """Read ``n`` whitespace-separated header tokens, skipping ``#`` comments."""
    out: list[bytes] = []
    L = len(buf)
    while len(out) < n:
        while pos < L and buf[pos:pos + 1].isspace():
            pos += 1
        if pos < L and buf[pos:pos + 1] == b"#":
            while pos < L and buf[pos:pos + 1] not in (b"\n", b"\r"):
                pos += 1
            continue
        start = pos
        while pos < L and not buf[pos:pos + 1].isspace() and buf[pos:pos + 1] != b"#":
            pos += 1
        if start == pos:
            raise MapFormatError(f"{path}: PGM header is truncated")
        out.append(buf[start:pos])
    return out, pos


#: Bytes of memory per pixel while a map is read: the file, uint16 pixels, two float64
#: arrays of the occupancy rule and the boolean layer.
_BYTES_PER_PIXEL = 24.0
#: Largest side (pixels) of a map image.
MAX_PGM_SIDE = 1_000_000


def read_pgm(path: str | os.PathLike[str]) -> tuple[np.ndarray, int]:
    """Read a binary (P5) or ASCII (P2) PGM, 8- or 16-bit.

    Returns
    -------
    (pixels, maxval)
        ``pixels`` as stored (row 0 = top edge), uint16 array.

    Raises
    ------
    MapFormatError
        Not a regular file, too large, a bad header, pixel data shorter or longer than the
        header says, values out of range.
    """
    p = Path(path)
    buf = read_bytes(p, "map image", error=MapFormatError)
    magic = buf[:2]
    if magic not in (b"P5", b"P2"):
        raise MapFormatError(f"{p}: bad PGM magic number {shown(magic)}; expected P5 or P2")
    (w_s, h_s, m_s), pos = _tokens(buf, 2, 3, p)
    if not all(t.isdigit() and len(t) <= 12 for t in (w_s, h_s, m_s)):
        raise MapFormatError(f"{p}: PGM header has a width, height or maxval that is not a "
                             f"positive integer ({shown(b' '.join((w_s, h_s, m_s)))})")
    w, h, maxval = int(w_s), int(h_s), int(m_s)
    if not (0 < w <= MAX_PGM_SIDE and 0 < h <= MAX_PGM_SIDE):
        raise MapFormatError(f"{p}: PGM size {w}x{h} must be positive and at most "
                             f"{MAX_PGM_SIDE} pixels a side")
    if not (0 < maxval <= 65535):
        raise MapFormatError(f"{p}: PGM maxval {maxval} must be in 1..65535")
    check_allocation(float(w) * h * _BYTES_PER_PIXEL, f"{p}: a {w}x{h} image")
    if magic == b"P5":
        pos += 1  # exactly one whitespace byte after maxval
        bpp = 2 if maxval > 255 else 1
        need = w * h * bpp
        data = buf[pos:pos + need]
        if len(data) < need:
            raise MapFormatError(
                f"{p}: PGM pixel data truncated: {len(data)} of {need} bytes for {w}x{h}")
        extra = buf[pos + need:]
        if extra.strip():
            raise MapFormatError(f"{p}: {len(extra)} bytes after the {w}x{h} pixel data; the "
                                 "PGM header does not match its data")
        dt = np.dtype(">u2") if bpp == 2 else np.dtype(np.uint8)
        arr = np.frombuffer(data, dtype=dt).reshape(h, w).astype(np.uint16)
    else:
        body = re.sub(rb"#[^\n]*", b"", buf[pos:]).split()
        if len(body) != w * h:
            what = "truncated" if len(body) < w * h else "longer than its header says"
            raise MapFormatError(
                f"{p}: PGM pixel data {what}: {len(body)} of {w * h} values for {w}x{h}")
        tokens = np.array(body, dtype="S")
        # Digits only, at most 5 (65535): a 40-digit or signed value is an error, not an
        # overflow.
        if tokens.dtype.itemsize > 5 or not np.char.isdigit(tokens).all():
            raise MapFormatError(f"{p}: ASCII PGM has a pixel value that is not an integer "
                                 f"in 0..maxval ({maxval})")
        vals = tokens.astype(np.int64).reshape(h, w)
        if int(vals.max(initial=0)) > maxval:
            raise MapFormatError(f"{p}: a pixel value is outside 0..maxval ({maxval})")
        arr = vals.astype(np.uint16)
    if int(arr.max(initial=0)) > maxval:
        raise MapFormatError(f"{p}: a pixel value exceeds the PGM maxval {maxval}")
    return arr, maxval


def write_pgm(path: str | os.PathLike[str], pixels: np.ndarray, maxval: int = 255,
              comment: str = "CREATOR: utm-toolkit") -> None:
    """Write a binary P5 PGM (16-bit big-endian when ``maxval > 255``), atomically."""
    px = np.asarray(pixels)
    h, w = px.shape
    header = f"P5\n# {comment}\n{w} {h}\n{maxval}\n".encode()
    body = px.astype(">u2" if maxval > 255 else np.uint8).tobytes()
    atomic_write(path, header + body, "map image")


def occupancy_from_pixels(pixels: np.ndarray, maxval: int, info: MapInfo) -> np.ndarray:
    """map_server's rule: p = (maxval - v) / maxval (v / maxval when negated);
    occupied when p > occupied_thresh. Unknown (between the thresholds) counts as occupied,
    since no route may use space the map does not know to be free."""
    v = pixels.astype(np.float64)
    p = v / maxval if info.negate else (maxval - v) / maxval
    if info.mode == "trinary":
        return ~(p < info.free_thresh)
    return p > info.free_thresh


def load_map(path: str | os.PathLike[str]) -> tuple[np.ndarray, MapInfo]:
    """One map_server map: boolean occupancy ``[iy, ix]`` (iy north) and its YAML info."""
    info = read_map_yaml(path)
    pixels, maxval = read_pgm(info.image)
    occ = occupancy_from_pixels(pixels, maxval, info)
    return occ[::-1].copy(), info


_NUM = re.compile(r"(-?\d+(?:\.\d+)?)")


def _altitude_from_name(path: Path) -> float:
    m = _NUM.findall(path.stem)
    if not m:
        raise MapFormatError(
            f"{path}: no altitude in the file name (expected e.g. map55.yaml) and no "
            f"levels.yaml beside it")
    return float(check_number(m[-1], f"{path}: altitude in the file name", 0.0,
                              MAX_ALTITUDE_M, unit="m", error=MapFormatError))


def load_map_stack(directory: str | os.PathLike[str]) -> OccupancyGrid:
    """A directory of map_server maps as an OccupancyGrid, one level per map.

    Level altitudes come from ``levels.yaml`` (``levels: [55, 65, ...]`` matching the maps
    sorted by altitude in the name, or a mapping ``{map55.yaml: 55, ...}``) or from the
    number in each file name.
    """
    d = Path(directory)
    if not d.is_dir():
        raise MapFormatError(f"{d}: not a directory of map_server maps")
    yamls = sorted(p for p in d.glob("*.yaml") if p.name != "levels.yaml")
    yamls += sorted(p for p in d.glob("*.yml") if p.name != "levels.yml")
    if not yamls:
        raise MapFormatError(f"{d}: no map YAML files found")
    if len(yamls) > MAX_LEVELS:
        raise MapFormatError(f"{d}: {len(yamls)} map YAML files, more than the {MAX_LEVELS} "
                             "levels a grid may have")
    levels_file = d / "levels.yaml"
    alts: dict[Path, float] = {}

    def altitude(v: Any) -> float:
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise MapFormatError(f"{levels_file}: altitude {shown(v)} is not a number of metres")
        return float(check_number(v, f"{levels_file}: altitude", 0.0, MAX_ALTITUDE_M,
                                  unit="m", error=MapFormatError))

    if levels_file.exists() or levels_file.is_symlink():
        doc = _yaml_load(levels_file, "levels file")
        lv = doc.get("levels") if isinstance(doc, dict) else None
        if isinstance(lv, dict):
            for k, v in lv.items():
                alts[d / str(k)] = altitude(v)
            missing = [p.name for p in yamls if p not in alts]
            if missing:
                raise MapFormatError(f"{levels_file}: no altitude for {missing[0]}")
        elif isinstance(lv, list):
            if len(lv) != len(yamls):
                raise MapFormatError(
                    f"{levels_file}: 'levels' must list {len(yamls)} numbers (one per map)")
            ordered = sorted(yamls, key=_altitude_from_name)
            alts = {p: altitude(v) for p, v in zip(ordered, lv, strict=True)}
        else:
            raise MapFormatError(f"{levels_file}: expected a 'levels:' list (one altitude per "
                                 "map) or a mapping {map55.yaml: 55, ...}")
    else:
        alts = {p: _altitude_from_name(p) for p in yamls}
    order = sorted(yamls, key=lambda p: alts[p])
    layers: list[np.ndarray] = []
    first: MapInfo | None = None
    for p in order:
        occ, info = load_map(p)
        if first is None:
            first = info
            # every level as large as the first, and the stack and world made from them
            check_allocation(len(order) * occ.size * 3.0,
                             f"{d}: a stack of {len(order)} maps of {occ.shape[1]}x"
                             f"{occ.shape[0]} pixels")
        else:
            if occ.shape != layers[0].shape:
                raise MapFormatError(
                    f"{p}: map size {occ.shape[1]}x{occ.shape[0]} differs from "
                    f"{first.path.name}'s {layers[0].shape[1]}x{layers[0].shape[0]}")
            if abs(info.resolution - first.resolution) > 1e-9 or any(
                abs(a - b) > 1e-9 for a, b in zip(info.origin, first.origin, strict=True)
            ):
                raise MapFormatError(
                    f"{p}: resolution/origin differ from {first.path.name}'s")
        layers.append(occ)
    assert first is not None
    levels = [alts[p] for p in order]
    if len(set(levels)) != len(levels):
        raise MapFormatError(f"{d}: two maps have the same altitude {levels}")
    return OccupancyGrid(np.stack(layers), first.resolution, first.origin[:2], tuple(levels),
                         source=str(d))


def save_map_stack(grid: OccupancyGrid, directory: str | os.PathLike[str],
                   prefix: str = "map") -> list[Path]:
    """Write each level as ``<prefix><altitude>.yaml``/``.pgm`` (map_server, 0 = occupied,
    254 = free, like map_saver), each file through a temporary name."""
    d = check_output_dir(directory, "map folder")
    out = []
    for L, h in enumerate(grid.levels):
        tag = f"{h:g}".replace("-", "m")
        pgm = d / f"{prefix}{tag}.pgm"
        yml = d / f"{prefix}{tag}.yaml"
        pixels = np.where(grid.data[L][::-1], 0, 254).astype(np.uint8)
        write_pgm(pgm, pixels, 255, "CREATOR: utm-toolkit map_saver 1.000 m/pix")
        ox, oy = grid.origin
        atomic_write(yml, f"image: {pgm.name}\nresolution: {grid.resolution:.6f}\n"
                     f"origin: [{ox:.6f}, {oy:.6f}, 0.000000]\nnegate: 0\n"
                     f"occupied_thresh: 0.65\nfree_thresh: 0.196\n\n", "map file")
        out.append(yml)
    return out


def parse_levels(spec: str | float | Sequence[float], what: str = "levels"
                 ) -> tuple[float, ...]:
    """``"55:115:10"`` (inclusive), ``"55,65,75"``, one number or a sequence -> level
    altitudes (m); :func:`utm_toolkit.geometry.raster.parse_levels` with map errors."""
    from ..raster import parse_levels as levels_of  # with its kernels: when asked

    return levels_of(spec, what, error=MapFormatError)


#: numpy dtype kinds an occupancy array may have: bool, signed, unsigned, float.
_NPY_KINDS = "biuf"
#: Largest dimension of a .npy occupancy array.
MAX_NPY_SIDE = 10_000_000


def _npy_header(fh: Any, p: Path) -> tuple[tuple[int, ...], np.dtype, int]:
    """Shape, dtype and data offset of an opened .npy file, validated before reading data."""
    try:
        version = np.lib.format.read_magic(fh)
        if version not in ((1, 0), (2, 0), (3, 0)):
            raise ValueError(f"unsupported .npy version {version}")
        read_header = (np.lib.format.read_array_header_1_0 if version == (1, 0)
                       else np.lib.format.read_array_header_2_0)
        shape, _, dtype = read_header(fh)
    except Exception as exc:  # numpy raises ValueError, SyntaxError, ... for bad headers
        raise MapFormatError(f"{p}: not a readable .npy file ({_first_line(exc)})") from None
    if not all(isinstance(n, int) and 1 <= n <= MAX_NPY_SIDE for n in shape):
        raise MapFormatError(f"{p}: array shape {shown(shape)}: every dimension must be an "
                             f"integer in 1..{MAX_NPY_SIDE} (an empty grid has no cells)")
    if dtype.kind not in _NPY_KINDS or dtype.fields is not None or dtype.subdtype is not None:
        raise MapFormatError(f"{p}: array dtype {shown(str(dtype))}; expected bool (True = "
                             "occupied) or 0/1 integers or floats")
    return tuple(shape), dtype, fh.tell()


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return (text[0] if text else type(exc).__name__)[:120]


def _origin_of(value: Any, src: str) -> tuple[float, float]:
    vals = value.split(",") if isinstance(value, str) else value
    if not isinstance(vals, list | tuple) or len(vals) not in (2, 3):
        raise MapFormatError(f"{src}: origin must be X,Y (m), got {shown(value)}")
    o = [check_number(v, f"{src}: origin", -MAX_COORD_M, MAX_COORD_M, unit="m",
                      error=MapFormatError) for v in vals]
    return (o[0], o[1])


def load_npy_grid(path: str | os.PathLike[str], resolution: float | None = None,
                  origin: Sequence[float] | None = None,
                  levels: str | Sequence[float] | None = None) -> OccupancyGrid:
    """A boolean ``.npy`` array ``[level, iy, ix]`` (True = occupied).

    Resolution, origin and levels come from the arguments or from a sidecar YAML of the
    same name (``grid.npy`` -> ``grid.yaml`` with ``resolution``, ``origin``, ``levels``).
    """
    p = Path(path)
    if not p.exists():
        raise MapFormatError(f"{p}: file not found")
    side = p.with_suffix(".yaml")
    meta: dict[str, Any] = {}
    if side.exists() or side.is_symlink():
        doc = _yaml_load(side, "grid sidecar")
        if not isinstance(doc, dict):
            raise MapFormatError(f"{side}: expected a mapping with resolution, origin, levels")
        meta = doc
    res = resolution if resolution is not None else meta.get("resolution")
    org = origin if origin is not None else meta.get("origin")
    lv = levels if levels is not None else meta.get("levels")
    src = f"{p} (or its sidecar {side.name})"
    if res is None:
        raise MapFormatError(f"{src}: resolution missing; give --resolution M")
    if org is None:
        raise MapFormatError(f"{src}: origin missing; give --origin X,Y")
    if lv is None:
        raise MapFormatError(f"{src}: level altitudes missing; give --levels 55:115:10")
    if isinstance(res, bool) or not isinstance(res, int | float | str):
        raise MapFormatError(f"{src}: resolution {shown(res)} is not a number of metres")
    res_f = float(check_number(res, f"{src}: resolution", MIN_RESOLUTION_M, MAX_RESOLUTION_M,
                               unit="m", error=MapFormatError))
    org_t = _origin_of(org, src)
    lv_t = parse_levels(lv, f"{src}: levels")
    with open_file(p, "npy grid", error=MapFormatError) as fh:
        shape, dtype, offset = _npy_header(fh, p)
        n = int(np.prod(shape, dtype=object))
        # the array, and for other dtypes its 0/1 test and boolean copy
        per_cell = 1.0 if dtype.kind == "b" else dtype.itemsize + 2.0
        check_allocation(float(n) * per_cell, f"{p}: array {shape}")
        size = os.fstat(fh.fileno()).st_size
        if size - offset < n * dtype.itemsize:
            raise MapFormatError(f"{p}: truncated: {size - offset} bytes of data for an array "
                                 f"{shape} of {dtype} ({n * dtype.itemsize} bytes)")
        fh.seek(0)
        try:
            arr = np.lib.format.read_array(fh, allow_pickle=False)
        except (ValueError, OSError) as exc:
            raise MapFormatError(f"{p}: not a readable .npy file ({_first_line(exc)})") from None
    if arr.ndim == 2:
        arr = arr[None]
    if arr.ndim != 3:
        raise MapFormatError(f"{p}: expected a 3D array [level, iy, ix], got shape {arr.shape}")
    if arr.dtype != np.bool_:
        if not np.isin(arr, (0, 1)).all():
            raise MapFormatError(f"{p}: expected a boolean array (True = occupied), got "
                                 f"{arr.dtype} with values other than 0/1")
        arr = arr.astype(bool)
    if len(lv_t) != arr.shape[0]:
        raise MapFormatError(f"{p}: {len(lv_t)} level altitudes for {arr.shape[0]} levels")
    return OccupancyGrid(arr, res_f, (org_t[0], org_t[1]), lv_t, source=str(p))


def load_grid(src: str | os.PathLike[str], *, resolution: float | None = None,
              origin: Sequence[float] | None = None,
              levels: str | Sequence[float] | None = None) -> OccupancyGrid:
    """Load an OccupancyGrid from a map directory, a single map YAML (or its PGM, read
    through the YAML of the same name beside it), or a ``.npy`` file."""
    p = Path(src)
    if p.is_dir():
        return load_map_stack(p)
    suffix = p.suffix.lower()
    if suffix == ".npy":
        return load_npy_grid(p, resolution, origin, levels)
    if suffix == ".pgm":
        p = _yaml_of_pgm(p)
        suffix = ".yaml"
    if suffix in (".yaml", ".yml"):
        occ, info = load_map(p)
        lv = parse_levels(levels) if levels is not None else (_altitude_from_name(p),)
        return OccupancyGrid(occ[None], info.resolution, info.origin[:2], lv, source=str(p))
    if not p.exists():
        raise MapFormatError(f"{p}: no such file or directory")
    raise MapFormatError(f"{p}: unsupported grid source (expected a map directory, a map "
                         f".yaml or .pgm, or a .npy array)")


def _yaml_of_pgm(pgm: Path) -> Path:
    """The map_server YAML beside ``pgm`` (same name) whose ``image`` is that PGM: only the
    YAML gives a map its resolution and origin."""
    for yml in (pgm.with_suffix(".yaml"), pgm.with_suffix(".yml")):
        if yml.exists():
            image = read_map_yaml(yml).image
            if image.exists() and pgm.exists() and image.samefile(pgm):
                return yml
            raise MapFormatError(f"{pgm}: its YAML {yml.name} describes {image.name}, not "
                                 "this image; give the YAML of this map")
    if not pgm.exists():
        raise MapFormatError(f"{pgm}: no such file or directory")
    raise MapFormatError(f"{pgm}: a PGM map needs its map_server YAML (resolution, origin) "
                         f"beside it as {pgm.with_suffix('.yaml').name}; none found")


class OccupancyLoader:
    """map_server map stacks (a directory), single maps (``.yaml``/``.pgm``) and ``.npy``
    stacks -> the grid as given and :func:`~utm_toolkit.geometry.world.world_from_grid` of
    it. ``.npy`` stacks take resolution, origin and levels from the options (else from their
    sidecar YAML); a single map takes its altitude from ``levels`` (else from its name)."""

    name = "occupancy"
    summary = "a map_server maps directory, map .yaml/.pgm or .npy occupancy stack"

    def matches(self, src: str) -> bool:
        """Whether ``src`` is a directory or an ``.npy``, ``.yaml`` or ``.pgm`` file."""
        return os.path.isdir(src) or src.lower().endswith((".npy", ".yaml", ".yml", ".pgm"))

    def load(self, src: str, options: LoadOptions) -> Source:
        """The world and grid of a map_server directory, map YAML/PGM or ``.npy`` array."""
        if not os.path.exists(src):
            raise WorldError(f"world source {src!r}: no such file or directory")
        grid = load_grid(src, resolution=options.resolution_m, origin=options.origin,
                         levels=options.levels)
        return Source(world_from_grid(grid, source=src), grid, src)
