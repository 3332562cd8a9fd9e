"""Lattice validity of the OMPL planners: the segment traversal and certified routes."""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
import pytest

pytest.importorskip("ompl")

from utm_toolkit.compare import random_pairs  # noqa: E402
from utm_toolkit.errors import InputError  # noqa: E402
from utm_toolkit.geometry.freespace.traverse import (  # noqa: E402
    segment_free,
    shorten_on_lattice,
)
from utm_toolkit.geometry.loaders import load_world  # noqa: E402
from utm_toolkit.geometry.world import World  # noqa: E402
from utm_toolkit.planners.base import FAILED, SOLVED, Problem  # noqa: E402
from utm_toolkit.planners.registry import make_planner  # noqa: E402
from utm_toolkit.planners.run import plan  # noqa: E402


def _reference(mask: np.ndarray, ox: float, oy: float, res: float, a: np.ndarray,
               b: np.ndarray, n: int = 2000) -> bool:
    """Free iff 2000 samples of the segment and both endpoints' exact cells are free."""
    ny, nx = mask.shape
    t = np.linspace(0.0, 1.0, n)[:, None]
    p = a[None] + t * (b - a)[None]
    p = np.vstack([p, a, b])
    ix = np.floor((p[:, 0] - ox) / res).astype(int)
    iy = np.floor((p[:, 1] - oy) / res).astype(int)
    if ((ix < 0) | (iy < 0) | (ix >= nx) | (iy >= ny)).any():
        return False
    return not mask[iy, ix].any()


def test_traversal_is_sound_against_dense_sampling() -> None:
    rng = np.random.default_rng(7)
    agree = total = 0
    for trial in range(40):
        ny, nx = rng.integers(3, 25, size=2)
        mask = (rng.random((ny, nx)) < rng.uniform(0.02, 0.3)).astype(np.uint8)
        res = float(rng.choice([1.0, 0.5, 2.5]))
        ox, oy = rng.uniform(-50, 50, size=2)
        for _ in range(25):
            # endpoints inside the grid, sometimes just outside, sometimes axis-aligned
            a = np.array([ox, oy]) + rng.uniform(-0.05, 1.05, 2) * [nx * res, ny * res]
            b = np.array([ox, oy]) + rng.uniform(-0.05, 1.05, 2) * [nx * res, ny * res]
            if trial % 5 == 0:
                b[trial % 2] = a[trial % 2]
            got = bool(segment_free(mask, ox, oy, res, a[0], a[1], b[0], b[1]))
            ref = _reference(mask, ox, oy, res, a, b)
            assert not (got and not ref), (mask, ox, oy, res, a, b)  # never accepts a miss
            agree += got == ref
            total += 1
    assert agree >= 0.98 * total, (agree, total)


def test_traversal_corners_and_edges() -> None:
    mask = np.zeros((3, 3), np.uint8)
    mask[1, 0] = 1  # west of the centre
    # exactly through the corner (1, 1) between cells (0,0) and (1,1): the corner rule checks
    # both side cells, one of them blocked, so the segment is refused (conservative)
    assert not segment_free(mask, 0.0, 0.0, 1.0, 0.5, 0.5, 1.5, 1.5)
    assert segment_free(mask, 0.0, 0.0, 1.0, 0.5, 0.2, 1.5, 1.2)  # beside the corner
    assert segment_free(mask, 0.0, 0.0, 1.0, 2.5, 0.5, 2.5, 2.5)  # straight up column 2
    assert not segment_free(mask, 0.0, 0.0, 1.0, 0.5, 0.5, 0.5, 2.5)  # through the block
    assert not segment_free(mask, 0.0, 0.0, 1.0, 0.5, 0.5, 3.5, 0.5)  # leaves the grid
    assert not segment_free(mask, 0.0, 0.0, 1.0, -0.2, 0.5, 0.5, 0.5)
    assert segment_free(mask, 0.0, 0.0, 1.0, 2.2, 0.3, 2.2, 0.3)  # a point


