"""The ``corridors`` traffic strategy: flights on an air-route network, strategically
deconflicted in time on its edges within their capacity.

The network is a file (``-o network=FILE``, validated against the world) or generated for the
world (``auto``: streets for an OpenStreetMap world, lanes otherwise), with the edges that do
not keep the traffic's clearance model closed. Every vertiport of the demand is linked to it
(:func:`~utm_toolkit.geometry.network.link_pads`: a column above the pad and a level leg to
each of its nearest nodes, certified); a flight uses only its own pads' links.

Flights are taken in priority then first-come order. For each, up to ``routes`` distinct
routes on the network (the shortest, then ones that avoid its edges where the detour is
short) are timed by the route follower (rest-to-rest legs split at the corners, the same
timing ``utm simulate`` flies) and the earliest departure, from the requested one, is found
at which

- its operational intent (F3548) meets none of the accepted ones (the exact planning
  conflict of :class:`~.reservations.Reservations`: disjoint intents keep the separation, on
  shared edges and at shared nodes alike, by time);
- every edge of the route holds at most its ``capacity`` drones at once, this one included
  (a drone occupies an edge from the instant it reaches the edge's first node to the instant
  it reaches its last);
- no edge is flown while a restricting constraint (``-o constraints=FILE``: prohibited, or
  requiring an authorisation) whose volume, grown by the margin, touches it is active.

The route with the earliest arrival wins; a flight whose arrival delay would exceed the
maximum delay is rejected, never forced. The delay is counted over the flight's shortest
network route flown on time (``delay_over=network``, the structure's own schedule) or over
its free-route optimum, the solo route of the other strategies (``delay_over=free``: the
network's detour then uses up the delay too). Either way ``delay_s`` and ``extra_m`` of the
outcomes are against the free-route optimum. Trajectories follow the edges' centrelines,
so they stay within the edges' widths. ``metrics`` (merged into the traffic metrics) hold
the per-edge peak occupancy against capacity and how far any trajectory strays from its
edges.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from .strategies import BaseStrategy, StrategyOption, priority_order

if TYPE_CHECKING:  # pragma: no cover
    from ..geometry.network import Network
    from .core import FlightOutcome, TrafficContext
    from .demand import FlightRequest

#: A departure the exact check refused is retried this much later (s), a few times.
RETRY_S = 0.5
RETRIES = 8


def pad_name(x: float, y: float) -> str:
    """The pad id of a ground point: its coordinates (m, mm precision)."""
    return f"{x:.3f},{y:.3f}"


def occupancy_forbidden(spans: Sequence[tuple[float, float]], a: float, b: float,
                        capacity: int) -> list[tuple[float, float]]:
    """Departures ``tau`` at which an edge occupied over ``[tau + a, tau + b]`` (s from the
    departure) would be over ``capacity`` at some instant, given the accepted occupancies
    ``spans`` (absolute s): the open intervals ``(p - b, q - a)`` for every stretch
    ``[p, q)`` during which ``capacity`` or more of ``spans`` hold the edge at once."""
    if len(spans) < capacity:
        return []
    ev = sorted([(s, 1) for s, _ in spans] + [(f, -1) for _, f in spans],
                key=lambda e: (e[0], e[1]))  # an interval ends before another opens there
    out: list[tuple[float, float]] = []
    n = 0
    start = 0.0
    for t, d in ev:
        before = n
        n += d
        if before < capacity <= n:
            start = t
        elif n < capacity <= before and t > start:
            out.append((start - b, t - a))
    return out


def peak_occupancy(spans: Sequence[tuple[float, float]]) -> int:
    """The most intervals (closed-open) of ``spans`` overlapping at one instant."""
    ev = sorted([(s, 1) for s, _ in spans] + [(f, -1) for _, f in spans],
                key=lambda e: (e[0], e[1]))
    n = best = 0
    for _, d in ev:
        n += d
        best = max(best, n)
    return best


def earliest(lo: float, hi: float, bad: list[tuple[float, float]]) -> float | None:
    """The earliest time in ``[lo, hi]`` outside every interval of ``bad`` (treated as
    closed), or None."""
    t = lo
    for a, b in sorted(bad):
        if a > t:
            break
        t = max(t, b)
    if t > lo:
        t += 1e-6  # just past the end of a closed interval
    return t if t <= hi else None


class CorridorsStrategy(BaseStrategy):
    """Flights on an air-route network, deconflicted in time within each edge's capacity."""

    name: ClassVar[str] = "corridors"
    summary: ClassVar[str] = ("fixed air routes: flights on a network (-o network=FILE), "
                              "deconflicted in time on its edges within their capacity")
    separates: ClassVar[bool] = True
    options: ClassVar[tuple[StrategyOption, ...]] = (
        StrategyOption("network", str, "auto",
                       "a network GeoJSON file (`utm network build`), or auto|streets|grid: "
                       "generated for the world"),
        StrategyOption("routes", int, 3, "distinct network routes tried per flight",
                       min=1, max=20),
        StrategyOption("link_nodes", int, 8, "network positions each vertiport is linked to", min=1,
                       max=50),
        StrategyOption("delay_over", str, "network",
                       "what the maximum delay is counted over: the flight's shortest network "
                       "route flown on time (network), or its free-route optimum (free: the "
                       "network's detour counts as delay)", choices=("network", "free")),
        StrategyOption("constraints", str, "",
                       "an airspace constraints file: restricting volumes close the edges "
                       "they touch while active"),
    )

    def __init__(self, **opts: Any) -> None:
        super().__init__(**opts)
        #: per-edge and per-flight figures of the last plan (merged into the metrics)
        self.metrics: dict[str, Any] = {}

    # ------------------------------------------------------------------ set-up
    def network(self, ctx: TrafficContext, requests: Sequence[FlightRequest]
                ) -> tuple[Network, int]:
        """The network with the demand's pads linked, and how many edges the margin
        closed."""
        from dataclasses import replace

        from ..geometry.network import NetworkSpec, link_pads, network_for

        resolved = network_for(ctx.world, ctx.model, str(self.config["network"]))
        pads = {pad_name(*p): p for r in requests for p in (r.start, r.goal)}
        spec = replace(NetworkSpec(), link_nodes=int(self.config["link_nodes"]))
        net = link_pads(resolved.network, ctx.model,
                        [(k, float(x), float(y)) for k, (x, y) in sorted(pads.items())], spec)
        return net, resolved.closed_by_margin

    def closures(self, ctx: TrafficContext, net: Network, t0: float, t1: float
                 ) -> dict[int, list[tuple[float, float]]]:
        """Per edge index, when a restricting constraint closes it within ``[t0, t1)``."""
        path = str(self.config["constraints"]).strip()
        if not path:
            return {}
        from ..geometry.constraints import read_constraints

        cs = read_constraints(path, world=ctx.world).restricting().grown(ctx.margin_m)
        a = np.concatenate([g[:-1] for g in net.geometry])
        b = np.concatenate([g[1:] for g in net.geometry])
        seg_edge = np.repeat(np.arange(net.n_edges), [len(g) - 1 for g in net.geometry])
        out: dict[int, list[tuple[float, float]]] = {}
        seen: set[tuple[int, tuple[int, int]]] = set()
        for s, ref in cs.near_pieces(a, b):
            e = int(seg_edge[s])
            if (e, ref) in seen or not cs.volume(ref).spans(a[s], b[s]):
                continue
            seen.add((e, ref))
            out.setdefault(e, []).extend(cs.intervals(ref, t0, t1))
        return out

    # ------------------------------------------------------------------ planning
    def plan(self, ctx: TrafficContext, requests: Sequence[FlightRequest]
             ) -> list[FlightOutcome]:
        """Every request routed on the network at its earliest departure whose intent
        is disjoint from the accepted ones and whose edges stay within capacity."""
        from ..geometry.network.model import VERTIPORT
        from ..geometry.network.route import alternatives, route_points
        from .pieces import shifted
        from .profile import TimedPlan, legs_of
        from .reservations import Reservations

        net, closed_margin = self.network(ctx, requests)
        horizon = (min((r.requested_departure_s for r in requests), default=0.0),
                   max((r.requested_departure_s for r in requests), default=0.0)
                   + ctx.max_delay_s + 24 * 3600.0)
        closed = self.closures(ctx, net, *horizon)
        vport = net.kinds == VERTIPORT
        res = Reservations(ctx.shape)
        spans: dict[int, list[tuple[float, float]]] = {}
        routes_of: dict[str, list[int]] = {}
        offtrack = 0.0
        out: list[FlightOutcome] = []
        k_routes = int(self.config["routes"])
        for k, req in enumerate(priority_order(requests)):
            t0 = time.perf_counter()
            corr, solo = ctx.solo(req)
            if solo is None:
                out.append(ctx.reject(req, ctx.no_route_reason(req, corr), None, t0))
                continue
            try:
                s_pad = net.node(f"pad:{pad_name(*req.start)}")
                g_pad = net.node(f"pad:{pad_name(*req.goal)}")
            except KeyError:
                out.append(ctx.reject(req, "a vertiport has no link to the network that "
                                      "keeps the margin", solo, t0))
                continue
            # only this flight's own pad links: no landing on another pad on the way
            others = vport & ~(net.src == s_pad) & ~(net.dst == g_pad)
            cands = alternatives(net, s_pad, g_pad, k_routes, exclude=others)
            if not cands:
                out.append(ctx.reject(req, "its vertiports are not connected on the network",
                                      solo, t0))
                continue
            req_t = req.requested_departure_s
            ref0: float | None = None  # the shortest network route's duration on time
            if self.config["delay_over"] == "network":
                ref0 = _duration(net, cands[0], ctx.speeds)
            best: tuple[float, Any, list[int], list[tuple[float, float]], np.ndarray] | None \
                = None
            for edges in cands:
                legs = legs_of(route_points(net, edges), ctx.speeds)
                starts = np.concatenate([[0.0], np.cumsum([g.duration for g in legs])[:-1]])
                plan0 = TimedPlan(tuple(legs), tuple(float(s) for s in starts))
                # the latest departure that keeps the arrival delay within the maximum
                hi = req_t + ctx.max_delay_s + (ref0 if ref0 is not None else solo[0]) \
                    - plan0.arrival_s
                if hi < req_t:
                    continue
                occ = _edge_times(net, edges, legs, starts)
                rel = ctx.pieces(plan0)
                bad = [tuple(iv) for iv in res.bad_departures(rel, req_t, hi)]
                for e, (a, b) in zip(edges, occ, strict=True):
                    bad += occupancy_forbidden(spans.get(e, ()), a, b, int(net.capacity[e]))
                    bad += [(w0 - b, w1 - a) for w0, w1 in closed.get(e, ())]
                for _ in range(RETRIES):
                    tau = earliest(req_t, hi, bad)  # type: ignore[arg-type]
                    if tau is None:
                        break
                    if res.conflicts(shifted(rel, tau)) < 0 and self._fits(
                            net, spans, edges, occ, tau, closed):
                        if best is None or tau + plan0.arrival_s < best[0]:
                            best = (tau + plan0.arrival_s, plan0.shifted(tau), edges,
                                    [(tau + a, tau + b) for a, b in occ], shifted(rel, tau))
                        break
                    bad.append((tau, tau + RETRY_S))
            if best is None:
                over = "network route" if ref0 is not None else "free route"
                out.append(ctx.reject(req, "no departure within the maximum delay of "
                                      f"{ctx.max_delay_s:g} s over the {over} keeps the "
                                      "separation and the edges' capacity on the network",
                                      solo, t0))
                continue
            _, plan, edges, occ_abs, pieces = best
            outcome = ctx.accept(req, corr, plan, solo, t0, how="network", pieces=pieces)
            if outcome.accepted:
                res.add(pieces, k)
                for e, iv in zip(edges, occ_abs, strict=True):
                    spans.setdefault(e, []).append(iv)
                routes_of[req.flight_id] = edges
                offtrack = max(offtrack, _offtrack(net, edges, outcome.xyz))
            out.append(outcome)
        self.metrics = self._report(net, spans, routes_of, offtrack, closed_margin, closed)
        return out

    @staticmethod
    def _fits(net: Network, spans: dict[int, list[tuple[float, float]]], edges: list[int],
              occ: list[tuple[float, float]], tau: float,
              closed: dict[int, list[tuple[float, float]]]) -> bool:
        """The capacity and closure rules, counted again at departure ``tau``."""
        for e, (a, b) in zip(edges, occ, strict=True):
            s, f = tau + a, tau + b
            if any(w0 <= f and s <= w1 for w0, w1 in closed.get(e, ())):
                return False
            overlapping = [iv for iv in spans.get(e, ()) if iv[0] < f and s < iv[1]]
            if peak_occupancy(overlapping + [(s, f)]) > int(net.capacity[e]):
                return False
        return True

    @staticmethod
    def _report(net: Network, spans: dict[int, list[tuple[float, float]]],
                routes_of: dict[str, list[int]], offtrack: float, closed_margin: int,
                closed: dict[int, list[tuple[float, float]]]) -> dict[str, Any]:
        rows = []
        for e, iv in spans.items():
            rows.append((peak_occupancy(iv), int(net.capacity[e]), net.edge_ids[e],
                         net.kind_of(e), len(iv)))
        over = sum(1 for p, c, *_ in rows if p > c)
        top = sorted(rows, key=lambda r: (-r[0] / r[1], -r[0], r[2]))[:10]
        return {
            "network_edges": net.n_edges,
            "network_edges_closed_by_margin": closed_margin,
            "network_edges_closed_by_constraints": len(closed),
            "network_edges_used": len(rows),
            "network_edges_over_capacity": over,
            "network_peak_occupancy_max": max((r[0] for r in rows), default=0),
            "network_peak_load_max": max((r[0] / r[1] for r in rows), default=0.0),
            "network_busiest_edges": [{"id": i, "kind": kd, "peak": p, "capacity": c,
                                       "flights": n} for p, c, i, kd, n in top],
            "network_offtrack_max_m": offtrack,
            "network_route_edges_mean": (float(np.mean([len(r) for r in routes_of.values()]))
                                         if routes_of else None),
        }


