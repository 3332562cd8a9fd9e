"""Georeference: WGS84 <-> the local world frame of a World built from geodata.

The "Georeference" contract: the world frame is a local projection centred on the data (x east,
y north, metres from the origin). The projection is a transverse Mercator centred on the
origin (``+proj=tmerc +lat_0=LAT +lon_0=LON +k=1``): at the origin its scale is exactly 1 and
grid north is true north; over a city-sized area (a few km) its scale error is below 1e-6
(``(d / R)^2 / 2``), a millimetre per kilometre. The PROJ string is what ``utm world info``
reports, so anyone can rebuild the frame (``pyproj.Transformer.from_crs("EPSG:4326", PROJ)``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import InputError


def tmerc_proj(lat: float, lon: float) -> str:
    """The PROJ string of the local transverse Mercator frame centred on (lat, lon) (deg)."""
    return (f"+proj=tmerc +lat_0={float(lat)!r} +lon_0={float(lon)!r} +k=1 +x_0=0 +y_0=0 "
            "+ellps=WGS84 +units=m +no_defs +type=crs")


@dataclass(frozen=True, eq=False)
class Georef:
    """The origin (WGS84 degrees) and projection (PROJ string) of a world frame.

    Use :meth:`centred` to make one; :meth:`to_local` and :meth:`to_wgs84` convert points
    (vectorised). z is height above ground (m) and passes through unchanged.
    """

    origin_lat: float
    origin_lon: float
    proj: str
    _fwd: Any = field(default=None, repr=False, compare=False)
    _inv: Any = field(default=None, repr=False, compare=False)

    @staticmethod
    def centred(lat: float, lon: float) -> Georef:
        """The local transverse Mercator frame whose origin is (lat, lon) in degrees."""
        if not (math.isfinite(lat) and math.isfinite(lon) and -90 < lat < 90
                and -180 <= lon <= 180):
            raise InputError(f"georeference origin lat {lat!r}, lon {lon!r}: expected WGS84 "
                             "degrees, -90 < lat < 90 and -180 <= lon <= 180")
        return Georef(float(lat), float(lon), tmerc_proj(lat, lon))

    def __getstate__(self) -> dict[str, Any]:
        # pyproj transformers are rebuilt on first use after unpickling
        return {**self.__dict__, "_fwd": None, "_inv": None}

    def _transformers(self) -> tuple[Any, Any]:
        if self._fwd is None:
            from pyproj import Transformer

            fwd = Transformer.from_crs("EPSG:4326", self.proj, always_xy=True)
            inv = Transformer.from_crs(self.proj, "EPSG:4326", always_xy=True)
            object.__setattr__(self, "_fwd", fwd)
            object.__setattr__(self, "_inv", inv)
        return self._fwd, self._inv

    def to_local(self, lon: Any, lat: Any) -> tuple[np.ndarray, np.ndarray]:
        """(lon, lat) in degrees (arrays) -> (x, y) in metres of the world frame."""
        x, y = self._transformers()[0].transform(np.asarray(lon, float), np.asarray(lat, float))
        return np.asarray(x, float), np.asarray(y, float)

    def to_wgs84(self, x: Any, y: Any) -> tuple[np.ndarray, np.ndarray]:
        """(x, y) in metres of the world frame (arrays) -> (lon, lat) in degrees."""
        lon, lat = self._transformers()[1].transform(np.asarray(x, float), np.asarray(y, float))
        return np.asarray(lon, float), np.asarray(lat, float)

    def points_to_wgs84(self, points: Any) -> np.ndarray:
        """(N, 3) world points (m) -> (N, 3) ``[lon, lat, z]`` (deg, deg, m above ground)."""
        P = np.asarray(points, float).reshape(-1, 3)
        lon, lat = self.to_wgs84(P[:, 0], P[:, 1])
        return np.column_stack([lon, lat, P[:, 2]])

    def points_to_local(self, points: Any) -> np.ndarray:
        """(N, 2 or 3) ``[lon, lat(, z)]`` -> (N, 3) world points (m)."""
        P = np.asarray(points, float)
        P = P.reshape(-1, P.shape[-1]) if P.ndim > 1 else P.reshape(1, -1)
        x, y = self.to_local(P[:, 0], P[:, 1])
        z = P[:, 2] if P.shape[1] > 2 else np.zeros(len(P))
        return np.column_stack([x, y, z])

    def to_json(self) -> dict[str, Any]:
        """Origin (WGS84 degrees) and PROJ string as JSON."""
        return {"origin_lat": self.origin_lat, "origin_lon": self.origin_lon, "proj": self.proj}


def parse_bbox(text: str | Any, flag: str = "--bbox") -> tuple[float, float, float, float]:
    """``"LON_MIN,LAT_MIN,LON_MAX,LAT_MAX"`` (or a 4-sequence) -> a checked WGS84 box."""
    try:
        vals = tuple(float(v) for v in (text.split(",") if isinstance(text, str) else text))
    except (TypeError, ValueError):
        raise InputError(f"{flag} {text!r}: expected LON_MIN,LAT_MIN,LON_MAX,LAT_MAX in "
                         "degrees") from None
    if len(vals) != 4 or not all(math.isfinite(v) for v in vals):
        raise InputError(f"{flag} {text!r}: expected 4 finite numbers LON_MIN,LAT_MIN,"
                         "LON_MAX,LAT_MAX (degrees)")
    x0, y0, x1, y1 = vals
    if not (-180 <= x0 < x1 <= 180 and -90 <= y0 < y1 <= 90):
        raise InputError(f"{flag} {text!r}: expected -180 <= LON_MIN < LON_MAX <= 180 and "
                         "-90 <= LAT_MIN < LAT_MAX <= 90")
    return (x0, y0, x1, y1)
