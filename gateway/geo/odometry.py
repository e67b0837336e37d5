"""Position, speed and distance along the track from noisy GNSS fixes.

A Kalman filter in a local metric frame takes each fix weighted by the accuracy
the receiver reports, and the receiver's own speed over ground (Doppler: NMEA
RMC / VTG, a ROS velocity topic) where it came. State: east, north, v_east,
v_north (constant velocity, white-noise acceleration) and the receiver's slowly
wandering position bias, east and north (first-order Gauss-Markov: without
RTK, fix errors are mostly a bias that drifts over minutes, which the Doppler
speed sees through). Logs are smoothed afterwards (Rauch-Tung-Striebel); live
use runs the same filter forward only (Odometer). Distance along the track is
the length of the smoothed path through 1 m chords (along_path_m), never the sum
of distances between raw fixes: noise across the track only ever adds length to such a sum (2.8 cm of
noise over the 8 cm steps of 3 km/h at 10 Hz adds 5 %).

Why no library: filterpy and pykalman are linear filters with fixed models; this one
needs per-fix noise, a speed-magnitude update (receivers give speed, not velocity),
innovation gating of multipath jumps and the very same step live and offline.
Units: m, s, m/s.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike


@dataclass(frozen=True)
class ErrorBudget:
    """A receiver class's horizontal error per axis at HDOP <= 1: white noise plus a bias."""

    white_m: float
    bias_m: float = 0.0
    bias_tau_s: float = 300.0

    @property
    def sigma_m(self) -> float:
        return math.hypot(self.white_m, self.bias_m)


# By GGA quality (1 GPS, 2 DGPS, 4 RTK fixed, 5 RTK float): the open-sky figures receiver
# makers give. An unknown quality is taken as white noise only.
BUDGET_BY_QUALITY = {4: ErrorBudget(0.02), 5: ErrorBudget(0.15, 0.25, 60.0), 2: ErrorBudget(0.3, 0.4, 60.0),
                     1: ErrorBudget(0.7, 2.0, 300.0)}
UNKNOWN_QUALITY = 0
SIGMA_UNKNOWN_M = 5.0
BIAS_FLOOR_M2 = 1e-10    # (0.01 mm)^2: keeps P invertible for the smoother when a receiver has no bias
KNOT_M = 1.0             # chord length for the distance along the smoothed path
SPEED_SIGMA_MPS = 0.05   # Doppler speed over ground (u-blox M8/F9: 0.05 m/s)


@dataclass(frozen=True)
class OdometryParams:
    accel_psd: float = 0.05       # white-noise acceleration, m2/s3: a tractor changes speed gently
    gate_chi2: float = 16.0       # a fix this far (Mahalanobis squared) from the prediction is a jump
    stopped_mps: float = 0.05     # a receiver speed below this says the sprayer stands still
    initial_speed_sigma_mps: float = 5.0
    max_rejected_run: int = 5     # this many fixes refused in a row: the filter lost the track, not a jump


def position_sigma_m(quality: ArrayLike, hdop: ArrayLike | None = None, covariance_sigma_m: ArrayLike | None = None) -> np.ndarray:
    """Per-fix 1-sigma per axis: the receiver's covariance when it gave one, else quality x HDOP."""
    q = np.atleast_1d(np.asarray(quality, int))
    base = np.array([BUDGET_BY_QUALITY[int(v)].sigma_m if int(v) in BUDGET_BY_QUALITY else SIGMA_UNKNOWN_M
                     for v in q], float)
    h = np.ones(q.shape) if hdop is None else np.nan_to_num(np.asarray(hdop, float), nan=1.0)
    sigma = base * np.maximum(h, 1.0)
    if covariance_sigma_m is not None:
        c = np.asarray(covariance_sigma_m, float)
        sigma = np.where(np.isfinite(c) & (c > 0), c, sigma)
    return sigma