def test_shortening_on_the_lattice_keeps_every_segment_free() -> None:
    rng = np.random.default_rng(3)
    mask = (rng.random((60, 60)) < 0.15).astype(np.uint8)
    mask[:, 28:32] = 1
    mask[50:54, 28:32] = 0  # one door in a wall
    # a free staircase path from the west to the east through the door, cell by cell
    free = [(iy, ix) for iy in range(60) for ix in range(60) if not mask[iy, ix]]
    from scipy.sparse import lil_matrix
    from scipy.sparse.csgraph import shortest_path

    index = {c: k for k, c in enumerate(free)}
    g = lil_matrix((len(free), len(free)))
    for (iy, ix), k in index.items():
        for dy, dx in ((0, 1), (1, 0)):
            j = index.get((iy + dy, ix + dx))
            if j is not None:
                g[k, j] = g[j, k] = 1.0
    a, b = index[min(c for c in free if c[1] == 2)], index[max(c for c in free if c[1] == 57)]
    _, pred = shortest_path(g.tocsr(), indices=a, return_predecessors=True)
    chain = [b]
    while chain[-1] != a:
        chain.append(int(pred[chain[-1]]))
    P = np.array([[free[k][1] + 0.5, free[k][0] + 0.5] for k in reversed(chain)])
    assert all(segment_free(mask, 0.0, 0.0, 1.0, *P[i], *P[i + 1]) for i in range(len(P) - 1))
    Q = shorten_on_lattice(P, mask, 0.0, 0.0, 1.0)
    assert np.array_equal(Q[0], P[0]) and np.array_equal(Q[-1], P[-1])
    assert all(segment_free(mask, 0.0, 0.0, 1.0, *Q[i], *Q[i + 1]) for i in range(len(Q) - 1))
    length = lambda X: float(np.hypot(*np.diff(X, axis=0).T).sum())  # noqa: E731
    assert len(Q) < len(P) and length(Q) < 0.9 * length(P)


@lru_cache(maxsize=1)
def city() -> World:
    return load_world("city:3:400")


def _problems(n: int = 3) -> list[Problem]:
    w = city()
    pairs = random_pairs(w, n, 0, 3.0, min_distance_m=250.0)
    return [Problem(a, b, world=w, margin_m=3.0, seed=0, time_budget_s=10.0) for a, b in pairs]


def test_lattice_routes_certified_and_reproducible() -> None:
    pl = make_planner("rrtconnect", validity="lattice", cache_dir="off")
    solved = 0
    for p in _problems():
        r = plan(p, pl)
        assert r.info["validity"] == "lattice" and r.info["lattice_resolution_m"] == 1.0
        if r.status is not SOLVED:
            assert r.status is FAILED, r.message
            continue
        solved += 1
        assert r.min_clearance_m is not None and r.min_clearance_m >= p.margin_m - 1e-9
        cert = p.clearance.certify(np.asarray(r.waypoints))  # type: ignore[union-attr]
        assert cert.passed, cert
        again = plan(p, make_planner("rrtconnect", validity="lattice", cache_dir="off"))
        assert again.waypoints == r.waypoints
        # OMPL itself (before the toolkit's shortening) keeps every margin too
        raw = plan(p, pl, smooth=False)
        assert raw.solved and raw.min_clearance_m >= p.margin_m - 1e-9  # type: ignore[operator]
        assert raw.info["motion_checks"] > 0
    assert solved >= 2


def test_lattice_resolution_option_and_hover_attach() -> None:
    p = _problems(1)[0]
    r = plan(p, "rrtconnect", validity="lattice", lattice_resolution_m=2.0, cache_dir="off")
    assert r.solved and r.info["lattice_resolution_m"] == 2.0
    assert all(d >= 0 for d in r.info["attach_m"])
    assert r.min_clearance_m >= p.margin_m - 1e-9  # type: ignore[operator]


def test_auto_picks_field_on_small_worlds_and_lattice_when_coarse() -> None:
    from importlib import resources

    from utm_toolkit.geometry.loaders.sdf import load_sdf

    w = load_sdf(str(resources.files("utm_toolkit").joinpath("data", "paper", "worlds",
                                                             "city2.world")))
    p = Problem((-80, -80, 0), (80, 80, 0), world=w, margin_m=3.0, seed=0)
    assert make_planner("rrtconnect").validity(p) == "field"
    assert make_planner("rrtconnect", validity="lattice").validity(p) == "lattice"
    big = Problem((0, 0, 0), (1, 1, 0), world=World.from_boxes(
        [(0, 0, 0, 10, 10, 30)], bounds=(-2500, -2500, 0, 2500, 2500, 120), levels=(60.0,)),
        margin_m=3.0)
    assert make_planner("rrtconnect").validity(big) == "lattice"
    assert make_planner("rrtconnect", validity="field").validity(big) == "field"


