"""An independent exact loss-of-separation check for the tests: every pair of flights,
every pair of their pieces, closest approach in closed form (numpy, no index, no shared
code with utm_toolkit.traffic)."""

from __future__ import annotations

import numpy as np

TOL = 1e-6  # the toolkit's documented tolerance (m)


def _offsets(ta, pa, tb, pb):  # type: ignore[no-untyped-def]
    """For all piece pairs: (overlap exists, start of overlap, its length, offset of A from
    B at that start, offset rate)."""
    a0, a1 = pa[:-1][:, None, :], pa[1:][:, None, :]
    b0, b1 = pb[:-1][None, :, :], pb[1:][None, :, :]
    sa0, sa1 = ta[:-1][:, None], ta[1:][:, None]
    sb0, sb1 = tb[:-1][None, :], tb[1:][None, :]
    o0 = np.maximum(sa0, sb0)
    o1 = np.minimum(sa1, sb1)
    with np.errstate(divide="ignore", invalid="ignore"):
        va = np.where((sa1 - sa0)[..., None] > 0, (a1 - a0) / (sa1 - sa0)[..., None], 0.0)
        vb = np.where((sb1 - sb0)[..., None] > 0, (b1 - b0) / (sb1 - sb0)[..., None], 0.0)
    d = (a0 + va * (o0 - sa0)[..., None]) - (b0 + vb * (o0 - sb0)[..., None])
    return o0 <= o1, o0, o1 - o0, d, va - vb


def _window_and_closest(ok, T, d, r, V):  # type: ignore[no-untyped-def]
    """The vertical window [lo, hi] (within the overlap, where |dz| < V) and the closest
    horizontal approach inside it: (window exists, lo, hi, s*, s clipped, dmin^2, rr)."""
    Vs = V - TOL
    rz, dz = r[..., 2], d[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        za = np.where(rz != 0, np.minimum((-Vs - dz) / rz, (Vs - dz) / rz), -np.inf)
        zb = np.where(rz != 0, np.maximum((-Vs - dz) / rz, (Vs - dz) / rz), np.inf)
    flat_ok = (rz != 0) | (np.abs(dz) < Vs)
    lo = np.maximum(za, 0.0)
    hi = np.minimum(zb, T)
    win = ok & flat_ok & (za < T) & (zb > 0) & (lo <= hi)
    rh, dh = r[..., :2], d[..., :2]
    rr = (rh * rh).sum(-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        s_star = np.where(rr > 0, -(dh * rh).sum(-1) / rr, lo)
    s_c = np.clip(s_star, lo, hi)
    c = dh + rh * s_c[..., None]
    return win, lo, hi, s_star, (c * c).sum(-1), rr


def piece_pair_los(ta: np.ndarray, pa: np.ndarray, tb: np.ndarray, pb: np.ndarray,
                   H: float, V: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For all piece pairs of two flights: (hit mask, t_lo, t_hi) of the loss of
    separation, found from the closest horizontal approach inside the vertical window."""
    ok, o0, T, d, r = _offsets(ta, pa, tb, pb)
    win, lo, hi, s_star, dmin2, rr = _window_and_closest(ok, T, d, r, V)
    Hs = H - TOL
    hit = win & (dmin2 < Hs * Hs)
    # the horizontal window around the closest approach, cut to the vertical one
    with np.errstate(divide="ignore", invalid="ignore"):
        free = d[..., :2] + r[..., :2] * s_star[..., None]
        w = np.where(rr > 0, np.sqrt(np.maximum(Hs * Hs - (free * free).sum(-1), 0) / rr),
                     np.inf)
    t_lo = o0 + np.maximum(lo, np.where(rr > 0, s_star - w, -np.inf))
    t_hi = o0 + np.minimum(hi, np.where(rr > 0, s_star + w, np.inf))
    return hit, t_lo, t_hi


def merge(intervals: list[tuple[float, float]]) -> list[tuple[float, float]]:
    out: list[list[float]] = []
    for lo, hi in sorted(intervals):
        if out and lo <= out[-1][1] + 1e-9:
            out[-1][1] = max(out[-1][1], hi)
        else:
            out.append([lo, hi])
    return [(a, b) for a, b in out]


def _pairs(trajs):  # type: ignore[no-untyped-def]
    ids = list(trajs)
    for i, a in enumerate(ids):
        ta, pa = trajs[a]
        for b in ids[i + 1:]:
            tb, pb = trajs[b]
            if ta[-1] >= tb[0] and tb[-1] >= ta[0]:
                yield a, b, ta, pa, tb, pb


def brute_conflicts(trajs: dict[str, tuple[np.ndarray, np.ndarray]], H: float, V: float
                    ) -> dict[tuple[str, str], list[tuple[float, float]]]:
    """Every flight pair in loss of separation, with its merged events."""
    out: dict[tuple[str, str], list[tuple[float, float]]] = {}
    for a, b, ta, pa, tb, pb in _pairs(trajs):
        hit, lo, hi = piece_pair_los(ta, pa, tb, pb, H, V)
        if hit.any():
            out[(a, b)] = merge(list(zip(lo[hit].tolist(), hi[hit].tolist(), strict=True)))
    return out


def min_horizontal_when_close(trajs: dict[str, tuple[np.ndarray, np.ndarray]], V: float
                              ) -> float:
    """Smallest horizontal distance between two drones at instants when they are
    vertically closer than V (inf if never)."""
    best = np.inf
    for _, _, ta, pa, tb, pb in _pairs(trajs):
        ok, _, T, d, r = _offsets(ta, pa, tb, pb)
        win, _, _, _, dmin2, _ = _window_and_closest(ok, T, d, r, V)
        if win.any():
            best = min(best, float(np.sqrt(dmin2[win].min())))
    return float(best)