def split_sigma(sigma_m: float, quality: int) -> tuple[float, float, float]:
    """(white, bias, tau) for a fix of total 1-sigma sigma_m, in its quality's proportions."""
    b = BUDGET_BY_QUALITY.get(int(quality))
    if b is None or b.bias_m == 0.0:
        return sigma_m, 0.0, 300.0
    k = sigma_m / b.sigma_m
    return b.white_m * k, b.bias_m * k, b.bias_tau_s


def _inv_small(S: np.ndarray) -> np.ndarray:
    """Inverse of a 1x1 or 2x2 innovation covariance, written out (numpy's inv costs more here)."""
    if S.shape == (1, 1):
        return 1.0 / S
    a, b, c, d = S[0, 0], S[0, 1], S[1, 0], S[1, 1]
    det = a * d - b * c
    return np.array([[d, -b], [-c, a]]) / det


POS_H = np.array([[1.0, 0, 0, 0, 1.0, 0], [0, 1.0, 0, 0, 0, 1.0]])   # a fix sees position + bias
ZERO_V_H = np.array([[0, 0, 1.0, 0, 0, 0], [0, 0, 0, 1.0, 0, 0]])
EYE2 = np.eye(2)


class Odometer:
    """The filter, one fix at a time: what the gateway runs live (and the first half of smoothing)."""

    def __init__(self, params: OdometryParams = OdometryParams()):
        self.p = params
        self.t: float | None = None
        self.x = np.zeros(6)
        self.P = np.eye(6)
        self.distance_m = 0.0      # live: the integral of the estimated speed
        self.rejected = 0
        self._bias = (0.0, 300.0, UNKNOWN_QUALITY)   # sigma, tau and quality of the current bias
        self._last_key: tuple | None = None
        self._rejected_run = 0
        self.inflation: np.ndarray | None = None   # extra process noise of the last step, if any
        self._last_fq: tuple[np.ndarray, np.ndarray] | None = None

    @property
    def speed_mps(self) -> float:
        return float(math.hypot(self.x[2], self.x[3])) if self.t is not None else 0.0

    def _transition(self, dt: float, bias_m: float, tau_s: float, fresh: bool) -> tuple[np.ndarray, np.ndarray]:
        key = (dt, bias_m, tau_s, fresh)
        if key == self._last_key and self._last_fq is not None:   # fixes come at a steady rate: F and Q once
            return self._last_fq
        F = np.eye(6)
        F[0, 2] = F[1, 3] = dt
        q = self.p.accel_psd
        Q = np.zeros((6, 6))
        Q[0, 0] = Q[1, 1] = q * dt ** 3 / 3.0
        Q[0, 2] = Q[2, 0] = Q[1, 3] = Q[3, 1] = q * dt ** 2 / 2.0
        Q[2, 2] = Q[3, 3] = q * dt
        # a new receiver mode (RTK lost, DGPS back) brings a new bias, unrelated to the last one
        phi = 0.0 if fresh else math.exp(-dt / tau_s)
        F[4, 4] = F[5, 5] = phi
        Q[4, 4] = Q[5, 5] = max(bias_m ** 2 * (1.0 - phi ** 2), BIAS_FLOOR_M2)
        self._last_key, self._last_fq = key, (F, Q)
        return F, Q

    def predict(self, t: float, sigma_m: float = math.nan, quality: int = UNKNOWN_QUALITY
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Move the state to time t, where a fix of this accuracy and quality arrives.

        Returns (F, x_pred, P_pred) for a smoother."""
        if self.t is None:
            raise ValueError("odometry: predict needs a first fix (start) to move from")
        dt = t - self.t
        if dt < 0:
            raise ValueError(f"odometry: fix at {t:.3f} s is older than the last one ({self.t:.3f} s)")
        bias, tau, q0 = self._bias
        fresh = False
        if math.isfinite(sigma_m):
            _, bias, tau = split_sigma(sigma_m, quality)
            fresh = quality != q0
            self._bias = (bias, tau, quality)
        F, Q = self._transition(dt, bias, tau, fresh)
        v0 = self.speed_mps
        self.x = F @ self.x
        self.P = F @ self.P @ F.T + Q
        self.distance_m += 0.5 * (v0 + self.speed_mps) * dt
        self.t = t
        return F, self.x.copy(), self.P.copy()

    def _update(self, y: np.ndarray, H: np.ndarray, R: np.ndarray, gate: float | None) -> bool:
        PHt = self.P @ H.T
        S = H @ PHt + R
        Si = _inv_small(S)
        if gate is not None and float(y @ Si @ y) > gate:
            return False
        K = PHt @ Si
        self.x = self.x + K @ y
        P = self.P - K @ PHt.T
        self.P = 0.5 * (P + P.T)     # stays symmetric over thousands of steps
        return True

    def update(self, t: float, east_m: float, north_m: float, sigma_m: float, quality: int = UNKNOWN_QUALITY,
               speed_mps: float = math.nan, grid_course_deg: float = math.nan,
               speed_sigma_mps: float = SPEED_SIGMA_MPS) -> bool:
        """Take one fix (and the receiver's speed, if any); False if the position was rejected."""
        if self.t is None:
            self.start(t, east_m, north_m, sigma_m, quality)
            accepted = True
        else:
            self.predict(t, sigma_m, quality)
            accepted = self.correct(east_m, north_m, sigma_m, quality)
        if math.isfinite(speed_mps):
            self.correct_speed(speed_mps, speed_sigma_mps, grid_course_deg)
        return accepted

    def start(self, t: float, east_m: float, north_m: float, sigma_m: float, quality: int) -> None:
        white, bias, tau = split_sigma(sigma_m, quality)
        s0 = self.p.initial_speed_sigma_mps
        self.t, self.x = t, np.array([east_m, north_m, 0.0, 0.0, 0.0, 0.0])
        b2 = max(bias ** 2, BIAS_FLOOR_M2)
        self.P = np.diag([white ** 2, white ** 2, s0 ** 2, s0 ** 2, b2, b2])
        self._bias = (bias, tau, quality)

    def correct(self, east_m: float, north_m: float, sigma_m: float, quality: int = UNKNOWN_QUALITY) -> bool:
        """The position update at the current time; a jump beyond the gate is refused and counted.

        Fixes refused max_rejected_run times in a row are the filter that lost the track (a turn
        through a dropout), not jumps: the prediction's covariance is widened (a larger process
        noise for this step, kept in `inflation` for the smoother) and the fix is taken.
        """
        white, _, _ = split_sigma(sigma_m, quality)
        y = np.array([east_m, north_m]) - POS_H @ self.x
        self.inflation = None
        accepted = self._update(y, POS_H, EYE2 * white ** 2, self.p.gate_chi2)
        self._rejected_run = 0 if accepted else self._rejected_run + 1
        if not accepted and self._rejected_run >= self.p.max_rejected_run:
            jump = np.zeros((6, 6))
            jump[0, 0] = jump[1, 1] = float(y @ y)
            jump[2, 2] = jump[3, 3] = self.p.initial_speed_sigma_mps ** 2
            self.P = self.P + jump
            self.inflation = jump
            accepted = self._update(y, POS_H, EYE2 * white ** 2, None)
            self._rejected_run = 0
        self.rejected += not accepted
        return accepted

    def correct_speed(self, speed: float, sigma: float = SPEED_SIGMA_MPS, grid_course_deg: float = math.nan) -> None:
        """The receiver's speed over ground (and course, clockwise from grid north) at the current time."""
        if speed < self.p.stopped_mps:
            # standing still: the velocity itself is zero (no drift of the estimate while stopped)
            self._update(-self.x[2:4], ZERO_V_H, EYE2 * sigma ** 2, None)
            return
        if math.isfinite(grid_course_deg):
            # Doppler velocity: the same noise along and across the course
            c = math.radians(grid_course_deg)
            z = np.array([speed * math.sin(c), speed * math.cos(c)])
            self._update(z - self.x[2:4], ZERO_V_H, EYE2 * sigma ** 2, None)
            return
        v = self.speed_mps
        # Speed alone is |v|: linearise about the predicted direction, once that direction is known.
        if v < 0.1 or math.sqrt(self.P[2, 2] + self.P[3, 3]) > 0.5 * v:
            return
        H = np.array([[0, 0, self.x[2] / v, self.x[3] / v, 0, 0]])
        self._update(np.array([speed - v]), H, np.array([[sigma ** 2]]), None)


@dataclass(frozen=True)
class OdometryTrack:
    """Estimated states at the fix times."""

    t_s: np.ndarray
    east_m: np.ndarray
    north_m: np.ndarray
    v_east_mps: np.ndarray
    v_north_mps: np.ndarray
    sigma_m: np.ndarray        # estimated 1-sigma position error per axis
    distance_m: np.ndarray     # path length of the estimated positions from the first fix
    rejected: np.ndarray       # bool: fixes the filter refused as jumps

    @property
    def speed_mps(self) -> np.ndarray:
        return np.hypot(self.v_east_mps, self.v_north_mps)


def _check(t: ArrayLike, east: ArrayLike, north: ArrayLike, sigma: ArrayLike, speed: ArrayLike | None, quality: ArrayLike | None,
           course: ArrayLike | None) -> tuple[np.ndarray, ...]:
    arrays = [np.atleast_1d(np.asarray(a, float)) for a in (t, east, north, sigma)]
    n = arrays[0].size
    sp = np.full(n, np.nan) if speed is None else np.atleast_1d(np.asarray(speed, float))
    qu = np.full(n, UNKNOWN_QUALITY) if quality is None else np.atleast_1d(np.asarray(quality, int))
    co = np.full(n, np.nan) if course is None else np.atleast_1d(np.asarray(course, float))
    if any(a.shape != (n,) for a in arrays + [sp, qu, co]):
        raise ValueError("odometry: t, east, north, sigma (speed, quality) must be 1-D arrays of one length")
    if n and np.any(np.diff(arrays[0]) < 0):
        raise ValueError("odometry: fix times must not go backwards")
    if not np.all(np.isfinite(arrays[1]) & np.isfinite(arrays[2])):
        raise ValueError("odometry: every fix needs a finite east and north")
    if not np.all(np.isfinite(arrays[3]) & (arrays[3] > 0)):
        raise ValueError("odometry: every fix needs an accuracy sigma > 0")
    return (*arrays, sp, qu, co)


def along_path_m(t_s: ArrayLike, east_m: ArrayLike, north_m: ArrayLike, speed_mps: ArrayLike, knot_m: float = KNOT_M) -> np.ndarray:
    """Cumulative distance along a smoothed path, from 0.

    Chords between knots about knot_m apart (placed by the integral of the speed) carry the
    length: what jitter is left in the smoothed positions adds its square over every step
    (3 mm over 8 cm steps is 0.07 %), over 1 m chords nothing measurable; a chord is shorter
    than its arc by c^3 / (24 r^2), 0.5 % on a headland turn of 3 m radius and nothing on a row.
    Between knots the distance follows the speed.
    """
    t, e, n = (np.asarray(a, float) for a in (t_s, east_m, north_m))
    if t.size < 2:
        return np.zeros(t.size)
    v = np.asarray(speed_mps, float)
    travelled = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t))])
    cell = np.floor(travelled / knot_m)
    knots = np.unique(np.concatenate([[0], np.flatnonzero(np.diff(cell) > 0) + 1, [t.size - 1]]))
    chord = np.hypot(np.diff(e[knots]), np.diff(n[knots]))
    at_knot = np.concatenate([[0.0], np.cumsum(chord)])
    seg = np.clip(np.searchsorted(knots, np.arange(t.size), side="right") - 1, 0, knots.size - 2)
    a, b = knots[seg], knots[seg + 1]
    span = travelled[b] - travelled[a]
    w = np.divide(travelled - travelled[a], span, out=np.zeros(t.size), where=span > 0)
    return at_knot[seg] + w * chord[seg]


