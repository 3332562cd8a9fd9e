"""The compiled segment-box kernel against its vectorised reference, and against dense
sampling of the exact point formula."""

from __future__ import annotations

import numpy as np

from utm_toolkit.geometry._kernels import _sd_points, _sd_segments_box, sd_segments_box


def _cases(n: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    a = rng.normal(0, 3, (n, 3))
    d = rng.normal(0, 3, (n, 3))
    e = np.abs(rng.normal(1, 1, (n, 3))) + 0.01
    q = n // 10
    d[:q, 0] = 0.0  # parallel to a face pair
    d[q:2 * q, :2] = 0.0  # vertical segments
    d[2 * q:3 * q] = 0.0  # points
    a[3 * q:4 * q] = 0.0  # from the centre (inside)
    a[4 * q:5 * q, 0] = e[4 * q:5 * q, 0]  # in a face plane, moving along it
    d[4 * q:5 * q, 0] = 0.0
    e[5 * q:6 * q, 2] = 0.0  # zero thickness (prism walls)
    return a, d, e


def test_compiled_segment_kernel_equals_the_reference() -> None:
    a, d, e = _cases(20_000, 1)
    assert np.array_equal(sd_segments_box(a, d, e), _sd_segments_box(a, d, e))


def test_segment_kernel_is_the_minimum_over_the_segment() -> None:
    a, d, e = _cases(400, 2)
    t = np.linspace(0.0, 1.0, 4001)
    got = sd_segments_box(a, d, e)
    for k in range(len(a)):
        pts = a[k][None, :] + t[:, None] * d[k][None, :]
        dense = _sd_points(pts, np.broadcast_to(e[k], pts.shape), np.zeros(len(t), int)).min()
        # the exact minimum is never above a sample, and samples 1/4000 apart come close
        assert got[k] <= dense + 1e-12
        assert got[k] >= dense - np.linalg.norm(d[k]) / 4000 - 1e-9


def test_segments_keep_decides_as_the_exact_excess() -> None:
    """The cut-off decision of the smoother equals ``excess_segments >= -tol`` on random
    segments (short and long, through and around buildings) over boxes (a generated city)
    and real prisms (the Helsinki extract), with per-building margins from a regulation."""
    from utm_toolkit.geometry.clearance import ClearanceModel
    from utm_toolkit.geometry.loaders import load_world

    rng = np.random.default_rng(3)
    for spec, reg in (("city:3:400", None), ("helsinki", None), ("city:5:300", "brazil")):
        w = load_world(spec)
        model = ClearanceModel.for_world(w, 3.0, reg)
        x0, y0, _, x1, y1, _ = w.bounds
        n = 600
        A = np.column_stack([rng.uniform(x0, x1, n), rng.uniform(y0, y1, n),
                             rng.choice([0.0, 30.0, 55.0, 85.0], n)])
        step = rng.choice([2.0, 20.0, 300.0], n)[:, None]
        B = A + np.column_stack([rng.normal(0, 1, (n, 2)), np.zeros(n)]) * step
        B[:, :2] = np.clip(B[:, :2], [x0, y0], [x1, y1])
        for tol in (0.0, 1e-6, 0.5):
            exact = model.excess_segments(A, B) >= -tol
            assert np.array_equal(model.segments_keep(A, B, tol), exact), (spec, tol)
        assert 0 < exact.sum() < n  # both outcomes occur
