"""OccupancyGrid: frames, reduction, the paper's inflation and the Euclidean margin."""

from __future__ import annotations

import math

import numpy as np
import pytest

from utm_toolkit.errors import InputError, ResourceError
from utm_toolkit.geometry.grid import OccupancyGrid, check_allocation


def test_world_cell_conversion_and_paper_indices() -> None:
    g = OccupancyGrid(np.zeros((1, 40, 40), bool), 5.0, (-100.0, -100.0), (55.0,))
    assert g.cell_of(-97.5, 97.5) == (39, 0)
    assert g.row_col_to_cell(0, 0) == (39, 0)
    assert g.world_of(0, 39, 0) == (-97.5, 97.5, 55.0)
    assert g.extent == (-100.0, -100.0, 100.0, 100.0)


def test_reduce_any_occupied_and_padding() -> None:
    data = np.zeros((1, 7, 7), bool)
    data[0, 6, 0] = True
    g = OccupancyGrid(data, 1.0, (0, 0), (10.0,)).reduce(5)
    assert g.shape == (1, 2, 2) and g.resolution == 5.0
    # (6, 0) falls in block (1, 0); the padded east/north blocks are occupied
    assert g.data[0].tolist() == [[False, True], [True, True]]
    assert g.reduce_padding == (3, 3) and g.reduce_factor == 5


def test_paper_inflation_square_and_levels_up() -> None:
    data = np.zeros((3, 30, 30), bool)
    data[0, 15, 15] = True
    g = OccupancyGrid(data, 1.0, (0, 0), (10.0, 20.0, 30.0)).inflate_paper(10)
    assert g.data[0].sum() == 21 * 21
    assert g.data[1].sum() == 21 * 21  # 10 // 10 = 1 level upward
    assert not g.data[2].any()


def brute_clearance(data: np.ndarray, res: float, levels, x, y, zlo, zhi) -> float:
    """Min 3D distance from the vertical segment [zlo, zhi] at (x, y) to the obstacle boxes."""
    best = math.inf
    nl = len(levels)
    for L, iy, ix in zip(*np.nonzero(data), strict=True):
        olo = levels[L - 1] if L > 0 else -math.inf
        ohi = levels[L + 1] if nl > L + 1 else math.inf
        dx = max(ix * res - x, 0, x - (ix + 1) * res)
        dy = max(iy * res - y, 0, y - (iy + 1) * res)
        dz = max(0.0, olo - zhi, zlo - ohi)
        best = min(best, math.sqrt(dx * dx + dy * dy + dz * dz))
    return best


def test_clearance_mask_equals_brute_force_distance() -> None:
    rng = np.random.default_rng(1)
    for _ in range(5):
        data = rng.random((3, 12, 12)) < 0.05
        levels = (20.0, 30.0, 45.0)
        g = OccupancyGrid(data, 2.0, (0, 0), levels)
        margin = float(rng.uniform(0, 12))
        slack = 2.0 / math.sqrt(2)
        for zlo, zhi in [(20, 20), (30, 45), (0, 20)]:
            mask = g.clearance_mask(zlo, zhi, margin)
            for iy in range(12):
                for ix in range(12):
                    x, y = g.cell_center(iy, ix)
                    d = brute_clearance(data, 2.0, levels, x, y, zlo, zhi)
                    if abs(d - (margin + slack)) > 1e-6:
                        assert mask[iy, ix] == (d < margin + slack)


