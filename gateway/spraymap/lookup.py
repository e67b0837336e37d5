"""Per-section canopy cross-section ahead of the nozzles, from a tree map (pure functions).

A surveyed tree is known by its centre (UTM), its length along the row, its top
and its volume per height section (seed 000 II-D: thirds of the plane height,
V = integral of 2 R ds dz). Within a section the canopy's depth R (surface to
the tree's centre plane, what the LiDAR's setpoints call depth) is taken as the
section's mean, V_j / (2 L h_j) over the height h_j the canopy fills, and along
the row as an ellipse, R(s) = (4 / pi) R_j sqrt(1 - (2 (s - c) / L)^2), so that
the cross-section integrated along the row gives back each half of the tree's
measured volume. A boom band's cross-section is the sum over sections of its
overlap with the section times that depth (m2: depth x band height).

The geometry is asked for at the point the PLC's look-ahead queue expects it:
lookahead_m ahead of the nozzles (the queue carries it that far back), the
nozzles being antenna_ahead_m behind the GNSS antenna.
"""
from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from gateway.setpoints import Boom

PLANE_SECTIONS = 3


@dataclass(frozen=True)
class TreeMap:
    east_m: np.ndarray               # (m,) tree centre, UTM (m)
    north_m: np.ndarray
    length_m: np.ndarray             # (m,) canopy length along the row (m)
    height_m: np.ndarray             # (m,) canopy top (m)
    section_volumes_m3: np.ndarray   # (m, 3) bottom, middle, top
    plane_height_m: float = 4.0      # the survey's plane, split in thirds

    def __post_init__(self) -> None:
        m = self.east_m.shape[0]
        for name in ("north_m", "length_m", "height_m"):
            if getattr(self, name).shape != (m,):
                raise ValueError(f"TreeMap.{name}: shape {getattr(self, name).shape}, expected ({m},)")
        if self.section_volumes_m3.shape != (m, PLANE_SECTIONS):
            raise ValueError(f"TreeMap.section_volumes_m3: shape {self.section_volumes_m3.shape}, expected ({m}, 3)")
        for name, arr in (("east_m", self.east_m), ("north_m", self.north_m), ("height_m", self.height_m)):
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"TreeMap.{name}: tree {int(np.flatnonzero(~np.isfinite(arr))[0])} is not finite")
        bad = np.flatnonzero(~(self.length_m > 0))
        if bad.size:
            raise ValueError(f"TreeMap.length_m: tree {int(bad[0])} has length {self.length_m[bad[0]]} m")
        bad = np.flatnonzero(~np.all(self.section_volumes_m3 >= 0, axis=1))
        if bad.size:
            raise ValueError(f"TreeMap.section_volumes_m3: tree {int(bad[0])} has a negative or missing volume")
        if not self.plane_height_m > 0:
            raise ValueError(f"TreeMap.plane_height_m = {self.plane_height_m}: must be > 0")


def tree_map_from_table(text: str, plane_height_m: float = 4.0, where: str = "trees.csv") -> TreeMap:
    """The survey's tree table (gateway/geo/georef.py's trees.csv): the placed trees."""
    rows = [r for r in csv.DictReader(io.StringIO(text)) if r.get("placed", "").strip() == "True"]
    cols = ("east_m", "north_m", "length_m", "height_m", "volume_bottom_m3", "volume_middle_m3", "volume_top_m3")
    vals = np.empty((len(rows), len(cols)))
    for i, r in enumerate(rows):
        for j, c in enumerate(cols):
            try:
                vals[i, j] = float(r[c])
            except (KeyError, TypeError, ValueError):
                raise ValueError(f"{where}: placed tree {i + 1} ({r.get('side')} {r.get('index')}): "
                                 f"{c} = {r.get(c)!r} is not a number") from None
    return TreeMap(vals[:, 0], vals[:, 1], vals[:, 2], vals[:, 3], vals[:, 4:7], plane_height_m)


def section_depths(tmap: TreeMap) -> tuple[np.ndarray, np.ndarray]:
    """Per tree and plane section: the mean depth R_j (m) and the height span [lo, hi] it fills."""
    h = tmap.plane_height_m / PLANE_SECTIONS
    lo = np.arange(PLANE_SECTIONS) * h
    hi = np.minimum(lo + h, tmap.height_m[:, None])                       # the canopy ends at its top
    filled = np.clip(hi - lo, 0.0, None)
    with np.errstate(divide="ignore", invalid="ignore"):
        depth = np.where(filled > 0, tmap.section_volumes_m3 / (2.0 * tmap.length_m[:, None] * filled), 0.0)
    return depth, np.stack([np.broadcast_to(lo, hi.shape), hi], axis=-1)


