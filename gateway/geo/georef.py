"""Trees beside the track: the seed's equations 5 and 6 in UTM, then back to WGS84.

X_tree = X_s + R(h_s + 90 deg) d for a tree on the right, R(h_s - 90 deg) d on the left,
with h_s the sprayer's heading at the moment the LiDAR passed the tree's centre and d the
horizontal sensor-to-tree-centre distance. Headings are bearings (clockwise from north),
so a vector of length d at bearing b is (east, north) = d (sin b, cos b).
"""
from __future__ import annotations

import csv
import io
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np
from numpy.typing import ArrayLike

from gateway.geo.track import DEFAULT_MAX_GAP_S, Track

SIDE_SIGN = {"right": 1.0, "left": -1.0}


def offset_positions(east_m: ArrayLike, north_m: ArrayLike, grid_heading_deg: ArrayLike, side_sign: ArrayLike,
                     lateral_m: ArrayLike, forward_m: ArrayLike = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Equations 5 and 6: sprayer position plus d rotated by heading +90 (right) or -90 (left).

    forward_m shifts the sensor along the heading first (antenna-to-LiDAR lever arm).
    """
    h = np.radians(np.asarray(grid_heading_deg, float))
    side = np.radians(np.asarray(grid_heading_deg, float) + 90.0 * np.asarray(side_sign, float))
    d = np.asarray(lateral_m, float)
    f = np.asarray(forward_m, float)
    east = np.asarray(east_m, float) + f * np.sin(h) + d * np.sin(side)
    north = np.asarray(north_m, float) + f * np.cos(h) + d * np.cos(side)
    return east, north


@dataclass(frozen=True)
class PlacedTree:
    """A detected tree and where it stands; unplaced (positions None) when no fix covers it."""

    tree: Any  # gateway.canopy.trees.Tree
    placed: bool
    east_m: float | None
    north_m: float | None
    lat_deg: float | None
    lon_deg: float | None
    heading_deg: float | None
    note: str = ""


def place_trees(trees: Sequence, track: Track, max_gap_s: float = DEFAULT_MAX_GAP_S,
                time_offset_s: float = 0.0, forward_m: float = 0.0) -> list[PlacedTree]:
    """Position every tree at its centre time (tree.t_center_s + time_offset_s = GNSS time)."""
    if not trees:
        return []
    bad = [t.side for t in trees if t.side not in SIDE_SIGN]
    if bad:
        raise ValueError(f"tree side must be 'left' or 'right', got {bad[0]!r}")
    t = np.array([tr.t_center_s for tr in trees], float) + time_offset_s
    poses = track.poses_at(t, max_gap_s)
    east, north = offset_positions(poses.east_m, poses.north_m, poses.grid_heading_deg,
                                   [SIDE_SIGN[tr.side] for tr in trees],
                                   [tr.lateral_m for tr in trees], forward_m)
    lat, lon = track.frame.inverse(np.nan_to_num(east), np.nan_to_num(north))
    out = []
    for i, tr in enumerate(trees):
        if poses.valid[i]:
            out.append(PlacedTree(tr, True, float(east[i]), float(north[i]), float(lat[i]),
                                  float(lon[i]), float(poses.grid_heading_deg[i])))
        else:
            why = "outside the GNSS track" if not (track.t_s.size and track.t_s[0] <= t[i] <= track.t_s[-1]) \
                else f"in a fix gap longer than {max_gap_s:g} s"
            out.append(PlacedTree(tr, False, None, None, None, None, None, why))
    return out


TABLE_FIELDS = ["side", "index", "placed", "lat_deg", "lon_deg", "east_m", "north_m", "start_m", "end_m",
                "length_m", "t_center_s", "lateral_m", "height_m", "volume_m3", "volume_bottom_m3",
                "volume_middle_m3", "volume_top_m3", "kind", "note"]


def tree_table_rows(placed: Sequence[PlacedTree]) -> list[dict]:
    """One flat record per tree: what the LiDAR measured and where the tree stands."""
    rows = []
    for p in placed:
        tr = p.tree
        sec = list(tr.section_volumes_m3) + [None] * (3 - len(tr.section_volumes_m3))
        rows.append({
            "side": tr.side, "index": tr.index, "placed": p.placed,
            "lat_deg": p.lat_deg, "lon_deg": p.lon_deg, "east_m": p.east_m, "north_m": p.north_m,
            "start_m": tr.start_m, "end_m": tr.end_m, "length_m": tr.length_m, "t_center_s": tr.t_center_s,
            "lateral_m": tr.lateral_m, "height_m": tr.height_m, "volume_m3": tr.volume_m3,
            "volume_bottom_m3": sec[0], "volume_middle_m3": sec[1], "volume_top_m3": sec[2],
            "kind": tr.kind, "note": p.note,
        })
    return rows


def tree_table_csv(placed: Sequence[PlacedTree]) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=TABLE_FIELDS, lineterminator="\n")
    w.writeheader()
    for row in tree_table_rows(placed):
        w.writerow({k: ("" if v is None else (f"{v:.8f}" if k in ("lat_deg", "lon_deg") else
                                              f"{v:.3f}" if isinstance(v, float) else v))
                    for k, v in row.items()})
    return buf.getvalue()