def test_clearance_mask_with_obstacle_extents_is_the_exact_box_distance() -> None:
    """With each cell's obstacle altitudes known, a cell is restricted exactly when its
    vertical reach comes within R of some obstacle box (square x [z_lo, z_hi]), by brute
    force over boxes; and the extents only ever relax the band model."""
    rng = np.random.default_rng(7)
    res, levels = 2.0, (20.0, 30.0, 45.0)
    for _ in range(5):
        data = rng.random((3, 14, 14)) < 0.06
        # extents inside each layer's band (levels[L-1], levels[L+1]), as a raster makes
        band_lo = np.array([0.0, 20.0, 30.0])[:, None, None]
        band_hi = np.array([30.0, 45.0, 90.0])[:, None, None]
        a = rng.uniform(0, 1, data.shape)
        b = rng.uniform(0, 1, data.shape)
        lo_v = band_lo + np.minimum(a, b) * (band_hi - band_lo)
        hi_v = band_lo + np.maximum(a, b) * (band_hi - band_lo)
        z_lo = np.where(data, lo_v, np.inf)
        z_hi = np.where(data, hi_v, -np.inf)
        g = OccupancyGrid(data, res, (0, 0), levels, z_lo=z_lo, z_hi=z_hi)
        plain = OccupancyGrid(data, res, (0, 0), levels)
        margin = float(rng.uniform(0, 10))
        R = margin + res / math.sqrt(2)
        boxes = [(ix * res, iy * res, (ix + 1) * res, (iy + 1) * res, z_lo[L, iy, ix],
                  z_hi[L, iy, ix]) for L, iy, ix in zip(*np.nonzero(data), strict=True)]
        for lo, hi in [(20, 20), (30, 45), (0, 20), (45, 80)]:
            mask = g.clearance_mask(lo, hi, margin)
            assert not (mask & ~plain.clearance_mask(lo, hi, margin)).any()
            for iy in range(14):
                for ix in range(14):
                    x, y = g.cell_center(iy, ix)
                    d = min((math.hypot(max(x0 - x, 0, x - x1), max(y0 - y, 0, y - y1)) ** 2
                             + max(0.0, b0 - hi, lo - b1) ** 2) ** 0.5
                            for x0, y0, x1, y1, b0, b1 in boxes)
                    if abs(d - R) > 1e-6:
                        assert mask[iy, ix] == (d < R), (iy, ix, d, R)


def test_a_world_raster_knows_its_obstacles_altitudes_and_reduce_keeps_them() -> None:
    from utm_toolkit.geometry.raster import rasterize
    from utm_toolkit.geometry.world import World

    w = World.from_boxes([(10, 10, 0, 20, 20, 40), (30, 10, 0, 40, 20, 70)],
                         bounds=(0, 0, 0, 60, 40, 120), levels=(55.0, 65.0, 75.0))
    g = rasterize(w, w.levels, 1.0, vertical="band")
    assert g.z_lo is not None and g.z_hi is not None
    # the 40 m block is in level 0's band only, up to its roof; the 70 m one in 0 and 1
    assert g.z_hi[0, 15, 15] == 40.0 and g.z_lo[0, 15, 15] == 0.0
    assert g.z_hi[0, 15, 35] == 55.0 and (g.z_lo[1, 15, 35], g.z_hi[1, 15, 35]) == (55.0, 65.0)
    assert not g.data[1, 15, 15]
    # at 55 m the 40 m roof is 15 m below: a 5 m margin restricts nothing over it
    assert not g.clearance_mask(55.0, 55.0, 5.0)[15, 15]
    assert g.clearance_mask(55.0, 55.0, 5.0)[15, 35]
    r = g.reduce(5)
    assert r.z_hi is not None and r.z_hi[0, 3, 3] == 40.0


def test_inflate_is_a_disc_not_a_square() -> None:
    data = np.zeros((1, 41, 41), bool)
    data[0, 20, 20] = True
    g = OccupancyGrid(data, 1.0, (0, 0), (50.0,)).inflate(10.0, segment_slack_m=0.0)
    # a cell centre at offset (dy, dx) is within 10 m of the occupied square iff
    # (|dx| - 0.5)^2 + (|dy| - 0.5)^2 < 100
    d = np.arange(41) - 20
    ex = np.maximum(np.abs(d) - 0.5, 0)
    expect = (ex[:, None] ** 2 + ex[None, :] ** 2) < 100
    assert np.array_equal(g.data[0], expect)
    assert g.data[0, 20, 30] and not g.data[0, 20, 31]
    assert g.data[0, 27, 27] and not g.data[0, 28, 28]  # a square of 10 would block (28, 28)


def test_bad_values() -> None:
    with pytest.raises(InputError, match="resolution must be > 0"):
        OccupancyGrid(np.zeros((1, 2, 2)), 0.0, (0, 0), (1.0,))
    with pytest.raises(InputError, match="strictly increasing"):
        OccupancyGrid(np.zeros((2, 2, 2)), 1.0, (0, 0), (5.0, 5.0))
    g = OccupancyGrid(np.zeros((1, 2, 2)), 1.0, (0, 0), (1.0,))
    with pytest.raises(InputError, match="margin must be a finite number"):
        g.inflate(float("nan"))
    with pytest.raises(InputError, match="reduction factor must be a positive integer"):
        g.reduce(0)
    with pytest.raises(ResourceError, match="needs about 20.0 GB"):
        check_allocation(2e10, "test")
