"""Intent pieces: a flight's operational intent as arrays, the form deconfliction, the
metrics and the files share.

A *piece* is one stretch of a 4D trajectory over which the drone moves along one straight
track (or stays at one point): its track segment ``(AX, AY) -> (BX, BY)`` (m), the track's
altitude range ``[Z0, Z1]`` (m above ground) and its closed time span ``[T0, T1]`` (s). A
piece array is ``(m, 8)`` float with those columns (:data:`AX` ... :data:`T1`).

The volume of a piece (one F3548 ``Volume4D``, :class:`IntentShape`) is its track grown by
the horizontal buffer ``b_h`` (a polygon circumscribing the exact buffer, reaching at most
:attr:`IntentShape.reach` from the track; a circle of radius ``b_h`` for a piece without
horizontal motion), from ``max(0, Z0 - b_v)`` to ``Z1 + b_v``, over ``[T0, T1]``.

Cutting (:func:`row_pieces`): the rows are split into *runs* (consecutive rows moving in one
direction, or at rest), and each run wherever its horizontal travel since the run's start
reaches a multiple of ``chunk_h``, its vertical travel a multiple of ``chunk_v``, or its time
a multiple of ``chunk_s`` (the instants interpolated on the piecewise-linear rows, so exact).
Within a run the positions are collinear and monotone, so a piece's track is the segment
between its end positions and every instant of the trajectory lies on the track of the piece
whose span holds it. A flight's intent is cut per move (:func:`leg_pieces`, cached on the
leg, and :func:`rest_pieces` for waits in the air and the pad dwell after landing), so the
search can price a move once and shift it in time (:func:`plan_pieces`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

#: Columns of a piece array.
AX, AY, BX, BY, Z0, Z1, T0, T1 = range(8)
#: Longest time span (s) of one piece (a drone at rest, hovering or on its pad).
CHUNK_S = 60.0
#: A piece's horizontal travel, at most, as a share of the horizontal buffer (the vertical:
#: the vertical buffer).
CHUNK_SHARE_H = 1.0 / 3.0
#: Polygon vertices per quarter circle of a buffer's rounded ends.
QUAD_SEGS = 3
#: The circumscribed polygon's growth over the exact buffer radius.
GROW = 1.0 / math.cos(math.pi / (4 * QUAD_SEGS))
#: Two consecutive row moves are one run when their unit directions differ by less.
SAME_DIRECTION = 1e-9


@dataclass(frozen=True)
class IntentShape:
    """The buffers (m) of every volume and how long a piece may be.

    ``buffer_h = H / 2 + e_h`` and ``buffer_v = V / 2 + e_v`` (half the separation plus the
    tracking allowance): disjoint intents keep two flights' trajectories ``2 b_h`` apart
    horizontally or ``2 b_v`` vertically at every instant.
    """

    buffer_h: float
    buffer_v: float
    chunk_s: float = CHUNK_S

    @property
    def reach(self) -> float:
        """How far (m) a volume's outline reaches from its track, at most."""
        return GROW * self.buffer_h

    @property
    def chunk_h(self) -> float:
        """The longest horizontal travel (m) of one piece."""
        return max(self.buffer_h * CHUNK_SHARE_H, 1.0)

    @property
    def chunk_v(self) -> float:
        """The longest vertical travel (m) of one piece."""
        return max(self.buffer_v, 1.0)

    @property
    def key(self) -> tuple[float, float, float]:
        """``(chunk_h m, chunk_v m, chunk_s s)``: what splitting a track into pieces depends on."""
        return (self.chunk_h, self.chunk_v, self.chunk_s)

    def lower(self, z0: np.ndarray | float) -> Any:
        """Volume floors (m) of tracks starting at ``z0``: ``max(0, z0 - b_v)``."""
        return np.maximum(0.0, np.asarray(z0, dtype=float) - self.buffer_v)

    def upper(self, z1: np.ndarray | float) -> Any:
        """Volume ceilings (m) of tracks ending at ``z1``: ``z1 + b_v``."""
        return np.asarray(z1, dtype=float) + self.buffer_v

    def area(self, pieces: np.ndarray) -> np.ndarray:
        """Outline areas (m^2): ``2 R L + 3 R^2`` for a moving piece's polygon (``R`` the
        reach; its caps are half 12-gons inscribed in radius R), ``pi b_h^2`` for a circle."""
        L = np.hypot(pieces[:, BX] - pieces[:, AX], pieces[:, BY] - pieces[:, AY])
        R = self.reach
        return np.where(still(pieces), math.pi * self.buffer_h ** 2, 2.0 * R * L + 3.0 * R * R)

    def measure(self, pieces: np.ndarray) -> np.ndarray:
        """4D measures (m^3 s) of the pieces' volumes: area x height x duration."""
        h = self.upper(pieces[:, Z1]) - self.lower(pieces[:, Z0])
        return self.area(pieces) * h * (pieces[:, T1] - pieces[:, T0])  # type: ignore[no-any-return]


