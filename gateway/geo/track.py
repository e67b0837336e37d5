"""The sprayer's track: fixes in time order, in UTM, smoothed by the odometry filter.

Positions, speed and distance along the track are the odometry estimates (gateway.geo.
odometry: a Kalman filter and, for logs, its RTS smoother) from the fixes weighted by their
reported accuracy and the receiver's speed over ground; the heading of seed 000's equations
1-4 is taken over the same smoothed positions. Poses between fixes are interpolated only
across gaps up to max_gap_s (a few seconds the filter bridges on its constant-velocity
model); a time in a longer gap, or outside the track, has no pose rather than an invented one.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Sequence

import numpy as np
from numpy.typing import ArrayLike

from gateway.geo.bearing import DEFAULT_BASELINE_M, mean_angle_deg, smoothed_bearing_deg
from gateway.geo.odometry import UNKNOWN_QUALITY, Odometer, OdometryParams, filter_track, position_sigma_m, \
    smooth_track
from gateway.geo.utm import UtmFrame

if TYPE_CHECKING:
    from gateway.gnss.fix import Fix

DEFAULT_MAX_GAP_S = 5.0  # a dropout the filter bridges on a straight row; more is a gap
MIN_SCATTER_SIGMA_M = 0.005
DEFAULT_LIVE_SIGMA_M = 0.05  # a live fix with no accuracy at all: nothing to estimate a scatter from yet


@dataclass(frozen=True)
class Poses:
    """Interpolated sprayer poses at requested times; `valid` False where there is no pose."""

    east_m: np.ndarray
    north_m: np.ndarray
    grid_heading_deg: np.ndarray
    valid: np.ndarray


def scatter_sigma_m(east_m: np.ndarray, north_m: np.ndarray) -> float:
    """Fix noise per axis estimated from the fixes themselves, for tracks that report none.

    The second difference of positions at a steady pace is noise times sqrt(6); the median
    absolute deviation keeps turns and jumps from inflating it.
    """
    e, n = np.asarray(east_m, float), np.asarray(north_m, float)
    if e.size < 3:
        return 1.0
    d2 = np.concatenate([np.diff(e, 2), np.diff(n, 2)])
    return max(float(np.median(np.abs(d2)) / 0.6745 / np.sqrt(6.0)), MIN_SCATTER_SIGMA_M)


@dataclass(frozen=True)
class Track:
    frame: UtmFrame
    t_s: np.ndarray
    lat_deg: np.ndarray           # smoothed positions, WGS84
    lon_deg: np.ndarray
    east_m: np.ndarray            # smoothed positions, UTM
    north_m: np.ndarray
    heading_deg: np.ndarray       # true bearing, equations 1-4 over the baseline of smoothed positions
    grid_heading_deg: np.ndarray  # the same in the UTM grid (meridian convergence applied)
    speed_mps: np.ndarray         # estimated ground speed
    distance_m: np.ndarray        # estimated distance along the track from the first fix
    sigma_m: np.ndarray           # per-fix accuracy the filter used (1 sigma per axis)
    rejected: np.ndarray          # fixes the filter refused as jumps
    course_grid_deg: np.ndarray   # direction of the estimated velocity, grid bearing: local, for turns

    @classmethod
    def from_arrays(cls, t_s: ArrayLike, lat_deg: ArrayLike, lon_deg: ArrayLike, speed_mps: ArrayLike | None = None,
                    sigma_m: ArrayLike | None = None, quality: ArrayLike | None = None, course_deg: ArrayLike | None = None,
                    baseline_m: float = DEFAULT_BASELINE_M, smooth: bool = True,
                    params: OdometryParams = OdometryParams()) -> "Track":
        """sigma_m: per-fix accuracy (NaN or None: estimated from the fixes' scatter); quality: GGA
        quality (its error budget: how much is a slowly wandering bias); speed_mps, course_deg: the
        receiver's speed and true course over ground (NaN where none came); smooth False gives the
        forward filter alone, what live use estimates."""
        t = np.asarray(t_s, float)
        lat, lon = np.asarray(lat_deg, float), np.asarray(lon_deg, float)
        nan = np.full(t.shape, np.nan)
        speed = nan if speed_mps is None else np.asarray(speed_mps, float)
        sigma = nan if sigma_m is None else np.asarray(sigma_m, float)
        course = nan if course_deg is None else np.asarray(course_deg, float)
        qual = np.full(t.shape, UNKNOWN_QUALITY) if quality is None else np.asarray(quality, int)
        if not (t.shape == lat.shape == lon.shape == speed.shape == sigma.shape == course.shape == qual.shape) \
                or t.ndim != 1:
            raise ValueError("track arrays must be 1-D and of equal length")
        order = np.argsort(t, kind="stable")
        # One pose per time stamp: a repeated stamp keeps its first fix.
        keep = np.concatenate([[True], np.diff(t[order]) > 0.0]) if t.size else np.zeros(0, bool)
        t, lat, lon, speed, sigma, course, qual = (a[order][keep] for a in (t, lat, lon, speed, sigma, course, qual))
        frame = UtmFrame.for_position(lat[0], lon[0]) if t.size else UtmFrame(zone=31)
        east, north = (np.atleast_1d(a) for a in frame.forward(lat, lon))
        sigma = np.where(np.isfinite(sigma) & (sigma > 0), sigma, scatter_sigma_m(east, north))
        convergence = frame.true_north_grid_bearing_deg(lat, lon) if t.size else nan
        odo = (smooth_track if smooth else filter_track)(t, east, north, sigma, speed, qual,
                                                         (course + convergence) % 360.0, params=params)
        if t.size:
            lat, lon = (np.atleast_1d(a) for a in frame.inverse(odo.east_m, odo.north_m))
        heading = smoothed_bearing_deg(lat, lon, baseline_m)
        grid = (heading + frame.true_north_grid_bearing_deg(lat, lon)) % 360.0 if t.size else heading
        course_grid = np.degrees(np.arctan2(odo.v_east_mps, odo.v_north_mps)) % 360.0
        return cls(frame, t, lat, lon, odo.east_m, odo.north_m, heading, grid, odo.speed_mps, odo.distance_m,
                   sigma, odo.rejected, course_grid)

    @classmethod
    def from_fixes(cls, fixes: Sequence[Fix], baseline_m: float = DEFAULT_BASELINE_M, smooth: bool = True,
                   params: OdometryParams = OdometryParams()) -> "Track":
        """From gateway.gnss.fix.Fix records: accuracy from their covariance, else quality and HDOP
        (else from the scatter of the fixes), speed and course over ground where they came."""
        def opt(v: float | None) -> float:
            return np.nan if v is None else v
        reported = [f.sigma_m if f.sigma_m is not None else
                    float(position_sigma_m(f.quality, f.hdop)[0]) if f.hdop is not None else np.nan
                    for f in fixes]
        return cls.from_arrays(
            [f.t_s for f in fixes], [f.lat_deg for f in fixes], [f.lon_deg for f in fixes],
            [opt(f.speed_mps) for f in fixes], reported,
            [f.quality if f.hdop is not None or f.sigma_m is not None else UNKNOWN_QUALITY for f in fixes],
            [opt(f.course_deg) for f in fixes], baseline_m, smooth, params)

    def __len__(self) -> int:
        return int(self.t_s.size)

    def gaps(self, max_gap_s: float = DEFAULT_MAX_GAP_S) -> list[tuple[float, float]]:
        """(t_before, t_after) of every interval between fixes longer than max_gap_s."""
        dt = np.diff(self.t_s)
        return [(float(self.t_s[i]), float(self.t_s[i + 1])) for i in np.flatnonzero(dt > max_gap_s)]

    def distance_at(self, t_s: ArrayLike) -> np.ndarray:
        """Distance along the track at times t_s; beyond the ends, at the end speed (a short lead-in)."""
        t = np.atleast_1d(np.asarray(t_s, float))
        if len(self) == 0:
            return np.full(t.shape, np.nan)
        d = np.interp(t, self.t_s, self.distance_m)
        d = np.where(t < self.t_s[0], self.distance_m[0] + self.speed_mps[0] * (t - self.t_s[0]), d)
        return np.where(t > self.t_s[-1], self.distance_m[-1] + self.speed_mps[-1] * (t - self.t_s[-1]), d)

    def displacement_m(self, t0: float | None = None, t1: float | None = None) -> float:
        """Distance travelled between t0 and t1 (default: the whole track), within the track."""
        if len(self) < 2:
            return 0.0
        a = self.t_s[0] if t0 is None else min(max(t0, self.t_s[0]), self.t_s[-1])
        b = self.t_s[-1] if t1 is None else min(max(t1, self.t_s[0]), self.t_s[-1])
        return float(max(np.interp(b, self.t_s, self.distance_m) - np.interp(a, self.t_s, self.distance_m), 0.0))

    def poses_at(self, t_s: ArrayLike, max_gap_s: float = DEFAULT_MAX_GAP_S) -> Poses:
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


class LiveTrack:
    """The forward filter on Fix records as they arrive: live speed and distance for the gateway.

    The same Odometer step as Track.from_fixes(smooth=False); a fix older than the last is
    refused (counted), as is one whose position the filter gates out as a jump.
    """

    def __init__(self, params: OdometryParams = OdometryParams()):
        self.odometer = Odometer(params)
        self.frame: UtmFrame | None = None
        self.out_of_order = 0

    def push(self, fix: Fix) -> bool:
        """Take one fix; False if it was refused."""
        if self.frame is None:
            self.frame = UtmFrame.for_position(fix.lat_deg, fix.lon_deg)
        if self.odometer.t is not None and fix.t_s <= self.odometer.t:
            self.out_of_order += 1
            return False
        east, north = (float(a) for a in self.frame.forward(fix.lat_deg, fix.lon_deg))
        known = fix.sigma_m is not None or fix.hdop is not None
        sigma = fix.sigma_m if fix.sigma_m is not None else \
            float(position_sigma_m(fix.quality, fix.hdop)[0]) if known else DEFAULT_LIVE_SIGMA_M
        course = math.nan
        if fix.course_deg is not None:
            course = (fix.course_deg + float(self.frame.true_north_grid_bearing_deg(fix.lat_deg, fix.lon_deg))) % 360
        return self.odometer.update(fix.t_s, east, north, sigma, fix.quality if known else UNKNOWN_QUALITY,
                                    math.nan if fix.speed_mps is None else fix.speed_mps, course)

    @property
    def speed_mps(self) -> float:
        return self.odometer.speed_mps

    @property
    def distance_m(self) -> float:
        return self.odometer.distance_m

    def pose(self, min_speed_mps: float = 0.2) -> tuple[float, float, float] | None:
        """The filtered (east, north, grid heading deg) at the last fix, in this track's UTM
        frame; None before the first fix or below min_speed_mps, where no heading is known."""
        odo = self.odometer
        if odo.t is None or odo.speed_mps < min_speed_mps:
            return None
        east, north, ve, vn = (float(v) for v in odo.x[:4])
        return east, north, math.degrees(math.atan2(ve, vn)) % 360.0
