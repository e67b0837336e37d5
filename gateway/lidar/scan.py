"""Scan records and the one interface every scan source offers.

A source yields Scan records (a timestamp, the ranges of one sweep in metres
with 0 for no return, and the distance travelled when known) and can be read
whole as a ScanLog (arrays scans x beams), which the canopy pipeline
processes in bulk.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Iterator, Protocol

import numpy as np

# Hokuyo UST-10LX: 270 deg in 0.25 deg steps, 0.06-10 m, 40 Hz
UST10LX_BEAMS = 1081
UST10LX_ANGLE_MIN = float(np.deg2rad(-135.0))
UST10LX_ANGLE_INCREMENT = float(np.deg2rad(0.25))


@dataclass(frozen=True)
class Scan:
    t_s: float                 # scan time (s)
    ranges: np.ndarray         # (beams,) float32 m, 0 = no return
    distance_m: float = float("nan")   # odometry distance along the track, nan if the source has none


@dataclass
class ScanLog:
    t_s: np.ndarray            # (scans,) float64 s
    ranges: np.ndarray         # (scans, beams) float32 m, 0 = no return
    angle_min: float = UST10LX_ANGLE_MIN
    angle_increment: float = UST10LX_ANGLE_INCREMENT
    distance_m: np.ndarray | None = None   # (scans,) odometry, None if unknown
    speed_mps: np.ndarray | None = None    # (scans,) if known
    skipped: int = 0                        # corrupt records skipped while reading
    source: str = ""
    problems: list[str] = field(default_factory=list)   # what was skipped and where (first few)

    def __len__(self) -> int:
        return len(self.t_s)

    @property
    def beams(self) -> int:
        return self.ranges.shape[1]

    def __iter__(self) -> Iterator[Scan]:
        d = self.distance_m if self.distance_m is not None else np.full(len(self), np.nan)
        for i in range(len(self)):
            yield Scan(float(self.t_s[i]), self.ranges[i], float(d[i]))


class ScanSource(Protocol):
    """Anything that yields timestamped range arrays."""
    angle_min: float
    angle_increment: float
    beams: int
    skipped: int

    def __iter__(self) -> Iterator[Scan]: ...


def distance_from_speed(t_s: np.ndarray, speed_mps: np.ndarray) -> np.ndarray:
    """Odometry: the trapezoidal integral of speed over time, 0 at the first scan."""
    t = np.asarray(t_s, float)
    v = np.asarray(speed_mps, float)
    d = np.zeros(len(t))
    if len(t) > 1:
        d[1:] = np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t))
    return d