def _empty() -> OdometryTrack:
    z = np.zeros(0)
    return OdometryTrack(z, z, z, z, z, z, z, np.zeros(0, bool))


def filter_track(t_s: ArrayLike, east_m: ArrayLike, north_m: ArrayLike, sigma_m: ArrayLike, speed_mps: ArrayLike | None = None,
                 quality: ArrayLike | None = None, grid_course_deg: ArrayLike | None = None,
                 speed_sigma_mps: float = SPEED_SIGMA_MPS, params: OdometryParams = OdometryParams()
                 ) -> OdometryTrack:
    """The forward filter over a whole log: exactly what live use would have estimated."""
    return _run(t_s, east_m, north_m, sigma_m, speed_mps, quality, grid_course_deg, speed_sigma_mps, params, False)


def smooth_track(t_s: ArrayLike, east_m: ArrayLike, north_m: ArrayLike, sigma_m: ArrayLike, speed_mps: ArrayLike | None = None,
                 quality: ArrayLike | None = None, grid_course_deg: ArrayLike | None = None,
                 speed_sigma_mps: float = SPEED_SIGMA_MPS, params: OdometryParams = OdometryParams()
                 ) -> OdometryTrack:
    """Forward filter then Rauch-Tung-Striebel smoother: every estimate uses the whole log."""
    return _run(t_s, east_m, north_m, sigma_m, speed_mps, quality, grid_course_deg, speed_sigma_mps, params, True)


