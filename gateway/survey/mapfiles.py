"""A survey's maps: canopy volume of the whole trees and of each section, as the seed's map JSON
(a PNG overlay in its bounds) and as a figure PNG."""
from __future__ import annotations

import json
from pathlib import Path

from gateway.geo import maps
from gateway.geo.georef import PlacedTree
from gateway.geo.track import Track

WHOLE_TREE_RANGE_M3 = (0.0, 3 * maps.SECTION_RANGE_M3[1])   # three sections of 0-1.5 m3


def write_maps(out: Path, track: Track, placed: list[PlacedTree]) -> list[str]:
    """The canopy-volume maps (seed JSON, and PNG when there is a track), whole trees and per section;
    the names written."""
    written: list[str] = []
    ok = [p for p in placed if p.placed]
    lat = list(track.lat_deg) + [p.lat_deg for p in ok]
    lon = list(track.lon_deg) + [p.lon_deg for p in ok]
    if not lat:
        return written
    bounds = maps.map_bounds(lat, lon)
    for section in (None,) + maps.SECTIONS:
        vrange = WHOLE_TREE_RANGE_M3 if section is None else maps.SECTION_RANGE_M3
        values = maps.tree_values(placed, section)
        suffix = "" if section is None else f"_{section}"
        topic = "canopy_volume" + suffix
        png = maps.overlay_png(bounds, track.lat_deg, track.lon_deg, placed, values, vrange)
        (out / f"map{suffix}.json").write_text(json.dumps(maps.seed_map_document(png, bounds, topic), indent=1))
        if len(track):
            title = "whole trees" if section is None else f"{section} section"
            (out / f"map{suffix}.png").write_bytes(
                maps.figure_png(f"Canopy volume, {title}", track.east_m, track.north_m, placed, values, vrange))
            written.append(f"map{suffix}.png")
        written.append(f"map{suffix}.json")
    return written
