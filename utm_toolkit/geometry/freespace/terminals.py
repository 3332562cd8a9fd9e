"""Terminals: the certified ways between a point (a start, a goal, a vertiport, a hover point)
and a lattice's free nodes, and the one-line reason when there is none.

The cell holding the point serves when the grid allows its vertical leg to a level over the
leg's whole height (:meth:`.Lattice.column_ok`). The grid's restriction is conservative (it
includes a cell slack and treats every occupied cell as a full column band), so where it
refuses and a clearance model is known the point is joined exactly instead: its vertical
column is checked against the model, then straight legs at the level's altitude to the
nearest free nodes (up to ``max_nodes`` per level, within a few margins) are certified by
exact segment excess. Only where no certified connection exists is the point refused, and
the reason says which part failed. Every consumer of free space (grid planners, OMPL's
lattice validity, traffic's vertiports) attaches through :func:`terminals` and :func:`attach`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ...errors import InvalidEndpointError
from ..clearance import TOL_M
from .lattice import GROUND_TOL_M, Lattice

if TYPE_CHECKING:  # pragma: no cover
    from ..clearance import ClearanceModel

Point3 = tuple[float, float, float]

#: Nearby free nodes joined per level, by certified legs, when the point's own cell cannot
#: take it.
NEARBY_NODES = 8
#: Above this many cells per level, terminals check a point's column exactly instead of
#: computing the grid's column mask (a distance transform of every level).
COLUMN_MASK_MAX_CELLS = 1_000_000
#: Exact leg checks per batch (nearest candidates first).
_BATCH = 32


@dataclass(frozen=True)
class Terminal:
    """A way onto (start) or off (goal) the lattice: the node ``(L, iy, ix)``, the leg's
    length (m) and its points from the point to the attach point at the node's level (for
    a start; a goal's leg is read in reverse)."""

    node: tuple[int, int, int]
    cost_m: float
    leg: tuple[Point3, ...]

    @property
    def attach(self) -> Point3:
        """Where the leg meets the lattice (a free node's centre, or the point's x, y at the
        node's altitude when its own cell serves)."""
        return self.leg[-1]

    @property
    def level(self) -> int:
        """The flight level index of the terminal's node."""
        return self.node[0]


def search_radius_m(lat: Lattice, model: ClearanceModel) -> float:
    """How far (m) from a point its certified legs to free nodes are looked for."""
    res = lat.resolution
    return min(max(4.0 * res, 3.0 * model.max_margin_m + 2.0 * res), 100.0 * res)


def attach(lat: Lattice, L: int, model: ClearanceModel, p: Point3 | np.ndarray,
           max_nodes: int = 1) -> list[tuple[tuple[int, int, int], float, Point3]]:
    """Free nodes of level ``L`` that point ``p`` (at that level's altitude) joins by a
    straight leg certified exactly against ``model``, nearest first: ``(node, leg length m,
    node centre)``; ``p``'s own cell alone (length 0, the point itself) when it is free.
    Empty when none within :func:`search_radius_m`."""
    x, y, z = float(p[0]), float(p[1]), float(p[2])
    iy, ix = lat.cell_of(x, y)
    _, ny, nx = lat.shape
    if lat.in_grid(iy, ix) and not lat.blocked[L, iy, ix]:
        return [((L, iy, ix), 0.0, (x, y, z))]
    radius = search_radius_m(lat, model)
    r = int(math.ceil(radius / lat.resolution))
    y0, y1 = max(iy - r, 0), min(iy + r + 1, ny)
    x0, x1 = max(ix - r, 0), min(ix + r + 1, nx)
    if y0 >= y1 or x0 >= x1:
        return []
    fy, fx = np.nonzero(lat.blocked[L, y0:y1, x0:x1] == 0)
    fy, fx = fy + y0, fx + x0
    cx, cy = lat.cell_center(fy, fx)
    cx, cy = np.atleast_1d(np.asarray(cx, float)), np.atleast_1d(np.asarray(cy, float))
    d = np.hypot(cx - x, cy - y)
    order = np.flatnonzero(d <= radius)
    order = order[np.argsort(d[order], kind="stable")]
    out: list[tuple[tuple[int, int, int], float, Point3]] = []
    top = np.array([x, y, z])
    for k0 in range(0, len(order), _BATCH):
        idx = order[k0:k0 + _BATCH]
        B = np.column_stack([cx[idx], cy[idx], np.full(len(idx), z)])
        ok = model.segments_keep(np.repeat(top[None], len(B), 0), B, TOL_M)
        for k in np.flatnonzero(ok):
            j = int(idx[k])
            out.append(((L, int(fy[j]), int(fx[j])), float(d[j]),
                        (float(cx[j]), float(cy[j]), z)))
            if len(out) >= max_nodes:
                return out
    return out


