"""numba kernels of the space-time search: the departure times at which a move conflicts.

A move's piece starts ``sigma`` s after the move's departure ``tau``: position
``P0 + U (sigma - s0)`` for ``sigma`` in ``[s0, s1]``. A reserved piece is ``Q(t)``, linear
over ``[r0, r1]``. With ``t = tau + sigma`` the offset between them is affine in
``(sigma, tau)``, so the set of ``(sigma, tau)`` where they are within H horizontally (a
disc's preimage: an ellipse or a strip), within V vertically (a strip) and both pieces
exist (a parallelogram) is convex. Its projection on ``tau``, the departures for which the
pair conflicts, is therefore one interval; its ends are attained at extreme points of the
convex set: vertices of the clipped parallelogram inside the ellipse, crossings of the
ellipse with the polygon's edges, or the ellipse's own tau-extremes. All are closed forms.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def _clip(px, py, n, ax, ay, c):
    """Clip polygon (px, py)[:n] by ax*x + ay*y <= c (Sutherland-Hodgman)."""
    ox = np.empty(n + 2)
    oy = np.empty(n + 2)
    m = 0
    for i in range(n):
        j = (i + 1) % n
        xi, yi, xj, yj = px[i], py[i], px[j], py[j]
        fi = ax * xi + ay * yi - c
        fj = ax * xj + ay * yj - c
        if fi <= 0.0:
            ox[m] = xi
            oy[m] = yi
            m += 1
        if (fi < 0.0 < fj) or (fj < 0.0 < fi):
            lam = fi / (fi - fj)
            ox[m] = xi + lam * (xj - xi)
            oy[m] = yi + lam * (yj - yi)
            m += 1
    return ox, oy, m


@njit(cache=True)
def bad_tau(P0, U, s0, s1, Q0, Q1, r0, r1, H, V):
    """``(found, tau_lo, tau_hi)``: the closed hull of the departures ``tau`` for which the
    move's piece comes within H horizontally and V vertically of the reserved piece."""
    dr = r1 - r0
    W = np.zeros(3)
    if dr > 0:
        for k in range(3):
            W[k] = (Q1[k] - Q0[k]) / dr
    C = np.empty(3)
    M1 = np.empty(3)  # coefficient of sigma
    M2 = np.empty(3)  # coefficient of tau
    for k in range(3):
        C[k] = P0[k] - U[k] * s0 - Q0[k] + W[k] * r0
        M1[k] = U[k] - W[k]
        M2[k] = -W[k]
    # parallelogram: s0 <= sigma <= s1, r0 <= sigma + tau <= r1   (x = sigma, y = tau)
    px = np.array([s0, s1, s1, s0])
    py = np.array([r0 - s0, r0 - s1, r1 - s1, r1 - s0])
    n = 4
    # vertical strip |C_z + M1z sigma + M2z tau| <= V
    if abs(M1[2]) + abs(M2[2]) <= 1e-15:
        if abs(C[2]) > V:
            return False, 0.0, 0.0
    else:
        px, py, n = _clip(px, py, n, M1[2], M2[2], V - C[2])
        if n == 0:
            return False, 0.0, 0.0
        px, py, n = _clip(px, py, n, -M1[2], -M2[2], V + C[2])
        if n == 0:
            return False, 0.0, 0.0
    lo = math.inf
    hi = -math.inf
    H2 = H * H
    for i in range(n):
        gx = C[0] + M1[0] * px[i] + M2[0] * py[i]
        gy = C[1] + M1[1] * px[i] + M2[1] * py[i]
        if gx * gx + gy * gy <= H2:
            lo = min(lo, py[i])
            hi = max(hi, py[i])
        j = (i + 1) % n
        ex = px[j] - px[i]
        ey = py[j] - py[i]
        Bx = M1[0] * ex + M2[0] * ey
        By = M1[1] * ex + M2[1] * ey
        a = Bx * Bx + By * By
        if a <= 1e-24:
            continue
        b = 2.0 * (gx * Bx + gy * By)
        c = gx * gx + gy * gy - H2
        disc = b * b - 4.0 * a * c
        if disc < 0.0:
            continue
        sq = math.sqrt(disc)
        for lam in ((-b - sq) / (2.0 * a), (-b + sq) / (2.0 * a)):
            if 0.0 <= lam <= 1.0:
                t = py[i] + lam * ey
                lo = min(lo, t)
                hi = max(hi, t)
    det = M1[0] * M2[1] - M1[1] * M2[0]
    if abs(det) > 1e-12:
        # tau = w . (y - C_h) on the circle |y| = H; w = second row of M_h^-1
        wx = -M1[1] / det
        wy = M1[0] / det
        wn = math.sqrt(wx * wx + wy * wy)
        for sgn in (-1.0, 1.0):
            yx = sgn * H * wx / wn
            yy = sgn * H * wy / wn
            # x = M_h^-1 (y - C_h)
            bx = yx - C[0]
            by = yy - C[1]
            sig = (M2[1] * bx - M2[0] * by) / det
            tau = (-M1[1] * bx + M1[0] * by) / det
            inside = True
            for i in range(n):
                j = (i + 1) % n
                # counter-clockwise polygon: inside is to the left of every edge
                cr = (px[j] - px[i]) * (tau - py[i]) - (py[j] - py[i]) * (sig - px[i])
                scale = abs(px[j] - px[i]) + abs(py[j] - py[i])
                if cr < -1e-9 * max(scale, 1.0):
                    inside = False
                    break
            if inside:
                lo = min(lo, tau)
                hi = max(hi, tau)
    if lo > hi:
        return False, 0.0, 0.0
    return True, lo, hi


