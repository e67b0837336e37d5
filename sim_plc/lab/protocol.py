"""Seed 001 2.4 as an automated test: papers on a course, 35 passes at each of 3, 5
and 6 km/h, delays and spatial lags of every paper measured from the plant's spray.

Every replication is a fresh random draw of the plant (its own seed, the same for
the runs with and without compensation, so the two are paired)."""
from __future__ import annotations

import math
import random
from dataclasses import dataclass, replace
from typing import Callable

import numpy as np

from sim_plc.lab.measure import TargetEvent, measure_targets, section_bits
from sim_plc.lab.rig import LabRig, PassTrace
from sim_plc.plant.course import PAPER_GAPS_M, Course, paper_course
from sim_plc.plant.params import ParamError, PlantParams

SEED_SPEEDS_KMH = (3.0, 5.0, 6.0)
SEED_REPLICATIONS = 35
# seed 001 Table 4: average spatial lag (m) at the start and at the stop of spraying
SEED_TABLE4 = {3.0: (0.21, 0.41), 5.0: (0.43, 0.83), 6.0: (0.68, 1.01)}


@dataclass(frozen=True)
class LagProtocol:
    speeds_kmh: tuple[float, ...] = SEED_SPEEDS_KMH
    replications: int = SEED_REPLICATIONS
    gaps_m: tuple[float, ...] = PAPER_GAPS_M
    seed: int = 2019
    settle_s: float = 2.0          # driving with nothing in view before the first pass

    def __post_init__(self) -> None:
        if not self.speeds_kmh:
            raise ParamError("LagProtocol.speeds_kmh: need at least one speed")
        for s in self.speeds_kmh:
            if not s > 0:
                raise ParamError(f"LagProtocol.speeds_kmh contains {s}: every speed must be > 0 km/h")
        if self.replications < 2:
            raise ParamError(f"LagProtocol.replications = {self.replications}: need at least 2")
        if self.settle_s < 0:
            raise ParamError(f"LagProtocol.settle_s = {self.settle_s}: must be >= 0")

    def course(self) -> Course:
        return paper_course(self.gaps_m)


@dataclass(frozen=True)
class EventRow:
    """One paper in one pass (a miss has NaN delays and sprayed = False)."""
    compensate: bool
    speed_kmh: float
    replication: int
    target: int
    gap_before_m: float
    sprayed: bool
    start_delay_s: float
    stop_delay_s: float
    start_lag_m: float
    stop_lag_m: float
    start_bridged: bool
    stop_bridged: bool
    breaks: int
    latency_s: float               # the plant's detection latency for this target passage


@dataclass
class LagSeries:
    """All passes of one setting of the PLC (compensation off or on)."""
    compensate: bool
    open_s: float
    close_s: float
    events: list[EventRow]
    spurious: int                  # spray intervals that touched no paper
    example: PassTrace | None      # first pass at the highest speed, recorded in detail

    def column(self, name: str, speed_kmh: float | None = None) -> np.ndarray:
        rows = [e for e in self.events if speed_kmh is None or e.speed_kmh == speed_kmh]
        return np.array([getattr(e, name) for e in rows], dtype=float)

    def speeds(self) -> list[float]:
        return sorted({e.speed_kmh for e in self.events})

    def misses(self, speed_kmh: float | None = None) -> int:
        return sum(1 for e in self.events if not e.sprayed and (speed_kmh is None or e.speed_kmh == speed_kmh))


def replication_rng(seed: int, speed_kmh: float, rep: int) -> random.Random:
    """The replication's own generator (a string seed is hashed the same in every process)."""
    return random.Random(f"lag-{seed}-{speed_kmh:g}-{rep}")


def events_of_pass(trace: PassTrace, params: PlantParams) -> tuple[list[TargetEvent], int]:
    """Measure every target of a pass, side by side; returns events in course order."""
    targets = list(trace.course.targets)
    found: dict[int, TargetEvent] = {}
    spurious = 0
    for side in ("left", "right"):
        idx = [i for i, t in enumerate(targets) if t.side == side]
        if not idx:
            continue
        side_targets = [targets[i] for i in idx]
        bits = [section_bits(t, params.section_heights_m, params.section_band_m) for t in side_targets]
        evs, sp = measure_targets(trace.t, trace.x, trace.spray[side], side_targets, bits)
        spurious += sp
        for i, ev in zip(idx, evs):
            found[i] = replace(ev, target=i)      # the side's index -> the course's
    return [found[i] for i in range(len(targets))], spurious


def run_lag_series(rig: LabRig, protocol: LagProtocol, *, compensate: bool, open_s: float = 0.0,
                   close_s: float = 0.0, progress: Callable[[int], None] | None = None) -> LagSeries:
    """All speeds x replications with the program's compensation off or on, on one rig in turn."""
    rows: list[EventRow] = []
    spurious = 0
    example = None
    for speed in protocol.speeds_kmh:
        part = run_speed(rig, protocol, speed, compensate=compensate, open_s=open_s, close_s=close_s,
                         detail=example is None and speed == max(protocol.speeds_kmh), progress=progress)
        rows += part.rows
        spurious += part.spurious
        example = example or part.example
    return LagSeries(compensate, open_s, close_s, rows, spurious, example)


@dataclass
class SpeedPart:
    """The passes of one speed: a unit of work on its own."""
    rows: list[EventRow]
    spurious: int
    example: PassTrace | None


def run_speed(rig: LabRig, protocol: LagProtocol, speed: float, *, compensate: bool, open_s: float = 0.0,
              close_s: float = 0.0, detail: bool = False,
              progress: Callable[[int], None] | None = None) -> SpeedPart:
    """Every replication at one speed; detail: record the first pass in detail."""
    course = protocol.course()
    gaps = [math.nan] + [b.x_start - a.x_end for a, b in zip(course.targets, course.targets[1:])]
    base = rig.params
    rows: list[EventRow] = []
    spurious = 0
    example = None
    rig.configure(mode="sensor", compensate=compensate, open_s=open_s, close_s=close_s)
    params = rig.drive_at(speed / 3.6)
    rig.settle(protocol.settle_s, random.Random(protocol.seed))
    for rep in range(protocol.replications):
        rng = replication_rng(protocol.seed, speed, rep)
        trace = rig.run_pass(course, rng, detail=detail and rep == 0)
        if detail and rep == 0:
            example = trace
        evs, sp = events_of_pass(trace, params)
        spurious += sp
        for ev in evs:
            rows.append(EventRow(compensate, speed, rep, ev.target, gaps[ev.target], ev.sprayed,
                                 ev.start_delay_s, ev.stop_delay_s, ev.start_lag_m, ev.stop_lag_m,
                                 ev.start_bridged, ev.stop_bridged, ev.breaks, trace.latencies[ev.target]))
        if progress:
            progress(1)
    rig.drive_at(base.speed_mps)
    return SpeedPart(rows, spurious, example)


def calibration(series: LagSeries) -> tuple[float, float]:
    """The compensation delays a technician would enter: the mean measured start and
    stop delays of the uncompensated run."""
    start = series.column("start_delay_s")
    stop = series.column("stop_delay_s")
    return float(np.nanmean(start)), float(np.nanmean(stop))