def band_overlaps(spans: np.ndarray, boom: Boom) -> np.ndarray:
    """(m, 3, sections): metres of each boom band inside each tree's filled section span."""
    b_lo = boom.base_m + np.arange(boom.sections) * boom.pitch_m
    lo = np.maximum(spans[..., 0:1], b_lo)
    hi = np.minimum(spans[..., 1:2], b_lo + boom.pitch_m)
    return np.clip(hi - lo, 0.0, None)


def band_areas(tmap: TreeMap, boom: Boom) -> np.ndarray:
    """(m, sections): each tree's band cross-sections (m2) at the mean depth of its sections,
    before the along-row profile; computed once per map."""
    depth, spans = section_depths(tmap)
    return np.einsum("mj,mjk->mk", depth, band_overlaps(spans, boom))


def _geometry(tmap: TreeMap, areas: np.ndarray, idx: np.ndarray, e: np.ndarray, n: np.ndarray, hd: np.ndarray,
              shift_m: float, reach_m: float) -> np.ndarray:
    """The cross-sections at poses (e, n, hd) from trees idx, shift_m ahead along travel."""
    b = np.deg2rad(hd)[:, None]
    fe, fn = np.sin(b), np.cos(b)                      # forward
    de, dn = tmap.east_m[idx][None, :] - e[:, None], tmap.north_m[idx][None, :] - n[:, None]
    along = de * fe + dn * fn - shift_m                # tree centre ahead of the point asked
    lateral = de * fn - dn * fe                        # > 0: right of travel
    u = 2.0 * along / tmap.length_m[idx][None, :]
    profile = np.where(np.abs(u) < 1.0, (4.0 / np.pi) * np.sqrt(np.clip(1.0 - u * u, 0.0, None)), 0.0)
    near = (np.abs(lateral) <= reach_m) & (lateral != 0.0)
    out = np.zeros((e.size, 2, areas.shape[1]))
    for side, on_side in ((0, lateral < 0), (1, lateral > 0)):
        out[:, side, :] = (profile * (near & on_side)) @ areas[idx]
    return out


def _check(lookahead_m: float, *arrays: np.ndarray) -> None:
    if not all(np.all(np.isfinite(a)) for a in arrays):
        raise ValueError("section_geometry: position and heading must be finite")
    if not (math.isfinite(lookahead_m) and lookahead_m >= 0):
        raise ValueError(f"section_geometry: lookahead_m = {lookahead_m}: must be a distance >= 0 m")


def section_geometry(tmap: TreeMap, east_m: ArrayLike, north_m: ArrayLike, heading_deg: ArrayLike,
                     boom: Boom = Boom(), *,
                     lookahead_m: float = 0.0, antenna_ahead_m: float = 0.0, reach_m: float = 3.0) -> np.ndarray:
    """Canopy cross-section (m2) per position, side (0 left, 1 right) and boom band: shape (n, 2, sections).

    heading_deg: grid bearing of travel, clockwise from grid north. Trees farther than
    reach_m to either side (the next rows) are not sprayed from this alley."""
    e, n, hd = np.broadcast_arrays(*(np.atleast_1d(np.asarray(v, float)) for v in (east_m, north_m, heading_deg)))
    _check(lookahead_m, e, n, hd)
    return _geometry(tmap, band_areas(tmap, boom), np.arange(tmap.east_m.size), e, n, hd,
                     lookahead_m - antenna_ahead_m, reach_m)


class MapLookup:
    """section_geometry for one pose at a time on a large map: the band areas computed
    once, and only the trees within reach of the point asked (a k-d tree) evaluated."""

    def __init__(self, tmap: TreeMap, boom: Boom = Boom(), reach_m: float = 3.0):
        from scipy.spatial import cKDTree
        self.tmap, self.boom, self.reach_m = tmap, boom, reach_m
        self.areas = band_areas(tmap, boom)
        self._kd = cKDTree(np.column_stack([tmap.east_m, tmap.north_m])) if tmap.east_m.size else None
        self._radius = math.hypot(reach_m, float(tmap.length_m.max()) / 2.0) if tmap.east_m.size else 0.0

    def at(self, east_m: float, north_m: float, heading_deg: float, *, lookahead_m: float = 0.0,
           antenna_ahead_m: float = 0.0) -> np.ndarray:
        """(2, sections) cross-sections at one pose."""
        e, n, hd = (np.array([float(v)]) for v in (east_m, north_m, heading_deg))
        _check(lookahead_m, e, n, hd)
        if self._kd is None:
            return np.zeros((2, self.boom.sections))
        shift = lookahead_m - antenna_ahead_m
        b = math.radians(hd[0])
        point = (e[0] + shift * math.sin(b), n[0] + shift * math.cos(b))
        idx = np.array(self._kd.query_ball_point(point, self._radius), dtype=int)
        return _geometry(self.tmap, self.areas, idx, e, n, hd, shift, self.reach_m)[0]