def _duration(net: Network, edges: list[int], speeds: Any) -> float:
    """How long (s) the follower flies the route of ``edges`` without waiting."""
    from ..geometry.network.route import route_points
    from .profile import legs_of

    return float(sum(leg.duration for leg in legs_of(route_points(net, edges), speeds)))


def _edge_times(net: Network, edges: list[int], legs: Sequence[Any],
                starts: np.ndarray) -> list[tuple[float, float]]:
    """When (s from the departure) the drone reaches the first and the last node of each
    edge of its route (legs start at ``starts``)."""
    bounds = np.concatenate([[0.0], np.cumsum(net.length_m[edges])])
    leg_at = np.concatenate([[0.0], np.cumsum([g.length for g in legs])])

    def time_at(s: float) -> float:
        i = int(np.clip(np.searchsorted(leg_at, s, side="right") - 1, 0, len(legs) - 1))
        return float(starts[i]) + legs[i].time_of_arc(min(max(s - leg_at[i], 0.0),
                                                          legs[i].length))

    ts = [time_at(float(s)) for s in bounds]
    return [(ts[i], ts[i + 1]) for i in range(len(edges))]


def _offtrack(net: Network, edges: list[int], xyz: np.ndarray) -> float:
    """How far (m) beyond half its edge's width the farthest row of ``xyz`` lies from the
    route's edges (0 when every row is within an edge's corridor)."""
    if not len(xyz):
        return 0.0
    seg_a, seg_b, half = [], [], []
    for e in edges:
        g = net.geometry[e]
        seg_a.append(g[:-1])
        seg_b.append(g[1:])
        half.append(np.full(len(g) - 1, 0.5 * float(net.width_m[e])))
    A, B, W = np.concatenate(seg_a), np.concatenate(seg_b), np.concatenate(half)
    d = B - A
    dd = np.maximum((d * d).sum(axis=1), 1e-18)
    worst = 0.0
    for chunk in np.array_split(xyz, max(1, len(xyz) // 512)):
        u = np.clip(((chunk[:, None, :] - A[None]) * d[None]).sum(axis=2) / dd[None], 0, 1)
        dist = np.linalg.norm(chunk[:, None, :] - (A[None] + u[..., None] * d[None]), axis=2)
        worst = max(worst, float(np.min(dist - W[None], axis=1).max()))
    return max(worst, 0.0) if math.isfinite(worst) else 0.0
