"""The sprayer's track: fixes in time order, in UTM, with a smoothed heading.

Poses between fixes are interpolated only across short gaps (max_gap_s); a time in a
longer gap, or outside the track, has no pose rather than an invented one.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from gateway.geo.bearing import DEFAULT_BASELINE_M, mean_angle_deg, smoothed_bearing_deg
from gateway.geo.utm import UtmFrame

DEFAULT_MAX_GAP_S = 2.0  # two 1 Hz fixes, or twenty at 10 Hz, may be missing; more is a gap


@dataclass(frozen=True)
class Poses:
    """Interpolated sprayer poses at requested times; `valid` False where there is no pose."""

    east_m: np.ndarray
    north_m: np.ndarray
    grid_heading_deg: np.ndarray
    valid: np.ndarray


@dataclass(frozen=True)
class Track:
    frame: UtmFrame
    t_s: np.ndarray
    lat_deg: np.ndarray
    lon_deg: np.ndarray
    east_m: np.ndarray
    north_m: np.ndarray
    heading_deg: np.ndarray       # true bearing, equations 1-4 over the baseline
    grid_heading_deg: np.ndarray  # the same in the UTM grid (meridian convergence applied)
    speed_mps: np.ndarray         # speed over ground from the receiver, NaN where none came

    @classmethod
    def from_arrays(cls, t_s, lat_deg, lon_deg, speed_mps=None,
                    baseline_m: float = DEFAULT_BASELINE_M) -> "Track":
        t = np.asarray(t_s, float)
        lat, lon = np.asarray(lat_deg, float), np.asarray(lon_deg, float)
        speed = np.full(t.shape, np.nan) if speed_mps is None else np.asarray(speed_mps, float)
        if not (t.shape == lat.shape == lon.shape == speed.shape) or t.ndim != 1:
            raise ValueError("track arrays must be 1-D and of equal length")
        order = np.argsort(t, kind="stable")
        t, lat, lon, speed = t[order], lat[order], lon[order], speed[order]
        # One pose per time stamp: a repeated stamp keeps its first fix.
        keep = np.concatenate([[True], np.diff(t) > 0.0]) if t.size else np.zeros(0, bool)
        t, lat, lon, speed = t[keep], lat[keep], lon[keep], speed[keep]
        frame = UtmFrame.for_position(lat[0], lon[0]) if t.size else UtmFrame(zone=31)
        east, north = frame.forward(lat, lon)
        heading = smoothed_bearing_deg(lat, lon, baseline_m)
        grid = (heading + frame.true_north_grid_bearing_deg(lat, lon)) % 360.0 if t.size else heading
        return cls(frame, t, lat, lon, np.atleast_1d(east), np.atleast_1d(north), heading, grid, speed)

    @classmethod
    def from_fixes(cls, fixes: Sequence, baseline_m: float = DEFAULT_BASELINE_M) -> "Track":
        """From gateway.gnss.fix.Fix records (or anything with t_s, lat_deg, lon_deg, speed_mps)."""
        return cls.from_arrays(
            [f.t_s for f in fixes], [f.lat_deg for f in fixes], [f.lon_deg for f in fixes],
            [np.nan if f.speed_mps is None else f.speed_mps for f in fixes], baseline_m)

    def __len__(self) -> int:
        return int(self.t_s.size)

    def gaps(self, max_gap_s: float = DEFAULT_MAX_GAP_S) -> list[tuple[float, float]]:
        """(t_before, t_after) of every interval between fixes longer than max_gap_s."""
        dt = np.diff(self.t_s)
        return [(float(self.t_s[i]), float(self.t_s[i + 1])) for i in np.flatnonzero(dt > max_gap_s)]

    def displacement_m(self, t0: float | None = None, t1: float | None = None, step_m: float = 1.0) -> float:
        """Distance travelled between t0 and t1 (default: the whole track).

        Measured through points at least step_m apart, so centimetre GNSS jitter between
        close fixes does not add up to metres over a row.
        """
        if len(self) < 2:
            return 0.0
        sel = np.ones(len(self), bool)
        if t0 is not None:
            sel &= self.t_s >= t0
        if t1 is not None:
            sel &= self.t_s <= t1
        e, n = self.east_m[sel], self.north_m[sel]
        if e.size < 2:
            return 0.0
        total, last = 0.0, 0
        for i in range(1, e.size):
            d = float(np.hypot(e[i] - e[last], n[i] - n[last]))
            if d >= step_m or i == e.size - 1:
                total += d
                last = i
        return total

    def poses_at(self, t_s, max_gap_s: float = DEFAULT_MAX_GAP_S) -> Poses:
        """Linear pose interpolation between the two fixes around each time."""
        t = np.atleast_1d(np.asarray(t_s, float))
        n = len(self)
        nan = np.full(t.shape, np.nan)
        if n == 0:
            return Poses(nan, nan.copy(), nan.copy(), np.zeros(t.shape, bool))
        k = np.clip(np.searchsorted(self.t_s, t, side="right") - 1, 0, max(n - 2, 0))
        k1 = np.minimum(k + 1, n - 1)
        t0, t1 = self.t_s[k], self.t_s[k1]
        span = t1 - t0
        inside = (t >= self.t_s[0]) & (t <= self.t_s[-1])
        exact = np.isclose(t, t0, rtol=0.0, atol=1e-9) | np.isclose(t, t1, rtol=0.0, atol=1e-9)
        valid = inside & ((span <= max_gap_s) | exact) & np.isfinite(self.grid_heading_deg[k]) \
            & np.isfinite(self.grid_heading_deg[k1])
        w = np.divide(t - t0, span, out=np.zeros_like(t), where=span > 0)
        east = self.east_m[k] + w * (self.east_m[k1] - self.east_m[k])
        north = self.north_m[k] + w * (self.north_m[k1] - self.north_m[k])
        heading = mean_angle_deg(self.grid_heading_deg[k], self.grid_heading_deg[k1], w)
        return Poses(np.where(valid, east, np.nan), np.where(valid, north, np.nan),
                     np.where(valid, heading, np.nan), valid)
