"""The air-route network: fixed routes over the city (:mod:`.model`), their generator
(:mod:`.build`) and their files (:mod:`.io`).

:func:`network_for` is what the ``network`` planner and the ``corridors`` strategy use: a
network file read and validated against the world, or one generated for the world
(``auto``: streets for an OpenStreetMap world, a grid of lanes otherwise), cached on the
world per settings; in both cases with the edges that do not keep the given clearance
model's margin (exact) closed, and counted.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .build import STYLES, Layers, NetworkSpec, build_network, link_pads, links, prune
from .io import NetworkFileError, check_world, network_geojson, read_network, write_network
from .model import KINDS, EdgeSpec, Network, edges_touching

if TYPE_CHECKING:  # pragma: no cover
    from ..clearance import ClearanceModel
    from ..world import World

__all__ = ["KINDS", "STYLES", "EdgeSpec", "Layers", "Network", "NetworkFileError",
           "NetworkSpec", "Resolved", "build_network", "check_world", "edges_touching",
           "link_pads", "links", "network_for", "network_geojson", "prune", "read_network",
           "write_network"]


@dataclass(frozen=True, eq=False)
class Resolved:
    """A network ready for a clearance model: the edges that keep its margin, how many did
    not (closed), and where the network came from."""

    network: Network
    closed_by_margin: int
    source: str


def auto_style(world: World) -> str:
    """``streets`` for a world loaded from OpenStreetMap, ``grid`` otherwise."""
    from ..loaders.highways import osm_path

    return "streets" if world.georef is not None and osm_path(str(world.source)) else "grid"


def network_for(world: World, model: ClearanceModel, source: str = "auto",
                spec: NetworkSpec | None = None) -> Resolved:
    """The network named by ``source`` for ``world`` under ``model`` (module docstring):
    ``auto``, ``streets``, ``grid`` (generated, cached on the world) or a network file.

    Raises
    ------
    NetworkFileError
        A file that does not validate (dangling edge, capacity, an edge through a building).
    WorldError, InputError
        ``streets`` on a world without streets; a generated network without any edge.
    """
    from ..clearance import TOL_M
    from ..derived import derived

    src = str(source).strip() or "auto"
    style = auto_style(world) if src == "auto" else src
    if style in STYLES:
        sp = spec or NetworkSpec(style=style)
        if sp.style != style:
            from dataclasses import replace

            sp = replace(sp, style=style)
        key = (sp, model.margin_m, model.regulation)
        net = derived(world, "network", key, lambda: build_network(world, model, sp))
        return Resolved(net, 0, style)

    def load() -> Resolved:
        net = read_network(src, world)
        if not net.n_edges:
            return Resolved(net, 0, src)
        a = np.concatenate([g[:-1] for g in net.geometry])
        b = np.concatenate([g[1:] for g in net.geometry])
        ok_seg = model.segments_keep(a, b, TOL_M)
        seg_edge = np.repeat(np.arange(net.n_edges), [len(g) - 1 for g in net.geometry])
        bad = np.zeros(net.n_edges, bool)
        np.logical_or.at(bad, seg_edge, ~ok_seg)
        if bad.any():
            net, _ = prune(net.subset(~bad))
        return Resolved(net, int(bad.sum()), src)

    import os

    try:
        stamp = os.stat(src).st_mtime_ns
    except OSError:
        stamp = 0
    return derived(world, "network.file", (src, stamp, model.margin_m, model.regulation), load)
