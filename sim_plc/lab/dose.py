"""Dose trials: the program in SENSOR mode following canopy geometry, and what each
tree received, measured from the plant's nozzle flow.

The geometry is what a perfect LiDAR gateway would send: for the canopy that is
`lidar_ahead_m` in front of the nozzles, each section's mask bit and its canopy
cross-section in its band (depth x the band's height the canopy fills, m2),
written with a gateway heartbeat every scan. The litres each tree received are
the plant's section flows integrated over the stretch of row nearest to that
tree, against the tree's canopy volume within the boom's reach.
"""
from __future__ import annotations

import random
from dataclasses import dataclass

import numpy as np

from sim_plc.lab.rig import SIDES, LabRig, PassTrace
from sim_plc.plant.course import Course, Target
from sim_plc.plant.params import ParamError

BOOM_BASE_M = 0.5           # FB_Side's BOOM_BASE_M and SECTION_PITCH_M: the bands the PLC doses
SECTION_PITCH_M = 0.6


def band_overlap_m(t: Target, k: int) -> float:
    """Height of section k's band (1 = lowest) that the canopy of t fills (m)."""
    lo = BOOM_BASE_M + (k - 1) * SECTION_PITCH_M
    return max(0.0, min(t.z_high, lo + SECTION_PITCH_M) - max(t.z_low, lo))


def canopy_volume_m3(t: Target, sections: int) -> float:
    """The tree's canopy on this side within the boom's bands (m3)."""
    return t.length * t.depth_m * sum(band_overlap_m(t, k) for k in range(1, sections + 1))


class GeometryFeed:
    """Writes the canopy ahead of the nozzles as the gateway does, once per PLC scan."""

    def __init__(self, rig: LabRig, course: Course, lidar_ahead_m: float):
        if lidar_ahead_m < 0:
            raise ParamError(f"lidar_ahead_m = {lidar_ahead_m}: must be >= 0")
        self.rig, self.ahead = rig, lidar_ahead_m
        self.n = rig.params.sections
        self.by_side = {s: [t for t in course.targets if t.side == s] for s in SIDES}
        self.heartbeat = 0
        rig.set("cfg_lidar_ahead_m", lidar_ahead_m)

    def __call__(self, plant) -> None:
        x = plant.x + self.ahead
        for side in SIDES:
            tree = next((t for t in self.by_side[side] if t.x_start <= x < t.x_end), None)
            mask = 0
            for k in range(1, self.n + 1):
                h = band_overlap_m(tree, k) if tree is not None else 0.0
                if h > 0:
                    mask |= 1 << (k - 1)
                self.rig.set(f"lidar_area_{side}_{k}", h * tree.depth_m if h > 0 else 0.0)
            self.rig.set(f"lidar_mask_{side}", mask)
        self.heartbeat = (self.heartbeat + 1) % 65536
        self.rig.set("gw_heartbeat", self.heartbeat)


def configure_dosing(rig: LabRig) -> None:
    """SENSOR mode, compensated by the delays that act while dosing: the PWM nozzle
    solenoids start and stop the spray (the pipe behind them stays pressurised)."""
    p = rig.params
    rig.configure(mode="sensor", compensate=True, open_s=p.pwm_open_delay_s, close_s=p.pwm_close_delay_s)


@dataclass(frozen=True)
class TreeDose:
    side: str
    x_start: float
    volume_m3: float           # canopy within the boom's reach, this side
    litres: float              # what the nozzles of that side gave while passing it
    @property
    def l_per_m3(self) -> float:
        return self.litres / self.volume_m3


def tree_doses(trace: PassTrace, sections: int) -> list[TreeDose]:
    """Each tree's litres: the side's nozzle flow while the nozzles were nearer to it
    than to its neighbours (so spray that lags or leads an edge still counts)."""
    flow = trace.detail.get("section_flow")
    if flow is None or len(flow) != len(trace.x):
        raise ParamError("tree_doses needs a pass run with flows=True")
    dt = np.diff(trace.t, prepend=trace.t[0] - (trace.t[1] - trace.t[0]))
    out = []
    for s, side in enumerate(SIDES):
        litres_step = flow[:, s * sections:(s + 1) * sections].sum(axis=1) * dt
        trees = [t for t in trace.course.targets if t.side == side]
        for i, t in enumerate(trees):
            lo = -np.inf if i == 0 else (trees[i - 1].x_end + t.x_start) / 2
            hi = np.inf if i == len(trees) - 1 else (t.x_end + trees[i + 1].x_start) / 2
            sel = (trace.x >= lo) & (trace.x < hi)
            out.append(TreeDose(side, t.x_start, canopy_volume_m3(t, sections), float(litres_step[sel].sum())))
    return out


def dose_pass(rig: LabRig, course: Course, dose_l_m3: float, rng: random.Random, *,
              lidar_ahead_m: float = 1.0, settle_s: float = 2.0) -> tuple[PassTrace, list[TreeDose]]:
    """One pass in SENSOR mode on the geometry, delays compensated as a technician sets them."""
    p = rig.params
    rig.set_dose(dose_l_m3)
    rig.select_source("auto")
    configure_dosing(rig)
    feed = GeometryFeed(rig, course, lidar_ahead_m)
    rig.settle(settle_s, rng)
    trace = rig.run_pass(course, rng, flows=True, hook=feed)
    return trace, tree_doses(trace, p.sections)


@dataclass(frozen=True)
class DoseFigures:
    mean_l_per_m3: float       # all litres over all canopy
    mean_error_pct: float      # of that against the dose
    within_10_pct: float       # share of trees within 10 % of the dose
    trees: int


def dose_figures(trees: list[TreeDose], dose_l_m3: float) -> DoseFigures:
    litres = sum(t.litres for t in trees)
    volume = sum(t.volume_m3 for t in trees)
    err = np.array([t.l_per_m3 / dose_l_m3 - 1.0 for t in trees])
    mean = litres / volume
    return DoseFigures(mean, 100.0 * (mean / dose_l_m3 - 1.0), float(np.mean(np.abs(err) <= 0.10)), len(trees))
