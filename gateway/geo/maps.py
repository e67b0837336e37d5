"""Maps of the track and the trees: the seed's PNG-in-JSON map, GeoJSON and PNGs for people.

Trees are circles (diameter = canopy length along the row) coloured by volume on the
seed's colour map (Fig. 3: blue, cyan, green, yellow, red) over 0-1.5 m3 per section.
The JSON map's image is an overlay: pixel columns linear in longitude and rows in
latitude between its lat/lon bounds, nothing else drawn, so a viewer can lay it on tiles.
"""
from __future__ import annotations

import base64
import io
import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np
from numpy.typing import ArrayLike
from matplotlib import colormaps
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.cm import ScalarMappable
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Ellipse

from gateway.geo.georef import PlacedTree

VOLUME_CMAP = "jet"
SECTION_RANGE_M3 = (0.0, 1.5)      # seed Figs. 12-14
SECTIONS = ("bottom", "middle", "top")
TOPIC_MAP = "/nodered/maps"
MAX_OVERLAY_PX = 4096


@dataclass(frozen=True)
class MapBounds:
    lat_down: float
    lon_down: float
    lat_up: float
    lon_up: float


def metres_per_degree(lat_deg: float) -> tuple[float, float]:
    """(m per degree of latitude, m per degree of longitude) on WGS84 at a latitude."""
    p = math.radians(lat_deg)
    m_lat = 111132.92 - 559.82 * math.cos(2 * p) + 1.175 * math.cos(4 * p)
    m_lon = 111412.84 * math.cos(p) - 93.5 * math.cos(3 * p)
    return m_lat, m_lon


def map_bounds(lat_deg: ArrayLike, lon_deg: ArrayLike, margin_m: float = 5.0) -> MapBounds:
    """Box around every point plus a margin; lat_up/lon_up is the north-east corner."""
    lat, lon = np.asarray(lat_deg, float), np.asarray(lon_deg, float)
    ok = np.isfinite(lat) & np.isfinite(lon)
    if not ok.any():
        raise ValueError("no positions to put on a map")
    lat, lon = lat[ok], lon[ok]
    m_lat, m_lon = metres_per_degree(float(np.mean(lat)))
    return MapBounds(float(lat.min() - margin_m / m_lat), float(lon.min() - margin_m / m_lon),
                     float(lat.max() + margin_m / m_lat), float(lon.max() + margin_m / m_lon))


def tree_values(placed: Sequence[PlacedTree], section: str | None) -> np.ndarray:
    """Volume to colour each tree by: one height section, or the whole tree (None)."""
    if section is None:
        return np.array([p.tree.volume_m3 for p in placed], float)
    i = SECTIONS.index(section)
    return np.array([p.tree.section_volumes_m3[i] for p in placed], float)


def _png(fig: Figure, transparent: bool = False) -> bytes:
    buf = io.BytesIO()
    FigureCanvasAgg(fig)
    fig.savefig(buf, format="png", transparent=transparent)
    return buf.getvalue()


def overlay_png(bounds: MapBounds, track_lat: ArrayLike, track_lon: ArrayLike, placed: Sequence[PlacedTree],
                values: Sequence[float] | np.ndarray, vrange: tuple[float, float] = SECTION_RANGE_M3, px_per_m: float = 10.0) -> bytes:
    """The JSON map's image: track and trees only, exactly filling the bounds."""
    m_lat, m_lon = metres_per_degree(0.5 * (bounds.lat_up + bounds.lat_down))
    w_m = (bounds.lon_up - bounds.lon_down) * m_lon
    h_m = (bounds.lat_up - bounds.lat_down) * m_lat
    scale = min(px_per_m, MAX_OVERLAY_PX / max(w_m, h_m, 1e-9))
    dpi = 100
    fig = Figure(figsize=(max(w_m * scale, 1) / dpi, max(h_m * scale, 1) / dpi), dpi=dpi)
    ax = fig.add_axes((0, 0, 1, 1))
    ax.set_xlim(bounds.lon_down, bounds.lon_up)
    ax.set_ylim(bounds.lat_down, bounds.lat_up)
    ax.set_axis_off()
    # the track as a 0.3 m wide line: pixels = 0.3 * scale, points = pixels * 72 / dpi
    ax.plot(track_lon, track_lat, color="black", linewidth=max(1.0, 0.3 * scale * 72.0 / dpi))
    cmap, norm = colormaps[VOLUME_CMAP], Normalize(*vrange)
    for p, v in zip(placed, values):
        if not p.placed:
            continue
        assert p.lon_deg is not None and p.lat_deg is not None      # placed
        r = max(p.tree.length_m, 0.2) / 2.0
        ax.add_patch(Ellipse((p.lon_deg, p.lat_deg), 2 * r / m_lon, 2 * r / m_lat,
                             facecolor=cmap(norm(v)), edgecolor="none"))
    return _png(fig, transparent=True)


