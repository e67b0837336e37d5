"""Start / stop delays and spatial lags, measured from the plant's spray output.

Seed 001 2.4: the start delay is the time from the nozzle passing a paper's
leading edge to spray reaching it; the stop delay the time from passing its
trailing edge to the spray stopping; the spatial lag is the distance travelled
in that time (negative when the spray leads). Pure functions on numpy arrays.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim_plc.plant.course import Target


@dataclass(frozen=True)
class TargetEvent:
    target: int            # index of the target in its course
    sprayed: bool          # False: a miss, no spray reached the target at all
    start_delay_s: float   # NaN when a miss or when the spray ran on from the previous target
    stop_delay_s: float    # NaN when a miss, when it ran on into the next target, or never stopped
    start_lag_m: float
    stop_lag_m: float
    start_bridged: bool    # spray did not stop between the previous target and this one
    stop_bridged: bool     # spray did not stop between this target and the next (or ever)
    breaks: int            # times the spray stopped and restarted while on the target


def section_bits(target: Target, heights_m: tuple[float, ...], band_m: float) -> int:
    """Bit mask of the sections whose spray band overlaps the target vertically."""
    bits = 0
    for k, h in enumerate(heights_m):
        if h - band_m / 2 < target.z_high and h + band_m / 2 > target.z_low:
            bits |= 1 << k
    return bits


def crossing_times(t: np.ndarray, x: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Times at which the (increasing) position x(t) passes each edge, interpolated."""
    return np.interp(edges, x, t, left=np.nan, right=np.nan)


def spray_intervals(t: np.ndarray, on: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Index of the first 'on' sample and first 'off' sample of each on-interval.

    Returns (on_idx, off_idx, t_on, t_off); an interval still on at the end has
    off_idx = -1 and t_off = +inf."""
    d = np.diff(np.concatenate(([0], on.astype(np.int8), [0])))
    starts = np.flatnonzero(d == 1)
    stops = np.flatnonzero(d == -1)
    open_end = stops >= len(on)
    t_on = t[starts]
    t_off = np.where(open_end, np.inf, t[np.minimum(stops, len(on) - 1)])
    return starts, np.where(open_end, -1, stops), t_on, t_off


def measure_targets(t: np.ndarray, x: np.ndarray, spray_mask: np.ndarray, targets: list[Target],
                    bits: list[int]) -> tuple[list[TargetEvent], int]:
    """Delays and lags of `targets` (all on one side) from a trace of scan times `t`,
    nozzle positions `x` and spray masks (a bit per section that sprays).

    Returns the events, one per target, and the number of spray intervals that
    touched no target (spraying in the gaps)."""
    events: list[TargetEvent | None] = [None] * len(targets)
    spurious = 0
    leads = crossing_times(t, x, np.array([tg.x_start for tg in targets], dtype=float))
    trails = crossing_times(t, x, np.array([tg.x_end for tg in targets], dtype=float))
    for group_bits in sorted(set(bits)):
        members = [i for i, b in enumerate(bits) if b == group_bits]
        on = (spray_mask & group_bits) != 0
        on_idx, off_idx, t_on, t_off = spray_intervals(t, on)
        touched = np.zeros(len(t_on), dtype=bool)
        hits = []
        for i in members:
            j = np.flatnonzero((t_on < trails[i]) & (t_off > leads[i]))
            touched[j] = True
            hits.append(j)
        spurious += int(np.count_nonzero(~touched))
        for k, i in enumerate(members):
            j = hits[k]
            tg = targets[i]
            if len(j) == 0:
                events[i] = TargetEvent(i, False, np.nan, np.nan, np.nan, np.nan, False, False, 0)
                continue
            first, last = j[0], j[-1]
            start_bridged = k > 0 and first in hits[k - 1]
            stop_bridged = (k + 1 < len(members) and last in hits[k + 1]) or off_idx[last] < 0
            start = np.nan if start_bridged else t_on[first] - leads[i]
            start_lag = np.nan if start_bridged else x[on_idx[first]] - tg.x_start
            stop = np.nan if stop_bridged else t_off[last] - trails[i]
            stop_lag = np.nan if stop_bridged else x[off_idx[last]] - tg.x_end
            events[i] = TargetEvent(i, True, float(start), float(stop), float(start_lag),
                                    float(stop_lag), bool(start_bridged), bool(stop_bridged), len(j) - 1)
    return events, spurious  # type: ignore[return-value]
