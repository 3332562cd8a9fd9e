"""Vertical prisms (polygon footprints, holes, several parts): exact distances against FCL on
the extruded mesh and dense sampling, lazy meshes, rasters and no-fly columns."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from shapely.geometry import MultiPolygon, Polygon

from utm_toolkit.geometry.building import Building
from utm_toolkit.geometry.clearance import ClearanceModel, no_fly_columns
from utm_toolkit.geometry.loaders import load_world
from utm_toolkit.geometry.raster import _occupied, rasterize
from utm_toolkit.geometry.world import World

COURT = Polygon([(0, 0), (30, 0), (30, 20), (15, 28), (0, 20)], [[(10, 5), (20, 5), (20, 12),
                                                                  (10, 12)]])
TWO = MultiPolygon([Polygon([(40, 0), (60, 5), (45, 20)]),
                    Polygon([(70, 0), (80, 0), (80, 4), (74, 4), (74, 15), (70, 15)])])


@pytest.fixture(scope="module")
def world() -> World:
    return World([Building.prism("court", COURT, 25, base=3),
                  Building.prism("two", TWO, 40)], (-20, -20, 0, 100, 50, 120))


def test_prism_shape_bounds_and_lazy_mesh(world: World) -> None:
    court, two = world.buildings
    assert court.is_prism and not court.is_box and court._mesh is None
    np.testing.assert_allclose(court.bounds, [[0, 0, 3], [30, 28, 28]])
    assert court.top_m == 28 and court.footprint_area_m2 == pytest.approx(COURT.area)
    # the mesh is built on demand, watertight, with the same bounds and the hole's volume out
    m = court.mesh
    assert m.is_watertight and court._mesh is m
    np.testing.assert_allclose(m.bounds, court.bounds, atol=1e-9)
    assert m.volume == pytest.approx(COURT.area * 25, rel=1e-9)
    assert two.mesh.volume == pytest.approx(TWO.area * 40, rel=1e-9)


def test_point_distances_match_fcl_and_honour_holes(world: World) -> None:
    rng = np.random.default_rng(3)
    P = np.column_stack([rng.uniform(-10, 90, 3000), rng.uniform(-10, 40, 3000),
                         rng.uniform(0, 50, 3000)])
    np.testing.assert_allclose(world.distance(P), world.distance_fcl(P), atol=1e-9)
    # the courtyard is outside: 2 m from the nearest wall of the hole at mid height
    assert world.distance([15, 8.5, 10])[0] == pytest.approx(3.5)
    # inside the solid part: negative, the depth to the nearest wall
    assert world.distance([5, 2, 10])[0] == pytest.approx(-2.0)
    # above the roof: the vertical gap
    assert world.distance([5, 10, 30])[0] == pytest.approx(2.0)


def test_segment_distances_are_exact_never_over_estimated(world: World) -> None:
    rng = np.random.default_rng(4)
    A = np.column_stack([rng.uniform(-10, 90, 400), rng.uniform(-10, 40, 400),
                         rng.uniform(0, 50, 400)])
    B = A + rng.normal(0, 15, (400, 3))
    d = np.asarray(world.segments_clearance(A, B))
    t = np.linspace(0, 1, 3001)[:, None]
    sampled = np.array([world.distance(a + t * (b - a)).min() for a, b in zip(A, B, strict=True)])
    out = sampled > 1e-6
    assert out.sum() > 200
    # sampling can only over-estimate the minimum; the exact value is never above it
    assert np.all(d[out] <= sampled[out] + 1e-9)
    # and where the segment stays outside, it equals FCL's distance to the extruded mesh
    fcl = np.array([world.segment_clearance_fcl(a, b) for a, b in zip(A, B, strict=True)])
    np.testing.assert_allclose(d[out], fcl[out], atol=1e-7)
    # the sign is exact: segments that touch or enter are <= 0
    assert np.array_equal(d <= 0, sampled <= 1e-9)


def test_segments_through_the_courtyard_and_over_the_roof(world: World) -> None:
    # straight down into the courtyard: never closer than the hole's nearest wall
    assert world.segment_clearance([15, 8.5, 60], [15, 8.5, 0]) == pytest.approx(3.5)
    # over the roof at 30 m: 2 m above it
    assert world.segment_clearance([-5, 10, 30], [35, 10, 30]) == pytest.approx(2.0)
    # through the solid part: negative
    assert world.segment_clearance([-5, 2, 10], [35, 2, 10]) < 0


def test_prism_raster_matches_a_cell_by_cell_reference(world: World) -> None:
    grid = rasterize(world, (10.0, 35.0), 0.7)
    ex = grid.origin[0] + np.arange(grid.data.shape[2]) * 0.7
    ey = grid.origin[1] + np.arange(grid.data.shape[1]) * 0.7
    X0, Y0 = np.meshgrid(ex, ey)
    cells = shapely.box(X0, Y0, X0 + 0.7, Y0 + 0.7)
    at10 = shapely.intersects(COURT, cells) | shapely.intersects(TWO, cells)
    at35 = shapely.intersects(TWO, cells)
    assert np.array_equal(grid.data[0], at10) and np.array_equal(grid.data[1], at35)
    # the courtyard stays free at 10 m
    iy, ix = grid.cell_of(15, 8.5)
    assert not grid.data[0, iy, ix]


@pytest.mark.parametrize("res", [0.5, 1.0, 3.0])
def test_touch_occupancy_is_exact_on_real_footprints(res: float) -> None:
    w = load_world("helsinki")
    for b in w.buildings[::7]:
        x0, y0, x1, y1 = b.footprint.bounds
        ex = np.arange(np.floor(x0) - 2 * res, x1 + 2 * res, res)
        ey = np.arange(np.floor(y0) - 2 * res, y1 + 2 * res, res)
        X0, Y0 = np.meshgrid(ex, ey)
        ref = shapely.intersects(b.footprint, shapely.box(X0, Y0, X0 + res, Y0 + res))
        assert np.array_equal(_occupied(b.footprint, ex, ey, res, False), ref), b.name
        refc = shapely.intersects(b.footprint, shapely.points(X0 + res / 2, Y0 + res / 2))
        assert np.array_equal(_occupied(b.footprint, ex, ey, res, True), refc), b.name


def test_no_fly_column_keeps_the_footprint(world: World) -> None:
    cols = no_fly_columns(world, [0])
    c = cols.buildings[0]
    assert c.is_prism and c.footprint.equals(COURT)
    np.testing.assert_allclose(c.bounds, [[0, 0, 3], [30, 28, 120]])
    # the courtyard is still open, all the way up
    assert cols.segment_clearance([15, 8.5, 119], [15, 8.5, 0]) == pytest.approx(3.5)


def test_rectangles_become_boxes_and_boxes_are_lazy() -> None:
    b = Building.prism("r", [(0, 0), (4, 0), (4, 2), (0, 2)], 5, base=1)
    assert b.analytic_box and b._mesh is None
    np.testing.assert_allclose(b.bounds, [[0, 0, 1], [4, 2, 6]])
    w = load_world("city:7:5000")
    assert len(w.buildings) == 35574
    assert all(x._mesh is None for x in w.buildings)
    sample = w.buildings[::5000]
    for x in sample:
        np.testing.assert_allclose(x.mesh.bounds, x.bounds, atol=1e-9)


def test_clearance_model_takes_every_kind_of_an_element() -> None:
    tower = Building.prism("t", [(0, 0), (3, 0), (1, 3)], 40, kind="building",
                           also=("tower",))
    w = World([tower], (-50, -50, 0, 50, 50, 120))
    # China: buildings and tall towers 1 km; Japan: buildings 30 m
    assert ClearanceModel.for_world(w, 0.0, "china").margins[0] == 1000
    assert ClearanceModel.for_world(w, 0.0, "japan").margins[0] == 30
