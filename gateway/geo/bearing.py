"""Trajectory bearing by the seed's equations 1-4, and a smoothed bearing along a track.

B = atan2(Y, X), Y = sin(dLon) cos(lat2), X = cos(lat1) sin(lat2) - sin(lat1) cos(lat2) cos(dLon),
dLon = lon2 - lon1: the initial great-circle bearing from the previous to the current
position, clockwise from true north. atan2 (not atan) gives the right quadrant.
"""
from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

EARTH_RADIUS_M = 6371008.8  # mean radius; only used to measure distance along the track
DEFAULT_BASELINE_M = 5.0    # at 6 km/h this spans 3 s: stable against a few cm of GNSS noise


def bearing_deg(lat1: ArrayLike, lon1: ArrayLike, lat2: ArrayLike, lon2: ArrayLike) -> np.ndarray:
    """Equations 1-4, degrees in [0, 360); NaN where the two points coincide."""
    p1, p2 = np.radians(np.asarray(lat1, float)), np.radians(np.asarray(lat2, float))
    dlon = np.radians(np.asarray(lon2, float) - np.asarray(lon1, float))
    y = np.sin(dlon) * np.cos(p2)
    x = np.cos(p1) * np.sin(p2) - np.sin(p1) * np.cos(p2) * np.cos(dlon)
    b = np.degrees(np.arctan2(y, x)) % 360.0
    return np.where((x == 0.0) & (y == 0.0), np.nan, b)


def haversine_m(lat1: ArrayLike, lon1: ArrayLike, lat2: ArrayLike, lon2: ArrayLike) -> np.ndarray:
    p1, p2 = np.radians(np.asarray(lat1, float)), np.radians(np.asarray(lat2, float))
    dp = p2 - p1
    dl = np.radians(np.asarray(lon2, float) - np.asarray(lon1, float))
    a = np.sin(dp / 2) ** 2 + np.cos(p1) * np.cos(p2) * np.sin(dl / 2) ** 2
    return 2.0 * EARTH_RADIUS_M * np.arcsin(np.sqrt(np.clip(a, 0.0, 1.0)))


def along_track_m(lat: ArrayLike, lon: ArrayLike) -> np.ndarray:
    """Cumulative distance along the fixes, starting at 0."""
    lat, lon = np.asarray(lat, float), np.asarray(lon, float)
    if lat.size == 0:
        return np.zeros(0)
    return np.concatenate([[0.0], np.cumsum(haversine_m(lat[:-1], lon[:-1], lat[1:], lon[1:]))])


def smoothed_bearing_deg(lat: ArrayLike, lon: ArrayLike, baseline_m: float = DEFAULT_BASELINE_M) -> np.ndarray:
    """Bearing at each fix over a window of baseline_m of track centred on it.

    The "previous" and "actual" positions of equations 1-4 are the centroids of the fixes
    in the window's back and front halves, so GNSS noise averages out over the window.
    On a circular arc the two centroids are symmetric about the centre, so their chord is
    parallel to the tangent there: no lag in curves. Near the ends the window slides
    inwards to keep its length. A track that never moves has no heading (NaN).
    """
    lat, lon = np.asarray(lat, float), np.asarray(lon, float)
    s = along_track_m(lat, lon)
    n = s.size
    if n < 2 or s[-1] <= 0.0:
        return np.full(s.shape, np.nan)
    length = s[-1]
    b = min(baseline_m, length)
    lo = np.clip(s - b / 2.0, 0.0, length - b)
    mid, hi = lo + b / 2.0, lo + b
    a = np.searchsorted(s, lo, side="left")
    c = np.searchsorted(s, mid, side="left")
    z = np.searchsorted(s, hi, side="right")
    # Each half holds at least one fix, even where fixes are sparser than the window.
    c1 = np.clip(np.maximum(c, a + 1), 1, n - 1)
    a = np.minimum(a, c1 - 1)
    z = np.clip(np.maximum(z, c1 + 1), 2, n)
    cum_lat = np.concatenate([[0.0], np.cumsum(lat)])
    cum_lon = np.concatenate([[0.0], np.cumsum(lon)])
    back = c1 - a
    front = z - c1
    lat1, lon1 = (cum_lat[c1] - cum_lat[a]) / back, (cum_lon[c1] - cum_lon[a]) / back
    lat2, lon2 = (cum_lat[z] - cum_lat[c1]) / front, (cum_lon[z] - cum_lon[c1]) / front
    return bearing_deg(lat1, lon1, lat2, lon2)


def mean_angle_deg(a_deg: ArrayLike, b_deg: ArrayLike, w: ArrayLike) -> np.ndarray:
    """Angles interpolated as unit vectors: (1-w)*a + w*b on the circle, degrees [0, 360)."""
    a, b = np.radians(np.asarray(a_deg, float)), np.radians(np.asarray(b_deg, float))
    w = np.asarray(w, float)
    x = (1 - w) * np.cos(a) + w * np.cos(b)
    y = (1 - w) * np.sin(a) + w * np.sin(b)
    return np.degrees(np.arctan2(y, x)) % 360.0
