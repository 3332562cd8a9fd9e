"""A generated corpus of hostile ``utm`` invocations (issue 15), deterministic for a seed.

:func:`build` writes the input files (maps, PGMs, .npy stacks and sidecars, SDF worlds,
meshes, route, flight, pairs, vehicle and regulation files, FIFOs, directories where files
are expected) under a root folder and returns the cases: the arguments of one ``utm``
invocation, the exit statuses it may end with, and optionally a fault (a file-size limit that
makes writes fail like a full disk), a signal to send and a check of the files it leaves.

Groups (``case["group"]``): ``map_yaml``, ``map_file``, ``levels``, ``study``, ``pgm``, ``npy``,
``npy_sidecar``, ``npy_options``, ``sdf``, ``city``, ``cli_plan``, ``cli_simulate``,
``cli_compare``, ``cli_raster``, ``cli_view``, ``cli_paper``, ``routes``, ``flight``,
``pairs``, ``vehicle``, ``regulation``, ``output``, ``signal``, ``geodata`` (OpenStreetMap,
GeoJSON, GeoParquet), ``export`` (world export, plan --geojson), ``traffic``; and
``study_caps`` (study files past a cap), ``compare_folder`` and ``study_folder`` (folders
read back on ``--resume``/``--out``, damaged by class), ``engine`` (loopback servers that
are not Dask schedulers), ``traffic_inputs`` (demand and vertiport CSVs and values, by
field and class), ``geodata_meta`` (GeoJSON and GeoParquet metadata of the wrong type and
nesting, files of more buildings than a world may have) and ``lattice_cache`` (lattice
cache files damaged by class, read back by ``utm plan`` and ``utm traffic``).

Most input files are written by :func:`build`; the few that are large (the damaged copies
of a lattice cache) are written by :func:`prepare` for the cases that run.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import random
import shutil
import signal
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

Case = dict[str, Any]

#: Start and goal in the small maps world (20 x 20 m, levels 55 and 65 m).
S_OK, G_OK = "2.5,2.5,0", "17.5,17.5,0"
#: ... and in the small SDF world (0..100 m, one box in the middle).
S_SDF, G_SDF = "10,10,0", "90,90,0"

# A YAML document whose 9 aliases expand to 9^9 (387 million) strings.
_BOMB_DEFS = "\n".join(
    [f"{'a'}0: &l0 [lol, lol, lol, lol, lol, lol, lol, lol, lol]"]
    + [f"a{i}: &l{i} [" + ", ".join([f"*l{i - 1}"] * 9) + "]" for i in range(1, 9)])
BOMB_REF = "*l8"

#: Hostile numbers as text (CLI values).
NUMS = ["0", "-0", "-1", "1e-310", "1e-300", "1e-7", "0.001", "1e300", "1e308", "-1e308",
        "inf", "-inf", "nan", "1" * 5000, "abc", "", "2147483648", "-2147483649",
        "18446744073709551616", "1e6", "0x10", " 5 "]
#: Hostile integers as text.
INTS = ["0", "-1", "1", "3", "100000000", "2147483648", "99999999999999999999", "1e3", "abc",
        "", "nan", "1" * 5000]
#: Hostile YAML values (the text after ``key: ``).
YAML_VALUES = {
    "bomb": BOMB_REF, "deep": "[" * 100_000 + "]" * 100_000, "digits": "1" * 5000,
    "big": "1e300", "neg": "-1", "zero": "0", "nan": ".nan", "inf": ".inf", "str": "abc",
    "list": "[1, 2]", "null": "null", "map": "{a: 1}", "bool": "true", "hex": "0x1F",
    "recursive": "&r [*r]", "longstr": "x" * 200_000, "tiny": "1e-310",
}


# ----------------------------------------------------------------------------- files
def pgm_bytes(pixels: np.ndarray, maxval: int = 255) -> bytes:
    h, w = pixels.shape
    body = pixels.astype(">u2" if maxval > 255 else np.uint8).tobytes()
    return f"P5\n{w} {h}\n{maxval}\n".encode() + body


def map_yaml(image: str = "map55.pgm", extra: str = "", **fields: str) -> str:
    base = {"image": image, "resolution": "1.0", "origin": "[0.0, 0.0, 0.0]", "negate": "0",
            "occupied_thresh": "0.65", "free_thresh": "0.196"}
    base.update(fields)
    return (extra + "\n" if extra else "") + "".join(f"{k}: {v}\n" for k, v in base.items())


def _pixels() -> np.ndarray:
    px = np.full((20, 20), 254, np.uint8)
    px[8:12, 8:12] = 0
    return px


def write_maps(d: Path, yaml55: str | bytes | None = None, pgm55: bytes | None = None,
               levels: str | bytes | None = None) -> Path:
    """A maps folder with map55 and map65 (20 x 20 cells of 1 m, a block in the middle)."""
    d.mkdir(parents=True, exist_ok=True)
    for alt in (55, 65):
        (d / f"map{alt}.pgm").write_bytes(pgm_bytes(_pixels()))
        (d / f"map{alt}.yaml").write_text(map_yaml(f"map{alt}.pgm"))
    if yaml55 is not None:
        p = d / "map55.yaml"
        p.write_bytes(yaml55 if isinstance(yaml55, bytes) else yaml55.encode())
    if pgm55 is not None:
        (d / "map55.pgm").write_bytes(pgm55)
    if levels is not None:
        (d / "levels.yaml").write_bytes(levels if isinstance(levels, bytes) else levels.encode())
    return d


def npy_header(shape: str, descr: str = "|b1", fortran: str = "False") -> bytes:
    """A raw .npy v1.0 header (any text for the shape and dtype, even invalid ones)."""
    d = f"{{'descr': '{descr}', 'fortran_order': {fortran}, 'shape': {shape}, }}"
    pad = 64 - (10 + len(d) + 1) % 64
    hdr = (d + " " * pad + "\n").encode("latin-1")
    return b"\x93NUMPY\x01\x00" + len(hdr).to_bytes(2, "little") + hdr


def sdf_world(models: str, plugin: str | None = None) -> str:
    if plugin is None:
        plugin = ("<plugin name='gazebo_occupancy_map' filename='libgazebo_2Dmap_plugin.so'>"
                  "<map_size_x>100</map_size_x><map_size_y>100</map_size_y>"
                  "<init_robot_x>50</init_robot_x><init_robot_y>50</init_robot_y></plugin>")
    return f"<?xml version='1.0'?><sdf version='1.6'><world name='w'>{plugin}{models}</world></sdf>"


def box_model(size: str = "10 10 30", pose: str = "50 50 15 0 0 0", name: str = "b") -> str:
    return (f"<model name='{name}'><static>1</static><pose>{pose}</pose><link name='l'>"
            f"<collision name='c'><geometry><box><size>{size}</size></box></geometry>"
            "</collision></link></model>")


def geometry_model(geometry: str, pose: str = "50 50 15 0 0 0") -> str:
    return (f"<model name='g'><static>1</static><pose>{pose}</pose><link name='l'>"
            f"<collision name='c'><geometry>{geometry}</geometry></collision></link></model>")


def _fifo(p: Path) -> Path:
    p.parent.mkdir(parents=True, exist_ok=True)
    if not p.exists():
        os.mkfifo(p)
    return p


def _symlink(p: Path, target: str) -> Path:
    p.parent.mkdir(parents=True, exist_ok=True)
    if not p.is_symlink():
        p.symlink_to(target)
    return p


def _route(waypoints: Any, **kw: Any) -> dict[str, Any]:
    r = {"planner": "astar3d", "status": "solved", "length_m": 100.0, "time_ms": 1.0,
         "expansions": 10, "waypoints": waypoints, "margin_m": 0.0, "min_clearance_m": 1.0}
    r.update(kw)
    return r


FLIGHT_HEADER = "t,x,y,z,vx,vy,vz,qw,qx,qy,qz,p,q,r,u1,u2,u3,u4"


def _flight_rows(n: int = 5, scale: float = 1.0) -> str:
    rows = [",".join(str(v) for v in [0.1 * k, 2 + k * scale, 2 + k * scale, 1.0 * k,
                                      0, 0, 0, 1, 0, 0, 0, 0, 0, 0, 300, 300, 300, 300])
            for k in range(n)]
    return FLIGHT_HEADER + "\n" + "\n".join(rows) + "\n"


# ----------------------------------------------------------------------------- builder
class _Builder:
    def __init__(self, root: Path, seed: int) -> None:
        self.root = root
        self.files = root / "files"
        self.files.mkdir(parents=True, exist_ok=True)
        self.rng = random.Random(seed)
        self.cases: list[Case] = []
        self.n = 0
        self.maps_ok = write_maps(self.files / "maps_ok")
        self.sdf_ok = self.put("ok.world", sdf_world(box_model()))
        self.vehicle_ok = self.files / "vehicle_ok.yaml"
        from utm_toolkit.dynamics.quad import vehicle_template_path

        shutil.copy(vehicle_template_path(), self.vehicle_ok)

    def put(self, name: str, content: str | bytes) -> Path:
        p = self.files / name
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_bytes(content.encode() if isinstance(content, str) else content)
        return p

    def sparse(self, name: str, head: str | bytes, size: int) -> Path:
        """A file of ``size`` bytes: ``head`` then a hole (NUL bytes), made instantly."""
        p = self.put(name, head)
        with open(p, "r+b") as fh:
            fh.truncate(size)
        return p

    def add(self, group: str, argv: list[str], expect: tuple[int, ...] = (0, 2),
            prepare: Callable[[], Any] | None = None, **kw: Any) -> None:
        """A case; ``prepare`` writes its files when it is selected to run (:func:`prepare`),
        for inputs too large to write for every case of the corpus."""
        self.n += 1
        cid = f"{self.n:04d}-{group}"
        self.cases.append({"id": cid, "group": group, "argv": [str(a) for a in argv],
                           "expect": list(expect), **kw})
        if prepare is not None:
            _PREPARE[cid] = prepare


#: Case id -> what writes its files (see :meth:`_Builder.add`), for the last :func:`build`.
_PREPARE: dict[str, Callable[[], Any]] = {}


def _refused(name: str, *refused: str) -> tuple[int, ...]:
    """Exit 2 only, for the inputs the issue found *accepted silently* (negative levels, a
    PGM longer than its header, an empty SDF size, --repeats 0, ...) or that must be refused
    rather than half-handled (a 1e300 m cylinder); exit 0 or 2 for the others."""
    return (2,) if name in refused else (0, 2)


def _world_commands(src: str, *, planning: bool = True, grid: bool = True) -> list[list[str]]:
    cmds = [["world", "info", src]]
    if planning:
        s, g = (S_SDF, G_SDF) if src.endswith((".world", ".sdf")) else (S_OK, G_OK)
        cmds.append(["plan", "--world", src, "--start", s, "--goal", g, "--time-budget", "2"])
    if grid:
        cmds.append(["view", "--grid", src, "--png", "out.png"])
    return cmds


def _map_yaml_cases(b: _Builder) -> None:
    fields = ["image", "resolution", "origin", "negate", "mode", "occupied_thresh",
              "free_thresh"]
    for field in fields:
        values = dict(YAML_VALUES)
        if field == "image":
            fifo = _fifo(b.files / "fifo_image.pgm")
            values.update({"devzero": "/dev/zero", "passwd": "../../etc/passwd",
                           "abs_passwd": "/etc/passwd", "fifo": str(fifo),
                           "dir": str(b.files), "missing": "nope.pgm", "empty": "''",
                           "loop": "loop.pgm",
                           "self": "map55.yaml", "proc": "/proc/self/mem"})
        for name, v in values.items():
            extra = _BOMB_DEFS if v == BOMB_REF else ""
            d = write_maps(b.files / f"map_yaml_{field}_{name}",
                           yaml55=map_yaml(extra=extra, **{field: v}))
            if name == "loop":
                _symlink(d / "loop.pgm", str(d / "loop.pgm"))
            for argv in _world_commands(str(d), grid=False)[: 1 + (b.rng.random() < 0.5)]:
                b.add("map_yaml", argv)


def _map_file_cases(b: _Builder) -> None:
    good = map_yaml()
    variants: dict[str, bytes | str] = {
        "latin1": ("# caf\xe9\n" + good).encode("latin-1"),
        "utf16": good.encode("utf-16"),
        "empty": b"",
        "binary": bytes(b.rng.randrange(256) for _ in range(2000)),
        "huge": b"",
        "deep": "[" * 100_000 + "]" * 100_000,
        "recursive": "&a [*a]",
        "toplist": "- 1\n- 2\n",
        "dupkeys": good + "resolution: 2.0\n",
        "tabs": "image:\tmap55.pgm\n\tresolution: 1\n",
        "multidoc": good + "---\n" + good,
        "nul": good + "\x00",
        "pytag": "!!python/object/apply:os.system ['echo pwned']\n",
        "bomb_top": _BOMB_DEFS + "\nx: " + BOMB_REF + "\n",
        "longline": "image: " + "a" * 500_000 + "\n",
        "bom": b"\xef\xbb\xbf" + good.encode(),
    }
    for name, content in variants.items():
        d = write_maps(b.files / f"map_file_{name}", yaml55=content)
        if name == "huge":
            b.sparse(str((d / "map55.yaml").relative_to(b.files)), good, 3 << 20)
        for argv in _world_commands(str(d), grid=False):
            b.add("map_file", argv)
    specials = {
        "fifo": lambda d: _fifo(d / "map55.yaml"),
        "dir": lambda d: (d / "map55.yaml").mkdir(),
        "devzero": lambda d: _symlink(d / "map55.yaml", "/dev/zero"),
        "loop": lambda d: _symlink(d / "map55.yaml", str(d / "map55.yaml")),
        "pgm_fifo": lambda d: _fifo(d / "map55.pgm"),
        "pgm_devzero": lambda d: _symlink(d / "map55.pgm", "/dev/zero"),
        "pgm_dir": lambda d: (d / "map55.pgm").mkdir(),
    }
    for name, make in specials.items():
        d = b.files / f"map_special_{name}"
        d.mkdir(parents=True, exist_ok=True)
        (d / "map65.pgm").write_bytes(pgm_bytes(_pixels()))
        (d / "map65.yaml").write_text(map_yaml("map65.pgm"))
        if not name.startswith("pgm"):
            (d / "map55.pgm").write_bytes(pgm_bytes(_pixels()))
        else:
            (d / "map55.yaml").write_text(map_yaml())
        make(d)
        for argv in _world_commands(str(d), grid=False):
            b.add("map_file", argv)
        b.add("map_file", ["world", "info", str(d / "map55.yaml")])
        b.add("map_file", ["world", "info", str(d / "map55.pgm")])


def _levels_cases(b: _Builder) -> None:
    variants: dict[str, str | bytes] = {
        "scalar": "levels: 55\n", "negative": "levels: [-70, -10]\n",
        "neg_map": "levels: {map55.yaml: -70, map65.yaml: -10}\n",
        "bomb": _BOMB_DEFS + "\nlevels: " + BOMB_REF + "\n", "deep": "levels: " + YAML_VALUES["deep"],
        "latin1": "# \xe9\nlevels: [55, 65]\n".encode("latin-1"),
        "utf16": "levels: [55, 65]\n".encode("utf-16"), "big": "levels: [1e300, 1e301]\n",
        "digits": f"levels: [{'1' * 5000}, 2]\n", "nan": "levels: [.nan, 65]\n",
        "wrongcount": "levels: [55]\n", "strings": "levels: [a, b]\n", "equal": "levels: [55, 55]\n",
        "many": "levels: [" + ", ".join(str(i) for i in range(5000)) + "]\n",
        "range_huge": "levels: '0:1e9:1'\n", "map_unknown": "levels: {nope.yaml: 3}\n",
        "empty": "", "null": "levels: null\n", "recursive": "levels: &r [*r]\n",
        "mapping_list": "levels: {map55.yaml: [1], map65.yaml: 2}\n",
    }
    for name, content in variants.items():
        d = write_maps(b.files / f"levels_{name}", levels=content)
        for argv in _world_commands(str(d), grid=False):
            b.add("levels", argv, expect=_refused(name, "negative", "neg_map"))
    d = write_maps(b.files / "levels_fifo")
    _fifo(d / "levels.yaml")
    b.add("levels", ["world", "info", str(d)])
    d = write_maps(b.files / "levels_dir")
    (d / "levels.yaml").mkdir(exist_ok=True)
    b.add("levels", ["world", "info", str(d)])


def _pgm_cases(b: _Builder) -> None:
    px = _pixels()
    good = pgm_bytes(px)
    ascii_body = " ".join(str(v) for v in px.reshape(-1))
    variants = {
        "truncated": good[:-50], "header_only": b"P5\n20 20\n255\n",
        "extra_data": b"P5\n10 10\n255\n" + bytes(400),
        "ascii_40digit": f"P2\n20 20\n255\n{'9' * 40} ".encode() + ascii_body.encode(),
        "ascii_negative": b"P2\n20 20\n255\n-5 " + ascii_body.encode(),
        "ascii_above_max": b"P2\n20 20\n100\n" + ascii_body.encode(),
        "ascii_ok": b"P2\n20 20\n255\n" + ascii_body.encode(),
        "ascii_short": b"P2\n20 20\n255\n1 2 3",
        "ascii_words": b"P2\n20 20\n255\n" + b"x " * 400,
        "maxval0": b"P5\n20 20\n0\n" + px.tobytes(),
        "maxval_big": b"P5\n20 20\n70000\n" + px.tobytes(),
        "maxval_digits": b"P5\n20 20\n" + b"9" * 40 + b"\n" + px.tobytes(),
        "width0": b"P5\n0 20\n255\n", "width_neg": b"P5\n-5 20\n255\n" + px.tobytes(),
        "width_digits": b"P5\n" + b"9" * 40 + b" 20\n255\n" + px.tobytes(),
        "huge_dims": b"P5\n100000 100000\n255\n" + px.tobytes(),
        "magic": b"P7\n20 20\n255\n" + px.tobytes(), "p6": b"P6\n20 20\n255\n" + px.tobytes(),
        "comments": b"P5\n#c\n#c\n20 #x\n20\n#y\n255\n" + px.tobytes(),
        "empty": b"", "bits16": pgm_bytes(px.astype(np.uint16) * 200, 65535),
        "tiny": pgm_bytes(np.full((1, 1), 254, np.uint8)),
        "float_dims": b"P5\n20.5 20\n255\n" + px.tobytes(),
        "other_size": pgm_bytes(np.full((30, 30), 254, np.uint8)),
        "garbage": bytes(b.rng.randrange(256) for _ in range(600)),
    }
    for name, content in variants.items():
        d = write_maps(b.files / f"pgm_{name}", pgm55=content)
        for argv in _world_commands(str(d), grid=False):
            b.add("pgm", argv, expect=_refused(name, "extra_data"))
    b.add("pgm", ["world", "info", str(b.files / "pgm_ascii_ok" / "map55.pgm")])


def _npy_cases(b: _Builder) -> None:
    ok = np.zeros((2, 20, 20), bool)
    ok[:, 8:12, 8:12] = True
    side = "resolution: 1.0\norigin: [0.0, 0.0]\nlevels: [55, 65]\n"
    raw_ok = npy_header("(2, 20, 20)") + ok.tobytes()
    variants: dict[str, bytes] = {
        "truncated": raw_ok[:-100], "header_bigger": npy_header("(2, 20, 20)")[:40],
        "negative": npy_header("(-1, 20, 20)") + ok.tobytes(),
        "zero": npy_header("(0, 20, 20)"), "object": npy_header("(2, 20, 20)", "|O") + bytes(64),
        "huge_shape": npy_header("(100000, 100000, 100000)") + bytes(100),
        "digits_shape": npy_header(f"({'9' * 40}, 2, 2)") + bytes(100),
        "bad_magic": b"\x93NUMPX" + raw_ok[6:], "version3": b"\x93NUMPY\x03\x00" + raw_ok[8:],
        "garbage_header": b"\x93NUMPY\x01\x00\x20\x00" + b"{'x': __import__('os')}      \n",
        "complex": npy_header("(2, 20, 20)", "<c16") + bytes(2 * 400 * 16),
        "structured": npy_header("(2, 20, 20)", "[('a', '<i4')]") + bytes(2 * 400 * 4),
        "fortran": npy_header("(2, 20, 20)", fortran="True") + ok.tobytes(),
        "empty": b"", "text": b"hello",
        "unicode_dtype": npy_header("(2, 20, 20)", "<U4") + bytes(2 * 400 * 16),
        "shape_str": npy_header("'abc'") + bytes(10),
        "shape_float": npy_header("(2.5, 20, 20)") + bytes(10),
    }
    arrays = {
        "float_half": np.full((2, 20, 20), 0.5), "int2": np.full((2, 20, 20), 2, np.int64),
        "nan": np.full((2, 20, 20), np.nan), "dim4": np.zeros((1, 2, 20, 20), bool),
        "dim1": np.zeros(20, bool), "dim2": ok[0], "ok": ok, "ints01": ok.astype(np.int8),
        "big_endian": ok.astype(">i4"), "one_cell": np.zeros((2, 1, 1), bool),
    }
    for name, content in variants.items():
        p = b.put(f"npy_{name}/grid.npy", content)
        (p.parent / "grid.yaml").write_text(side)
        for argv in _world_commands(str(p), grid=False):
            b.add("npy", argv)
    for name, arr in arrays.items():
        p = b.files / f"npy_{name}" / "grid.npy"
        p.parent.mkdir(parents=True, exist_ok=True)
        np.save(p, arr)
        (p.parent / "grid.yaml").write_text(side)
        for argv in _world_commands(str(p), grid=False):
            b.add("npy", argv)
    sidecars: dict[str, str | bytes] = {
        "scalar_levels": "resolution: 1\norigin: [0, 0]\nlevels: 55\n",
        "neg_levels": "resolution: 1\norigin: [0, 0]\nlevels: [-70, -60]\n",
        "bomb": _BOMB_DEFS + "\nresolution: 1\norigin: [0, 0]\nlevels: " + BOMB_REF + "\n",
        "latin1": "# \xe9\nresolution: 1\norigin: [0, 0]\nlevels: [55, 65]\n".encode("latin-1"),
        "tiny_res": "resolution: 1e-310\norigin: [0, 0]\nlevels: [55, 65]\n",
        "digits_res": f"resolution: {'1' * 5000}\norigin: [0, 0]\nlevels: [55, 65]\n",
        "big_origin": "resolution: 1\norigin: [1e300, 0]\nlevels: [55, 65]\n",
        "str_origin": "resolution: 1\norigin: 'a,b'\nlevels: [55, 65]\n",
        "range_huge": "resolution: 1\norigin: [0, 0]\nlevels: '0:1e9:1'\n",
        "range_tiny": "resolution: 1\norigin: [0, 0]\nlevels: '55:115:1e-300'\n",
        "range_inf": "resolution: 1\norigin: [0, 0]\nlevels: '0:inf:1'\n",
        "many_levels": "resolution: 1\norigin: [0, 0]\nlevels: [" + ",".join(
            str(i) for i in range(3000)) + "]\n",
        "neg_res": "resolution: -1\norigin: [0, 0]\nlevels: [55, 65]\n",
        "deep": "resolution: " + YAML_VALUES["deep"],
        "list_top": "- 1\n", "str_levels": "resolution: 1\norigin: [0, 0]\nlevels: [a, b]\n",
        "levels_map": "resolution: 1\norigin: [0, 0]\nlevels: {a: 1}\n",
        "origin_1": "resolution: 1\norigin: [0]\nlevels: [55, 65]\n",
        "huge_res": "resolution: 1e300\norigin: [0, 0]\nlevels: [55, 65]\n",
    }
    for name, content in sidecars.items():
        p = b.files / f"npy_side_{name}" / "grid.npy"
        p.parent.mkdir(parents=True, exist_ok=True)
        np.save(p, ok)
        (p.parent / "grid.yaml").write_bytes(content if isinstance(content, bytes)
                                             else content.encode())
        for argv in _world_commands(str(p), grid=False):
            b.add("npy_sidecar", argv, expect=_refused(name, "neg_levels", "tiny_res"))
    for name, make in (("fifo", _fifo), ("dir", lambda q: q.mkdir(exist_ok=True))):
        p = b.files / f"npy_side_{name}" / "grid.npy"
        p.parent.mkdir(parents=True, exist_ok=True)
        np.save(p, ok)
        make(p.parent / "grid.yaml")
        b.add("npy_sidecar", ["world", "info", str(p)])
    bare = b.files / "npy_bare" / "grid.npy"
    bare.parent.mkdir(parents=True, exist_ok=True)
    np.save(bare, ok)
    opts = {"--resolution": NUMS, "--origin": [f"{v},0" for v in NUMS] + ["1,2,3,4", "a"],
            "--levels": ["0:1e9:1", "55:115:1e-300", "0:inf:1", "-70:-10:10", "a", "",
                         "55,55", "65,55", "1e300,1e301", "55:65:10", "55", "55:65:0",
                         "nan,65", "55:65:-10", ",", "55,,65"]}
    base = {"--resolution": "1", "--origin": "0,0", "--levels": "55,65"}
    for flag, values in opts.items():
        for v in values:
            kw = dict(base, **{flag: v})
            args = [x for k, val in kw.items() for x in (f"{k}={val}",)]
            b.add("npy_options", ["plan", "--world", str(bare), *args, "--start", S_OK,
                                  "--goal", G_OK], expect=_refused(v, "-70:-10:10", "1e-310"))


def _sdf_cases(b: _Builder) -> None:
    tri = b.put("mesh_tri.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    nanmesh = b.put("mesh_nan.obj", "v nan 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\n"
                                    "f 1 3 4\nf 2 3 4\n")
    bigmesh = b.put("mesh_big.obj", "v 1e300 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\n"
                                    "f 1 2 4\nf 1 3 4\nf 2 3 4\n")
    garbage = b.put("mesh_garbage.stl", bytes(b.rng.randrange(256) for _ in range(3000)))
    line = b.put("mesh_line.obj", "v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n")
    fifo_mesh = _fifo(b.files / "mesh_fifo.stl")
    nested = "".join(f"<model name='m{i}'>" for i in range(5000)) + box_model() + \
        "</model>" * 5000
    many = "".join(box_model("1 1 1", f"{(i % 90) + 5} {(i // 90) % 90 + 5} 0.5 0 0 0",
                             f"b{i}") for i in range(3000))
    bomb = ("<?xml version='1.0'?><!DOCTYPE lolz [<!ENTITY lol 'lol'>"
            + "".join(f"<!ENTITY lol{i} '" + f"&lol{i - 1};" * 10 + "'>" if i else
                      "<!ENTITY lol0 '&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;'>"
                      for i in range(10))
            + "]><sdf version='1.6'><world name='w'><model name='&lol9;'/></world></sdf>")
    xxe = ("<?xml version='1.0'?><!DOCTYPE x [<!ENTITY e SYSTEM 'file:///etc/passwd'>]>"
           "<sdf version='1.6'><world name='w'><model name='&e;'/></world></sdf>")

    def mesh(uri: str) -> str:
        return geometry_model(f"<mesh><uri>{uri}</uri></mesh>")

    variants: dict[str, str | bytes] = {
        "cyl_huge": sdf_world(geometry_model(
            "<cylinder><radius>1e300</radius><length>1e300</length></cylinder>")),
        "box_huge": sdf_world(box_model("1e300 1e300 1e300")),
        "pose_huge": sdf_world(box_model(pose="1e300 1e300 1e300 0 0 0")),
        "pose_nan": sdf_world(box_model(pose="nan 0 0 0 0 0")),
        "pose_rot_huge": sdf_world(box_model(pose="50 50 15 1e300 0 0")),
        "size_empty": sdf_world(box_model("")), "size_two": sdf_world(box_model("1 2")),
        "size_text": sdf_world(box_model("a b c")), "size_neg": sdf_world(box_model("-1 2 3")),
        "size_tiny": sdf_world(box_model("1e-310 1 1")),
        "sphere_huge": sdf_world(geometry_model("<sphere><radius>1e300</radius></sphere>")),
        "sphere_zero": sdf_world(geometry_model("<sphere><radius>0</radius></sphere>")),
        "mesh_tri": sdf_world(mesh(str(tri))), "mesh_nan": sdf_world(mesh(str(nanmesh))),
        "mesh_big": sdf_world(mesh(str(bigmesh))), "mesh_devzero": sdf_world(mesh("/dev/zero")),
        "mesh_fifo": sdf_world(mesh(str(fifo_mesh))), "mesh_missing": sdf_world(mesh("nope.stl")),
        "mesh_dir": sdf_world(mesh(str(b.files))), "mesh_garbage": sdf_world(mesh(str(garbage))),
        "mesh_line": sdf_world(mesh(str(line))),
        "nested5000": sdf_world(nested), "many3000": sdf_world(many),
        "bomb": bomb, "xxe": xxe, "malformed": "<sdf version='1.6'><world>",
        "latin1": sdf_world(box_model(name="caf\xe9")).encode("latin-1"),
        "utf16": sdf_world(box_model()).encode("utf-16"),
        "plugin_huge": sdf_world(box_model(), plugin=(
            "<plugin name='gazebo_occupancy_map' filename='x'><map_size_x>1e300</map_size_x>"
            "<map_size_y>1e300</map_size_y></plugin>")),
        "plugin_nan": sdf_world(box_model(), plugin=(
            "<plugin name='gazebo_occupancy_map' filename='x'><map_size_x>nan</map_size_x>"
            "</plugin>")),
        "plugin_neg": sdf_world(box_model(), plugin=(
            "<plugin name='gazebo_occupancy_map' filename='x'><map_size_x>-5</map_size_x>"
            "</plugin>")),
        "scale_huge": sdf_world(box_model() + "<state world_name='w'><model name='b'>"
                                "<scale>1e300 1e300 1e300</scale></model></state>"),
        "state_pose_huge": sdf_world(box_model() + "<state world_name='w'><model name='b'>"
                                     "<pose>1e300 0 0 0 0 0</pose></model></state>"),
        "no_name": sdf_world("<model><link name='l'/></model>"),
        "include": sdf_world("<include><uri>model://x</uri></include>"),
        "heightmap": sdf_world(geometry_model("<heightmap><uri>x.png</uri></heightmap>")),
        "empty": "",
        "digits": sdf_world(box_model(f"{'1' * 5000} 1 1")),
        "deep_xml": "<sdf version='1.6'>" + "<a>" * 100_000 + "</a>" * 100_000 + "</sdf>",
        "version": "<sdf version='9.9'><world name='w'/></sdf>",
        "ok_many_small": sdf_world("".join(box_model("2 2 10", f"{10 + 8 * i} 20 5 0 0 0",
                                                     f"b{i}") for i in range(10))),
    }
    for name, content in variants.items():
        p = b.put(f"sdf_{name}.world", content)
        cmds = _world_commands(str(p), grid=False)
        cmds.append(["world", "raster", str(p), "--out", "raster", "--levels", "55"])
        for argv in cmds:
            b.add("sdf", argv, timeout_s=60.0 if name.startswith("many") else 30.0,
                  expect=_refused(name, "size_empty", "cyl_huge", "box_huge", "pose_huge",
                                  "mesh_tri", "plugin_huge", "size_tiny"))
    huge = b.sparse("sdf_huge_file.world", sdf_world(box_model()), 70 << 20)
    b.add("sdf", ["world", "info", str(huge)])
    f = _fifo(b.files / "sdf_fifo.world")
    b.add("sdf", ["world", "info", str(f)])
    d = b.files / "sdf_dir.world"
    d.mkdir(exist_ok=True)
    b.add("sdf", ["world", "info", str(d)])
    z = _symlink(b.files / "sdf_devzero.world", "/dev/zero")
    b.add("sdf", ["plan", "--world", str(z), "--start", S_SDF, "--goal", G_SDF])


def _city_cases(b: _Builder) -> None:
    specs = ["city:-1", "city:1:1e9", "city:1:100000", "city:1:20000", "city:x", "city:1:inf",
             "city:1:nan", "city:1:-5", "city:1:0", "city:99999999999999999999999",
             "city:1:54", "city:1:1e-300", "city:", "city:1:2:3", "city:1.5", "city:0x10",
             f"city:1:{'1' * 5000}", "city:1: ", "city:1:300", "city:18446744073709551616",
             "city:1:1e6", "city:1:-inf", "city:-0", "city: 1"]
    for s in specs:
        b.add("city", ["world", "info", s])
        b.add("city", ["plan", "--world", s, "--start", "-96,-96,0", "--goal", "96,96,0",
                       "--time-budget", "2"])
        if b.rng.random() < 0.5:
            b.add("city", ["view", "--world", s, "--png", "out.png"])


def _cli_cases(b: _Builder) -> None:
    maps = str(b.maps_ok)
    plan = ["plan", "--world", maps, "--start", S_OK, "--goal", G_OK]
    float_flags = {"--margin": NUMS, "--time-budget": NUMS, "--resolution": NUMS[:8]}
    for flag, values in float_flags.items():
        for v in values:
            b.add("cli_plan", [*plan, f"{flag}={v}"])
    for flag in ("--seed", "--reduce", "--paper-inflation"):
        for v in INTS:
            b.add("cli_plan", [*plan, f"{flag}={v}"])
    for v in NUMS:
        b.add("cli_plan", ["plan", "--world", maps, f"--start={v},2.5,0", "--goal", G_OK])
        b.add("cli_plan", ["plan", "--world", maps, "--start", S_OK, f"--goal=17.5,17.5,{v}"])
        b.add("cli_plan", [*plan, "-o", f"weight={v}"])
        b.add("cli_plan", [*plan, f"--airspace=band:{v},100"])
        b.add("cli_plan", [*plan, "--planner", "rrtconnect", "-o", f"range={v}",
                           "--time-budget", "1"])
    for v in ["band:nan,inf", "band:-1e300,1e300", "band:1,1", "band:", "band:1", "bands",
              "band:50,1e300", "band:0,1e6", "band:60,60.000001"]:
        b.add("cli_plan", [*plan, f"--airspace={v}"])
    for p in ("astar3d", "astar2d", "thetastar", "rrtconnect", "aorrtc", "nope", "", "RRT"):
        b.add("cli_plan", [*plan, "--planner", p, "--time-budget", "1"])
    # simulate: a short route on the small maps
    sim = ["simulate", "--world", maps, "--start", S_OK, "--goal", G_OK]
    for flag, values in {"--dt": NUMS + ["0.005", "0.02"], "--cruise-speed": NUMS + ["0.01"],
                         "--gust": NUMS}.items():
        for v in values:
            b.add("cli_simulate", [*sim, f"{flag}={v}"], expect=(0, 1, 2), timeout_s=60.0)
    for v in NUMS[:14]:
        b.add("cli_simulate", [*sim, f"--wind={v},0,0"], expect=(0, 1, 2), timeout_s=60.0)
    # compare
    cmp_ = ["compare", "--world", maps, "--planners", "astar3d", "--no-figures",
            "--no-progress", "--out", "cmp"]
    for flag, values in {"--runs": INTS, "--pairs": INTS, "--seed": INTS}.items():
        for v in values:
            extra = [] if flag == "--pairs" else ["--pairs", "2"]
            b.add("cli_compare", [*cmp_, *extra, f"{flag}={v}"], timeout_s=60.0)
    for flag in ("--time-budget", "--margin"):
        for v in NUMS:
            b.add("cli_compare", [*cmp_, "--pairs", "2", f"{flag}={v}"], timeout_s=60.0)
    for v in ["astar3d,astar3d", ",", "astar3d:", "astar3d:weight", "astar3d:weight=x",
              "a" * 5000, "astar3d:heuristic=octile,astar2d:reduce=0", "rrt:range=-1"]:
        b.add("cli_compare", ["compare", "--world", maps, "--planners", v, "--pairs", "1",
                              "--out", "cmp", "--no-figures", "--no-progress"])
    # world raster
    ras = ["world", "raster", "city:1", "--out", "r"]
    for v in NUMS:
        b.add("cli_raster", [*ras, f"--resolution={v}"], timeout_s=60.0)
        b.add("cli_raster", [*ras, f"--margin={v}"], timeout_s=60.0)
        b.add("cli_raster", [*ras, f"--bounds={v},0,10,10"], timeout_s=60.0)
        b.add("cli_raster", [*ras, f"--bounds=0,0,{v},{v}"], timeout_s=60.0)
    for v in ["0:1e9:1", "55:115:1e-300", "0:inf:1", "-70:-10:10", "a", "", "55:55:1",
              "1e308:1e308:1", "0:10000:0.01", "55,65", "-5", "55:65:nan"]:
        b.add("cli_raster", [*ras, f"--levels={v}"], timeout_s=60.0,
              expect=_refused(v, "-70:-10:10", "0:1e9:1"))
    b.add("cli_raster", ["world", "raster", "city:1:20000", "--resolution", "0.1", "--out",
                         "r"], timeout_s=60.0)
    b.add("cli_raster", ["world", "raster", "city:1", "--resolution", "0.001", "--out", "r"])
    # view
    view = ["view", "--world", "city:1", "--png", "out.png"]
    for v in NUMS:
        b.add("cli_view", [*view, f"--margin={v}"], timeout_s=60.0)
    for v in INTS:
        b.add("cli_view", [*view, f"--max-faces={v}"], timeout_s=60.0)
    for v in ["-1", "70000", "abc", "99999999999999999999"]:
        b.add("cli_view", ["view", "--world", "city:1", f"--port={v}", "--png", "o.png"])
    # reproduce-paper
    for v in INTS:
        b.add("cli_paper", ["reproduce-paper", "--goals", "0,10", f"--repeats={v}"],
              expect=_refused(v, "0", "-1", "100000000"),
              timeout_s=60.0)
    for v in ["", ";", "a,b", "0,10;39,39", "40,40", "-1,0", "1e300,1", "0,10,3", "9" * 5000]:
        b.add("cli_paper", ["reproduce-paper", "--repeats", "1", f"--goals={v}"], timeout_s=60.0)


def _json_file_variants(b: _Builder, kind: str, valid: Any) -> dict[str, Path]:
    text = json.dumps(valid)
    out = {
        "ok": b.put(f"{kind}/ok.json", text),
        "utf16": b.put(f"{kind}/utf16.json", text.encode("utf-16")),
        "latin1": b.put(f"{kind}/latin1.json", (text[:-1] + ', "x\xe9"' + text[-1:]
                                                if text.endswith(("]", "}")) else text
                                                ).encode("latin-1")),
        "deep": b.put(f"{kind}/deep.json", "[" * 100_000 + "]" * 100_000),
        "digits": b.put(f"{kind}/digits.json", "[" + "1" * 5000 + "]"),
        "empty": b.put(f"{kind}/empty.json", ""),
        "garbage": b.put(f"{kind}/garbage.json", bytes(b.rng.randrange(256) for _ in range(999))),
        "huge": b.sparse(f"{kind}/huge.json", text, 300 << 20),
        "nan": b.put(f"{kind}/nan.json", text.replace("1.0", "NaN", 1)),
        "inf": b.put(f"{kind}/inf.json", text.replace("1.0", "1e400", 1)),
        "null": b.put(f"{kind}/null.json", "null"),
        "string": b.put(f"{kind}/string.json", '"abc"'),
        "wide": b.put(f"{kind}/wide.json", "[" + ",".join(["[]"] * 200_000) + "]"),
    }
    return out | _special_files(b, kind, ".json")


def _special_files(b: _Builder, kind: str, suffix: str) -> dict[str, Path]:
    """A FIFO, a link to /dev/zero and a folder, each named like a ``suffix`` file."""
    d = b.files / kind / f"dir{suffix}"
    d.mkdir(parents=True, exist_ok=True)
    return {"fifo": _fifo(b.files / kind / f"fifo{suffix}"),
            "devzero": _symlink(b.files / kind / f"devzero{suffix}", "/dev/zero"), "dir": d}


def _routes_cases(b: _Builder) -> None:
    wp = [[2.5, 2.5, 0.0], [2.5, 2.5, 55.0], [17.5, 17.5, 55.0], [17.5, 17.5, 0.0]]
    files = _json_file_variants(b, "routes", _route(wp))
    extra = {
        "huge_coord": [_route([[1e300, 0, 0], [0, 0, 0]])],
        "bad_shape": [_route([[1, 2], [3, 4]])], "missing": [{"status": "solved"}],
        "status": [_route(wp, status="great")], "empty_list": [],
        "wp_null": [_route(None)], "length_str": [_route(wp, length_m="long")],
        "exp_big": [_route(wp, expansions=1e400)], "nested": [_route([[[1, 2, 3]]])],
        "many_wp": [_route([[float(i % 20), 2.5, 55.0] for i in range(300_000)])],
        "bools": [_route([[True, False, True], [1, 2, 3]])],
        "strings": [_route([["1", "2", "3"], ["4", "5", "6"]])],
        "margin_nan": [_route(wp, margin_m=float("nan"))],
    }
    for name, doc in extra.items():
        files[name] = b.put(f"routes/{name}.json", json.dumps(doc))
    files["jsonl_broken"] = b.put("routes/r.jsonl", json.dumps(_route(wp)) + "\n{broken\n")
    files["jsonl_ok"] = b.put("routes/ok.jsonl", json.dumps(_route(wp)) + "\n")
    bad_dir = b.files / "routes" / "baddir"
    bad_dir.mkdir(parents=True, exist_ok=True)
    (bad_dir / "route.json").write_text("{nope")
    files["bad_dir"] = bad_dir
    for p in files.values():
        b.add("routes", ["view", "--routes", str(p), "--png", "out.png"], timeout_s=60.0)
        if b.rng.random() < 0.5:
            b.add("routes", ["view", "--routes", str(p), "--grid", str(b.maps_ok), "--html",
                             "out.html"], timeout_s=60.0)


def _flight_cases(b: _Builder) -> None:
    variants: dict[str, str | bytes] = {
        "ok": _flight_rows(), "utf16": _flight_rows().encode("utf-16"),
        "latin1": ("# \xe9\n" + _flight_rows()).encode("latin-1"),
        "binary": bytes(b.rng.randrange(256) for _ in range(2000)), "empty": "",
        "header_only": FLIGHT_HEADER + "\n", "one_row": _flight_rows(1),
        "backwards": FLIGHT_HEADER + "\n" + "\n".join(_flight_rows(3).splitlines()[:0:-1]),
        "huge_values": _flight_rows(5, 1e300), "nan": _flight_rows().replace("300", "nan"),
        "digits": _flight_rows().replace("300", "1" * 5000, 1),
        "no_t": "x,y,z\n1,2,3\n4,5,6\n", "ragged": FLIGHT_HEADER + "\n1,2,3\n",
        "words": FLIGHT_HEADER + "\n" + ",".join(["a"] * 18) + "\n",
        "many_cols": ",".join(f"c{i}" for i in range(100_000)) + "\n",
        "long_line": "t,x,y,z\n" + "1," * 1_000_000 + "\n",
        "zero_quat": _flight_rows().replace(",1,0,0,0,", ",0,0,0,0,"),
        "many_rows": FLIGHT_HEADER + "\n" + "\n".join(
            f"{k * 0.01},{2 + k * 1e-4},2.5,55," + "0,0,0,1,0,0,0,0,0,0,300,300,300,300"
            for k in range(100_000)) + "\n",
        "semicolons": _flight_rows().replace(",", ";"),
    }
    files = {k: b.put(f"flight/{k}.csv", v) for k, v in variants.items()}
    files["huge"] = b.sparse("flight/huge.csv", _flight_rows(), 600 << 20)
    files["fifo"] = _fifo(b.files / "flight" / "fifo.csv")
    files["devzero"] = _symlink(b.files / "flight" / "devzero.csv", "/dev/zero")
    files["dir"] = b.files / "flight"
    for name, p in files.items():
        b.add("flight", ["view", "--flight", str(p), "--png", "out.png"], timeout_s=60.0)
        if name in ("ok", "huge_values", "many_rows", "fifo", "utf16"):
            b.add("flight", ["view", "--flight", str(p), "--grid", str(b.maps_ok), "--html",
                             "out.html"], timeout_s=60.0)


def _pairs_cases(b: _Builder) -> None:
    files = _json_file_variants(b, "pairs", [[[2.5, 2.5, 0.0], [17.5, 17.5, 0.0]]])
    text = {"csv_ok": "2.5,2.5,0,17.5,17.5,0\n", "csv_short": "1,2,3\n",
            "csv_words": "a,b,c,d,e,f\n", "csv_huge": "1e300,0,0,0,0,0\n",
            "csv_nan": "nan,0,0,0,0,0\n", "csv_many": "2.5,2.5,0,17.5,17.5,0\n" * 200_000,
            "objects": json.dumps([{"start": [2.5, 2.5, 0]}]),
            "objects_ok": json.dumps([{"start": [2.5, 2.5, 0], "goal": [17.5, 17.5, 0]}]),
            "wrong_nesting": json.dumps([[1, 2, 3, 4, 5, 6]]),
            "csv_latin1": "# \xe9\n2.5,2.5,0,17.5,17.5,0\n".encode("latin-1"),
            "csv_utf16": "2.5,2.5,0,17.5,17.5,0\n".encode("utf-16")}
    for k, v in text.items():
        files[k] = b.put(f"pairs/{k}.txt", v)
    for _name, p in files.items():
        b.add("pairs", ["compare", "--world", str(b.maps_ok), "--planners", "astar3d",
                        "--pairs-file", str(p), "--out", "cmp", "--no-figures",
                        "--no-progress"], timeout_s=60.0)


def _yaml_file_variants(b: _Builder, kind: str, good: str) -> dict[str, Path]:
    v: dict[str, str | bytes] = {
        "ok": good, "bomb": _BOMB_DEFS + "\n" + good + "x: " + BOMB_REF + "\n",
        "deep": YAML_VALUES["deep"], "latin1": ("# \xe9\n" + good).encode("latin-1"),
        "utf16": good.encode("utf-16"), "empty": "", "list": "- 1\n", "recursive": "&a [*a]\n",
        "digits": good + f"zz: {'1' * 5000}\n",
        "binary": bytes(b.rng.randrange(256) for _ in range(999)),
        "pytag": "!!python/object/apply:os.system ['echo pwned']\n",
    }
    out = {k: b.put(f"{kind}/{k}.yaml", c) for k, c in v.items()}
    out["huge"] = b.sparse(f"{kind}/huge.yaml", good, 10 << 20)
    return out | _special_files(b, kind, ".yaml")


def _vehicle_cases(b: _Builder) -> None:
    good = b.vehicle_ok.read_text()
    files = _yaml_file_variants(b, "vehicle", good)
    for key, vals in {"mass_kg": ["1e300", ".nan", "-1", "abc", "1e-310", "[1]", "1" * 5000],
                      "arm_length_m": ["1e300", "0", ".inf"],
                      "rotor_speed_max_rad_s": ["1e300", "1e-300"]}.items():
        for i, val in enumerate(vals):
            lines = [f"{key}: {val}" if ln.startswith(f"{key}:") else ln
                     for ln in good.splitlines()]
            files[f"{key}_{i}"] = b.put(f"vehicle/{key}_{i}.yaml", "\n".join(lines) + "\n")
    for _name, p in files.items():
        b.add("vehicle", ["simulate", "--world", str(b.maps_ok), "--start", S_OK, "--goal",
                          G_OK, "--vehicle", str(p)], expect=(0, 1, 2), timeout_s=60.0)


def _regulation_cases(b: _Builder) -> None:
    from utm_toolkit.geometry.regulations import _builtin  # noqa: F401

    src = Path(__file__).resolve().parents[2] / "utm_toolkit" / "data" / "regulations.yaml"
    good = src.read_text(encoding="utf-8")
    files = _yaml_file_variants(b, "regulation", good)
    files["json_deep"] = b.put("regulation/deep.json", "[" * 100_000 + "]" * 100_000)
    files["json_digits"] = b.put("regulation/digits.json",
                                 '{"profiles": {"a": {"rules": [{"element": "x", "kinds": '
                                 '["building"], "distance": {"value": ' + "1" * 5000
                                 + ', "unit": "m"}}]}}}')
    files["json_huge_value"] = b.put("regulation/hugev.json",
                                     '{"profiles": {"a": {"rules": [{"element": "x", "kinds": '
                                     '["building"], "distance": {"value": 1e300, "unit": '
                                     '"m"}}]}}}')
    for _name, p in files.items():
        b.add("regulation", ["regulations", str(p)])
        b.add("regulation", ["plan", "--world", str(b.sdf_ok), "--start", S_SDF, "--goal",
                             G_SDF, "--regulation", str(p), "--time-budget", "2"],
              timeout_s=60.0)


def _output_cases(b: _Builder) -> None:
    a_file = b.put("out_existing_file", "x")
    a_dir = b.files / "out_existing_dir"
    a_dir.mkdir(exist_ok=True)
    # (path, whether a writer of files should get a suffix appended)
    paths = {"ok": ("o1", True), "file_as_dir": (str(a_file), False),
             "dir_as_file": (str(a_dir), False), "devfull": ("/dev/full", False),
             "devnull": ("/dev/null", False), "sys": ("/sys/utm-out/x", True),
             "proc": ("/proc/utm-out/x", True), "empty": ("", False),
             "negnum": ("-2147483649", True), "longname": ("n" * 300, True),
             "spaces": ("  ", False), "missing_parent": ("no/such/parent/x", True),
             "dot": (".", False), "fifo": (str(_fifo(b.files / "out_fifo")), False)}
    maps = str(b.maps_ok)
    writers: dict[str, tuple[Callable[[str], list[str]], str]] = {
        "simulate": (lambda p: ["simulate", "--world", maps, "--start", S_OK, "--goal", G_OK,
                                "--out", p], ""),
        "raster": (lambda p: ["world", "raster", "city:1", "--resolution", "2", "--out", p],
                   ""),
        "png": (lambda p: ["view", "--world", "city:1", "--png", p], ".png"),
        "html": (lambda p: ["view", "--grid", maps, "--html", p], ".html"),
        "paper": (lambda p: ["reproduce-paper", "--goals", "0,10", "--repeats", "1",
                             "--figures", p], ""),
        "compare": (lambda p: ["compare", "--world", maps, "--planners", "astar3d",
                               "--pairs", "2", "--no-progress", "--out", p], ""),
    }
    for wname, (make, suffix) in writers.items():
        folder = not suffix
        for pname, (p, add_suffix) in paths.items():
            ok = pname in ("ok", "negnum", "missing_parent" if folder else "file_as_dir") or (
                folder and pname in ("dir_as_file", "dot"))
            post = "ompl_db" if (wname, pname) == ("compare", "negnum") else "no_tmp"
            b.add("output", make(p + suffix if add_suffix else p),
                  expect=(0, 2) if ok else (2,), timeout_s=90.0, post=post)
        for fsize in (3000, 200_000):  # writes past fsize bytes fail, as on a full disk
            b.add("output", make(f"fault{suffix}"), expect=(2,) if fsize < 10_000 else (0, 2),
                  timeout_s=90.0, fsize=fsize, post="fault")


def _signal_cases(b: _Builder) -> None:
    maps = str(b.maps_ok)
    long_cmds: dict[str, tuple[list[str], dict[str, Any]]] = {
        "compare": (["compare", "--world", "city:1", "--planners", "astar3d,astar2d",
                     "--pairs", "40", "--runs", "50", "--out", "cmp", "--no-progress"],
                    {"when_lines": ["cmp/routes.jsonl", 3], "max_delay_s": 30.0}),
        "compare_ompl": (["compare", "--world", "city:1", "--planners", "rrtconnect,aorrtc",
                          "--pairs", "20", "--runs", "5", "--time-budget", "0.5", "--out",
                          "cmp", "--no-progress"],
                         {"when_lines": ["cmp/routes.jsonl", 2], "max_delay_s": 30.0}),
        "simulate": (["simulate", "--start", "-97.5,97.5,0", "--goal", "-47.5,97.5,0",
                      "--dt", "0.002", "--out", "sim"], {"delay_s": 2.0}),
        "serve": (["view", "--world", "city:1"], {"delay_s": 3.0}),
        "aorrtc": (["plan", "--world", "city:1", "--planner", "aorrtc", "--start",
                    "-96,-96,0", "--goal", "96,96,0", "--time-budget", "20"],
                   {"delay_s": 3.0}),
        "paper": (["reproduce-paper", "--repeats", "3", "--figures", "figs"],
                  {"delay_s": 2.0}),
        "raster": (["world", "raster", "city:1:2000", "--resolution", "0.5", "--out", "r"],
                   {"delay_s": 1.5}),
        "plan_maps": (["plan", "--world", maps, "--start", S_OK, "--goal", G_OK, "--planner",
                       "rrtstar", "--time-budget", "20"], {"delay_s": 2.0}),
    }
    for _name, (argv, trig) in long_cmds.items():
        for signum in (signal.SIGINT, signal.SIGTERM):
            b.add("signal", argv, expect=(0, 128 + signum), timeout_s=60.0,
                  signal=dict(trig, signum=int(signum)), post="signal")

def _lonlat_ring(x0: float, y0: float, x1: float, y1: float) -> list[list[float]]:
    """A rectangle near (60 N, 25 E), metres -> degrees (1e-5 deg ~ 1 m)."""
    pts = [(x0, y0), (x1, y0), (x1, y1), (x0, y1), (x0, y0)]
    return [[25.0 + x * 1.8e-5, 60.0 + y * 0.9e-5] for x, y in pts]


def _feature(props: dict[str, Any], ring: Any) -> dict[str, Any]:
    return {"type": "Feature", "properties": props,
            "geometry": {"type": "Polygon", "coordinates": [ring]}}


def _osm_xml(tags: str, lat: str = "60.0", lon: str = "25.0") -> str:
    nodes = "".join(f'<node id="{i + 1}" version="1" lat="{lat if i == 0 else 60.0 + i * 1e-4}" '
                    f'lon="{lon if i == 0 else 25.0 + (i % 2) * 2e-4}"/>' for i in range(4))
    return (f"<?xml version='1.0'?><osm version='0.6'>{nodes}<way id='1' version='1'>"
            + "".join(f"<nd ref='{k}'/>" for k in (1, 2, 4, 3, 1)) + f"{tags}</way></osm>")


def _geodata_cases(b: _Builder) -> None:
    ring = _lonlat_ring(0, 0, 20, 10)
    fc = {"type": "FeatureCollection", "features": [_feature({"height": 15}, ring)]}
    files: dict[str, Path] = {}
    gj = {
        "ok": fc,
        "height_huge": {"type": "FeatureCollection", "features": [_feature({"height": 1e300},
                                                                           ring)]},
        "height_neg": {"type": "FeatureCollection", "features": [_feature({"height": -5}, ring)]},
        "height_text": {"type": "FeatureCollection", "features": [_feature({"height": "abc"},
                                                                           ring)]},
        "levels_huge": {"type": "FeatureCollection", "features": [
            _feature({"building:levels": 1e9}, ring)]},
        "coords_huge": {"type": "FeatureCollection", "features": [
            _feature({}, [[1e300, 1e300], [0, 0], [1, 1], [1e300, 1e300]])]},
        "coords_out": {"type": "FeatureCollection", "features": [
            _feature({}, [[500, 95], [501, 95], [501, 96], [500, 95]])]},
        "many_vertices": {"type": "FeatureCollection", "features": [_feature({}, [
            [25.0 + 1e-3 * np.cos(t), 60.0 + 1e-3 * np.sin(t)]
            for t in np.linspace(0, 2 * np.pi, 200_000)])]},
        "not_geojson": {"type": "Nope"}, "list": [1, 2],
    }
    for name, doc in gj.items():
        files[f"gj_{name}"] = b.put(f"geo/{name}.geojson", json.dumps(doc))
    files["gj_deep"] = b.put("geo/deep.geojson", "[" * 100_000 + "]" * 100_000)
    files["gj_digits"] = b.put("geo/digits.geojson", json.dumps(fc).replace("15", "1" * 5000))
    files["gj_nan"] = b.put("geo/nan.geojson", json.dumps(fc).replace("15", "NaN"))
    files["gj_latin1"] = b.put("geo/latin1.geojson", json.dumps(
        {"type": "FeatureCollection", "features": [_feature({"name": "caf\xe9"}, ring)]},
        ensure_ascii=False).encode("latin-1"))
    files["gj_utf16"] = b.put("geo/utf16.geojson", json.dumps(fc).encode("utf-16"))
    files["gj_huge"] = b.sparse("geo/huge.geojson", json.dumps(fc), (1 << 30) + 10)
    files["gj_garbage"] = b.put("geo/garbage.geojson", bytes(b.rng.randrange(256)
                                                               for _ in range(500)))
    for name, tags in {"ok": "<tag k='building' v='yes'/><tag k='height' v='12'/>",
                       "height_huge": "<tag k='building' v='yes'/><tag k='height' v='1e300'/>",
                       "levels_huge": "<tag k='building' v='yes'/>"
                                      "<tag k='building:levels' v='1000000000'/>",
                       "height_words": "<tag k='building' v='yes'/><tag k='height' v='tall'/>",
                       }.items():
        files[f"osm_{name}"] = b.put(f"geo/{name}.osm", _osm_xml(tags))
    files["osm_latlon_huge"] = b.put("geo/latlon.osm", _osm_xml(
        "<tag k='building' v='yes'/>", lat="1e300", lon="nan"))
    files["osm_garbage"] = b.put("geo/garbage.osm.pbf", bytes(b.rng.randrange(256)
                                                              for _ in range(3000)))
    from utm_toolkit.geometry.loaders.osm import city_path

    pbf = city_path("helsinki").read_bytes()
    files["osm_truncated"] = b.put("geo/truncated.osm.pbf", pbf[: len(pbf) // 3])
    files["osm_empty"] = b.put("geo/empty.osm", "")
    files["pq_garbage"] = b.put("geo/garbage.parquet", bytes(b.rng.randrange(256)
                                                             for _ in range(3000)))
    files["pq_empty"] = b.put("geo/empty.parquet", b"")
    import pyarrow as pa
    import pyarrow.parquet as pq

    for name, geom in (("pq_bad_wkb", [b"\x01\x03garbage"]), ("pq_none", [None])):
        p = b.files / "geo" / f"{name}.parquet"
        pq.write_table(pa.table({"id": ["a"], "geometry": geom, "height": [1e300]}), p)
        files[name] = p
    files |= {f"sp_{k}": v for k, v in _special_files(b, "geo", ".geojson").items()}
    for name, p in files.items():
        b.add("geodata", ["world", "info", str(p)], timeout_s=60.0)
        if b.rng.random() < 0.5 or name.endswith("ok"):
            b.add("geodata", ["world", "export", str(p), "--sdf", "out.world"], timeout_s=60.0)
    for flag in ("--level-height", "--default-height"):
        for v in NUMS:
            b.add("geodata", ["world", "info", "helsinki", f"{flag}={v}"], timeout_s=60.0)
    for v in ["24.9,60.1,24.8", "24.9,60.1,24.8,60.2", "nan,nan,nan,nan", "0,0,1e300,1e300",
              "-200,-100,200,100", "24.94,60.16,24.95,60.17", "1,2,3,4", "", "a,b,c,d",
              "24.9,60.1,24.9000001,60.1000001"]:
        b.add("geodata", ["world", "info", "helsinki", f"--bbox={v}"], timeout_s=60.0)


_DEEP = "[" * 100_000 + "]" * 100_000
#: Values of the wrong type or size, by class, for any JSON member.
_JSON_VALUES: dict[str, Any] = {
    "number": 7, "float": 1.5, "string": "abc", "list": [1, 2], "empty_list": [],
    "mapping": {"a": 1}, "empty_mapping": {}, "null": None, "true": True,
    "long_string": "x" * 100_000, "digits": 10 ** 4000, "nested": [[[[[[[[1]]]]]]]],
}


def _json_text(doc: Any, deep: bool = False) -> str:
    """``doc`` as JSON; with ``deep``, its ``"@DEEP@"`` member nested 100 000 deep."""
    text = json.dumps(doc)
    return text.replace('"@DEEP@"', _DEEP) if deep else text


def _geoparquet(path: Path, geo: bytes | None, columns: dict[str, Any] | None = None,
                n: int = 1, spread: float = 2e-4) -> Path:
    """A GeoParquet file of ``n`` small boxes near (60 N, 25 E) ``spread`` degrees apart,
    with the raw ``geo`` metadata given (None: none)."""
    import pyarrow as pa
    import pyarrow.parquet as pq
    import shapely

    k = np.arange(n)
    x0 = 25.0 + (k % 1000) * spread
    y0 = 60.0 + (k // 1000) * spread
    boxes = shapely.box(x0, y0, x0 + spread / 3, y0 + spread / 3)
    cols: dict[str, Any] = {"id": [f"b{i}" for i in range(n)],
                            "geometry": list(shapely.to_wkb(boxes)), "height": [12.0] * n}
    cols.update(columns or {})
    table = pa.table(cols)
    if geo is not None:
        table = table.replace_schema_metadata({b"geo": geo})
    path.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(table, path)
    return path


def _geodata_meta_cases(b: _Builder) -> None:
    """Geodata whose metadata has the wrong type, size or nesting, by class: a GeoJSON
    ``crs``, ``type``, ``features``, feature and property members of each wrong kind; a
    GeoParquet ``geo`` document, its primary column, column spec, encoding and CRS of each
    wrong kind (and 100 000 deep); columns of unexpected types; and files of more buildings
    than a world may have (GeoJSON, GeoParquet, OpenStreetMap), with and without --bbox.
    Each ends in exit 0 or a one-line error, in seconds."""
    ring = _lonlat_ring(0, 0, 20, 10)
    feat = _feature({"height": 15}, ring)
    fc = {"type": "FeatureCollection", "features": [feat]}
    docs: dict[str, str] = {}

    def put_doc(name: str, doc: Any, deep: bool = False) -> None:
        docs[name] = _json_text(doc, deep)

    for name, v in [*_JSON_VALUES.items(), ("deep", "@DEEP@")]:
        deep = name == "deep"
        put_doc(f"crs_{name}", dict(fc, crs=v), deep)
        put_doc(f"crs_properties_{name}", dict(fc, crs={"type": "name", "properties": v}), deep)
        put_doc(f"crs_name_{name}", dict(fc, crs={"type": "name", "properties": {"name": v}}),
                deep)
        put_doc(f"type_{name}", dict(fc, type=v), deep)
        put_doc(f"features_{name}", dict(fc, features=v), deep)
        put_doc(f"feature_{name}", dict(fc, features=[v, feat]), deep)
        put_doc(f"properties_{name}", dict(fc, features=[dict(feat, properties=v)]), deep)
        put_doc(f"geometry_{name}", dict(fc, features=[dict(feat, geometry=v), feat]), deep)
        put_doc(f"geometry_type_{name}", dict(fc, features=[dict(feat, geometry={
            "type": v, "coordinates": [ring]}), feat]), deep)
        put_doc(f"coordinates_{name}", dict(fc, features=[dict(feat, geometry={
            "type": "Polygon", "coordinates": v}), feat]), deep)
        for key in ("height", "building:levels", "min_height", "utm:kinds", "utm:zone",
                    "@id", "building"):
            put_doc(f"prop_{key}_{name}", dict(fc, features=[_feature({key: v}, ring)]), deep)
        put_doc(f"id_{name}", dict(fc, features=[dict(feat, id=v)]), deep)
    put_doc("crs_projected", dict(fc, crs={"type": "name", "properties": {
        "name": "EPSG:3857"}}))
    put_doc("crs_link", dict(fc, crs={"type": "link", "properties": {"href": "x"}}))
    put_doc("kinds_unknown", dict(fc, features=[_feature({"utm:kinds": ["warp_core"]},
                                                        ring)]))
    put_doc("kinds_zone", dict(fc, features=[_feature({"utm:kinds": ["building"],
                                                       "utm:zone": True}, ring)]))
    for name, text in docs.items():
        p = b.put(f"geodata_meta/{name}.geojson", text)
        b.add("geodata_meta", ["world", "info", str(p)], timeout_s=60.0)
    # more buildings than a world may have: refused before any geometry is made
    many = 200_001
    k = np.arange(many)
    xs, ys = 25.0 + (k % 1000) * 2e-4, 60.0 + (k // 1000) * 1e-4
    with open(b.files / "geodata_meta" / "many.geojson", "w") as fh:
        fh.write('{"type": "FeatureCollection", "features": [')
        fh.write(",".join(
            f'{{"type": "Feature", "properties": {{}}, "geometry": {{"type": "Polygon", '
            f'"coordinates": [[[{x:.6f}, {y:.6f}], [{x + 5e-5:.6f}, {y:.6f}], '
            f'[{x + 5e-5:.6f}, {y + 5e-5:.6f}], [{x:.6f}, {y:.6f}]]]}}}}'
            for x, y in zip(xs.tolist(), ys.tolist(), strict=True)))
        fh.write("]}")
    many_gj = b.files / "geodata_meta" / "many.geojson"
    many_pq = _geoparquet(b.files / "geodata_meta" / "many.parquet", None, n=300_000)
    with open(b.files / "geodata_meta" / "many.osm", "w") as fh:
        fh.write("<?xml version='1.0'?><osm version='0.6'>")
        fh.write("".join(f'<node id="{i + 1}" version="1" lat="{y:.7f}" lon="{x:.7f}">'
                         '<tag k="building" v="yes"/></node>'
                         for i, (x, y) in enumerate(zip(xs.tolist(), ys.tolist(),
                                                        strict=True))))
        fh.write("</osm>")
    many_osm = b.files / "geodata_meta" / "many.osm"
    for p in (many_gj, many_pq, many_osm):
        b.add("geodata_meta", ["world", "info", str(p)], expect=(2,), timeout_s=60.0)
        b.add("geodata_meta", ["plan", "--world", str(p), "--start", "0,0,0", "--goal",
                               "50,50,0", "--time-budget", "1"], expect=(2,), timeout_s=60.0)
        # a box around a few hundred of them loads
        b.add("geodata_meta", ["world", "info", str(p), "--bbox", "25.0,60.0,25.004,60.002"],
              expect=(0,), timeout_s=60.0)
    # GeoParquet 'geo' metadata by class
    good = {"version": "1.0.0", "primary_column": "geometry",
            "columns": {"geometry": {"encoding": "WKB", "geometry_types": ["Polygon"]}}}
    geos: dict[str, bytes | None] = {"none": None, "ok": json.dumps(good).encode(),
                                     "not_json": b"{nope", "latin1": b'{"x": "\xe9"}',
                                     "deep": _DEEP.encode(), "empty": b"",
                                     "nan": b'{"primary_column": NaN}'}
    for name, v in [*_JSON_VALUES.items(), ("deep", "@DEEP@")]:
        def geo(doc: Any, deep: bool = name == "deep") -> bytes:
            return _json_text(doc, deep).encode()
        geos[f"top_{name}"] = geo(v)
        geos[f"primary_{name}"] = geo(dict(good, primary_column=v))
        geos[f"columns_{name}"] = geo(dict(good, columns=v))
        geos[f"spec_{name}"] = geo(dict(good, columns={"geometry": v}))
        geos[f"encoding_{name}"] = geo(dict(good, columns={"geometry": {"encoding": v}}))
        geos[f"crs_{name}"] = geo(dict(good, columns={"geometry": {"crs": v}}))
        geos[f"crs_id_{name}"] = geo(dict(good, columns={"geometry": {"crs": {"id": v}}}))
        geos[f"crs_code_{name}"] = geo(dict(good, columns={"geometry": {"crs": {
            "id": {"authority": v, "code": v}, "name": v}}}))
    geos |= {"no_primary": json.dumps({"columns": good["columns"]}).encode(),
             "no_columns": json.dumps({"primary_column": "geometry"}).encode(),
             "primary_elsewhere": json.dumps(dict(good, primary_column="other")).encode(),
             "primary_not_in_table": json.dumps(dict(good, primary_column="g2", columns={
                 "g2": {"encoding": "WKB"}})).encode(),
             "primary_height": json.dumps(dict(good, primary_column="height", columns={
                 "height": {"encoding": "WKB"}})).encode(),
             "wkt": json.dumps(dict(good, columns={"geometry": {"encoding": "WKT"}})).encode(),
             "crs_projected": json.dumps(dict(good, columns={"geometry": {"crs": {
                 "id": {"authority": "EPSG", "code": 3857}}}})).encode()}
    for name, g in geos.items():
        p = _geoparquet(b.files / "geodata_meta" / f"geo_{name}.parquet", g)
        b.add("geodata_meta", ["world", "info", str(p)], timeout_s=60.0)
    # columns of unexpected types
    import pyarrow as pa

    cols: dict[str, dict[str, Any]] = {
        "height_text": {"height": ["tall"]}, "height_list": {"height": [[1.0, 2.0]]},
        "height_bool": {"height": [True]}, "height_int_max": {"height": [2**63 - 1]},
        "height_inf": {"height": [float("inf")]}, "height_nan": {"height": [float("nan")]},
        "height_binary": {"height": [b"\x00\x01"]}, "height_struct": {"height": [{"a": 1}]},
        "id_binary": {"id": [b"\xff"]}, "id_long": {"id": ["i" * 100_000]},
        "id_null": {"id": pa.array([None], pa.string())},
        "class_int": {"class": [5]}, "class_list": {"class": [["a"]]},
        "building_id_int": {"building_id": [3]}, "underground_text": {"is_underground": ["yes"]},
        "num_floors_huge": {"num_floors": [10**18]}, "num_floors_neg": {"num_floors": [-5]},
        "min_height_over": {"min_height": [1e300]}, "geometry_int": {"geometry": [5]},
        "geometry_text": {"geometry": ["POLYGON((0 0, 1 0, 1 1, 0 0))"]},
        "geometry_null": {"geometry": pa.array([None], pa.binary())},
        "geometry_projected": {"geometry": [bytes.fromhex(
            "0103000000010000000400000000000000000000000000000000000000000000000088c34000"
            "00000000000000000000000088c34000000000000088c340000000000000000000000000000000"
            "00")]},
    }
    for name, c in cols.items():
        p = _geoparquet(b.files / "geodata_meta" / f"col_{name}.parquet", None, c)
        b.add("geodata_meta", ["world", "info", str(p)], timeout_s=60.0)


def _export_cases(b: _Builder) -> None:
    a_dir = b.files / "exp_dir"
    a_dir.mkdir(exist_ok=True)
    paths = {"ok": "e/x", "devfull": "/dev/full", "dir": str(a_dir), "empty": "",
             "sys": "/sys/utm-x/y", "long": "n" * 300, "fifo": str(_fifo(b.files / "exp_fifo"))}
    for pname, p in paths.items():
        expect = (0, 2) if pname == "ok" else (2,)
        for flag, suffix in (("--sdf", ".world"), ("--geojson", ".geojson"), ("--glb", ".glb")):
            target = p + suffix if pname in ("ok", "long", "sys") else p
            b.add("export", ["world", "export", "helsinki", f"{flag}={target}"], expect=expect,
                  timeout_s=60.0, post="no_tmp")
        b.add("export", ["plan", "--world", "helsinki", "--start", "0,0,0", "--goal",
                         "50,50,0", f"--geojson={p}.geojson" if pname == "ok" else
                         f"--geojson={p}"], expect=expect if pname != "ok" else (0, 2),
              timeout_s=60.0, post="no_tmp")
    for fsize in (3000, 200_000):
        for flag in ("--sdf", "--geojson", "--glb"):
            b.add("export", ["world", "export", "helsinki", f"{flag}=fault.out"],
                  expect=(2,) if fsize < 10_000 else (0, 2), timeout_s=60.0, fsize=fsize,
                  post="fault")


def _traffic_cases(b: _Builder) -> None:
    base = ["traffic", "--world", "city:1", "--flights", "4", "--vertiports", "6"]
    floats = {"--window": NUMS, "--vertiport-spacing": NUMS, "--margin": NUMS,
              "--max-delay": NUMS, "--cruise-speed": NUMS[:14], "--resolution": NUMS[:14]}
    for flag, values in floats.items():
        for v in values:
            b.add("traffic", [*base, f"{flag}={v}"], timeout_s=60.0)
    for flag in ("--flights", "--seed", "--intents"):
        for v in INTS:
            b.add("traffic", [t for t in base if t not in ("--flights", "4")] + (
                ["--flights", "4"] if flag != "--flights" else []) + [f"{flag}={v}"],
                timeout_s=60.0)
    for flag in ("--separation", "--allowance"):
        for v in [f"{x},10" for x in NUMS[:14]] + ["1", "1,2,3", ""]:
            b.add("traffic", [*base, f"{flag}={v}"], timeout_s=60.0)
    for v in ["0:1", "a:b", "0:0.5,0:0.5", "0:-1", "99999999999999999999:1", "0:nan", ""]:
        b.add("traffic", [*base, f"--priorities={v}"], timeout_s=60.0)
    for v in ["0", "-1", "100000000", "nan", "abc", str(b.files / "nope.csv")]:
        b.add("traffic", [*base[:-2], f"--vertiports={v}"], timeout_s=60.0)
    good = ("flight_id,start_x,start_y,goal_x,goal_y,requested_departure_s,priority\n"
            "f1,-96,-96,96,96,0,0\n")
    demands: dict[str, str | bytes] = {
        "ok": good, "utf16": good.encode("utf-16"), "latin1": ("# \xe9\n" + good).encode(
            "latin-1"), "empty": "", "binary": bytes(b.rng.randrange(256) for _ in range(999)),
        "huge_coords": good.replace("-96,-96", "1e300,1e300"),
        "nan": good.replace("-96,-96", "nan,nan"), "words": good.replace("-96", "abc"),
        "digits": good.replace(",0,0", "," + "1" * 5000 + ",0"),
        "departure_huge": good.replace(",0,0", ",1e300,0"),
        "many": good + "".join(f"f{i},-96,-96,96,96,{i},0\n" for i in range(2, 200_000)),
        "long_line": "flight_id," * 100_000 + "\n",
    }
    files = {k: b.put(f"traffic/{k}.csv", v) for k, v in demands.items()}
    files |= _special_files(b, "traffic", ".csv")
    files["huge"] = b.sparse("traffic/huge.csv", good, 300 << 20)
    for name, p in files.items():
        b.add("traffic", ["traffic", "--world", "city:1", "--demand", str(p)],
              timeout_s=60.0 if name != "many" else 90.0)
    a_file = b.put("traffic_out_file", "x")
    for pname, p in {"file": str(a_file), "sys": "/sys/utm-x", "empty": "", "devnull":
                     "/dev/null"}.items():
        b.add("traffic", [*base, "--out", p], expect=(2,), timeout_s=60.0, post="no_tmp")
        b.add("traffic", [*base, "--write-demand", p], expect=(2,) if pname != "file" else
              (0, 2), timeout_s=60.0, post="no_tmp")
        b.add("traffic", [*base, "--png", p], expect=(2,) if pname != "file" else (0, 2),
              timeout_s=60.0, post="no_tmp")
    for fsize in (3000, 200_000):
        b.add("traffic", [*base, "--out", "fault"], expect=(2,) if fsize < 10_000 else (0, 2),
              timeout_s=60.0, fsize=fsize, post="fault")


#: A valid demand row on ``city:1`` (two street corners), by column.
_DEMAND_ROW = {"flight_id": "f1", "start_x": "-96", "start_y": "-96", "goal_x": "96",
               "goal_y": "96", "requested_departure_s": "0", "priority": "0"}
#: Hostile CSV fields, by class (numbers past every limit, long text, CSV quoting).
_CSV_FIELDS = {
    "nan": "nan", "inf": "inf", "ninf": "-inf", "huge": "1e300", "nhuge": "-1e300",
    "max": "1e308", "over": "1e400", "tiny": "1e-310", "digits200": "1" * 200,
    "digits300": "1" * 300, "empty": "", "words": "abc", "hex": "0x10", "spaces": " 5 ",
    "negzero": "-0", "bigint": "99999999999999999999", "past_world": "1e6",
    "past_duration": "10000001", "neg": "-1", "half": "0.5", "prio_max": "1000",
    "prio_over": "1001", "quoted_newline": '"1\n2"', "quoted_comma": '"1,2"',
    "field_limit": '"' + "1" * 200_000 + '"', "at_cap": "1" * 256, "past_cap": "1" * 257,
    "unicode": "\u00fc\u4e2d", "quote": '"a""b"', "unclosed": '"abc',
}


def _csv(header: list[str], rows: list[list[str]]) -> str:
    return "".join(",".join(r) + "\n" for r in [header, *rows])


def _traffic_input_cases(b: _Builder) -> None:
    """`utm traffic` on demand and vertiport CSV files and values made wrong by class:
    every field of every column set to each hostile value, files of the wrong shape (ragged,
    missing, extra or repeated columns, blank, one field of a million commas, more rows than
    the caps), duplicate ids and names, weights and priority shares whose sums overflow,
    vertiport counts and spacings past the caps, absurd windows. Each ends in exit 0 or a
    one-line error, in seconds."""
    cols = list(_DEMAND_ROW)
    row = list(_DEMAND_ROW.values())
    demands: dict[str, str | bytes] = {}
    for c in cols:
        for name, v in _CSV_FIELDS.items():
            demands[f"{c}_{name}"] = _csv(cols, [[v if k == c else x
                                                  for k, x in _DEMAND_ROW.items()]])
    other = dict(_DEMAND_ROW, flight_id="f2", start_x="96", goal_x="-96")
    demands |= {
        "header_only": _csv(cols, []), "blank_rows": _csv(cols, [[""] * 7, row]) + "\n\n",
        "only_blank": _csv(cols, [[""] * 7]) + "\n" * 100,
        "dup_ids": _csv(cols, [row, row]),
        "dup_far": _csv(cols, [row] + [[f"g{i}", *row[1:]] for i in range(500)] + [row]),
        "dup_column": _csv([*cols, "priority"], [[*row, "0"]]),
        "missing_column": _csv(cols[:-1], [row[:-1]]), "extra_column": _csv(
            [*cols, "colour"], [[*row, "red"]]),
        "reordered": _csv(cols[::-1], [row[::-1]]), "short_row": _csv(cols, [row[:3]]),
        "long_row": _csv(cols, [[*row, "x", "y"]]), "ragged": _csv(cols, [row, row[:5],
                                                                          [*other.values()]]),
        "commas": "," * 1_000_000 + "\n", "header_commas": ",".join(cols) + "," * 100_000
        + "\n", "many_columns": _csv([f"c{i}" for i in range(5000)], []),
        "one_long_field": _csv(cols, [["x" * 5_000_000, *row[1:]]]),
        "crlf": _csv(cols, [row]).replace("\n", "\r\n"),
        "cr_only": _csv(cols, [row]).replace("\n", "\r"),
        "bom": "\ufeff" + _csv(cols, [row]), "same_start_goal": _csv(
            cols, [[*row[:3], "-96", "-96", *row[5:]]]),
        "in_building": _csv(cols, [["f1", "0", "0", *row[3:]]]),
        "past_world": _csv(cols, [["f1", "500", "500", *row[3:]]]),
        "too_many": _csv(cols, [[f"f{i}", *row[1:5], str(i % 900), "0"]
                                for i in range(100_001)]),
        "max_rows_ok": _csv(cols, [[f"f{i}", *row[1:]] for i in range(3)]),
        "quoted_header": _csv([f'"{c}"' for c in cols], [row]),
        "padded_header": _csv([f" {c} " for c in cols], [row]),
        "nul": _csv(cols, [row]) + "\x00",
    }
    for name, content in demands.items():
        p = b.put(f"traffic_inputs/demand_{name}.csv", content)
        b.add("traffic_inputs", ["traffic", "--world", "city:1", "--demand", str(p),
                                 "--strategy", "none"], timeout_s=60.0)
    ports = {"name": "A", "x": "-96", "y": "-96", "weight": "1"}
    pcols = list(ports)
    second = ["B", "96", "96", "1"]
    files: dict[str, str | bytes] = {}
    for c in pcols:
        for name, v in _CSV_FIELDS.items():
            files[f"{c}_{name}"] = _csv(pcols, [[v if k == c else x for k, x in ports.items()],
                                                second])
    for name, w in {"sum_overflow": "1e308", "cap": "1e12", "past_cap": "1e13",
                    "min": "1e-12", "past_min": "1e-13", "subnormal": "5e-324",
                    "zero": "0"}.items():
        files[f"weights_{name}"] = _csv(pcols, [["A", "-96", "-96", w], ["B", "96", "96", w],
                                                ["C", "-96", "96", "1"]])
    files |= {
        "no_weight": _csv(pcols[:3], [["A", "-96", "-96"], ["B", "96", "96"]]),
        "one": _csv(pcols, [["A", "-96", "-96", "1"]]), "header_only": _csv(pcols, []),
        "empty": "", "dup_names": _csv(pcols, [["A", "-96", "-96", "1"], ["A", "96", "96",
                                                                          "1"]]),
        "empty_name": _csv(pcols, [["", "-96", "-96", "1"], second]),
        "short_row": _csv(pcols, [["A", "1"], second]), "long_row": _csv(
            pcols, [["A", "-96", "-96", "1", "x"], second]),
        "missing_y": _csv(["name", "x"], [["A", "1"], ["B", "2"]]),
        "extra_column": _csv([*pcols, "height"], [["A", "1", "1", "1", "3"]]),
        "commas": "name,x,y\n" + "," * 1_000_000 + "\n",
        "too_many": _csv(pcols[:3], [[f"V{i}", str(-96 + i % 190), "-96"]
                                     for i in range(10_001)]),
        "at_cap_max_weights": _csv(pcols, [[f"V{i}", str(-96 + i % 190), str(-96 + 2 * (
            i // 190) % 190), "1e12"] for i in range(10_000)]),
        "outside_world": _csv(pcols, [["A", "500", "500", "1"], second]),
        "in_building": _csv(pcols, [["A", "0", "0", "1"], second]),
        "utf16": _csv(pcols, [["A", "-96", "-96", "1"], second]).encode("utf-16"),
    }
    for name, content in files.items():
        p = b.put(f"traffic_inputs/ports_{name}.csv", content)
        b.add("traffic_inputs", ["traffic", "--world", "city:1", "--vertiports", str(p),
                                 "--flights", "4", "--strategy", "none"], timeout_s=60.0)
    for p in _special_files(b, "traffic_inputs", ".csv").values():
        b.add("traffic_inputs", ["traffic", "--world", "city:1", "--vertiports", str(p),
                                 "--flights", "4"], expect=(2,), timeout_s=30.0)
    gen = ["traffic", "--world", "city:1", "--strategy", "none", "--flights", "4"]
    for n, spacing, expect in (("100000", "0", (2,)), ("10001", "0", (2,)),
                               ("10000", "0", (0, 2)), ("10000", "1", (0, 2)),
                               ("10000", "60", (2,)), ("5000", "1e-6", (0, 2)),
                               ("2", "1e5", (2,)), ("2", "1e300", (2,)), ("3", "nan", (2,)),
                               ("1e4", "0", (0, 2)), ("0x10", "0", (2,)),
                               ("9" * 5000, "0", (2,)), ("-5", "0", (2,)), ("2", "0", (0,))):
        b.add("traffic_inputs", [*gen, "--vertiports", n, "--vertiport-spacing", spacing],
              expect=expect, timeout_s=60.0)
    # the default 2 km city: 1.2 million cells of free ground to place pads on
    for n, spacing, expect in (("100000", "0", (2,)), ("10000", "60", (2,)),
                               ("10000", "0", (0,)), ("10000", "5", (0,))):
        b.add("traffic_inputs", ["traffic", "--world", "city:1:2000", "--strategy", "none",
                                 "--flights", "4", "--vertiports", n, "--vertiport-spacing",
                                 spacing], expect=expect, timeout_s=30.0)
    for pri, expect in (("0:1e308,1:1e308", (2,)), ("0:1e12,1:1e12", (0,)), ("0:1e13", (2,)),
                        ("0:5e-324", (0,)), ("0:0", (2,)), ("0:0,1:0", (2,)), ("1001:1", (2,)),
                        ("0:1," * 2000 + "0:1", (2,)), ("0:inf", (2,)), ("0:nan", (2,)),
                        ("0:-0", (2,)), ("0:1,0:1", (2,)), ("1000:1", (0,)),
                        (",".join(f"{i}:1e12" for i in range(1001)), (0,)),
                        (",".join(f"{i}:1" for i in range(1002)), (2,))):
        b.add("traffic_inputs", [*gen, "--vertiports", "4", f"--priorities={pri}"],
              expect=expect, timeout_s=60.0)
    for window in ("1e-300", "5e-324", "1e7", "10000001", "0"):
        for arrivals in ("uniform", "poisson"):
            b.add("traffic_inputs", [*gen, "--vertiports", "4", "--window", window,
                                     "--arrivals", arrivals], timeout_s=60.0,
                  expect=(2,) if window in ("10000001", "0") else (0, 2))


_STUDY = """\
study: corpus
kind: planners
worlds: [city:1:200]
planners: [astar3d]
grid: {margin_m: [2]}
pairs: 2
seed: 0
"""


def _study_cases(b: _Builder) -> None:
    """`utm sweep` and `utm compare` on the engine: hostile study files and values, all
    pointed at a scheduler that does not answer so no cluster starts (the valid file ends
    in the one-line unreachable-scheduler error)."""
    files = _yaml_file_variants(b, "study", _STUDY)
    for key, vals in {"pairs": ["1e300", "-1", "0", "1" * 5000, "abc", "[]"],
                      "seed": [".nan", "-5", "1e400"], "worlds": ["[]", "city:1:1e9", "7"],
                      "planners": ["[]", "[rrtconect]", "[{name: astar3d, options: {x: 1}}]"],
                      "grid": ["{}", "{margin_m: []}", "{margin_m: [1e300]}",
                               "{airspace: [band:100,40]}"]}.items():
        for i, val in enumerate(vals):
            lines = [f"{key}: {val}" if ln.startswith(f"{key}:") else ln
                     for ln in _STUDY.splitlines()]
            files[f"{key}_{i}"] = b.put(f"study/{key}_{i}.yaml", "\n".join(lines) + "\n")
    dead = ["--scheduler", "tcp://127.0.0.1:9", "--connect-timeout", "1"]
    for name, p in files.items():
        b.add("study", ["sweep", str(p), "--out", f"sweep-{name}", *dead], expect=(2,),
              timeout_s=60.0)
    base = ["compare", "--world", "city:1:200", "--planners", "astar3d", "--pairs", "2",
            "--no-figures", "--no-progress"]
    for i, extra in enumerate([["--workers", "0"], ["--workers", "-3"], ["--workers", "1e9"],
                               ["--workers", "100000"], ["--scheduler", "udp://x:1"],
                               ["--scheduler", "tcp://127.0.0.1:99999"],
                               ["--scheduler", "tcp://[::1"], dead,
                               [*dead[:2], "--connect-timeout", "1e300"],
                               [*dead[:2], "--connect-timeout", "nan"]]):
        b.add("study", [*base, "--out", f"engine-{i}", *extra], expect=(2,), timeout_s=60.0)


# ----------------------------------------------------------------------------- folders, studies, engine
#: A study that the study check accepts; its variants below each break one cap.
_TRAFFIC_STUDY = """\
study: corpus-traffic
kind: traffic
worlds: [city:1:200]
strategies: [none]
grid: {flights: [4], margin_m: [2]}
demand: {window_s: 300, vertiports: 4}
"""
_DEAD = ["--scheduler", "tcp://127.0.0.1:9", "--connect-timeout", "1"]


def _numbers_1(n: int) -> str:
    return "[" + ", ".join(str(i) for i in range(1, n + 1)) + "]"


def _study_caps_cases(b: _Builder) -> None:
    """Study files that break a cap by class: grids of too many cells (any pair of axes),
    studies of too many runs, priority keys and shares that are not finite integers and
    bounded numbers, budgets and durations past the documented limits, world options out
    of range, too many configurations. Every one is refused by the study check (exit 2)
    before any world loads, whatever the engine."""
    variants: dict[str, tuple[str, str, str]] = {}  # name -> (base, old, new)
    big = _numbers_1(1000)
    for axes in (("margin_m", "airspace"), ("margin_m", "regulation"),
                 ("airspace", "regulation")):
        vals = {"margin_m": big, "airspace": "[levels" + ", levels" * 999 + "]",
                "regulation": "[" + ", ".join(["null"] * 1000) + "]"}
        grid = "{" + ", ".join(f"{a}: {vals[a]}" for a in axes) + "}"
        variants[f"cells_{'_'.join(axes)}"] = (_STUDY, "grid: {margin_m: [2]}", f"grid: {grid}")
    variants["cells_traffic_flights_margins"] = (
        _TRAFFIC_STUDY, "grid: {flights: [4], margin_m: [2]}",
        f"grid: {{flights: {big}, margin_m: {big}}}")
    variants["cells_traffic_separations"] = (
        _TRAFFIC_STUDY, "grid: {flights: [4], margin_m: [2]}",
        "grid: {flights: " + big + ", separation: [" + ", ".join(
            f"[{30 + i}, 10]" for i in range(1000)) + "]}")
    variants["cells_worlds"] = (_STUDY, "worlds: [city:1:200]", "worlds: [" + ", ".join(
        f"{{source: city:1:200, name: w{i}}}" for i in range(200)) + "]\ngrid: {margin_m: "
        + _numbers_1(100) + "}")
    for name, (old, new) in {"runs_pairs": ("pairs: 2", "pairs: 100000\nruns: 20"),
                             "runs_reps": ("seed: 0", "seed: 0\nruns: 10000\n"
                                           "grid: {margin_m: " + _numbers_1(200) + "}"),
                             }.items():
        variants[name] = (_STUDY.replace("grid: {margin_m: [2]}\n", "") if name == "runs_reps"
                          else _STUDY, old, new)
    variants["runs_traffic"] = (_TRAFFIC_STUDY, "grid: {flights: [4], margin_m: [2]}",
                                f"grid: {{flights: {big}}}\nruns: 1001")
    for i, key in enumerate([".inf", "-.inf", ".nan", "-1", "1001", "1.5", "abc", "1e300",
                             "99999999999999999999999", "'1' ", "null", "true"]):
        variants[f"priority_key_{i}"] = (_TRAFFIC_STUDY, "vertiports: 4",
                                         f"vertiports: 4, priorities: {{{key}: 0.5}}")
    for i, share in enumerate([".inf", ".nan", "-1", "1.0e+308", "1.0e+13", "abc", "[1]",
                               "0"]):
        variants[f"priority_share_{i}"] = (_TRAFFIC_STUDY, "vertiports: 4",
                                           f"vertiports: 4, priorities: {{0: {share}, 1: "
                                           f"{share}}}")
    for i, v in enumerate(["86400.5", "1.0e+300", ".inf", "0", "-1", ".nan", "1" * 400]):
        variants[f"time_budget_{i}"] = (_STUDY, "seed: 0", f"seed: 0\ntime_budget_s: {v}")
    for key, vals in {"window_s": ["1.0e+300", ".inf", "10000001", "0"],
                      "vertiport_spacing_m": ["1.0e+300", "-1"]}.items():
        for i, v in enumerate(vals):
            variants[f"{key}_{i}"] = (_TRAFFIC_STUDY, "vertiports: 4",
                                      f"vertiports: 4, {key}: {v}")
    for key, vals in {"max_delay_s": ["1.0e+300", ".inf", "-1"],
                      "cruise_speed_m_s": ["1.0e-300", "1.0e+300", "0"],
                      "resolution_m": ["1.0e-6", "1.0e+300", "-1"]}.items():
        for i, v in enumerate(vals):
            variants[f"{key}_{i}"] = (_TRAFFIC_STUDY, "strategies: [none]",
                                      f"strategies: [none]\n{key}: {v}")
    for i, (k, v) in enumerate([("resolution_m", "1.0e+300"), ("origin", "[1.0e+300, 0]"),
                                ("levels", "[55, 1.0e+300]"), ("levels", _numbers_1(1001)),
                                ("level_height_m", ".inf"), ("default_height_m", "1.0e+300")]):
        variants[f"world_{k}_{i}"] = (_STUDY, "worlds: [city:1:200]",
                                      f"worlds: [{{source: city:1:200, {k}: {v}}}]")
    variants["many_planners"] = (_STUDY, "planners: [astar3d]", "planners: ["
                                 + ", ".join(f"{{name: astar3d, options: {{weight: {1 + i}}}}}"
                                             for i in range(1001)) + "]")
    variants["many_strategies"] = (_TRAFFIC_STUDY, "strategies: [none]",
                                   "strategies: [" + "none, " * 1000 + "none]")
    variants["margin_huge"] = (_STUDY, "grid: {margin_m: [2]}", "grid: {margin_m: [1.0e+300]}")
    for name, (base, old, new) in variants.items():
        assert old in base, name
        p = b.put(f"study_caps/{name}.yaml", base.replace(old, new))
        b.add("study_caps", ["sweep", str(p), "--out", f"sweep-{name}", *_DEAD], expect=(2,),
              timeout_s=60.0)


def _json_damage(good: dict[str, Any], deep_key: str) -> dict[str, str | bytes]:
    """Ways a JSON document of ours can be wrong, by class."""
    text = json.dumps(good)
    return {
        "empty": "", "garbage": bytes(range(256)) * 4, "utf16": text.encode("utf-16"),
        "latin1": text[:-1].encode() + b', "x": "\xe9"}', "nul": text + "\x00",
        "list": "[1, 2]", "number": "7", "null": "null", "string": '"abc"',
        "deep": "[" * 100_000 + "]" * 100_000,
        "deep_field": json.dumps({**good, deep_key: None}).replace(
            "null", "[" * 100_000 + "]" * 100_000),
        "digits": text[:-1] + ', "x": ' + "1" * 5000 + "}",
        "nan": json.dumps({**good, deep_key: float("nan")}),
        "truncated": text[: len(text) // 2],
    }


def _folder_specials(d: Path, name: str) -> dict[str, Callable[[], Any]]:
    """The entry ``name`` of folder ``d`` replaced by a special file, by class."""
    p = d / name

    def replace(make: Callable[[], Any]) -> Callable[[], Any]:
        def go() -> Any:
            if p.is_dir() and not p.is_symlink():
                shutil.rmtree(p)
            elif p.exists() or p.is_symlink():
                p.unlink()
            return make()
        return go

    return {"fifo": replace(lambda: os.mkfifo(p)),
            "devzero": replace(lambda: p.symlink_to("/dev/zero")),
            "dir": replace(lambda: p.mkdir()),
            "loop": replace(lambda: p.symlink_to(p)),
            "huge": replace(lambda: _sparse_at(p, 3 << 30))}


def _sparse_at(p: Path, size: int) -> None:
    with open(p, "wb") as fh:
        fh.write(b'{"format": ')
        fh.truncate(size)


def _made_folder(b: _Builder, kind: str, argv: list[str]) -> Path:
    """A real folder of ``kind`` made once in this process: ``utm compare`` run with
    ``argv``, or the study file ``argv[1]`` run task by task without a cluster (what the
    engine's workers would run)."""
    import io

    from utm_toolkit.cli import main

    d = b.files / f"made_{kind}"
    if (d / ("manifest.json" if kind == "compare" else "study.json")).exists():
        return d
    if kind == "compare":
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
            status = main([*argv, "--out", str(d)])
        assert status == 0, "could not make the corpus's comparison folder"
        return d
    from utm_toolkit.studies import run as study_run
    from utm_toolkit.studies.plan import plan_planner_study, planner_cells
    from utm_toolkit.studies.spec import load_study
    from utm_toolkit.studies.store import ResultStore
    from utm_toolkit.studies.tables import part_table
    from utm_toolkit.studies.tasks import run_planner_batch

    study = load_study(argv[1])
    store = ResultStore.open(d, study, resume=False)
    sources = [w.load() for w in study.worlds]
    plan = plan_planner_study(study, planner_cells(study, sources), 1)  # type: ignore[arg-type]
    store.start(study, plan, {"workers": 0})
    for t in plan.tasks:
        batch = study_run._planner_batch(study, plan, t)  # type: ignore[arg-type]
        rows = run_planner_batch(batch, sources[t.world].world, sources[t.world].grid,
                                 lambda _out: None)
        store.finish_task(t.id, part_table(plan, rows))
    store.close()
    store.mark_complete(study_run._write_final(store, study, plan, False)[3])
    return d


def _copy(src: Path, dst: Path, complete: bool | None = None) -> Path:
    if dst.exists():
        shutil.rmtree(dst)
    shutil.copytree(src, dst, symlinks=True)
    m = dst / ("manifest.json" if (dst / "manifest.json").exists() else "study.json")
    if complete is not None:
        doc = json.loads(m.read_text())
        doc["complete"] = complete
        m.write_text(json.dumps(doc))
    return dst


def _line_damage(line: dict[str, Any]) -> dict[str, Any]:
    """One run's line made wrong, by class (each a dict or a raw line)."""
    out: dict[str, Any] = {}
    for k in ("scenario", "config", "run", "seed", "status", "time_ms", "waypoints",
              "options"):
        out[f"missing_{k}"] = {kk: v for kk, v in line.items() if kk != k}
    for k, vals in {"run": [float("inf"), -1, "0", 1.5, 10**30, True, None],
                    "seed": [-1, 2**40, "x"], "status": ["great", 1, None],
                    "time_ms": [float("nan"), 1e400, -1.0, "fast", 1e300],
                    "length_m": [float("inf"), -5.0, "long"],
                    "waypoints": ["abc", [[1, 2]], [[1e300, 0, 0]], [[[1, 2, 3]]],
                                  [["a", "b", "c"]]],
                    "options": [[1, 2], "x", 7], "scenario": [7, None, ["a"]],
                    "expansions": [-1, 1.5, "many"], "min_clearance_m": ["x", [1]]}.items():
        for i, v in enumerate(vals):
            out[f"{k}_{i}"] = dict(line, **{k: v})
    out["deep"] = "[" * 100_000 + "]" * 100_000
    out["not_json"] = '{"scenario": broken}'
    out["list"] = "[1, 2, 3]"
    out["huge_line"] = json.dumps(dict(line, message="m" * (70 << 20)))
    return out


def _compare_folder_cases(b: _Builder) -> None:
    """`utm compare --resume/--out/--overwrite` on comparison folders damaged by class: the
    manifest (special files, JSON of the wrong kind or shape), the run log (special files,
    lines of the wrong shape in the middle), the folder's own entries of the wrong kind."""
    argv = ["compare", "--world", str(b.maps_ok), "--planners", "astar3d", "--pairs", "2",
            "--runs", "2", "--no-figures", "--no-progress"]
    made = _made_folder(b, "compare", argv)
    manifest = json.loads((made / "manifest.json").read_text())
    lines = (made / "routes.jsonl").read_text().splitlines()
    root = b.files / "compare_folder"
    root.mkdir(exist_ok=True)
    n = 0

    def case(name: str, damage: Callable[[Path], Any], resume: bool = True,
             expect: tuple[int, ...] = (2,), overwrite: bool = False) -> None:
        nonlocal n
        n += 1
        d = _copy(made, root / f"{n:03d}_{name}", complete=False if resume else None)
        damage(d)
        extra = ["--resume"] if resume else ["--overwrite"] if overwrite else []
        b.add("compare_folder", [*argv, "--out", str(d), *extra], expect=expect,
              timeout_s=60.0, post="no_tmp")

    def write(rel: str, content: str | bytes) -> Callable[[Path], Any]:
        return lambda d: (d / rel).write_bytes(content if isinstance(content, bytes)
                                               else content.encode())

    for name, content in _json_damage(manifest, "spec").items():
        case(f"manifest_{name}", write("manifest.json", content))
    for key, vals in {"spec": [7, [1, 2], "x"], "complete": ["no", 1, None],
                      "runs_done": [float("inf"), -1, "3", 1e400],
                      "runs_total": [None, 10**30], "format": ["utm-compare/2", 1],
                      "created": [5]}.items():
        for i, v in enumerate(vals):
            case(f"manifest_{key}_{i}", write("manifest.json", json.dumps(dict(manifest,
                                                                                 **{key: v}))))
    for key in ("runs_done", "runs_total", "complete", "created", "format"):
        case(f"manifest_no_{key}", write("manifest.json", json.dumps(
            {k: v for k, v in manifest.items() if k != key})))
    for rel in ("manifest.json", "routes.jsonl"):
        for kind, _ in _folder_specials(made, rel).items():
            case(f"{rel}_{kind}", lambda d, rel=rel, kind=kind: _folder_specials(d, rel)[kind]())
    for name, bad in _line_damage(json.loads(lines[0])).items():
        text = bad if isinstance(bad, str) else json.dumps(bad)
        case(f"line_{name}", write("routes.jsonl", "\n".join([lines[0], text, *lines[1:]])
                                   + "\n"))
    case("line_cut_last", write("routes.jsonl", "\n".join(lines) + "\n" + lines[0][:20]),
         expect=(0,))
    case("complete_new", lambda d: None, resume=False, expect=(2,))
    case("complete_resume", lambda d: _copy(made, d), expect=(0,))
    case("complete_missing_runs", lambda d: (_copy(made, d), write("routes.jsonl",
                                             lines[0] + "\n")(d)))
    for rel in ("figures", "ompl", "results.csv"):
        for kind in ("fifo", "devzero", "loop"):
            case(f"{rel}_{kind}", lambda d, rel=rel, kind=kind: _folder_specials(d, rel)[kind]())
    case("stray_file", write("notes.txt", "mine"), resume=False, overwrite=True)
    for kind in ("fifo", "dir", "devzero"):
        case(f"overwrite_{kind}", lambda d, kind=kind: _folder_specials(
            d, "routes.jsonl")[kind](), resume=False, overwrite=True, expect=(0, 2))


def _study_folder_cases(b: _Builder) -> None:
    """`utm sweep --resume/--out` on study folders damaged by class: the manifest, the
    journals and Parquet parts of the tasks, failures.jsonl, stray or special entries."""
    study = b.put("study_folder/study.yaml", _STUDY + "batch: 1\nruns: 2\n")
    argv = ["sweep", str(study), "--workers", "1", "--no-figures", "--no-progress"]
    made = _made_folder(b, "study", argv)
    manifest = json.loads((made / "study.json").read_text())
    root = b.files / "study_folder"
    parts = sorted((made / "runs").glob("task=*"))
    n = 0

    def case(name: str, damage: Callable[[Path], Any], expect: tuple[int, ...] = (2,),
             extra: tuple[str, ...] = ("--resume",)) -> None:
        nonlocal n
        n += 1
        d = _copy(made, root / f"{n:03d}_{name}", complete=False)
        damage(d)
        b.add("study_folder", [*argv[:2], "--out", str(d), *_DEAD, "--no-progress",
                               *extra], expect=expect, timeout_s=60.0, post="no_tmp")

    def write(rel: str, content: str | bytes) -> Callable[[Path], Any]:
        return lambda d: (d / rel).write_bytes(content if isinstance(content, bytes)
                                               else content.encode())

    for name, content in _json_damage(manifest, "plan").items():
        case(f"manifest_{name}", write("study.json", content))
    for key, vals in {"spec": [7, [1]], "plan": ["x", [1], {"digest": 1}],
                      "fingerprint": [1, None], "kind": ["other", 3],
                      "complete": ["yes"], "tasks_done": [float("inf"), -1]}.items():
        for i, v in enumerate(vals):
            case(f"manifest_{key}_{i}", write("study.json", json.dumps(dict(manifest,
                                                                              **{key: v}))))
    for key in ("plan", "spec", "kind", "fingerprint", "created"):
        case(f"manifest_no_{key}", write("study.json", json.dumps(
            {k: v for k, v in manifest.items() if k != key})))
    part = f"runs/{parts[0].name}/part-0.parquet"
    data = (made / part).read_bytes()
    for name, content in {"truncated": data[:-30], "head": data[:100], "empty": b"",
                          "garbage": bytes(range(256)) * 8, "other_parquet": b"",
                          }.items():
        if name == "other_parquet":
            import pyarrow as pa
            import pyarrow.parquet as pq

            def other(d: Path) -> None:
                pq.write_table(pa.table({"i": [0], "x": ["y"]}), d / part)
            case("part_other_parquet", other)
            continue
        case(f"part_{name}", write(part, content))
    for kind in ("fifo", "devzero", "dir", "loop", "huge"):
        case(f"part_{kind}", lambda d, kind=kind: _folder_specials(d / part.rsplit("/", 1)[0],
                                                                   "part-0.parquet")[kind]())
    journal = f"runs/{parts[1].name}/_journal.jsonl"

    def to_journal(d: Path, text: str) -> None:
        (d / journal.rsplit("/", 1)[0] / "part-0.parquet").unlink()
        (d / journal).write_text(text)

    good_line = json.dumps({"i": 1, "line": json.loads(
        (made / "routes.jsonl").read_text().splitlines()[1])})
    for name, bad in _line_damage(json.loads(good_line)["line"]).items():
        if name == "huge_line":
            continue
        text = bad if isinstance(bad, str) else json.dumps({"i": 1, "line": bad})
        case(f"journal_{name}", lambda d, text=text: to_journal(d, text + "\n" + good_line
                                                                + "\n"))
    for i, v in enumerate([float("inf"), -1, "1", 10**7]):
        case(f"journal_i_{i}", lambda d, v=v: to_journal(d, json.dumps(
            {"i": v, "line": json.loads(good_line)["line"]}) + "\n"))
    for kind in ("fifo", "devzero", "dir"):
        case(f"journal_{kind}", lambda d, kind=kind: (to_journal(d, ""), _folder_specials(
            d / journal.rsplit("/", 1)[0], "_journal.jsonl")[kind]()))
    case("failures_bad", write("failures.jsonl", '{"kind": "lost_attempt"}\n{}\n'))
    case("failures_fifo", lambda d: _folder_specials(d, "failures.jsonl")["fifo"]())
    case("stray_task_dir", lambda d: (d / "runs" / "other").mkdir())
    case("stray_in_task", write(f"runs/{parts[0].name}/notes.txt", "x"))
    case("task_beyond_plan", lambda d: shutil.copytree(parts[0], d / "runs" / "task=099999"))
    case("logs_fifo", lambda d: ((d / "logs").mkdir(exist_ok=True),
                                 os.mkfifo(d / "logs" / "engine.log")))
    case("runs_file", lambda d: _folder_specials(d, "runs")["fifo"]())
    case("not_resume", lambda d: None, extra=())
    case("overwrite_damaged", write("study.json", "[" * 100_000), extra=("--overwrite",))


#: Commands whose lattice is large enough to be kept in the disk cache (4.5 million nodes).
_CACHED = {"plan": ["plan", "--world", "city:1", "--resolution", "0.25", "--start",
                    "-96,-96,0", "--goal", "96,96,0", "--time-budget", "5"],
           "traffic": ["traffic", "--world", "city:1", "--resolution", "0.25", "--flights",
                       "2", "--vertiports", "3", "--strategy", "none"]}


def _made_cache(b: _Builder, name: str) -> Path:
    """A lattice cache folder written by running ``_CACHED[name]`` once in this process."""
    import io

    from utm_toolkit.cli import main

    d = b.files / "lattice_cache" / f"made_{name}"
    if not list(d.glob("lattice-*.bin")):
        old = os.environ.get("UTM_CACHE_DIR")
        os.environ["UTM_CACHE_DIR"] = str(d)
        try:
            with contextlib.redirect_stdout(io.StringIO()), \
                    contextlib.redirect_stderr(io.StringIO()):
                status = main(_CACHED[name])
        finally:
            if old is None:
                os.environ.pop("UTM_CACHE_DIR", None)
            else:
                os.environ["UTM_CACHE_DIR"] = old
        assert status == 0 and list(d.glob("lattice-*.bin")), f"no lattice cache for {name}"
    return d


def _split_cache(data: bytes) -> tuple[dict[str, Any], bytes]:
    n = int.from_bytes(data[8:16], "little")
    return json.loads(data[16:16 + n]), data[16 + n:]


def _join_cache(header: dict[str, Any] | bytes, payload: bytes, length: int | None = None
                ) -> bytes:
    raw = header if isinstance(header, bytes) else json.dumps(header).encode()
    return data_magic() + (len(raw) if length is None else length).to_bytes(8, "little") + \
        raw + payload


def data_magic() -> bytes:
    from utm_toolkit.geometry.freespace.cache import MAGIC

    return MAGIC


def _cache_damage(data: bytes) -> dict[str, Callable[[Path], Any]]:
    """Ways a lattice cache file can be wrong, by class: special files in its place, sizes,
    the header's length, text and shape (each field of the header and of its meta made of
    each wrong kind), the payload."""
    header, payload = _split_cache(data)
    out: dict[str, Callable[[Path], Any]] = {}

    def bytes_(content: bytes) -> Callable[[Path], Any]:
        return lambda p: p.write_bytes(content)

    def header_(h: Any) -> Callable[[Path], Any]:
        return bytes_(_join_cache(h if isinstance(h, bytes) else json.dumps(h).encode(),
                                  payload))

    def replace(make: Callable[[Path], Any]) -> Callable[[Path], Any]:
        def go(p: Path) -> None:
            p.unlink()
            make(p)
        return go

    out |= {"fifo": replace(os.mkfifo), "devzero": replace(lambda p: p.symlink_to(
        "/dev/zero")), "urandom": replace(lambda p: p.symlink_to("/dev/urandom")),
            "dir": replace(lambda p: p.mkdir()), "dangling": replace(lambda p: p.symlink_to(
                p.with_name("nowhere"))), "loop": replace(lambda p: p.symlink_to(p)),
            "proc_mem": replace(lambda p: p.symlink_to("/proc/self/mem")),
            "sparse_huge": lambda p: _sparse_at_bytes(p, data[:4096], 3 << 30),
            "empty": bytes_(b""), "magic_only": bytes_(data[:8]), "half": bytes_(
                data[:len(data) // 2]), "no_payload": bytes_(data[:len(data) - len(payload)]),
            "appended": bytes_(data + b"x" * 100), "payload_flip": bytes_(
                data[:-100] + bytes([data[-100] ^ 0xFF]) + data[-99:]),
            "payload_zero": bytes_(data[:len(data) - len(payload)] + bytes(len(payload)))}
    raw = json.dumps(header).encode()
    for name, n in {"len_zero": 0, "len_max": (1 << 64) - 1, "len_past_cap": (1 << 20) + 1,
                    "len_plus": len(raw) + 1, "len_minus": len(raw) - 1,
                    "len_file": len(data)}.items():
        out[f"header_{name}"] = bytes_(_join_cache(raw, payload, n))
    for name, text in {"garbage": bytes(range(256)) * 4, "latin1": b'{"v": "\xe9"}',
                       "deep": _DEEP.encode(), "list": b"[1, 2]", "number": b"7",
                       "null": b"null", "string": b'"x"', "digits": b"1" * 5000,
                       "nan": b'{"version": NaN}', "huge": b'{"k": "' + b"x" * 900_000
                       + b'"}'}.items():
        out[f"header_{name}"] = header_(text)
    for key in ("version", "code", "key", "arrays", "data_bytes", "meta"):
        for vname, v in _JSON_VALUES.items():
            out[f"{key}_{vname}"] = header_(dict(header, **{key: v}))
        out[f"no_{key}"] = header_({k: v for k, v in header.items() if k != key})
    entry = header["arrays"][0]
    for key, vals in {"name": [7, None, "x" * 300], "dtype": ["|O", "<U4", "V8", "garbage",
                                                          "[('a','<i4')]", "<c16", "|i1", 5],
                      "shape": [[10**12], [-1], [1.5], ["a"], [1] * 100, 7, [10**6] * 3],
                      "offset": [1, -1, 10**20, "0"], "nbytes": [entry["nbytes"] + 1, 10**20,
                                                                -1, 1.5],
                      "crc32": [entry["crc32"] ^ 1, -1, 2**40, "x"]}.items():
        for i, v in enumerate(vals):
            out[f"entry_{key}_{i}"] = header_(dict(header, arrays=[dict(entry, **{key: v}),
                                                                   *header["arrays"][1:]]))
    out["entries_none"] = header_(dict(header, arrays=[]))
    out["entries_many"] = header_(dict(header, arrays=header["arrays"] * 100))
    out["data_bytes_huge"] = header_(dict(header, data_bytes=10**15))
    meta = header["meta"]
    # values of another kind than the key's (a well-formed but different value, such as
    # another origin, is not a damaged file: the checksums cover the arrays only)
    kinds = {"number": 7, "float": 1.5, "neg": -5, "zero": 0, "huge": 1e300, "nan": math.nan,
             "digits": 10 ** 4000, "string": "abc", "long_string": "x" * 100_000,
             "null": None, "true": True, "list": [1, 2], "empty_list": [], "nested": [[1]],
             "strings": ["a", "b", "c"], "mapping": {"a": 1}, "long_list": list(range(5000))}
    wrong = {
        "shape": ("number", "string", "null", "list", "empty_list", "nested", "strings",
                  "mapping", "long_list"),
        "resolution": ("neg", "zero", "huge", "nan", "digits", "string", "null", "true",
                       "list"),
        "origin": ("number", "string", "null", "empty_list", "nested", "strings", "mapping",
                   "long_list"),
        "levels": ("number", "string", "null", "empty_list", "nested", "strings",
                   "long_list"),
        "source": ("number", "null", "list", "long_string"),
        "vertical": ("number", "null", "list", "long_string"),
        "reduce_factor": ("float", "neg", "zero", "huge", "digits", "string", "null", "true"),
        "reduce_padding": ("number", "empty_list", "nested", "strings", "long_list"),
        "certified": ("number", "string", "null", "list"),
        "margin_m": ("neg", "huge", "nan", "string", "null", "true", "list"),
        "paper_inflation": ("float", "neg", "huge", "digits", "string", "null", "true"),
        "component_margins": ("number", "empty_list", "nested", "strings", "null"),
    }
    for key in meta:
        for vname in wrong.get(key, ("string", "null", "list")):
            out[f"meta_{key}_{vname}"] = header_(dict(header, meta=dict(meta, **{
                key: kinds[vname]})))
        out[f"meta_no_{key}"] = header_(dict(header, meta={k: v for k, v in meta.items()
                                                          if k != key}))
    out["meta_shape_huge"] = header_(dict(header, meta=dict(meta, shape=[10**5] * 3)))
    out["meta_shape_other"] = header_(dict(header, meta=dict(meta, shape=[1, 2, 3])))
    out["meta_levels_many"] = header_(dict(header, meta=dict(meta, levels=list(range(5000)))))
    return out


def _sparse_at_bytes(p: Path, head: bytes, size: int) -> None:
    with open(p, "wb") as fh:
        fh.write(head)
        fh.truncate(size)


def _lattice_cache_cases(b: _Builder) -> None:
    """`utm plan` and `utm traffic` whose lattice is read back from a cache file made wrong
    by class (:func:`_cache_damage`): each is refused with a warning and rebuilt (exit 0),
    never a hang, an unbounded read or a traceback."""
    root = b.files / "lattice_cache"
    for cmd in _CACHED:
        made = _made_cache(b, cmd)
        files = sorted(made.glob("lattice-*.bin"))
        damages = _cache_damage(files[0].read_bytes())
        for k, (name, damage) in enumerate(damages.items()):
            if cmd == "plan" and k % 4:  # the same read path: a quarter of the classes
                continue
            d = root / f"{cmd}_{name}"

            def make(d: Path = d, made: Path = made, damage: Callable[[Path], Any] = damage
                     ) -> None:
                if d.exists() or d.is_symlink():
                    shutil.rmtree(d)
                shutil.copytree(made, d)
                for f in sorted(d.glob("lattice-*.bin")):
                    damage(f)
            b.add("lattice_cache", _CACHED[cmd], expect=(0,), timeout_s=60.0,
                  env={"UTM_CACHE_DIR": str(d)}, post="cache_warned", prepare=make)


#: Loopback servers that are not Dask schedulers, by what they send when a client connects.
def _garbage_servers() -> dict[str, str]:
    import socket
    import struct
    import threading

    from distributed.protocol.core import dumps
    from distributed.protocol.utils import pack_frames

    frames = pack_frames(dumps({"op": "hello"}))
    behaviours: dict[str, Callable[[socket.socket], None]] = {
        "silent": lambda c: None,
        "close": lambda c: c.close(),
        "garbage": lambda c: c.sendall(bytes(random.Random(1).randrange(256)
                                             for _ in range(4096))),
        "huge_frame": lambda c: c.sendall(struct.pack("Q", 1 << 62)),
        "big_frame": lambda c: c.sendall(struct.pack("Q", 5 << 30) + b"x" * 100),
        "cut_header": lambda c: c.sendall(b"\x05\x00\x00"),
        "bad_frames": lambda c: c.sendall(struct.pack("Q", 16) + b"\xff" * 16),
        "not_handshake": lambda c: c.sendall(struct.pack("Q", len(frames)) + frames),
        "http": lambda c: (c.sendall(b"HTTP/1.1 400 Bad Request\r\n\r\n"), c.close()),
    }
    out = {}
    for name, act in behaviours.items():
        srv = socket.socket()
        srv.bind(("127.0.0.1", 0))
        srv.listen(64)
        held: list[socket.socket] = []

        def serve(srv: socket.socket = srv, act: Callable[[socket.socket], None] = act,
                  held: list[socket.socket] = held) -> None:
            while True:
                try:
                    conn, _ = srv.accept()
                except OSError:
                    return
                held.append(conn)  # kept open: "accepts and sends nothing" stays so
                with contextlib.suppress(OSError):
                    act(conn)

        threading.Thread(target=serve, daemon=True, name=f"corpus-{name}").start()
        _SERVERS.append(srv)
        out[name] = f"tcp://127.0.0.1:{srv.getsockname()[1]}"
    return out


_SERVERS: list[Any] = []  # the servers live as long as the process that built the corpus


def _engine_cases(b: _Builder) -> None:
    """`utm sweep` and `utm compare` pointed at loopback servers that accept and send
    nothing, close, or send garbage: one line, exit 2, within --connect-timeout."""
    study = b.put("engine/study.yaml", _STUDY)
    for name, addr in _garbage_servers().items():
        for t in ("1", "2.5"):
            b.add("engine", ["sweep", str(study), "--out", f"sweep-{name}", "--scheduler", addr,
                             "--connect-timeout", t, "--no-progress"], expect=(2,),
                  timeout_s=30.0, post="no_tmp")
            b.add("engine", ["compare", "--world", str(b.maps_ok), "--planners", "astar3d",
                             "--pairs", "1", "--out", f"cmp-{name}", "--scheduler", addr,
                             "--connect-timeout", t, "--no-progress", "--no-figures"],
                  expect=(2,), timeout_s=30.0, post="no_tmp")


def _constraints_cases(b: _Builder) -> None:
    """Hostile constraints files (every reader) and times for `utm constraints info` and
    `utm plan --constraints`."""
    ring = [[10.0, 10.0], [30.0, 10.0], [30.0, 30.0], [10.0, 30.0]]
    good = {"format": "utm-constraints/1", "constraints": [
        {"id": "a", "restriction": "prohibited", "volumes": [
            {"outline_polygon": ring, "altitude_lower": 1.0, "altitude_upper": 60,
             "time_start": 0, "time_end": 600}]}]}
    files = _json_file_variants(b, "constraints", good)
    zone = {"identifier": "Z", "country": "FIN", "type": "COMMON", "restriction": "PROHIBITED",
            "applicability": [{"permanent": "YES"}], "zoneAuthority": [{}],
            "geometry": [{"uomDimensions": "M", "lowerLimit": 0,
                          "lowerVerticalReference": "AGL", "upperLimit": 60,
                          "upperVerticalReference": "AGL", "horizontalProjection": {
                              "type": "Circle", "center": [25.0, 60.0], "radius": 50}}]}
    variants: dict[str, Any] = {
        "many": {"format": "utm-constraints/1", "constraints": [good["constraints"][0]]
                 * 20_000},
        "vertices": {"format": "utm-constraints/1", "constraints": [
            {"id": "v", "restriction": "prohibited", "volumes": [
                {"outline_polygon": [[float(i), float(i % 7)] for i in range(200_000)]}]}]},
        "radius": {"format": "utm-constraints/1", "constraints": [
            {"id": "r", "restriction": "prohibited", "volumes": [
                {"outline_circle": {"center": [0, 0], "radius": 1e300}}]}]},
        "times": {"format": "utm-constraints/1", "constraints": [
            {"id": "t", "restriction": "prohibited", "volumes": [
                {"outline_polygon": ring, "time_start": "9" * 5000}]}]},
        "ed269": {"features": [zone]},
        "ed269_unit": {"features": [dict(zone, geometry=[dict(zone["geometry"][0],
                                                              uomDimensions="KM")])]},
        "ed269_time": {"features": [dict(zone, applicability=[{"permanent": "NO", "schedule": [
            {"day": ["MON"], "startTime": "x" * 5000, "endTime": "10:00Z"}]}])]},
        "ed269_nested": {"features": [dict(zone, geometry=[{"horizontalProjection": [[[[]]]]}])]},
        "f3548": {"volumes": [{"volume": {"outline_circle": {"center": {"lng": 1e400},
                                                             "radius": {"value": 5}}}}]},
        "geojson": {"type": "FeatureCollection", "features": [{"type": "Feature",
                                                               "geometry": None}]},
        "format": {"format": "utm-constraints/9"},
    }
    for name, doc in variants.items():
        files[name] = b.put(f"constraints/{name}.json", json.dumps(doc))
    for name, p in files.items():
        b.add("constraints", ["constraints", "info", str(p), "--json"],
              expect=(0,) if name in ("ok", "ed269") else (2,), timeout_s=60.0)
        if b.rng.random() < 0.3:
            b.add("constraints", ["plan", "--world", "city:1", "--start=-95,-95,0", "--goal",
                                  "95,95,0", "--constraints", str(p)], timeout_s=60.0)
    for v in [*NUMS, "2026-13-01T00:00:00Z", "2026-01-01T25:00:00Z", "tomorrow"]:
        b.add("constraints", ["constraints", "info", str(files["ok"]), f"--at={v}"],
              timeout_s=60.0)
        b.add("constraints", ["constraints", "info", str(files["ok"]), f"--epoch={v}"],
              timeout_s=60.0)
    for v in NUMS[:14]:
        b.add("constraints", ["plan", "--world", "city:1", "--start=-95,-95,0", "--goal",
                              "95,95,0", "--constraints", str(files["ok"]),
                              f"--depart={v}"], timeout_s=60.0)
        b.add("constraints", ["plan", "--world", "city:1", "--start=-95,-95,0", "--goal",
                              "95,95,0", "--depart", "0", f"--max-wait={v}"], timeout_s=60.0)


def _net_edge(eid: str, a: str, b: str, pts: list[list[float]], kind: str = "cruise",
              capacity: Any = 1, width: Any = 10.0) -> dict[str, Any]:
    return {"type": "Feature", "geometry": {"type": "LineString", "coordinates": pts},
            "properties": {"id": eid, "from": a, "to": b, "kind": kind, "capacity": capacity,
                           "width_m": width}}


def _net_doc(features: list[dict[str, Any]], frame: str | None = "world") -> dict[str, Any]:
    doc: dict[str, Any] = {"type": "FeatureCollection", "features": features}
    if frame is not None:
        doc["frame"] = frame
    return doc


def _network_cases(b: _Builder) -> None:
    """Issue 24's network files, generator flags and the planner and strategy reading them:
    a dangling edge, a negative capacity, an edge through a building, a world without
    streets for --style streets are each one line and exit 2."""
    lo, hi = [-96.0, -96.0, 55.0], [96.0, -96.0, 55.0]
    loop = [_net_edge("e1", "A", "B", [lo, hi]), _net_edge("e2", "B", "A", [hi, lo])]
    low = [[-150.0, -40.0, 1.0], [150.0, -40.0, 1.0]]  # at 1 m across the city's blocks
    bad: dict[str, Any] = {
        "dangling": _net_doc([loop[0]]),
        "capacity_negative": _net_doc([loop[0], _net_edge("e2", "B", "A", [hi, lo],
                                                          capacity=-2)]),
        "capacity_zero": _net_doc([loop[0], _net_edge("e2", "B", "A", [hi, lo], capacity=0)]),
        "capacity_float": _net_doc([loop[0], _net_edge("e2", "B", "A", [hi, lo],
                                                       capacity=1.5)]),
        "capacity_string": _net_doc([loop[0], _net_edge("e2", "B", "A", [hi, lo],
                                                        capacity="3")]),
        "width_negative": _net_doc([loop[0], _net_edge("e2", "B", "A", [hi, lo], width=-1)]),
        "kind": _net_doc([loop[0], _net_edge("e2", "B", "A", [hi, lo], kind="tube")]),
        "same_ends": _net_doc([_net_edge("e1", "A", "A", [lo, hi])]),
        "repeated_id": _net_doc([loop[0], _net_edge("e1", "B", "A", [hi, lo])]),
        "node_moved": _net_doc([loop[0], _net_edge("e2", "B", "A", [hi, [-90.0, -96.0,
                                                                          55.0]])]),
        "point_2d": _net_doc([_net_edge("e1", "A", "B", [[0, 0], [1, 1]])]),
        "one_point": _net_doc([_net_edge("e1", "A", "B", [lo])]),
        "repeated_point": _net_doc([_net_edge("e1", "A", "B", [lo, lo]), loop[1]]),
        "below_ground": _net_doc([_net_edge("e1", "A", "B", [[0, 0, -5], [9, 0, -5]])]),
        "huge": _net_doc([_net_edge("e1", "A", "B", [[1e300, 0, 55], [0, 0, 55]])]),
        "through_building": _net_doc([_net_edge("e1", "A", "B", low),
                                      _net_edge("e2", "B", "A", low[::-1])]),
        "outside": _net_doc([_net_edge("e1", "A", "B", [[0, 0, 55], [9e5, 0, 55]]),
                             _net_edge("e2", "B", "A", [[9e5, 0, 55], [0, 0, 55]])]),
        "wgs84_no_georef": _net_doc(loop, frame=None),
        "frame": _net_doc(loop, frame="ecef"),
        "features_empty": _net_doc([]),
        "not_collection": {"type": "Feature"},
        "properties_missing": _net_doc([{"type": "Feature", "geometry": None}]),
    }
    files = _json_file_variants(b, "network", _net_doc(loop))
    files |= {k: b.put(f"network/{k}.geojson", json.dumps(v)) for k, v in bad.items()}
    for name, p in files.items():
        exp = (2,) if name in bad else (0, 2)
        # without a world, nothing says where the buildings and the bounds are
        alone = (0, 2) if name in ("through_building", "outside") else exp
        b.add("network", ["network", "info", str(p)], expect=alone, timeout_s=60.0)
        b.add("network", ["network", "info", str(p), "--world", "city:1"], expect=exp,
              timeout_s=60.0)
        if name in ("dangling", "capacity_negative", "through_building", "garbage", "ok"):
            b.add("network", ["plan", "--world", "city:1", "--planner", "network", "-o",
                              f"network={p}", "--start", S_OK, "--goal", G_OK],
                  expect=exp, timeout_s=60.0)
            b.add("network", ["traffic", "--world", "city:1", "--flights", "4",
                              "--vertiports", "6", "--strategy", "corridors", "-o",
                              f"network={p}"], expect=exp, timeout_s=90.0)
    b.add("network", ["network", "build", "city:1", "--style", "streets", "--out", "n.json"],
          expect=(2,), timeout_s=60.0)
    b.add("network", ["network", "build", str(b.sdf_ok), "--style", "streets", "--out",
                      "n.json"], expect=(2,), timeout_s=60.0)
    base = ["network", "build", "city:1:400", "--out", "n.json"]
    for flag in ("--margin", "--headway", "--min-width", "--spacing", "--vertiport-spacing"):
        for v in NUMS:
            b.add("network", [*base, f"{flag}={v}"], timeout_s=60.0)
    for flag in ("--sectors", "--seed", "--vertiports"):
        for v in INTS:
            b.add("network", [*base, f"{flag}={v}"], timeout_s=60.0)
    for v in ["55", "55:115:20", "-1", "1e300", "a,b", "55,55", ""]:
        b.add("network", [*base, f"--levels={v}"], timeout_s=60.0)


GROUPS: tuple[Callable[[_Builder], None], ...] = (
    _map_yaml_cases, _map_file_cases, _levels_cases, _pgm_cases, _npy_cases, _sdf_cases,
    _city_cases, _cli_cases, _routes_cases, _flight_cases, _pairs_cases, _vehicle_cases,
    _regulation_cases, _output_cases, _signal_cases, _geodata_cases, _export_cases,
    _traffic_cases, _study_cases, _study_caps_cases, _compare_folder_cases,
    _study_folder_cases, _engine_cases, _traffic_input_cases, _geodata_meta_cases,
    _lattice_cache_cases, _constraints_cases, _network_cases,
)


def build(root: str | os.PathLike[str], seed: int = 0) -> list[Case]:
    """Write the corpus's input files under ``root`` and return every case (each with its
    own working folder ``cwd`` and ``scratch`` folder under ``root/cases``)."""
    b = _Builder(Path(root), seed)
    _PREPARE.clear()
    for group in GROUPS:
        group(b)
    for c in b.cases:
        c["cwd"] = str(b.root / "cases" / c["id"] / "cwd")
        c["scratch"] = str(b.root / "cases" / c["id"])
        os.makedirs(c["cwd"], exist_ok=True)
    return b.cases


def prepare(cases: list[Case]) -> list[Case]:
    """Write the files that :func:`build` left to be written for the cases that run (the
    damaged copies of a lattice cache); returns ``cases``."""
    for c in cases:
        make = _PREPARE.pop(c["id"], None)
        if make is not None:
            make()
    return cases


def subset(cases: list[Case], every: int = 4, seed: int = 0) -> list[Case]:
    """A deterministic sample: about one case in ``every`` of each group (at least one per
    group, every signal case's SIGTERM variant)."""
    rng = random.Random(seed)
    by_group: dict[str, list[Case]] = {}
    for c in cases:
        by_group.setdefault(c["group"], []).append(c)
    out: list[Case] = []
    for group, cs in by_group.items():
        if group == "signal":
            out += [c for c in cs if c["signal"]["signum"] == int(signal.SIGTERM)]
            continue
        k = max(1, len(cs) // every)
        out += rng.sample(cs, k)
    return sorted(out, key=lambda c: c["id"])
