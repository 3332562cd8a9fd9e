"""Intent pieces: the cuts bound every piece's travel and time, each instant lies on the track
of its piece, outlines and their areas match shapely's buffers, and the kernels (segment
distance, the search's bad departures, containment) agree with independent shapely
computations."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely

from utm_toolkit.traffic._intent_kernels import containment, seg_dist2
from utm_toolkit.traffic.intents import volumes_of
from utm_toolkit.traffic.pieces import (
    AX,
    AY,
    BX,
    BY,
    GROW,
    T0,
    T1,
    Z0,
    Z1,
    IntentShape,
    leg_pieces,
    plan_pieces,
    rest_pieces,
    row_pieces,
    translate,
)
from utm_toolkit.traffic.profile import Speeds, TimedPlan, legs_of
from utm_toolkit.traffic.reservations import SEARCH_PAD_S, Reservations

SHAPE = IntentShape(15.0, 5.0)


def _random_rows(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """A trajectory of straight runs, rests and climbs, with uneven row times."""
    t = [0.0]
    p = [np.array([0.0, 0.0, 30.0])]
    for _ in range(int(rng.integers(2, 8))):
        kind = rng.integers(0, 3)
        step = (rng.normal(size=3) * [40, 40, 0] if kind == 0 else
                np.array([0.0, 0.0, rng.uniform(-10, 20)]) if kind == 1 else np.zeros(3))
        n = int(rng.integers(1, 6))
        for _ in range(n):
            t.append(t[-1] + rng.uniform(0.2, 15.0))
            p.append(p[-1] + step / n)
    z = np.array(p)
    z[:, 2] = np.maximum(z[:, 2], 0.0)
    return np.array(t), z


@pytest.mark.parametrize("seed", range(12))
def test_pieces_bound_travel_and_hold_every_instant_on_their_track(seed: int) -> None:
    rng = np.random.default_rng(seed)
    t, p = _random_rows(rng)
    P = row_pieces(t, p, SHAPE)
    # contiguous in time, from the first row to the last
    assert P[0, T0] == t[0] and P[-1, T1] == t[-1]
    assert np.all(P[1:, T0] == P[:-1, T1])
    assert np.all(P[:, T1] - P[:, T0] <= SHAPE.chunk_s + 1e-9)
    assert np.all(np.hypot(P[:, BX] - P[:, AX], P[:, BY] - P[:, AY]) <= SHAPE.chunk_h + 1e-9)
    assert np.all(P[:, Z1] - P[:, Z0] <= SHAPE.chunk_v + 1e-9)
    for s in rng.uniform(t[0], t[-1], 400):
        q = np.array([np.interp(s, t, p[:, k]) for k in range(3)])
        k = int(np.searchsorted(P[:, T0], s, side="right") - 1)
        seg = shapely.LineString([(P[k, AX], P[k, AY]), (P[k, BX], P[k, BY])]) \
            if (P[k, AX], P[k, AY]) != (P[k, BX], P[k, BY]) else shapely.Point(P[k, AX], P[k, AY])
        assert seg.distance(shapely.Point(q[0], q[1])) <= 1e-7
        assert P[k, Z0] - 1e-9 <= q[2] <= P[k, Z1] + 1e-9


def test_outlines_are_shapely_buffers_and_contain_the_exact_buffer() -> None:
    rng = np.random.default_rng(1)
    P = np.zeros((50, 8))
    P[:, [AX, AY]] = rng.uniform(-100, 100, (50, 2))
    P[:, [BX, BY]] = P[:, [AX, AY]] + rng.normal(size=(50, 2)) * 4
    P[:, [Z0, Z1]] = 40.0
    P[:, T1] = 1.0
    P[:5, [BX, BY]] = P[:5, [AX, AY]]  # circles
    vols = volumes_of("f", P, SHAPE)
    area = SHAPE.area(P)
    for v, row, a in zip(vols, P, area, strict=True):
        line = shapely.LineString([row[[AX, AY]], row[[BX, BY]]])
        exact = line.buffer(SHAPE.buffer_h, quad_segs=64) if line.length > 0 else \
            shapely.Point(row[AX], row[AY]).buffer(SHAPE.buffer_h, quad_segs=64)
        assert v.shape().buffer(1e-9).covers(exact)
        if v.center is None:
            ref = line.buffer(SHAPE.reach, quad_segs=3)
            assert v.shape().symmetric_difference(ref).area < 1e-6
            assert a == pytest.approx(v.shape().area, rel=1e-12)
        else:
            assert v.radius == SHAPE.buffer_h and a == pytest.approx(math.pi * 15.0 ** 2)
    assert SHAPE.reach == pytest.approx(15.0 * GROW)


def test_segment_distance_matches_shapely() -> None:
    rng = np.random.default_rng(2)
    for trial in range(3000):
        a, b, c, d = rng.uniform(-10, 10, (4, 2))
        if trial % 5 == 0:
            b = a.copy()  # a point
        if trial % 7 == 0:
            d = c + (b - a) * rng.uniform(-2, 2)  # parallel
        if trial % 11 == 0:
            c, d = a + (b - a) * 0.3, a + (b - a) * 1.4  # collinear, overlapping
        ga = shapely.LineString([a, b]) if (a != b).any() else shapely.Point(a)
        gb = shapely.LineString([c, d]) if (c != d).any() else shapely.Point(c)
        got = math.sqrt(seg_dist2(*a, *b, *c, *d))
        assert got == pytest.approx(ga.distance(gb), abs=1e-9)


def _conflict_ref(q: np.ndarray, s: np.ndarray, R: float, bv: float) -> bool:
    """Space part of the planning conflict, by shapely."""
    lo = max(max(0.0, q[Z0] - bv), max(0.0, s[Z0] - bv))
    hi = min(q[Z1], s[Z1]) + bv
    if hi - lo <= 1e-6:
        return False
    ga = shapely.LineString([q[[AX, AY]], q[[BX, BY]]]) if (q[[AX, AY]] != q[[BX, BY]]).any() \
        else shapely.Point(q[[AX, AY]])
    gb = shapely.LineString([s[[AX, AY]], s[[BX, BY]]]) if (s[[AX, AY]] != s[[BX, BY]]).any() \
        else shapely.Point(s[[AX, AY]])
    return bool(ga.distance(gb) < 2 * R)


@pytest.mark.parametrize("seed", range(4))
def test_bad_departures_are_exactly_the_sampled_conflicts(seed: int) -> None:
    rng = np.random.default_rng(seed)
    res = Reservations(SHAPE)
    store = []
    for owner in range(40):
        t, p = _random_rows(rng)
        p[:, :2] += rng.uniform(-150, 150, 2)
        P = row_pieces(t + rng.uniform(0, 300), p, SHAPE)
        res.add(P, owner)
        store.append(P)
    S = np.concatenate(store)
    t, p = _random_rows(rng)
    Q = row_pieces(t, p, SHAPE)
    bad = res.bad_departures(Q, 0.0, 400.0)
    assert np.all(np.diff(bad[:, 0]) > 0) and np.all(bad[:, 1] >= bad[:, 0])
    space = [[j for j in range(len(S)) if _conflict_ref(Q[k], S[j], SHAPE.reach, 5.0)]
             for k in range(len(Q))]
    hits = 0
    for tau in np.linspace(0.0, 400.0, 1601):
        conflict = any(S[j, T0] < Q[k, T1] + tau and tau + Q[k, T0] < S[j, T1]
                       for k in range(len(Q)) for j in space[k])
        inside = bool(((bad[:, 0] <= tau) & (tau <= bad[:, 1])).any())
        near_edge = bool((np.abs(bad - tau) <= 2 * SEARCH_PAD_S).any())
        if not near_edge:
            assert conflict == inside
        hits += conflict
        # and the store's own check says the same for that departure
        if not near_edge:
            Qt = Q.copy()
            Qt[:, [T0, T1]] += tau
            assert (res.conflicts(Qt) >= 0) == conflict
    assert hits > 20


def test_containment_against_shapely() -> None:
    rng = np.random.default_rng(5)
    t, p = _random_rows(rng)
    P = row_pieces(t, p, SHAPE)
    vols = volumes_of("f", P, SHAPE)
    ts = rng.uniform(t[0], t[-1], 3000)
    base = np.column_stack([np.interp(ts, t, p[:, k]) for k in range(3)])
    off = rng.normal(size=(3000, 3)) * [12.0, 12.0, 4.0]
    q = base + off
    got = containment(ts, q, P, SHAPE.buffer_h, SHAPE.reach, SHAPE.buffer_v, 0.0)
    for k in range(3000):
        ref = any(v.time_start <= ts[k] <= v.time_end
                  and v.altitude_lower <= q[k, 2] <= v.altitude_upper
                  and v.shape().covers(shapely.Point(q[k, 0], q[k, 1])) for v in vols)
        if got[k] == 1:
            assert ref
        elif got[k] == 0:
            assert not ref
    assert (got == 1).sum() > 500 and (got == 0).sum() > 500


def test_leg_pieces_translate_with_the_leg_and_plans_add_hovers_and_dwell() -> None:
    speeds = Speeds(5.0, 2.0, 1.5, 2.0)
    legs = legs_of(np.array([[0.0, 0, 0], [0, 0, 30], [80, 0, 30], [80, 60, 30], [80, 60, 0]]),
                   speeds)
    proto = legs[2]
    off = np.array([10.0, -5.0, 2.0])
    moved = proto.translated(off)
    a = leg_pieces(proto, 0.25, SHAPE)  # cached on the prototype, moved for the copy
    assert leg_pieces(proto, 0.25, SHAPE) is a
    assert np.array_equal(leg_pieces(moved, 0.25, SHAPE), translate(a, off))
    twice = moved.translated(-off)  # a translation of a translation: the same prototype
    assert twice.prototype[0] is proto and np.allclose(twice.prototype[1], 0.0)
    assert np.allclose(leg_pieces(twice, 0.25, SHAPE), a)
    # the rows of the moved leg are the prototype's moved, the same as made from scratch
    fresh = type(proto)(proto.points + off, proto.cum, proto.v, proto.a, proto.duration)
    assert np.allclose(moved.rel_rows(0.25)[1], fresh.rel_rows(0.25)[1])
    starts = np.concatenate([[0.0], np.cumsum([leg.duration for leg in legs[:-1]])])
    starts[2:] += 7.0  # a 7 s hover before the third leg
    plan = TimedPlan(tuple(legs), tuple(starts.tolist()))
    P = plan_pieces(plan, 0.25, SHAPE, dwell_s=3.0)
    rest = rest_pieces(legs[1].points[-1], starts[1] + legs[1].duration, starts[2], SHAPE)
    assert len(rest) == 1 and rest[0, T1] - rest[0, T0] == pytest.approx(7.0)
    assert any(np.allclose(row, rest[0]) for row in P)
    assert P[-1, T1] == pytest.approx(plan.arrival_s + 3.0) and P[-1, Z1] == 0.0
    assert np.all(P[1:, T0] >= P[:-1, T1] - 1e-9)
