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
    sprayed: bool          # spray overlapped the nozzle's passage over the target (else: a miss)
    start_delay_s: float   # NaN when no spray followed the target, or it ran on from the previous one
    stop_delay_s: float    # NaN when no spray followed, it ran on into the next target, or never stopped
    start_lag_m: float
    stop_lag_m: float
    start_bridged: bool    # spray did not stop between the previous target and this one
    stop_bridged: bool     # spray did not stop between this target and the next (or ever)
    breaks: int            # times the spray stopped and started again for this target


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
                    bits: list[int], max_early_m: float = 1.0,
                    max_late_m: float = 1.5) -> tuple[list[TargetEvent], int]:
    """Delays and lags of `targets` (all on one side, in order) from a trace of scan times
    `t`, nozzle positions `x` and spray masks (a bit per section that sprays).

    A spray interval belongs to the target whose leading edge it follows: its onset
    lies between half the gap before that target (at most `max_early_m`, the earliest
    a compensated spray may lead) and the same point of the next target, and at most
    `max_late_m` past its trailing edge. The target
    counts as sprayed when spray overlaps the nozzle's passage over it. Returns the
    events, one per target, and the number of intervals that belong to no target."""
    events: list[TargetEvent | None] = [None] * len(targets)
    spurious = 0
    leads = crossing_times(t, x, np.array([tg.x_start for tg in targets], dtype=float))
    trails = crossing_times(t, x, np.array([tg.x_end for tg in targets], dtype=float))
    for group_bits in sorted(set(bits)):
        members = [i for i, b in enumerate(bits) if b == group_bits]
        on = (spray_mask & group_bits) != 0
        on_idx, off_idx, t_on, t_off = spray_intervals(t, on)
        x_on = x[on_idx]
        # windows (m): from half the gap before a target (at most max_early_m) to the
        # next window, or at most max_late_m past the target's trailing edge
        lo, hi = [], []
        prev_end = -np.inf
        for i in members:
            tg = targets[i]
            lo.append(tg.x_start - min(max_early_m, (tg.x_start - prev_end) / 2))
            prev_end = tg.x_end
        for k, i in enumerate(members):
            hi.append(min(lo[k + 1] if k + 1 < len(members) else np.inf, targets[i].x_end + max_late_m))
        owner = np.searchsorted(np.array(lo), x_on, side="right") - 1
        valid = owner >= 0
        valid[valid] = x_on[valid] < np.array(hi)[owner[valid]]
        owner = np.where(valid, owner, -1)
        spurious += int(np.count_nonzero(~valid))
        for k, i in enumerate(members):
            tg = targets[i]
            own = np.flatnonzero(owner == k)
            # spray that began for an earlier target and is still on when the nozzle reaches this one
            carried = np.flatnonzero((owner >= 0) & (owner < k) & (t_off > leads[i]))
            sprayed = bool(np.any(valid & (t_on < trails[i]) & (t_off > leads[i])))
            start_bridged = len(carried) > 0
            if len(own) == 0 and not start_bridged:
                events[i] = TargetEvent(i, sprayed, np.nan, np.nan, np.nan, np.nan, False, False, 0)
                continue
            last = max(np.concatenate((own, carried)))
            # an interval that outlasts the next target's leading edge has no stop of its own
            nxt = leads[members[k + 1]] if k + 1 < len(members) else np.inf
            stop_bridged = bool(off_idx[last] < 0 or t_off[last] > nxt)
            start = start_lag = np.nan
            if not start_bridged:
                start = t_on[own[0]] - leads[i]
                start_lag = x[on_idx[own[0]]] - tg.x_start
            stop = np.nan if stop_bridged else t_off[last] - trails[i]
            stop_lag = np.nan if stop_bridged else x[off_idx[last]] - tg.x_end
            breaks = max(len(own) - (0 if start_bridged else 1), 0)
            events[i] = TargetEvent(i, sprayed, float(start), float(stop), float(start_lag),
                                    float(stop_lag), start_bridged, stop_bridged, breaks)
    return events, spurious  # type: ignore[return-value]