def terminals(lat: Lattice, model: ClearanceModel | None, p: Point3, levels: list[int],
              max_nodes: int = NEARBY_NODES) -> tuple[tuple[Terminal, ...], dict[int, str]]:
    """The ways between point ``p`` and the lattice at ``levels`` (see the module
    docstring), and for each level without one, why (``"grid"``: the grid refuses and no
    model can decide exactly; else the exact check that failed). ``model`` is None for a
    lattice without a clearance model (a bare grid, the paper's protocol)."""
    if not lat.certified:
        model = None
    iy, ix = lat.cell_of(p[0], p[1])
    inside = lat.in_grid(iy, ix)
    out: list[Terminal] = []
    why: dict[int, str] = {}
    for L in levels:
        h = lat.levels[L]
        col: tuple[Point3, ...] = (p,) if abs(p[2] - h) <= GROUND_TOL_M else \
            (p, (p[0], p[1], h))
        vert = abs(p[2] - h)
        # on a large lattice one exact column check beats a full-grid column mask
        if inside and (model is None or lat.shape[1] * lat.shape[2] <= COLUMN_MASK_MAX_CELLS) \
                and lat.column_ok(iy, ix, p[2], L):
            out.append(Terminal((L, iy, ix), vert, col))
            continue
        if model is None:
            why[L] = "grid"
            continue
        excess = model.route_excess(np.asarray(col, float))
        if excess < -TOL_M:
            into = float(model.world.distance(np.asarray([p], float))[0]) <= 1e-9 \
                if model.world.buildings else False
            why[L] = "grid" if into else (f"its vertical leg to {h:g} m comes "
                                          f"{-excess:.2f} m inside the margin")
            continue
        if inside and not lat.blocked[L, iy, ix]:
            # its own node is free; only the grid's conservative column test refused
            out.append(Terminal((L, iy, ix), vert, col))
            continue
        near = attach(lat, L, model, col[-1], max_nodes)
        if near:
            out.extend(Terminal(node, vert + d, (*col, centre)) for node, d, centre in near)
        else:
            why[L] = (f"no straight leg at {h:g} m from it to an unrestricted node within "
                      f"{search_radius_m(lat, model):.0f} m keeps the margin")
    return tuple(out), why


def _which(what: str) -> str:
    return "goal" if "goal" in what else "start"


def explain_blocked(lat: Lattice, p: Point3, L: int, what: str) -> InvalidEndpointError:
    """Why the grid connects ``p`` (the start or the goal, ``what``) to no node of level
    ``L`` (an obstacle, or the margin)."""
    g = lat.grid
    iy, ix = g.cell_of(p[0], p[1])
    where_p = f"{what} ({p[0]:g}, {p[1]:g}, {p[2]:g})"
    if not lat.in_grid(iy, ix):
        return InvalidEndpointError(_which(what), f"{where_p} is outside the grid")
    if g.data[L, iy, ix]:
        dist = g.nearest_free_distance(L, iy, ix)
        where = f"at {g.levels[L]:g} m"
        if L == 0 and g.vertical == "band":
            where = f"at or below {g.levels[0]:g} m"
        return InvalidEndpointError(_which(what), f"{where_p} is inside an obstacle {where}; "
                                    f"the nearest free cell is {dist:.1f} m away")
    restricted = g.with_data(lat.blocked.astype(bool))
    dist = restricted.nearest_free_distance(L, iy, ix)
    rule = (f"the {lat.margin_m:g} m margin" if lat.certified
            else f"the paper's {lat.paper_inflation}-cell inflation")
    more = (f"; the nearest unrestricted cell is {dist:.1f} m away" if math.isfinite(dist)
            else "; that level has no unrestricted cell")
    return InvalidEndpointError(_which(what), f"{where_p} is within {rule} of a building "
                                f"at {g.levels[L]:g} m{more}")


def refusal(lat: Lattice, p: Point3, what: str, levels: list[int],
            why: dict[int, str]) -> InvalidEndpointError:
    """No way connects ``p`` (the start or the goal, ``what`` names it) to any of
    ``levels``: the grid's reason, or (with a clearance model) which exact check failed."""
    first = levels[0]
    reason = why.get(first, "grid")
    if reason == "grid":
        err = explain_blocked(lat, p, first, what)
        if len(levels) > 1:
            return InvalidEndpointError(
                err.which, f"{err} (and no other flight level is reachable there)")
        return err
    more = " (and on every other level)" if len(levels) > 1 else ""
    return InvalidEndpointError(_which(what), f"{what} ({p[0]:g}, {p[1]:g}, {p[2]:g}) cannot "
                                f"be joined to the lattice by a certified connection: "
                                f"{reason}{more}")
