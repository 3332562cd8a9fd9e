"""The disk cache of lattices: reloaded when it matches, rebuilt when it is stale, truncated
or corrupt, skipped with a warning when the directory cannot be written; one file shared by
every consumer of the same free space."""

from __future__ import annotations

import json
import os
import threading
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

from utm_toolkit.geometry.freespace import cache as lc
from utm_toolkit.geometry.freespace import lattice as fl
from utm_toolkit.geometry.loaders.city import CityParams, generate_city
from utm_toolkit.planners.base import Problem
from utm_toolkit.planners.registry import make_planner
from utm_toolkit.planners.run import plan

START, GOAL = (-140.0, -140.0, 0.0), (140.0, 135.0, 0.0)


@pytest.fixture(autouse=True)
def _small_lattices_cached(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(lc, "MIN_NODES", 0)


def _plan(cache: Path | str, name: str = "astar3d", margin: float = 3.0, seed: int = 3):
    world = generate_city(seed, CityParams(size_m=300))  # a fresh World: nothing in memory
    # a budget no loaded machine runs out of: this file tests the cache, not speed
    p = Problem(START, GOAL, world=world, margin_m=margin, time_budget_s=120.0)
    planner = make_planner(name, cache_dir=str(cache), heuristic="octile")
    return plan(p, planner), planner.prepare(p)


def _files(d: Path) -> list[Path]:
    return sorted(d.glob("lattice-*.bin"))


def _no_rebuild(monkeypatch: pytest.MonkeyPatch) -> None:
    def refuse(*args: object) -> None:
        raise AssertionError("the lattice was rebuilt instead of reloaded")

    monkeypatch.setattr(fl, "_build", refuse)


@pytest.mark.parametrize("name", ["astar3d", "astar2d"])
def test_a_lattice_is_saved_once_and_reloaded(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                              name: str) -> None:
    r1, lat1 = _plan(tmp_path, name)
    assert r1.solved and len(_files(tmp_path)) == 1
    with monkeypatch.context() as m:
        _no_rebuild(m)
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            r2, lat2 = _plan(tmp_path, name)
    assert lat2 is not lat1
    assert np.array_equal(lat2.blocked, lat1.blocked)
    assert np.array_equal(lat2.between, lat1.between)
    assert np.array_equal(lat2.grid.data, lat1.grid.data)
    assert r2.solved and r2.length_m == pytest.approx(r1.length_m, rel=1e-12)
    assert r2.waypoints == r1.waypoints
    assert r2.min_clearance_m is not None and r2.min_clearance_m >= 3.0 - 1e-6


def test_other_settings_and_worlds_get_their_own_file(tmp_path: Path) -> None:
    _plan(tmp_path)
    _plan(tmp_path, margin=4.0)
    _plan(tmp_path, seed=4)
    assert len(_files(tmp_path)) == 3


def _damage_and_replan(tmp_path: Path, damage, match: str) -> None:
    r1, _ = _plan(tmp_path)
    (f,) = _files(tmp_path)
    size = f.stat().st_size
    damage(f)
    with pytest.warns(lc.CacheWarning, match=match):
        r2, _ = _plan(tmp_path)
    assert r2.solved and r2.length_m == pytest.approx(r1.length_m, rel=1e-12)
    assert f.stat().st_size == size  # rewritten whole
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        _plan(tmp_path)  # and now trusted again


def test_a_truncated_file_is_rebuilt(tmp_path: Path) -> None:
    def cut(f: Path) -> None:
        data = f.read_bytes()
        f.write_bytes(data[:len(data) // 2])

    _damage_and_replan(tmp_path, cut, "truncated")


def test_a_corrupt_payload_is_rebuilt(tmp_path: Path) -> None:
    def flip(f: Path) -> None:
        data = bytearray(f.read_bytes())
        data[-100] ^= 0xFF
        f.write_bytes(bytes(data))

    _damage_and_replan(tmp_path, flip, "checksum")


def test_a_garbage_file_is_rebuilt(tmp_path: Path) -> None:
    def garbage(f: Path) -> None:
        n = f.stat().st_size
        f.write_bytes(np.random.default_rng(0).bytes(n))

    _damage_and_replan(tmp_path, garbage, "corrupt")


def test_a_stale_file_is_rebuilt(tmp_path: Path) -> None:
    """Another format version, or the key of another world under this name."""
    def old_version(f: Path) -> None:
        data = f.read_bytes()
        v = f'"version": {lc.FORMAT_VERSION}'.encode()
        assert v in data
        f.write_bytes(data.replace(v, b'"version": 0', 1))

    _damage_and_replan(tmp_path, old_version, "stale")

    def other_code(f: Path) -> None:  # written by another version of the lattice code
        data = f.read_bytes()
        code = lc.code_digest().encode()
        assert code in data
        f.write_bytes(data.replace(code, b"0" * len(code), 1))

    _damage_and_replan(tmp_path, other_code, "stale")

    # another world's file under this world's name (e.g. a copied cache directory)
    other = tmp_path / "other"
    _plan(other, seed=4)
    (mine,) = _files(tmp_path)
    (theirs,) = _files(other)
    theirs.replace(mine)
    header = json.loads(mine.read_bytes()[16:16 + int.from_bytes(mine.read_bytes()[8:16],
                                                                    "little")])
    assert '"world"' in header["key"]
    with pytest.warns(lc.CacheWarning, match="another world or other settings"):
        r, _ = _plan(tmp_path)
    assert r.solved


def test_an_unwritable_cache_directory_warns_and_plans_without(tmp_path: Path) -> None:
    blocker = tmp_path / "a-file"
    blocker.write_text("not a directory")
    with pytest.warns(lc.CacheWarning, match="cannot write"):
        r, _ = _plan(blocker / "cache")
    assert r.solved


def test_the_cache_can_be_turned_off(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("UTM_CACHE_DIR", "off")
    r, _ = _plan("")
    assert r.solved
    assert lc.cache_dir("") is None
    monkeypatch.setenv("UTM_CACHE_DIR", str(tmp_path))
    assert lc.cache_dir("") == tmp_path
    _plan("")
    assert len(_files(tmp_path)) == 1


def test_the_least_recently_used_files_are_evicted(tmp_path: Path,
                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(lc, "MAX_FILES", 2)
    _plan(tmp_path, margin=3.0)
    first = _files(tmp_path)
    _plan(tmp_path, margin=4.0)
    os.utime(first[0], (time.time() + 10, time.time() + 10))  # used again, most recently
    _plan(tmp_path, margin=5.0)
    left = _files(tmp_path)
    assert len(left) == 2 and first[0] in left


def test_traffic_and_astar3d_share_one_lattice_and_one_file(tmp_path: Path,
                                                           monkeypatch: pytest.MonkeyPatch
                                                           ) -> None:
    """The traffic lattice is astar3d's: one object in memory, one file on disk, and the
    planner's extra arrays (jump-point bit planes) are added to a file traffic wrote."""
    from utm_toolkit.traffic.lattice import build_lattice

    world = generate_city(3, CityParams(size_m=300))
    lat_t = build_lattice(world, 3.0, cache_dir=str(tmp_path))
    (f,) = _files(tmp_path)
    size = f.stat().st_size
    p = Problem(START, GOAL, world=world, margin_m=3.0)
    planner = make_planner("astar3d", cache_dir=str(tmp_path), heuristic="octile")
    assert planner.prepare(p) is lat_t
    assert _files(tmp_path) == [f] and f.stat().st_size > size  # the bit planes added
    with monkeypatch.context() as m:  # a new process: reloaded, bit planes included
        _no_rebuild(m)
        fresh = generate_city(3, CityParams(size_m=300))
        r = plan(Problem(START, GOAL, world=fresh, margin_m=3.0),
                 make_planner("astar3d", cache_dir=str(tmp_path), heuristic="octile"))
        again = build_lattice(fresh, 3.0, cache_dir=str(tmp_path))
    assert r.solved and np.array_equal(again.blocked, lat_t.blocked)


def _rewrite_header(f: Path, change) -> None:  # type: ignore[no-untyped-def]
    """The file with its header changed by ``change(header)`` (the payload kept)."""
    data = f.read_bytes()
    n = int.from_bytes(data[8:16], "little")
    header = json.loads(data[16:16 + n])
    raw = json.dumps(change(header)).encode()
    f.write_bytes(data[:8] + len(raw).to_bytes(8, "little") + raw + data[16 + n:])


def test_a_fifo_in_place_of_the_file_is_refused_without_blocking(tmp_path: Path) -> None:
    timers: list[threading.Timer] = []

    def fifo(f: Path) -> None:
        f.unlink()
        os.mkfifo(f)
        # if the open blocked, this writer would release it (and the test would fail)
        timers.append(threading.Timer(30.0, lambda: open(f, "wb").close()))  # noqa: SIM115
        timers[0].start()

    try:
        _damage_and_replan(tmp_path, fifo, "is a FIFO")
    finally:
        for t in timers:
            t.cancel()


def test_a_device_or_a_folder_in_place_of_the_file_is_refused(tmp_path: Path) -> None:
    def devzero(f: Path) -> None:
        f.unlink()
        f.symlink_to("/dev/zero")

    _damage_and_replan(tmp_path, devzero, "is a character device")
    (f,) = _files(tmp_path)
    f.unlink()
    f.mkdir()
    with pytest.warns(lc.CacheWarning) as caught:
        r, _ = _plan(tmp_path)
    assert r.solved
    said = [str(w.message) for w in caught]
    assert any("is a directory" in m for m in said)  # not read
    assert any("cannot write" in m for m in said)  # and not replaced: no cache this time


@pytest.mark.parametrize(("length", "match"), [
    ((1 << 64) - 1, "header length out of range"), ((1 << 20) + 1, "header length out of"),
    (0, "unreadable header")])
def test_a_header_length_out_of_range_is_not_read(tmp_path: Path, length: int,
                                                  match: str) -> None:
    def lie(f: Path) -> None:
        data = f.read_bytes()
        f.write_bytes(data[:8] + length.to_bytes(8, "little") + data[16:])

    _damage_and_replan(tmp_path, lie, match)


@pytest.mark.parametrize(("change", "match"), [
    (lambda h: dict(h, arrays=7), "header: arrays: expected a list"),
    (lambda h: dict(h, arrays=[dict(h["arrays"][0], shape=[10 ** 12]),
                               *h["arrays"][1:]]), "array sizes disagree"),
    (lambda h: dict(h, arrays=[dict(h["arrays"][0], dtype="|O"), *h["arrays"][1:]]),
     "is not numeric"),
    (lambda h: dict(h, arrays=[dict(h["arrays"][0], shape=-1), *h["arrays"][1:]]),
     r"arrays\[0\].shape: expected a list"),
    (lambda h: dict(h, data_bytes="all"), "data_bytes: expected an integer"),
    (lambda h: dict(h, meta=[1]), "meta: expected a mapping"),
    (lambda h: dict(h, meta=dict(h["meta"], shape=[10 ** 5] * 3)), "needs about"),
    (lambda h: dict(h, meta=dict(h["meta"], component_margins=[])),
     "meta.component_margins: expected a list of at least 1"),
    (lambda h: dict(h, meta=dict(h["meta"], resolution="fine")), "meta.resolution"),
    (lambda h: dict(h, version=True), "stale"),
    (lambda h: dict(h, meta=dict(h["meta"], pad="x" * (1 << 20))), "header length out of"),
])
def test_a_header_of_the_wrong_shape_is_rebuilt(tmp_path: Path, change, match: str
                                                ) -> None:  # type: ignore[no-untyped-def]
    _damage_and_replan(tmp_path, lambda f: _rewrite_header(f, change), match)


def test_a_reload_maps_the_file_and_checks_its_checksums_once(tmp_path: Path,
                                                               monkeypatch: pytest.MonkeyPatch
                                                               ) -> None:
    """A reloaded lattice's arrays are read-only views of the file (nothing copied); its
    CRCs are verified by the first reload of a file version, then trusted by its stamp."""
    import mmap
    import zlib

    _plan(tmp_path)
    crcs = []
    real = zlib.crc32
    monkeypatch.setattr(lc.zlib, "crc32", lambda b, *a: crcs.append(1) or real(b, *a))
    (f,) = _files(tmp_path)
    lc._stamp_path(f).unlink()  # as if written elsewhere: verified at the next reload
    _, lat = _plan(tmp_path)
    verified = len(crcs)
    assert verified >= 3  # blocked, between, occupancy (and the bit planes)
    base = lat.blocked.base
    while base is not None and not isinstance(base, mmap.mmap):
        base = getattr(base, "base", None) or getattr(base, "obj", None)
    assert isinstance(base, mmap.mmap) and not lat.blocked.flags.writeable
    _plan(tmp_path)
    assert len(crcs) == verified + 1  # only the stamp's header CRC


def test_components_are_kept_beside_other_consumers_arrays(tmp_path: Path,
                                                          monkeypatch: pytest.MonkeyPatch
                                                          ) -> None:
    """OMPL's lattice validity adds each level's components to the file astar2d wrote (its
    bit planes kept), and a new process reloads both without labelling again."""
    world = generate_city(3, CityParams(size_m=300))
    p = Problem(START, GOAL, world=world, margin_m=3.0)
    make_planner("astar2d", cache_dir=str(tmp_path), heuristic="octile").prepare(p)
    make_planner("rrtconnect", cache_dir=str(tmp_path), validity="lattice").prepare(p)
    (f,) = _files(tmp_path)
    n = int.from_bytes(f.read_bytes()[8:16], "little")
    names = {e["name"] for e in json.loads(f.read_bytes()[16:16 + n])["arrays"]}
    assert any(k.startswith("jps_") for k in names) and "labels_0_count" in names
    from scipy import ndimage

    with monkeypatch.context() as m:
        _no_rebuild(m)
        m.setattr(ndimage, "label", lambda *a, **k: pytest.fail("labelled again"))
        fresh = generate_city(3, CityParams(size_m=300))
        q = Problem(START, GOAL, world=fresh, margin_m=3.0)
        r = plan(q, make_planner("rrtconnect", cache_dir=str(tmp_path), validity="lattice"))
    assert r.solved
    assert _files(tmp_path) == [f]