def test_lattice_refused_in_a_band() -> None:
    w = city()
    p = Problem((-150, -150, 0), (150, 150, 0), world=w, margin_m=3.0, airspace="band:50,110")
    with pytest.raises(InputError, match="'lattice' plans on the flight levels only"):
        plan(p, "rrtconnect", validity="lattice")
    assert make_planner("rrtconnect").validity(p) == "field"


def test_disconnected_lattice_is_failed_not_no_path() -> None:
    # a wall with a 9.5 m gap: a 3 m margin leaves 3.5 m of the gap, which the 1 m lattice
    # (cell slack 0.71 m each side) does not connect; the field planner gets through
    w = World.from_boxes([(40, 0, 0, 60, 45, 50), (40, 54.5, 0, 60, 100, 50)],
                         bounds=(0.0, 0.0, 0.0, 100.0, 100.0, 60.0), levels=(20.0,))
    p = Problem((10, 50, 0), (90, 50, 0), world=w, margin_m=3.0, seed=0, time_budget_s=5.0)
    r = plan(p, "rrtconnect", validity="lattice", lattice_resolution_m=2.0, cache_dir="off")
    assert r.status is FAILED and "does not connect" in r.message, r.message
    assert "validity='field'" in r.message
    f = plan(p, "rrtconnect", validity="field")
    assert f.solved and f.min_clearance_m >= 3.0 - 1e-9  # type: ignore[operator]
    assert math.isfinite(f.length_m)  # type: ignore[arg-type]


def test_hover_point_in_a_blocked_cell_is_attached_exactly() -> None:
    # 3.5 m from a wall with a 3 m margin: exactly fine, but its 1 m cell is blocked (the
    # cell slack); the route joins the nearest free cell by a certified leg
    w = World.from_boxes([(40, 0, 0, 60, 100, 50)], bounds=(0.0, 0.0, 0.0, 100.0, 100.0, 60.0),
                         levels=(20.0,))
    p = Problem((36.5, 20.2, 0), (10, 90, 0), world=w, margin_m=3.0, seed=0, time_budget_s=5.0)
    r = plan(p, "rrtconnect", validity="lattice", cache_dir="off")
    assert r.solved, r.message
    assert r.info["attach_m"][0] > 0 and r.info["attach_m"][1] == 0
    assert r.waypoints[0] == (36.5, 20.2, 0.0) and r.waypoints[1] == (36.5, 20.2, 20.0)
    assert r.min_clearance_m >= 3.0 - 1e-9  # type: ignore[operator]
    far = Problem((37.0, 20.2, 0), (10, 90, 0), world=w, margin_m=3.0, seed=0)
    r = plan(far, "rrtconnect", validity="lattice", lattice_resolution_m=20.0, cache_dir="off")
    assert r.status == "invalid_start" and "start (37, 20.2, 0): no free cell" in r.message


