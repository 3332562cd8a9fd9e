"""Small OpenStreetMap XML files for the real-city tests, written from a compact description."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from xml.sax.saxutils import quoteattr

from utm_toolkit.geometry.georef import Georef

#: The frame test data is placed in: metres east and north of (60 N, 25 E).
FRAME = Georef.centred(60.0, 25.0)


class OsmXml:
    """Nodes at metre offsets from (60 N, 25 E); ways and relations by node/way ids."""

    def __init__(self) -> None:
        self.nodes: list[str] = []
        self.ways: list[str] = []
        self.rels: list[str] = []
        self._id = 0

    def _next(self) -> int:
        self._id += 1
        return self._id

    @staticmethod
    def lonlat(x: float, y: float) -> tuple[float, float]:
        lon, lat = FRAME.to_wgs84(x, y)
        return float(lon), float(lat)

    @staticmethod
    def _tags(tags: dict[str, str]) -> str:
        return "".join(f"<tag k={quoteattr(k)} v={quoteattr(v)}/>" for k, v in tags.items())

    def node(self, x: float, y: float, **tags: str) -> int:
        i = self._next()
        lon, lat = self.lonlat(x, y)
        body = self._tags(tags)
        self.nodes.append(f'<node id="{i}" version="1" lat="{lat:.10f}" lon="{lon:.10f}">{body}'
                          "</node>")
        return i

    def way(self, pts: Sequence[tuple[float, float]] | Sequence[int], closed: bool = True,
            tags: dict[str, str] | None = None) -> int:
        refs = [p if isinstance(p, int) else self.node(*p) for p in pts]
        if closed:
            refs.append(refs[0])
        i = self._next()
        nds = "".join(f'<nd ref="{r}"/>' for r in refs)
        self.ways.append(f'<way id="{i}" version="1">{nds}{self._tags(tags or {})}</way>')
        return i

    def relation(self, members: Sequence[tuple[int, str]], tags: dict[str, str]) -> int:
        i = self._next()
        ms = "".join(f'<member type="way" ref="{r}" role="{role}"/>' for r, role in members)
        self.rels.append(f'<relation id="{i}" version="1">{ms}{self._tags(tags)}</relation>')
        return i

    def write(self, path: Path) -> Path:
        path.write_text('<?xml version="1.0" encoding="UTF-8"?>\n<osm version="0.6">\n'
                        + "\n".join(self.nodes + self.ways + self.rels) + "\n</osm>\n")
        return path


def rect(x0: float, y0: float, x1: float, y1: float) -> list[tuple[float, float]]:
    return [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
