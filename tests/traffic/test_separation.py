"""Exact loss-of-separation detection against the independent brute force, the pinned
semantics (closed airborne intervals, exactly H or V apart is separated) and bad input."""

from __future__ import annotations

import numpy as np
import pytest

from utm_toolkit.errors import InputError
from utm_toolkit.traffic.separation import Trajectories, detect_conflicts

from .brute import brute_conflicts, min_horizontal_when_close


def _random_trajs(seed: int, n: int) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    rng = np.random.default_rng(seed)
    out = {}
    for f in range(n):
        k = int(rng.integers(2, 9))
        t = np.cumsum(rng.uniform(0.5, 15.0, k)) + rng.uniform(0, 60)
        p = rng.uniform([-120, -120, 0], [120, 120, 40], (k, 3))
        if f % 5 == 0:  # some hover (two rows at one place) and some sit on a level
            p[1] = p[0]
            p[:, 2] = 20.0
        out[f"f{f:03d}"] = (t, p)
    return out


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_detector_matches_the_brute_force(seed: int) -> None:
    trajs = _random_trajs(seed, 120)
    rep = detect_conflicts(Trajectories.from_rows(trajs), 30.0, 10.0)
    ref = brute_conflicts(trajs, 30.0, 10.0)
    assert set(rep.pairs) == set(ref)
    assert len(ref) > 50  # the case is not trivial
    for pair, events in ref.items():
        got = rep.pairs[pair]
        assert len(got) == len(events), pair
        np.testing.assert_allclose(np.asarray(got), np.asarray(events), atol=1e-6)
    assert rep.los_events == sum(len(v) for v in ref.values())
    assert rep.min_separation_m == pytest.approx(min_horizontal_when_close(trajs, 10.0),
                                                 abs=1e-9)


def _pair(ta, pa, tb, pb):  # type: ignore[no-untyped-def]
    return Trajectories.from_rows({"a": (np.asarray(ta, float), np.asarray(pa, float)),
                                   "b": (np.asarray(tb, float), np.asarray(pb, float))})


def test_landing_at_the_instant_of_a_take_off_on_one_pad_is_a_loss() -> None:
    # a lands on the pad at t = 10 exactly when b takes off from it
    tr = _pair([0, 10], [[0, 0, 20], [0, 0, 0]], [10, 20], [[0, 0, 0], [0, 0, 20]])
    rep = detect_conflicts(tr, 30.0, 10.0)
    assert rep.pairs == {("a", "b"): ((10.0, 10.0),)}
    # one millisecond later the pad is free
    tr = _pair([0, 10], [[0, 0, 20], [0, 0, 0]], [10.001, 20], [[0, 0, 0], [0, 0, 20]])
    assert detect_conflicts(tr, 30.0, 10.0).conflict_pairs == 0


def test_exactly_h_or_v_apart_is_separated() -> None:
    # parallel flights exactly H = 30 m apart, same level
    tr = _pair([0, 60], [[0, 0, 50], [300, 0, 50]], [0, 60], [[0, 30, 50], [300, 30, 50]])
    assert detect_conflicts(tr, 30.0, 10.0).conflict_pairs == 0
    # crossing on levels exactly V = 10 m apart (the flight levels): separated
    tr = _pair([0, 60], [[0, 0, 50], [300, 0, 50]], [0, 60], [[150, -150, 60],
                                                                [150, 150, 60]])
    assert detect_conflicts(tr, 30.0, 10.0).conflict_pairs == 0
    # 5 cm closer vertically: a loss, around the crossing instant t = 30 s
    tr = _pair([0, 60], [[0, 0, 50], [300, 0, 50]], [0, 60], [[150, -150, 59.95],
                                                                [150, 150, 59.95]])
    rep = detect_conflicts(tr, 30.0, 10.0)
    (lo, hi), = rep.pairs[("a", "b")]
    # relative speed 5*sqrt(2) m/s: within 30 m for 2 * 30 / (5 sqrt 2) s around t = 30
    half = 30.0 / (5.0 * np.sqrt(2.0))
    assert lo == pytest.approx(30.0 - half, abs=1e-6) and hi == pytest.approx(30.0 + half,
                                                                               abs=1e-6)


def test_head_on_same_level_closest_approach() -> None:
    # head-on at 5 m/s each, 10 m lateral offset: LoS while the x gap < sqrt(30^2 - 10^2)
    tr = _pair([0, 100], [[0, 0, 40], [500, 0, 40]], [0, 100], [[500, 10, 40],
                                                                  [0, 10, 40]])
    rep = detect_conflicts(tr, 30.0, 10.0)
    (lo, hi), = rep.pairs[("a", "b")]
    w = np.sqrt(30.0**2 - 10.0**2) / 10.0  # closing speed 10 m/s
    assert lo == pytest.approx(50 - w, abs=1e-6) and hi == pytest.approx(50 + w, abs=1e-6)
    assert rep.min_separation_m == pytest.approx(10.0, abs=1e-9)


def test_events_split_when_separation_is_regained() -> None:
    # b hovers at the origin; a passes over it twice, 60 s apart
    tr = _pair([0, 10, 20, 30], [[-50, 0, 20], [50, 0, 20], [50, 5, 20], [-50, 5, 20]],
               [0, 40], [[0, 0, 20], [0, 0, 20]])
    rep = detect_conflicts(tr, 30.0, 10.0)
    assert rep.conflict_pairs == 1 and rep.los_events == 2


def test_bad_input() -> None:
    tr = _pair([0, 1], [[0, 0, 0], [1, 0, 0]], [0, 1], [[0, 0, 0], [1, 0, 0]])
    for h, v in ((0.0, 10.0), (30.0, -1.0), (float("nan"), 10.0)):
        with pytest.raises(InputError, match="separation"):
            detect_conflicts(tr, h, v)
    with pytest.raises(InputError, match="goes back in time"):
        Trajectories.from_rows({"x": (np.array([0.0, 2.0, 1.0]), np.zeros((3, 3)))})
    with pytest.raises(InputError, match="at least two rows"):
        Trajectories.from_rows({"x": (np.array([0.0]), np.zeros((1, 3)))})