def test_lattice_keeps_per_building_margins_and_no_fly(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from tests.planners.test_regulation_margins import PROFILE
    from tests.planners.test_regulation_margins import world as regulation_world

    prof = tmp_path / "regs.yaml"
    prof.write_text(PROFILE)
    w = regulation_world()
    for start, goal in (((-15, 0, 0), (15, 0, 0)), ((-40, -30, 0), (-40, 30, 0))):
        p = Problem(start, goal, world=w, regulation=str(prof), seed=2)
        r = plan(p, "rrtconnect", validity="lattice", cache_dir="off")
        assert r.status is SOLVED and r.info["validity"] == "lattice", r.message
        d = np.array([w.subset([i]).route_clearance(r.path) for i in range(3)])
        assert d[0] >= 4.0 - 1e-9 and d[1] >= 25.0 - 1e-9
        assert r.certification is not None and r.certification.passed
        xs, ys = r.path[:, 0], r.path[:, 1]
        assert not ((np.abs(xs + 40) < 15) & (np.abs(ys) < 15)).any()  # the crowd: no-fly


def test_cells_touching_at_a_corner_only_are_not_connected() -> None:
    """No motion crosses between free cells that share only a corner, and the components
    the connectivity test uses (4-connectivity) agree."""
    from utm_toolkit.geometry.freespace import prepare_lattice
    from utm_toolkit.geometry.grid import OccupancyGrid

    mask = np.array([[0, 1], [1, 0]], np.uint8)  # free (0, 0) and (1, 1), diagonal
    rng = np.random.default_rng(5)
    for _ in range(500):
        a, b = rng.uniform(0, 1, 2), rng.uniform(1, 2, 2)
        assert not segment_free(mask, 0.0, 0.0, 1.0, a[0], a[1], b[0], b[1])
    assert not segment_free(mask, 0.0, 0.0, 1.0, 0.5, 0.5, 1.5, 1.5)  # through the corner
    grid = OccupancyGrid(mask[None].astype(bool), 1.0, (0.0, 0.0), (55.0,))
    lat = prepare_lattice(grid, 0.0, paper_inflation=0, three_d=False)
    assert lat.blocked[0].tolist() == mask.tolist()
    assert lat.component(0, 0, 0) != lat.component(0, 1, 1)


def test_levels_solved_in_parallel_give_the_same_route() -> None:
    """level_workers=2 forks two processes that take the flight levels in turn: the route,
    its length and the per-level outcomes are those of the serial run."""
    for p in _problems(2):
        serial = plan(p, make_planner("rrtconnect", validity="lattice", cache_dir="off",
                                      level_workers=1))
        par = plan(p, make_planner("rrtconnect", validity="lattice", cache_dir="off",
                                   level_workers=2))
        assert par.status == serial.status
        assert par.waypoints == serial.waypoints
        assert [(e["altitude_m"], e["status"], e["length_m"]) for e in par.info["levels"]] == \
            [(e["altitude_m"], e["status"], e["length_m"]) for e in serial.info["levels"]]


@pytest.mark.parametrize("after_s", [0.0, 1e9])
def test_levels_solved_in_parallel_when_the_first_is_slow(monkeypatch, after_s: float  # type: ignore[no-untyped-def]
                                                          ) -> None:
    """Auto level_workers solves the first level here and forks for the others only when it
    took long enough (here: always, or never): the route is the serial run's either way."""
    from utm_toolkit.planners.ompl import fork
    from utm_toolkit.planners.ompl import planner as op

    monkeypatch.setattr(op, "PARALLEL_AFTER_S", after_s)
    monkeypatch.setattr(op.OMPLPlanner, "_level_workers",  # two cores, whatever this has
                        lambda self, v, layers: 1 if self.config["level_workers"] else 2)
    forked = []
    real = fork.map_forked
    monkeypatch.setattr(fork, "map_forked",
                        lambda *a, **k: forked.append(a[1]) or real(*a, **k))
    p = _problems(1)[0]
    serial = plan(p, make_planner("rrtconnect", validity="lattice", cache_dir="off",
                                  level_workers=1))
    auto = plan(p, make_planner("rrtconnect", validity="lattice", cache_dir="off"))
    assert auto.waypoints == serial.waypoints
    assert [(e["altitude_m"], e["status"]) for e in auto.info["levels"]] == \
        [(e["altitude_m"], e["status"]) for e in serial.info["levels"]]
    levels = len(p.world.levels)  # type: ignore[union-attr]
    assert forked == ([levels - 1] if after_s == 0.0 else [])


def test_a_level_whose_process_dies_is_a_failed_level(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    """A crash inside OMPL kills only the process solving that level: the level is failed
    with a message, the other levels still give the route."""
    import os
    import signal

    from utm_toolkit.planners.ompl import OMPLPlanner

    p = _problems(1)[0]
    levels = p.world.levels  # type: ignore[union-attr]
    real = OMPLPlanner._layer

    def crashing(self, problem, validity, prep, reused, layer, flat, deadline,  # type: ignore[no-untyped-def]
                 isolated=False):
        if isolated and layer[0] == levels[0]:  # the first level: never skipped
            os.kill(os.getpid(), signal.SIGKILL)
        return real(self, problem, validity, prep, reused, layer, flat, deadline, isolated)

    monkeypatch.setattr(OMPLPlanner, "_layer", crashing)
    r = plan(p, make_planner("rrtconnect", validity="lattice", cache_dir="off",
                             level_workers=2))
    low = [e for e in r.info["levels"] if e["altitude_m"] == levels[0]]
    assert low and low[0]["status"] == "failed"
    assert r.solved and r.min_clearance_m >= p.margin_m - 1e-9  # type: ignore[operator]
