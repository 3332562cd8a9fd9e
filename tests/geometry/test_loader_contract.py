"""The world-loader contract, checked for every loader in a registry (the built-ins, plugins)
and for the template of ``geometry/loaders/_template.py``, registered in-process on that
registry after them.

Each loader reads a small sample of its format written here and a damaged one. Its
``matches`` is total (a bool for any string, never an exception), the matching order gives
it its own samples (no loader before it claims them), a loaded Source is a world or grid
inside its bounds, and bad input is one line naming the source. A plugin loader for which
this file knows no sample is checked on the parts that need none.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from utm_toolkit.errors import InputError
from utm_toolkit.geometry.loaders import LoaderRegistry, Source
from utm_toolkit.geometry.loaders._template import BoxesCsvLoader
from utm_toolkit.paper import paper_maps_dir, paper_world_path

from .osm_files import OsmXml, rect
from .test_geojson_parquet import _overture, _poly, _ring
from .test_loaders import BOXES

REGISTRY = LoaderRegistry()
REGISTRY.register(BoxesCsvLoader())
NAMES = list(REGISTRY.names())
GARBAGE = b"garbage\x00\xff not any format"


def _garbage(name: str) -> Callable[[Path], str]:
    def write(d: Path) -> str:
        (d / name).write_bytes(GARBAGE)
        return str(d / name)

    return write


def _osm(d: Path) -> str:
    osm = OsmXml()
    osm.way(rect(0, 0, 20, 10), tags={"building": "yes", "height": "12"})
    osm.way(rect(40, 0, 50, 30), tags={"building": "yes", "building:levels": "5"})
    return str(osm.write(d / "two.osm"))


def _geojson(d: Path) -> str:
    doc = {"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {"height": 18.5},
         "geometry": {"type": "Polygon", "coordinates": [_ring(0, 0, 20, 10)]}}]}
    (d / "one.geojson").write_text(json.dumps(doc))
    return str(d / "one.geojson")


def _geoparquet(d: Path) -> str:
    rows = [{"id": "b1", "geom": _poly(0, 0, 30, 20), "height": 25.0}]
    return str(_overture(d / "one.parquet", rows))


def _boxes(d: Path) -> str:
    (d / "site.boxes.csv").write_text(BOXES)
    return str(d / "site.boxes.csv")


#: loader name -> (writes a good sample into a directory, writes a damaged one)
SAMPLES: dict[str, tuple[Callable[[Path], str], Callable[[Path], str]]] = {
    "city": (lambda d: "city:7:300", lambda d: "city:7:-300"),
    "sdf": (lambda d: str(paper_world_path()), _garbage("bad.world")),
    "occupancy": (lambda d: str(paper_maps_dir()), _garbage("bad.npy")),
    "osm": (_osm, _garbage("bad.osm")),
    "geojson": (_geojson, _garbage("bad.geojson")),
    "geoparquet": (_geoparquet, _garbage("bad.parquet")),
    "boxes-csv": (_boxes, _garbage("bad.boxes.csv")),
}


def _sample(name: str) -> tuple[Callable[[Path], str], Callable[[Path], str]]:
    if name not in SAMPLES:
        pytest.skip(f"no sample source of world loader {name!r} is known here")
    return SAMPLES[name]


def test_every_builtin_and_the_template_have_samples() -> None:
    from utm_toolkit.geometry.loaders import BUILTINS

    assert NAMES[:len(BUILTINS)] == list(BUILTINS)  # the matching order of the built-ins
    assert NAMES[-1] == "boxes-csv"  # in-process registrations come after every entry point
    assert set(BUILTINS) | {"boxes-csv"} <= set(SAMPLES)
    assert REGISTRY.problems() == ()


@pytest.mark.parametrize("name", NAMES)
def test_declares_a_name_and_a_summary(name: str) -> None:
    lo = REGISTRY.get(name).loader
    assert lo.name == name
    assert isinstance(lo.summary, str) and lo.summary and "\n" not in lo.summary


@pytest.mark.parametrize("name", NAMES)
def test_matches_is_total(name: str, tmp_path: Path) -> None:
    lo = REGISTRY.get(name).loader
    hostile = ["", " ", "x" * 5000, "\x00", "/nonexistent/dir/", "city:", ":", str(tmp_path),
               str(tmp_path / "missing.world"), "🛸.boxes.csv", "a" * 300 + ".osm.pbf"]
    for src in hostile:
        assert isinstance(lo.matches(src), bool), repr(src)


@pytest.mark.parametrize("name", NAMES)
def test_loads_its_sample_through_the_registry(name: str, tmp_path: Path) -> None:
    good, _ = _sample(name)
    src = good(tmp_path)
    assert REGISTRY.get(name).loader.matches(src)
    out = REGISTRY.load_source(src)  # the first loader that matches: this one
    assert isinstance(out, Source) and out.loader == name and out.name == src
    if out.grid is not None:
        assert out.grid.levels and out.grid.data.any()
    w = out.world
    assert w is not None and w.buildings
    xmin, ymin, zmin, xmax, ymax, zmax = w.bounds
    assert np.all(np.isfinite(w.bounds)) and xmin < xmax and ymin < ymax and zmin < zmax
    assert w.levels and all(zmin < h <= zmax for h in w.levels)
    for b in w.buildings:
        (bx0, by0, bz0), (bx1, by1, bz1) = b.bounds
        assert xmin - 1e-6 <= bx0 < bx1 <= xmax + 1e-6 and ymin - 1e-6 <= by0 < by1 <= ymax + 1e-6
        assert 0.0 <= bz0 < bz1, b.name


@pytest.mark.parametrize("name", NAMES)
def test_bad_input_is_one_line_naming_the_source(name: str, tmp_path: Path) -> None:
    _, bad = _sample(name)
    src = bad(tmp_path)
    assert REGISTRY.get(name).loader.matches(src)
    with pytest.raises(InputError) as exc:
        REGISTRY.load_source(src)
    msg = str(exc.value)
    assert "\n" not in msg and Path(src).name in msg, msg