def _run(t_s: ArrayLike, east_m: ArrayLike, north_m: ArrayLike, sigma_m: ArrayLike, speed_mps: ArrayLike | None, quality: ArrayLike | None,
         course: ArrayLike | None, speed_sigma: float, params: OdometryParams, smooth: bool) -> OdometryTrack:
    t, e, n, sig, sp, qu, co = _check(t_s, east_m, north_m, sigma_m, speed_mps, quality, course)
    k = t.size
    if k == 0:
        return _empty()
    odo = Odometer(params)
    xf, Pf = np.zeros((k, 6)), np.zeros((k, 6, 6))
    xp, Pp, F = np.zeros((k, 6)), np.zeros((k, 6, 6)), np.zeros((k, 6, 6))
    rejected = np.zeros(k, bool)
    # Origin at the first fix keeps the state small: UTM northings lose digits in P updates.
    e0, n0 = e[0], n[0]
    for i in range(k):
        if i == 0:
            odo.start(t[0], 0.0, 0.0, sig[0], int(qu[0]))
        else:
            F[i], xp[i], Pp[i] = odo.predict(t[i], sig[i], int(qu[i]))
            rejected[i] = not odo.correct(e[i] - e0, n[i] - n0, sig[i], int(qu[i]))
            if odo.inflation is not None:
                Pp[i] = Pp[i] + odo.inflation
        if math.isfinite(sp[i]):
            odo.correct_speed(sp[i], speed_sigma, co[i])
        xf[i], Pf[i] = odo.x, odo.P
    x, P = xf, Pf
    if smooth:
        x, P = xf.copy(), Pf.copy()
        # the smoother gains need no smoothed values: all at once
        gains = np.einsum("kij,klj,klm->kim", Pf[:-1], F[1:], np.linalg.inv(Pp[1:])) if k > 1 else Pf[:0]
        for i in range(k - 2, -1, -1):
            C = gains[i]
            x[i] = xf[i] + C @ (x[i + 1] - xp[i + 1])
            P[i] = Pf[i] + C @ (P[i + 1] - Pp[i + 1]) @ C.T
    sigma = np.sqrt(np.maximum(0.5 * (P[:, 0, 0] + P[:, 1, 1]), 0.0))
    east, north = x[:, 0] + e0, x[:, 1] + n0
    speed = np.hypot(x[:, 2], x[:, 3])
    return OdometryTrack(t, east, north, x[:, 2], x[:, 3], sigma, along_path_m(t, east, north, speed), rejected)