@njit(cache=True)
def move_bad_intervals(P0, U, s0, s1, cand, RP0, RP1, RT0, RT1, H, V, tau_lo, tau_hi, pad):
    """Departure times in ``[tau_lo, tau_hi]`` at which a move (pieces ``P0, U, s0, s1``)
    conflicts with one of the reserved pieces ``cand``: sorted, merged ``(k, 2)`` array of
    closed intervals, each grown by ``pad`` s."""
    out_lo = np.empty(64)
    out_hi = np.empty(64)
    m = 0
    for i in range(P0.shape[0]):
        # the piece's space box does not depend on the departure
        bx0 = min(P0[i, 0], P0[i, 0] + U[i, 0] * (s1[i] - s0[i])) - H
        bx1 = max(P0[i, 0], P0[i, 0] + U[i, 0] * (s1[i] - s0[i])) + H
        by0 = min(P0[i, 1], P0[i, 1] + U[i, 1] * (s1[i] - s0[i])) - H
        by1 = max(P0[i, 1], P0[i, 1] + U[i, 1] * (s1[i] - s0[i])) + H
        bz0 = min(P0[i, 2], P0[i, 2] + U[i, 2] * (s1[i] - s0[i])) - V
        bz1 = max(P0[i, 2], P0[i, 2] + U[i, 2] * (s1[i] - s0[i])) + V
        for q in range(cand.shape[0]):
            j = cand[q]
            # quick rejects: the piece exists for tau + [s0, s1]; boxes must meet
            if RT1[j] < tau_lo + s0[i] - pad or RT0[j] > tau_hi + s1[i] + pad:
                continue
            if (max(RP0[j, 0], RP1[j, 0]) < bx0 or min(RP0[j, 0], RP1[j, 0]) > bx1
                    or max(RP0[j, 1], RP1[j, 1]) < by0 or min(RP0[j, 1], RP1[j, 1]) > by1
                    or max(RP0[j, 2], RP1[j, 2]) < bz0 or min(RP0[j, 2], RP1[j, 2]) > bz1):
                continue
            ok, lo, hi = bad_tau(P0[i], U[i], s0[i], s1[i], RP0[j], RP1[j], RT0[j], RT1[j],
                                 H, V)
            if not ok:
                continue
            lo -= pad
            hi += pad
            if hi < tau_lo or lo > tau_hi:
                continue
            if m >= out_lo.shape[0]:
                a = np.empty(2 * m)
                b = np.empty(2 * m)
                a[:m] = out_lo[:m]
                b[:m] = out_hi[:m]
                out_lo = a
                out_hi = b
            out_lo[m] = lo
            out_hi[m] = hi
            m += 1
    res = np.empty((m, 2))
    if m == 0:
        return res
    order = np.argsort(out_lo[:m])
    k = 0
    res[0, 0] = out_lo[order[0]]
    res[0, 1] = out_hi[order[0]]
    for q in range(1, m):
        a = out_lo[order[q]]
        b = out_hi[order[q]]
        if a <= res[k, 1]:
            if b > res[k, 1]:
                res[k, 1] = b
        else:
            k += 1
            res[k, 0] = a
            res[k, 1] = b
    return res[: k + 1].copy()


@njit(cache=True)
def earliest_free(bad, lo, hi):
    """The earliest time in ``[lo, hi]`` outside the sorted merged intervals ``bad``, or
    ``inf`` when there is none."""
    t = lo
    for k in range(bad.shape[0]):
        if bad[k, 1] < t:
            continue
        if bad[k, 0] > t:
            break
        t = bad[k, 1] + 1e-9  # the intervals are closed: just past the end
    return t if t <= hi else math.inf
