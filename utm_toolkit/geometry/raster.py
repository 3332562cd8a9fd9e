"""World -> flight-level occupancy layers (what Gazebo's 2D-map plugin did for the paper).

A cell at altitude ``h`` is occupied when

- ``rule="touch"`` (the plugin's behaviour): its *closed* square touches the cross-section at
  ``h`` of a building whose base is at or below ``h`` and whose top is above ``h``;
- ``rule="center"``: its centre lies in (or on the edge of) that cross-section.

With ``margins`` (one value per building, m) a building also occupies every cell whose square
(or centre) comes closer than its margin to it in 3D (horizontal distance combined with the
vertical gap above its roof or below its base, so roofs count): the inflated raster for
per-building regulation margins. For axis-aligned upright boxes this is exact and pure numpy;
other buildings use shapely on their footprint (the cross-section for margin 0; for a margin,
the whole mesh's ground projection extruded over its height, which contains the building and
therefore only over-restricts). Prisms use their footprint itself, which is both their exact
cross-section and their exact ground projection.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numba
import numpy as np
from numba import njit

from .._numba import fork_safe_threading
from ..errors import InputError
from ..io.inputs import check_number, shown
from ..io.limits import (
    MAX_ALTITUDE_M,
    MAX_COORD_M,
    MAX_LEVELS,
    MAX_RESOLUTION_M,
    MIN_RESOLUTION_M,
)
from .building import Building
from .grid import OccupancyGrid, check_allocation
from .world import World

fork_safe_threading()  # parallel kernels below: a fork-safe threading layer

RULES = ("touch", "center")
VERTICAL = ("section", "band")


def parse_levels(spec: str | float | Sequence[float], what: str = "levels",
                 error: Callable[[str], Exception] = InputError) -> tuple[float, ...]:
    """Level altitudes (m) from ``"55:115:10"`` (start:stop:step, stop included), ``"55,65"``,
    one number or a sequence: finite, strictly increasing, in ``[0, MAX_ALTITUDE_M]`` and at
    most ``MAX_LEVELS`` of them (a range's count is computed before any list is built).

    Raises
    ------
    InputError (or ``error``)
        Naming ``what`` and the spec.
    """
    def bad(why: str) -> Exception:
        return error(f"{what} {shown(spec)}: {why}")

    expected = "expected START:STOP:STEP (m, step > 0, e.g. 55:115:10) or a list (e.g. 55,65)"
    if isinstance(spec, str):
        text = spec.strip()
        if ":" in text:
            parts = text.split(":")
            if len(parts) != 3:
                raise bad(expected)
            lo, hi, step = (check_number(v, what, error=lambda m: bad(expected))
                            for v in parts)
            if step <= 0 or hi < lo:
                raise bad(expected)
            count = math.floor((hi - lo) / step + 1e-9) + 1
            if count > MAX_LEVELS:
                raise bad(f"{count:.3g} levels, more than the {MAX_LEVELS} a grid may have")
            vals = [lo + i * step for i in range(int(count))]
        else:
            items = [v for v in text.split(",")]
            if len(items) > MAX_LEVELS:
                raise bad(f"{len(items)} levels, more than the {MAX_LEVELS} a grid may have")
            vals = [check_number(v, what, error=lambda m: bad(expected)) for v in items]
    elif isinstance(spec, int | float) and not isinstance(spec, bool):
        vals = [check_number(spec, what, error=error)]
    else:
        try:
            items = list(spec)  # type: ignore[arg-type]
        except TypeError:
            raise bad(expected) from None
        if len(items) > MAX_LEVELS:
            raise bad(f"{len(items)} levels, more than the {MAX_LEVELS} a grid may have")
        vals = [check_number(v, what, error=lambda m: bad("expected numbers of metres"))
                for v in items]
    if not vals:
        raise bad(expected)
    if any(not 0 <= v <= MAX_ALTITUDE_M for v in vals):
        raise bad(f"altitudes must lie in [0, {MAX_ALTITUDE_M:g}] m (above the ground)")
    if any(b <= a for a, b in zip(vals, vals[1:], strict=False)):
        raise bad("expected finite, strictly increasing altitudes (m)")
    return tuple(float(v) for v in vals)


def rasterize(
    world: World,
    levels: Sequence[float] | None = None,
    resolution: float = 1.0,
    bounds: Sequence[float] | None = None,
    rule: str = "touch",
    margins: np.ndarray | Sequence[float] | float | None = None,
    vertical: str = "section",
) -> OccupancyGrid:
    """Occupancy layers of ``world`` at ``levels`` (m, default ``world.levels``).

    Parameters
    ----------
    resolution
        Cell size (m).
    bounds
        ``(xmin, ymin, xmax, ymax)`` (m) of the grid; default the world's ground bounds.
    rule
        ``"touch"`` or ``"center"`` (see the module docstring).
    margins
        Per-building margin (m), an array of ``len(world.buildings)`` or one number.
    vertical
        ``"section"`` (default): level ``L`` shows the cross-section at its altitude, like
        the plugin (a building whose roof is below the level is not in it).
        ``"band"``: level ``L`` shows every building reaching into the slab
        ``(levels[L-1], levels[L]]`` (everything below for level 0, everything above for the
        top level), so each obstacle point lies in the altitude band ``(levels[L-1],
        levels[L+1])`` of a level where it is marked. That is what
        :meth:`OccupancyGrid.inflate` / ``clearance_mask`` assume, so grids for
        margin-certified planning must be rasterised with ``vertical="band"``.

    Returns
    -------
    OccupancyGrid
        ``[level, iy, ix]``, origin at ``(xmin, ymin)``.
    """
    if vertical not in VERTICAL:
        raise InputError(f"raster vertical mode {vertical!r}: expected one of "
                         f"{', '.join(VERTICAL)}")
    if rule not in RULES:
        raise InputError(f"raster rule {rule!r}: expected one of {', '.join(RULES)}")
    lv = parse_levels(world.levels if levels is None else levels)
    res = check_number(resolution, "resolution", MIN_RESOLUTION_M, MAX_RESOLUTION_M, unit="m")
    if bounds is None:
        xmin, ymin, _, xmax, ymax, _ = world.bounds
    else:
        try:
            xmin, ymin, xmax, ymax = (check_number(v, "bounds", -MAX_COORD_M, MAX_COORD_M)
                                      for v in bounds)
        except (TypeError, ValueError):
            raise InputError(f"bounds {shown(bounds)}: expected XMIN,YMIN,XMAX,YMAX, each a "
                             f"number of metres within +-{MAX_COORD_M:g}") from None
        if not (xmin < xmax and ymin < ymax):
            raise InputError(f"bounds {shown(bounds)}: expected XMIN < XMAX, YMIN < YMAX")
    nx = int(math.ceil((xmax - xmin) / res - 1e-9))
    ny = int(math.ceil((ymax - ymin) / res - 1e-9))
    # The layers (1 byte per cell), two float64 distance rows per building window, and for
    # buildings that are not upright boxes a float64 distance per cell and level.
    meshy = any(not b.is_box for b in world.buildings)
    check_allocation(len(lv) * nx * ny * (9.0 if meshy else 1.0) + 16.0 * nx * ny,
                     f"rasterising {len(lv)} levels of {ny} x {nx} cells")
    M = len(world.buildings)
    if margins is None:
        marg = np.zeros(M)
    else:
        marg = np.broadcast_to(np.asarray(margins, dtype=float), (M,)).copy() if M else np.zeros(0)
        if not np.isfinite(marg).all() or (marg < 0).any():
            raise InputError("margins must be finite and >= 0 m")
    data = np.zeros((len(lv), ny, nx), dtype=bool)
    hv = np.asarray(lv)
    if vertical == "section":
        zlo_l, zhi_l = hv, hv
    else:
        zlo_l = np.r_[-np.inf, hv[:-1]]
        zhi_l = hv.copy()
        zhi_l[-1] = np.inf
    band = vertical == "band"
    # Cell edges (m) for the touch rule, centres for the centre rule.
    ex0 = xmin + np.arange(nx) * res
    ey0 = ymin + np.arange(ny) * res
    # A band raster without margins also records each cell's obstacle altitudes: the
    # building's extent clipped to the level's slab (what clearance_mask then uses exactly),
    # in float32 rounded outwards (the boxes only grow), 8 bytes per cell.
    ext = None
    if band and margins is None:
        check_allocation(8.0 * len(lv) * nx * ny,
                         f"obstacle altitudes of {len(lv)} levels of {ny} x {nx} cells")
        # zeros: untouched pages cost nothing; a cell's first obstacle sets its extent
        # (the values of free cells are then set to +-inf at the end, where it is cheap)
        ext = (np.zeros(data.shape, np.float32), np.zeros(data.shape, np.float32))
    M = len(world.buildings)
    cand = [k for k in range(M) if marg[k] <= 0 and world.buildings[k].is_box
            and world.buildings[k].box_transform is not None]
    boxes: list[int] = []
    if cand:
        rot = np.stack([np.asarray(world.buildings[k].box_transform)[:3, :3] for k in cand])
        eye = np.eye(3)
        upright = np.all(np.abs(np.abs(rot) - eye) <= 1e-12 + 1e-5 * eye, axis=(1, 2))
        boxes = [k for k, u in zip(cand, upright, strict=True) if u]
    in_boxes = np.zeros(M, bool)
    in_boxes[boxes] = True
    for k, (b, m) in enumerate(zip(world.buildings, marg, strict=True)):
        if not in_boxes[k]:
            _raster_building(b, float(m), hv, zlo_l, zhi_l, band, data, xmin, ymin, res, ex0,
                             ey0, rule, ext)
    if boxes:
        # the common case (axis-aligned upright boxes) in one compiled pass
        bb = np.array([np.r_[world.buildings[k].bounds[0], world.buildings[k].bounds[1]]
                       for k in boxes], dtype=np.float64).reshape(-1, 6)
        lo32, hi32 = ext if ext is not None else (np.zeros((0, 1, 1), np.float32),) * 2
        _raster_boxes(bb, np.asarray(zlo_l, float), np.asarray(zhi_l, float), data, lo32,
                      hi32, ext is not None, float(xmin), float(ymin), res, rule == "center")
    if ext is not None:
        _free_extents(data, ext[0], ext[1])
    meta: dict[str, object] = {"raster_rule": rule}
    if margins is not None:
        meta["building_margins_m"] = (float(marg.min()), float(marg.max())) if M else (0.0, 0.0)
    return OccupancyGrid(data, res, (xmin, ymin), lv, f"raster of {world.source or 'world'}",
                         vertical=vertical, z_lo=None if ext is None else ext[0],
                         z_hi=None if ext is None else ext[1], meta=meta)


@njit(cache=True)
def _down32(v: float) -> np.float32:
    """``v`` as the largest float32 <= v (obstacle extents only ever grow)."""
    f = np.float32(v)
    if float(f) > v:
        f = np.nextafter(f, np.float32(-np.inf))
    return f


@njit(cache=True)
def _up32(v: float) -> np.float32:
    f = np.float32(v)
    if float(f) < v:
        f = np.nextafter(f, np.float32(np.inf))
    return f


@njit(cache=True, parallel=True)
def _raster_boxes(bb: np.ndarray, zl: np.ndarray, zh: np.ndarray, data: np.ndarray,
                  ext_lo: np.ndarray, ext_hi: np.ndarray, with_ext: bool, ox: float,
                  oy: float, res: float, center: bool) -> None:
    """Axis-aligned boxes ``bb`` (M, 6: xmin, ymin, zmin, xmax, ymax, zmax) into ``data``
    (the same cells and levels as :func:`_raster_building` without a margin)."""
    nl, ny, nx = data.shape
    for L in numba.prange(nl):  # levels are disjoint slices: no write races
        for k in range(bb.shape[0]):
            x0, y0, zlo = bb[k, 0], bb[k, 1], bb[k, 2]
            x1, y1, top = bb[k, 3], bb[k, 4], bb[k, 5]
            if not (zlo <= zh[L] and zl[L] < top):
                continue
            ix0 = max(0, int(math.floor((x0 - ox) / res)) - 1)
            ix1 = min(nx, int(math.ceil((x1 - ox) / res)) + 1)
            iy0 = max(0, int(math.floor((y0 - oy) / res)) - 1)
            iy1 = min(ny, int(math.ceil((y1 - oy) / res)) + 1)
            if ix0 >= ix1 or iy0 >= iy1:
                continue
            lo_v = _down32(max(zlo, zl[L]))
            hi_v = _up32(min(top, zh[L]))
            for iy in range(iy0, iy1):
                e = oy + iy * res
                if center:
                    c = e + res / 2
                    gy = max(0.0, max(y0 - c, c - y1))
                else:
                    gy = max(0.0, max(y0 - (e + res), e - y1))
                if gy > 0.0:
                    continue
                for ix in range(ix0, ix1):
                    e = ox + ix * res
                    if center:
                        c = e + res / 2
                        gx = max(0.0, max(x0 - c, c - x1))
                    else:
                        gx = max(0.0, max(x0 - (e + res), e - x1))
                    if gx > 0.0:
                        continue
                    if with_ext:
                        if not data[L, iy, ix]:
                            ext_lo[L, iy, ix] = lo_v
                            ext_hi[L, iy, ix] = hi_v
                        else:
                            if lo_v < ext_lo[L, iy, ix]:
                                ext_lo[L, iy, ix] = lo_v
                            if hi_v > ext_hi[L, iy, ix]:
                                ext_hi[L, iy, ix] = hi_v
                    data[L, iy, ix] = True


@njit(cache=True, parallel=True)
def _free_extents(data: np.ndarray, ext_lo: np.ndarray, ext_hi: np.ndarray) -> None:
    """Free cells get the empty extent (+inf, -inf)."""
    nl, ny, nx = data.shape
    for L in numba.prange(nl):
        for iy in range(ny):
            for ix in range(nx):
                if not data[L, iy, ix]:
                    ext_lo[L, iy, ix] = np.inf
                    ext_hi[L, iy, ix] = -np.inf


def _axis_dist(lo_edge: np.ndarray, res: float, a0: float, a1: float, center: bool) -> np.ndarray:
    """Per cell, the 1D gap (m) between the cell (its closed interval, or centre) and [a0, a1]."""
    if center:
        c = lo_edge + res / 2
        return np.maximum(0.0, np.maximum(a0 - c, c - a1))
    return np.maximum(0.0, np.maximum(a0 - (lo_edge + res), lo_edge - a1))


def _raster_building(b: Building, m: float, hv: np.ndarray, zl: np.ndarray, zh: np.ndarray,
                     band: bool, data: np.ndarray, ox: float, oy: float, res: float,
                     ex0: np.ndarray, ey0: np.ndarray, rule: str,
                     ext: tuple[np.ndarray, np.ndarray] | None = None) -> None:
    lo, hi = b.bounds
    zlo, top = float(lo[2]), float(hi[2])
    # Level L stands for the altitudes [zl, zh] (a single altitude for cross-sections).
    in_range = (zlo <= zh) & (zl < top)
    dz = np.maximum(0.0, np.maximum(zl - top, zlo - zh))
    hit = in_range | (dz < m)
    if not hit.any():
        return
    r_max = m
    _, ny, nx = data.shape
    ix0 = max(0, int(math.floor((lo[0] - r_max - ox) / res)) - 1)
    ix1 = min(nx, int(math.ceil((hi[0] + r_max - ox) / res)) + 1)
    iy0 = max(0, int(math.floor((lo[1] - r_max - oy) / res)) - 1)
    iy1 = min(ny, int(math.ceil((hi[1] + r_max - oy) / res)) + 1)
    if ix0 >= ix1 or iy0 >= iy1:
        return
    center = rule == "center"
    R = b.box_transform[:3, :3] if (b.is_box and b.box_transform is not None) else None
    if R is not None and np.allclose(np.abs(R), np.diag([1.0, 1.0, 1.0]), atol=1e-12):
        # Axis-aligned upright box: exact separable distances.
        gx = _axis_dist(ex0[ix0:ix1], res, float(lo[0]), float(hi[0]), center)
        gy = _axis_dist(ey0[iy0:iy1], res, float(lo[1]), float(hi[1]), center)
        d2 = gy[:, None] ** 2 + gx[None, :] ** 2
    else:
        sec_levels = in_range & (not band) & (m <= 0)
        d2 = _shapely_dist2(b, hv, sec_levels, hit & ~sec_levels, m, ex0[ix0:ix1],
                            ey0[iy0:iy1], res, center)
        if d2 is None:
            return
    for L in np.flatnonzero(hit):
        dd = d2[L] if d2.ndim == 3 else d2
        occ = (dd <= 0.0) if in_range[L] else np.zeros(dd.shape, bool)
        if m > 0:
            occ |= dd + dz[L] ** 2 < m * m
        if ext is not None and occ.any():
            new = occ & ~data[L, iy0:iy1, ix0:ix1]
            lo_v = ext[0][L, iy0:iy1, ix0:ix1]
            hi_v = ext[1][L, iy0:iy1, ix0:ix1]
            za, zb = _down32(max(zlo, float(zl[L]))), _up32(min(top, float(zh[L])))
            lo_v[new] = za
            hi_v[new] = zb
            old = occ & ~new
            lo_v[old] = np.minimum(lo_v[old], za)
            hi_v[old] = np.maximum(hi_v[old], zb)
        data[L, iy0:iy1, ix0:ix1] |= occ


def _occupied(geom: object, ex: np.ndarray, ey: np.ndarray, res: float, center: bool
              ) -> np.ndarray:
    """(ny, nx) cells whose closed square (or centre, ``center``) touches polygonal
    ``geom``.

    A closed square touches a polygon iff its centre is inside (boundary included) or the
    square meets one of the polygon's edges. Centres are one vectorised ``intersects_xy``;
    the cells an edge meets are, column by column, the rows whose closed interval meets the
    edge's y range over that column (one numpy pass over all edges). Cell lines are widened
    by 1e-9 cell, so rounding can only add a cell that grazes the footprint, never drop one.
    """
    import shapely

    X, Y = np.meshgrid(ex + res / 2, ey + res / 2)
    out = np.asarray(shapely.intersects_xy(geom, X, Y), bool)
    if center:
        return out
    coords, ring = [], []
    for k, poly in enumerate(_polys(geom)):
        for r in (poly.exterior, *poly.interiors):
            c = np.asarray(r.coords)[:, :2]
            coords.append(c)
            ring.append(np.full(len(c), k))
    if not coords:
        return out
    c = np.concatenate(coords)
    same = np.concatenate(ring)
    ok = np.r_[same[1:] == same[:-1], False]  # consecutive points of one ring
    ok[np.cumsum([len(a) for a in coords]) - 1] = False
    P, Q = c[:-1][ok[:-1]], c[1:][ok[:-1]]
    # cell coordinates: cell (i, j) is [i, i + 1] x [j, j + 1]
    u0, u1 = (P[:, 0] - ex[0]) / res, (Q[:, 0] - ex[0]) / res
    v0, v1 = (P[:, 1] - ey[0]) / res, (Q[:, 1] - ey[0]) / res
    eps = 1e-9
    xlo, xhi = np.minimum(u0, u1), np.maximum(u0, u1)
    i0 = np.ceil(xlo - eps).astype(np.int64) - 1
    i1 = np.floor(xhi + eps).astype(np.int64)
    n = i1 - i0 + 1
    e = np.repeat(np.arange(len(P)), n)
    i = np.repeat(i0, n) + (np.arange(int(n.sum())) - np.repeat(np.cumsum(n) - n, n))
    a = np.maximum(i, xlo[e])
    b = np.minimum(i + 1, xhi[e])
    du = u1[e] - u0[e]
    with np.errstate(divide="ignore", invalid="ignore"):
        ta = np.where(du != 0, (a - u0[e]) / du, 0.0)
        tb = np.where(du != 0, (b - u0[e]) / du, 1.0)
    ya = v0[e] + np.clip(ta, 0, 1) * (v1[e] - v0[e])
    yb = v0[e] + np.clip(tb, 0, 1) * (v1[e] - v0[e])
    ylo, yhi = np.minimum(ya, yb), np.maximum(ya, yb)
    j0 = np.ceil(ylo - eps).astype(np.int64) - 1
    j1 = np.floor(yhi + eps).astype(np.int64)
    m = j1 - j0 + 1
    keep = (b >= a - eps) & (m > 0)
    e2 = np.repeat(np.flatnonzero(keep), m[keep])
    jj = np.repeat(j0[keep], m[keep]) + (np.arange(int(m[keep].sum()))
                                        - np.repeat(np.cumsum(m[keep]) - m[keep], m[keep]))
    ii = i[e2]
    inside = (ii >= 0) & (ii < len(ex)) & (jj >= 0) & (jj < len(ey))
    out[jj[inside], ii[inside]] = True
    return out


def _polys(geom: object) -> list:  # type: ignore[type-arg]
    from .building import polygons_of

    return polygons_of(geom)


def _shapely_dist2(b: Building, hv: np.ndarray, sec_levels: np.ndarray, proj_levels: np.ndarray,
                   m: float, ex: np.ndarray, ey: np.ndarray, res: float, center: bool
                   ) -> np.ndarray | None:
    """Squared 2D distances (L, ny, nx) from cells to the building's footprint at each level:
    the exact cross-section at ``sec_levels`` (levels cutting the building, no margin: only
    0 where a cell touches it, inf elsewhere), the ground projection of the whole mesh (a
    superset) at ``proj_levels`` (again only 0 or inf without a margin ``m``); inf at the
    other levels."""
    import shapely

    out = np.full((len(hv), len(ey), len(ex)), np.inf)
    d_proj: np.ndarray | None = None
    done: dict[int, np.ndarray] = {}  # a prism's section is its footprint at every level

    def touch(geom: object) -> np.ndarray:
        return np.where(_occupied(geom, ex, ey, res, center), 0.0, np.inf)

    for L, h in enumerate(hv):
        if sec_levels[L]:
            sec = _section(b, float(h))
            if sec is None:
                continue
            if id(sec) not in done:
                done[id(sec)] = touch(sec)
            out[L] = done[id(sec)]
        elif proj_levels[L]:
            if d_proj is None:
                proj = _projection(b)
                if m > 0:
                    X0, Y0 = np.meshgrid(ex, ey)
                    cells = (shapely.points(X0 + res / 2, Y0 + res / 2) if center else
                             shapely.box(X0, Y0, X0 + res, Y0 + res))
                    shapely.prepare(proj)
                    d_proj = shapely.distance(proj, cells) ** 2
                else:
                    d_proj = touch(proj)
            out[L] = d_proj
    return out


def _projection(b: Building):  # type: ignore[no-untyped-def]
    """The ground projection (shapely geometry) of a building's mesh."""
    import shapely
    from shapely.geometry import MultiPoint

    if b.footprint is not None:
        return b.footprint  # prisms (and boxes made from a footprint): exact
    if b.analytic_box or b.is_cylinder:
        return b.ground_shape()  # convex: the projection is the hull
    hull = MultiPoint(b.mesh.vertices[:, :2]).convex_hull
    faces = b.mesh.vertices[b.mesh.faces][:, :, :2]
    tris = shapely.polygons(np.concatenate([faces, faces[:, :1]], axis=1))
    tris = tris[shapely.area(tris) > 1e-12]
    if len(tris) == 0:
        return hull
    return shapely.union_all(tris)


def _section(b: Building, h: float):  # type: ignore[no-untyped-def]
    """Cross-section (shapely geometry in world x, y) of a building at altitude ``h``."""
    import shapely

    if b.footprint is not None:
        lo, hi = b.bounds
        return b.footprint if lo[2] <= h < hi[2] else None
    sec = b.mesh.section(plane_origin=(0.0, 0.0, h), plane_normal=(0.0, 0.0, 1.0))
    if sec is None:
        return None
    polys = []
    for ent in sec.discrete:
        xy = np.asarray(ent)[:, :2]
        if len(xy) >= 3:
            polys.append(shapely.Polygon(xy).buffer(0))
    if not polys:
        return None
    # Nested loops (holes) are unioned away: that keeps courtyards occupied, on the safe side.
    return shapely.union_all(polys)