def still(pieces: np.ndarray) -> np.ndarray:
    """Pieces without horizontal motion (their volume is a circle)."""
    return (np.abs(pieces[:, BX] - pieces[:, AX]) <= 1e-6) & \
        (np.abs(pieces[:, BY] - pieces[:, AY]) <= 1e-6)  # type: ignore[no-any-return]


def row_pieces(t: np.ndarray, p: np.ndarray, shape: IntentShape) -> np.ndarray:
    """The pieces (m, 8) of a trajectory's rows ``t`` (n,) s, ``p`` (n, 3) m (see the module
    docstring). A single row gives one piece of no duration."""
    t = np.asarray(t, dtype=float)
    p = np.asarray(p, dtype=float).reshape(-1, 3)
    if len(t) < 2:
        out = np.zeros((len(t), 8))
        if len(t):
            out[0] = (p[0, 0], p[0, 1], p[0, 0], p[0, 1], p[0, 2], p[0, 2], t[0], t[0])
        return out
    from ._piece_kernels import row_pieces_kernel

    ch, cv, cs = shape.key
    return row_pieces_kernel(np.ascontiguousarray(t), np.ascontiguousarray(p), ch, cv, cs,
                             SAME_DIRECTION)  # type: ignore[no-any-return]


def rest_pieces(xyz: np.ndarray | tuple[float, float, float], t0: float, t1: float,
                shape: IntentShape) -> np.ndarray:
    """The pieces of a drone at rest at ``xyz`` (m) over ``[t0, t1]`` (s): none when the
    span is empty, else one per ``chunk_s``."""
    if t1 - t0 <= 1e-9:
        return np.zeros((0, 8))
    x, y, z = (float(v) for v in np.asarray(xyz, dtype=float).reshape(3))
    n = max(1, int(math.ceil((t1 - t0) / shape.chunk_s - 1e-9)))
    cuts = np.minimum(t0 + shape.chunk_s * np.arange(n + 1), t1)
    cuts[-1] = t1
    out = np.empty((n, 8))
    out[:, :6] = (x, y, x, y, z, z)
    out[:, T0], out[:, T1] = cuts[:-1], cuts[1:]
    return out


def leg_pieces(leg: Any, linearisation_m: float, shape: IntentShape) -> np.ndarray:
    """A leg's pieces relative to its start (times from 0), from its 4D rows: cached on the
    leg, or for a translated leg its prototype's moved (made when asked for). Read-only."""
    proto, off = leg.prototype
    if proto is not leg:
        return translate(leg_pieces(proto, linearisation_m, shape), off)
    cache: dict[tuple, np.ndarray] = leg.__dict__.setdefault("_ipieces", {})
    key = (float(linearisation_m),) + shape.key
    hit = cache.get(key)
    if hit is None:
        tau, p = leg.rel_rows(linearisation_m)
        hit = row_pieces(tau, p, shape)
        hit.flags.writeable = False
        cache[key] = hit
    return hit


def translate(pieces: np.ndarray, offset: np.ndarray) -> np.ndarray:
    """Pieces moved by ``offset`` (3,) m (same times)."""
    out = pieces.copy()
    out[:, AX] += offset[0]
    out[:, BX] += offset[0]
    out[:, AY] += offset[1]
    out[:, BY] += offset[1]
    out[:, Z0] += offset[2]
    out[:, Z1] += offset[2]
    out.flags.writeable = False
    return out


def shifted(pieces: np.ndarray, dt: float) -> np.ndarray:
    """Pieces ``dt`` s later."""
    out = pieces.copy()
    out[:, T0] += dt
    out[:, T1] += dt
    return out


def plan_pieces(plan: Any, linearisation_m: float, shape: IntentShape,
                dwell_s: float = 0.0) -> np.ndarray:
    """The intent of a :class:`~.profile.TimedPlan`: each leg's pieces at its start, a drone
    at rest between legs (a hover), and ``dwell_s`` s on the pad after landing."""
    parts: list[np.ndarray] = []
    legs, starts = plan.legs, plan.starts
    for i, (leg, s) in enumerate(zip(legs, starts, strict=True)):
        parts.append(shifted(leg_pieces(leg, linearisation_m, shape), float(s)))
        end = float(s) + leg.duration
        nxt = float(starts[i + 1]) if i + 1 < len(legs) else end + max(float(dwell_s), 0.0)
        if nxt - end > 1e-9:
            parts.append(rest_pieces(leg.points[-1], end, nxt, shape))
    return np.concatenate(parts)
