"""Polar to Cartesian with the mount, and the thresholds that keep the nearest row (seed II-B).

A beam at angle a (from the sensor's x axis, which points at the ground) is at
world angle phi = a + tilt; its point at range r is at lateral
y = r sin(phi) (> 0: right of the sprayer) and height z = h - r cos(phi).
Works on one scan (beams,) or a whole log (scans x beams) alike.
"""
from __future__ import annotations

import numpy as np

from gateway.canopy.params import CanopyParams


def beam_trig(beams: int, angle_min: float, angle_increment: float, params: CanopyParams
              ) -> tuple[np.ndarray, np.ndarray]:
    """sin(phi), cos(phi) per beam, float32 (precomputed once per sensor)."""
    phi = angle_min + angle_increment * np.arange(beams) + np.deg2rad(params.tilt_deg)
    return np.sin(phi).astype(np.float32), np.cos(phi).astype(np.float32)


def polar_to_cartesian(ranges: np.ndarray, sin_p: np.ndarray, cos_p: np.ndarray,
                       height_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Lateral y and height z of every beam's point (same shape as ranges)."""
    r = np.asarray(ranges, np.float32)
    return r * sin_p, np.float32(height_m) - r * cos_p


def near_row_cells(ranges: np.ndarray, sin_p: np.ndarray, cos_p: np.ndarray, params: CanopyParams
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Points of the nearest rows as plane cells.

    Returns flat point indices (into ranges.ravel()), their plane row (height
    cell), side (True = right) and lateral distance |y|. A point counts when it
    is a return (r > 0), its |y| is within [min_lateral, max_lateral] and its
    height within [min_height, plane_height).
    """
    y, z = polar_to_cartesian(ranges, sin_p, cos_p, params.mount_height_m)
    ay = np.abs(y)
    keep = ((np.asarray(ranges) > 0) & (ay >= params.min_lateral_m) & (ay <= params.max_lateral_m)
            & (z >= params.min_height_m) & (z < params.plane_height_m))
    idx = np.flatnonzero(keep)
    row = (z.ravel()[idx] * np.float32(1.0 / params.resolution_m)).astype(np.int32)
    np.minimum(row, params.rows - 1, out=row)   # float32 rounding at the top edge
    return idx, row, y.ravel()[idx] > 0, ay.ravel()[idx]


class ScanProjector:
    """near_row_cells for one scan at a time, computed in preallocated buffers (streaming)."""

    def __init__(self, sin_p: np.ndarray, cos_p: np.ndarray, params: CanopyParams):
        self.sin_p, self.cos_p, self.p = sin_p, cos_p, params
        n = len(sin_p)
        self.r = np.empty(n, np.float32)
        self.y, self.z, self.ay = (np.empty(n, np.float32) for _ in range(3))
        self.keep, self.tmp = np.empty(n, bool), np.empty(n, bool)
        self.h = np.float32(params.mount_height_m)
        self.inv_res = np.float32(1.0 / params.resolution_m)

    def cells(self, ranges: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Plane row, side (True = right) and lateral distance of the scan's near-row points."""
        p, r, y, z, ay, keep, tmp = self.p, self.r, self.y, self.z, self.ay, self.keep, self.tmp
        r[:] = ranges
        np.multiply(r, self.sin_p, out=y)
        np.multiply(r, self.cos_p, out=z)
        np.subtract(self.h, z, out=z)
        np.abs(y, out=ay)
        np.greater(r, 0, out=keep)
        keep &= np.greater_equal(ay, p.min_lateral_m, out=tmp)
        keep &= np.less_equal(ay, p.max_lateral_m, out=tmp)
        keep &= np.greater_equal(z, p.min_height_m, out=tmp)
        keep &= np.less(z, p.plane_height_m, out=tmp)
        idx = np.flatnonzero(keep)
        row = (z[idx] * self.inv_res).astype(np.int32)
        np.minimum(row, p.rows - 1, out=row)
        return row, y[idx] > 0, ay[idx]
