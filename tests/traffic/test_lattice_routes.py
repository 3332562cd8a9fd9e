"""The lattice adapter and solo routes: restrictions from the grid planners, routes whose
every segment keeps the margin by exact clearance, corridors valid per level."""

from __future__ import annotations

import numpy as np

from utm_toolkit.geometry.freespace import planning_grid, prepare_lattice
from utm_toolkit.traffic.corridor import build_corridor
from utm_toolkit.traffic.lattice import build_lattice
from utm_toolkit.traffic.profile import Speeds
from utm_toolkit.traffic.routes import RouteFinder

from .conftest import PADS


def test_lattice_is_the_grid_planners(world) -> None:  # type: ignore[no-untyped-def]
    lat = build_lattice(world, 2.0)
    prep = prepare_lattice(planning_grid(world), 2.0, three_d=True)
    np.testing.assert_array_equal(lat.free, prep.blocked == 0)
    assert lat.levels == tuple(world.levels)
    col = lat.column_free(-1, 2)
    np.testing.assert_array_equal(col, ~prep.column_mask(0.0, lat.levels[2])
                                  & (prep.blocked[2] == 0))
    assert build_lattice(world, 2.0) is lat  # cached per world and margin


def test_routes_keep_the_margin_exactly_on_every_level(world) -> None:  # type: ignore[no-untyped-def]
    from utm_toolkit.geometry.clearance import ClearanceModel

    lat = build_lattice(world, 2.0)
    finder = RouteFinder(lat, ClearanceModel.for_world(world, 2.0))
    sp = Speeds.of_vehicle("ardrone2")
    n_checked = 0
    for i, a in enumerate(PADS):
        for b in PADS[i + 1:]:
            corr = build_corridor(finder, sp, a, b, (0, 1, 2))
            assert corr.options
            for r, opt in enumerate(corr.options):
                for L in range(lat.n_levels):
                    if not (opt.valid[:, L].all() and corr.takeoff_ok[L]
                            and corr.landing_ok[L]):
                        continue
                    plan = corr.direct_plan(r, L, 0.0)
                    p = plan.waypoints()
                    seg = np.linalg.norm(np.diff(p, axis=0), axis=1) > 1e-9
                    d = world.segments_clearance(p[:-1][seg], p[1:][seg])
                    assert float(np.min(d)) >= 2.0 - 1e-7
                    n_checked += 1
                # level changes allowed at a corner keep the margin too
                for k, c in enumerate(opt.corners):
                    for L in range(lat.n_levels - 1):
                        if opt.change_ok[k, L]:
                            seg_a = np.array([[c[0], c[1], lat.levels[L]]])
                            seg_b = np.array([[c[0], c[1], lat.levels[L + 1]]])
                            assert world.segments_clearance(seg_a, seg_b)[0] >= 2.0 - 1e-7
    assert n_checked > 50