def seed_map_document(png: bytes, bounds: MapBounds, topic_overlay: str,
                      map_type: str = "canopy_volume", units: str = "m3",
                      topic_map: str = TOPIC_MAP) -> dict:
    """The seed's Fig. 6 JSON: string bounds, topics and the base64 PNG after a comma."""
    return {
        "map_type": map_type,
        "units": units,
        "lat_up": f"{bounds.lat_up:.7f}",
        "lon_up": f"{bounds.lon_up:.7f}",
        "lat_down": f"{bounds.lat_down:.7f}",
        "lon_down": f"{bounds.lon_down:.7f}",
        "topic_map": topic_map,
        "topic_overlay": topic_overlay,
        "map": "data:image/png;base64," + base64.b64encode(png).decode("ascii"),
    }


def decode_map_png(doc: dict) -> bytes:
    """The PNG bytes of a seed map document (the text after the comma is base64)."""
    return base64.b64decode(doc["map"].split(",", 1)[1])


def figure_png(title: str, track_east: Sequence[float] | np.ndarray, track_north: Sequence[float] | np.ndarray,
               placed: Sequence[PlacedTree], values: Sequence[float] | np.ndarray, vrange: tuple[float, float] = SECTION_RANGE_M3,
               label: str = "volume (m3)") -> bytes:
    """A map for people: metres from the track start, a colour bar, over-range trees counted."""
    e0, n0 = float(track_east[0]), float(track_north[0])
    fig = Figure(figsize=(8, 7), dpi=110)
    ax = fig.add_subplot(1, 1, 1)
    ax.plot(np.asarray(track_east) - e0, np.asarray(track_north) - n0, color="black", lw=1.2, label="track")
    cmap, norm = colormaps[VOLUME_CMAP], Normalize(*vrange)
    shown = [(p, v) for p, v in zip(placed, values) if p.placed]
    for p, v in shown:
        assert p.east_m is not None and p.north_m is not None       # placed
        r = max(p.tree.length_m, 0.2) / 2.0
        ax.add_patch(Circle((p.east_m - e0, p.north_m - n0), r, facecolor=cmap(norm(v)), edgecolor="0.2", lw=0.4))
    ax.set_aspect("equal", adjustable="datalim")
    ax.autoscale_view()
    ax.set_xlabel("east from start (m)")
    ax.set_ylabel("north from start (m)")
    notes = []
    unplaced = len(placed) - len(shown)
    if unplaced:
        notes.append(f"{unplaced} unplaced")
    over = sum(v > vrange[1] for _, v in shown)
    if over:
        notes.append(f"{over} above {vrange[1]:g} m3")
    ax.set_title(title + (f"  ({', '.join(notes)})" if notes else ""))
    ax.legend(loc="upper left", fontsize=8)
    fig.colorbar(ScalarMappable(norm=norm, cmap=cmap), ax=ax, label=label, extend="max" if over else "neither")
    return _png(fig)


def geojson(track_t: Sequence[float] | np.ndarray, track_lat: Sequence[float] | np.ndarray,
            track_lon: Sequence[float] | np.ndarray, placed: Sequence[PlacedTree]) -> dict:
    """RFC 7946 FeatureCollection: the track as a LineString, each tree a Point (null if unplaced)."""
    def r(x: float) -> float:
        return round(float(x), 8)   # 1e-8 deg is about 1 mm

    features: list[dict[str, Any]] = []
    if len(track_lat) >= 2:
        features.append({
            "type": "Feature",
            "geometry": {"type": "LineString", "coordinates": [[r(lo), r(la)] for la, lo in zip(track_lat, track_lon)]},
            "properties": {"kind": "track", "t_start_s": float(track_t[0]), "t_end_s": float(track_t[-1]),
                           "fixes": len(track_lat)},
        })
    for p in placed:
        t = p.tree
        b, m, top = t.section_volumes_m3
        features.append({
            "type": "Feature",
            "geometry": {"type": "Point", "coordinates": [r(p.lon_deg), r(p.lat_deg)]}
            if p.lon_deg is not None and p.lat_deg is not None else None,   # None: unplaced
            "properties": {"kind": "tree", "side": t.side, "index": t.index, "placed": p.placed,
                           "height_m": t.height_m, "volume_m3": t.volume_m3, "volume_bottom_m3": b,
                           "volume_middle_m3": m, "volume_top_m3": top, "length_m": t.length_m,
                           "start_m": t.start_m, "end_m": t.end_m, "t_center_s": t.t_center_s,
                           "lateral_m": t.lateral_m, "note": p.note},
        })
    return {"type": "FeatureCollection", "features": features}
