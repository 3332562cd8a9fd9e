"""Shortest routes on a network: Dijkstra (scipy's, compiled) over the lightest edge of each
ordered node pair, edges left out on request (closed), routes as edge sequences and as the
polyline a drone flies."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .model import Network


class Router:
    """Shortest routes on ``network`` by ``weight`` (E,) (default: length, m), the edges
    where ``exclude`` (E,) is true left out."""

    def __init__(self, network: Network, weight: np.ndarray | None = None,
                 exclude: np.ndarray | None = None) -> None:
        from scipy.sparse import csr_matrix

        self.network = network
        idx, w = network.pair_edges(weight, exclude)
        n = network.n_nodes
        # scipy treats a stored zero as no edge: a zero-length edge costs a femtometre
        self.graph = csr_matrix((np.maximum(w, 1e-15), (network.src[idx], network.dst[idx])),
                                shape=(n, n))
        self._pair = {(int(network.src[e]), int(network.dst[e])): int(e) for e in idx}
        self._trees: dict[int, tuple[np.ndarray, np.ndarray]] = {}

    def tree(self, source: int) -> tuple[np.ndarray, np.ndarray]:
        """Distances (N,) from node ``source`` and the predecessors of the shortest-path
        tree (cached per source)."""
        hit = self._trees.get(source)
        if hit is None:
            from scipy.sparse.csgraph import dijkstra

            dist, pred = dijkstra(self.graph, directed=True, indices=int(source),
                                  return_predecessors=True)
            hit = self._trees[source] = (dist, pred)
        return hit

    def route(self, source: int, target: int) -> tuple[list[int], float] | None:
        """The edges (indices) of a shortest route from node ``source`` to ``target`` and its
        weight, or None when ``target`` cannot be reached."""
        dist, pred = self.tree(source)
        if not np.isfinite(dist[target]):
            return None
        nodes = [int(target)]
        while nodes[-1] != source:
            nodes.append(int(pred[nodes[-1]]))
        nodes.reverse()
        return [self._pair[(a, b)] for a, b in zip(nodes[:-1], nodes[1:], strict=True)], \
            float(dist[target])


def route_points(network: Network, edges: Sequence[int]) -> np.ndarray:
    """The polyline (k, 3) m of a route: its edges' geometries, shared ends once."""
    if not edges:
        return np.zeros((0, 3))
    parts = [network.geometry[edges[0]]] + [network.geometry[e][1:] for e in edges[1:]]
    return np.concatenate(parts)


def alternatives(network: Network, source: int, target: int, k: int = 3,
                 penalty: float = 2.0, exclude: np.ndarray | None = None
                 ) -> list[list[int]]:
    """Up to ``k`` distinct routes from ``source`` to ``target``: the shortest, then the
    shortest with the edges of those found so far ``penalty`` times longer (routes that
    avoid the first ones where a detour is not too long)."""
    w = network.length_m.copy()
    out: list[list[int]] = []
    seen: set[tuple[int, ...]] = set()
    for _ in range(max(1, 2 * k)):
        r = Router(network, w, exclude).route(source, target)
        if r is None:
            break
        key = tuple(r[0])
        if key not in seen:
            seen.add(key)
            out.append(r[0])
            if len(out) >= k:
                break
        w[r[0]] *= penalty
    return out
