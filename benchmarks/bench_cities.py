"""Real-city and large-world loading: generated 35k-box city, the shipped OpenStreetMap
extract, a 1,300-building extract, exports; medians of one run, ratios in the same run."""

from __future__ import annotations

import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path


def _median_s(fn: Callable[[], object], repeat: int) -> float:
    return _medians(fn, repeat)[0]


def _medians(fn: Callable[[], object], repeat: int) -> tuple[float, float]:
    """Median wall and CPU (this process) seconds: on a shared machine the CPU time is the
    steadier of the two."""
    wall, cpu = [], []
    for _ in range(repeat):
        c, t = time.process_time(), time.perf_counter()
        fn()
        wall.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
    return statistics.median(wall), statistics.median(cpu)


def _fmt(wc: tuple[float, float]) -> str:
    return f"{wc[0]:.3f} s (cpu {wc[1]:.3f})"


def tiled_extract(src: Path, dst: Path, copies: int, dlon: float = 0.02) -> int:
    """Write an OSM extract of ``copies`` side-by-side copies of ``src`` (ids and longitudes
    shifted) and return how many building/part ways and relations it has. The copies are
    the same real buildings, so the file is a city of ``copies`` times their number."""
    import osmium

    shift = 10**9
    n_build = 0
    with osmium.SimpleWriter(str(dst)) as w:
        for k in range(copies):
            for o in osmium.FileProcessor(str(src)):
                off = k * shift
                if o.is_node():
                    loc = o.location
                    if not loc.valid():
                        continue
                    w.add_node(o.replace(id=o.id + off, location=(loc.lon + k * dlon, loc.lat)))
                elif o.is_way():
                    n_build += "building" in o.tags or "building:part" in o.tags
                    w.add_way(o.replace(id=o.id + off, nodes=[n.ref + off for n in o.nodes]))
                elif o.is_relation():
                    n_build += "building" in o.tags or "building:part" in o.tags
                    w.add_relation(o.replace(id=o.id + off, members=[
                        (m.type, m.ref + off, m.role) for m in o.members]))
    return n_build


def run(quick: bool = False) -> str:
    """Median load times (s) and the ratio to building every mesh eagerly."""
    from utm_toolkit.geometry.export import write_sdf
    from utm_toolkit.geometry.loaders import load_world
    from utm_toolkit.geometry.loaders.osm import city_path

    rep = 3 if quick else 7
    rows: list[tuple[str, str, str]] = []
    load_world("city:1:200")  # imports
    w = load_world("city:7:5000")
    n = len(w.buildings)
    wc_city = _medians(lambda: load_world("city:7:5000"), 3 if quick else 5)
    t_city = wc_city[0]
    rows.append((f"load_world('city:7:5000'), {n} boxes", _fmt(wc_city), "target < 1 s"))
    w.buildings[0]._make_mesh()  # imports trimesh
    t_mesh = _median_s(lambda: [b._make_mesh() for b in w.buildings[:2000]], 1) * n / 2000
    rows.append(("  building every box's trimesh too (what loading did before)",
                 f"{t_mesh:.2f} s", f"{t_mesh / t_city:.0f}x the lazy load"))
    def first_query() -> None:
        w._idx = None  # forget the index: the first query builds it
        w.distance([[0.0, 0.0, 30.0]])

    t_idx = _median_s(first_query, 1)
    rows.append(("  first clearance query (builds the spatial index)", f"{t_idx:.2f} s", ""))

    hel = str(city_path("helsinki"))
    load_world(hel)
    h = load_world(hel)
    wc_h = _medians(lambda: load_world(hel), rep)
    assert h.report is not None
    nh = h.report.features["buildings"] + h.report.features["building_parts"]
    rows.append((f"OSM Helsinki extract ({nh} buildings; {len(h.buildings)} obstacles, "
                 f"{len(h.zones)} zones)", _fmt(wc_h), ""))
    with tempfile.TemporaryDirectory() as tmp:
        big = Path(tmp) / "helsinki_x2.osm.pbf"
        nb = tiled_extract(Path(hel), big, 2)
        wb = load_world(str(big))
        wc_b = _medians(lambda: load_world(str(big)), rep)
        rows.append((f"OSM extract of {nb} buildings (Helsinki tiled x2; {len(wb.buildings)} "
                     f"obstacles, {len(wb.zones)} zones)", _fmt(wc_b),
                     "target < 0.5 s (read, project, extrude)"))
        t_sdf = _median_s(lambda: write_sdf(Path(tmp) / "h.world", h), 3)
        rows.append(("export Helsinki to SDF (polylines)", f"{t_sdf:.3f} s", ""))
        t_back = _median_s(lambda: load_world(str(Path(tmp) / "h.world")), 3)
        rows.append(("load that SDF back", f"{t_back:.3f} s", ""))
    w1 = max(len(r[0]) for r in rows)
    w2 = max(len(r[1]) for r in rows)
    lines = [f"{'cities benchmark (medians)':{w1}s}  {'time':{w2}s}  note",
             "-" * (w1 + w2 + 30)]
    lines += [f"{a:{w1}s}  {b:{w2}s}  {c}" for a, b, c in rows]
    return "\n".join(lines)


if __name__ == "__main__":
    print(run(quick=False))
