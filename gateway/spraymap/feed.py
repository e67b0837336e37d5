"""The gateway's map feed: SENSOR mode with source MAP. Every GNSS pose becomes the
per-section canopy geometry ahead of the nozzles (lookup.py), written to the PLC with
the speed and a heartbeat, as the LiDAR feed writes a scan's.

A stale or absent pose writes nothing: the heartbeat stops, and the PLC falls back to
its optical sensors within its heartbeat timeout, exactly as when the LiDAR is lost.

It writes what the LiDAR feed writes: the presence mask and each section's canopy
cross-section (GEOMETRY_REGISTER, m2), which the PLC doses; the source code it asks
for is FB_Sprayer's SOURCE_MAP (followed by the PLC as the LiDAR's geometry).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from gateway.lidar_feed import Writer
from gateway.plc.exchange_map import ExchangeMap
from gateway.setpoints import Boom
from gateway.spraymap.lookup import MapLookup, TreeMap

GEOMETRY_REGISTER = "lidar_area_{side}_{k}"   # the dose work's per-section cross-section (m2)
SIDES = ("left", "right")
MIN_DEPTH_M = 0.01                             # a band with less canopy than this is not sprayed

Encoder = Callable[[np.ndarray], dict[str, float]]


@dataclass(frozen=True)
class Pose:
    t_s: float               # when the fix was taken (the clock `now_s` is read on)
    east_m: float            # GNSS antenna, UTM of the tree map
    north_m: float
    heading_deg: float       # grid bearing of travel


def geometry_encoder(boom: Boom) -> Encoder:
    """The cross-section of each section's band, and the mask beside it."""
    def encode(area: np.ndarray) -> dict[str, float]:
        out: dict[str, float] = {}
        for s, side in enumerate(SIDES):
            present = area[s] / boom.pitch_m >= MIN_DEPTH_M
            out[f"lidar_mask_{side}"] = int(sum(1 << k for k in range(boom.sections) if present[k]))
            for k in range(boom.sections):
                out[GEOMETRY_REGISTER.format(side=side, k=k + 1)] = float(area[s, k]) if present[k] else 0.0
        return out
    return encode


def encoder_for(xmap: ExchangeMap, boom: Boom) -> Encoder:
    names = [GEOMETRY_REGISTER.format(side=s, k=k) for s in SIDES for k in range(1, boom.sections + 1)]
    missing = [n for n in names if n not in xmap.entries]
    if missing:
        raise KeyError(f"the PLC's exchange map has no {', '.join(missing[:3])}...: a program without "
                       "per-section geometry registers cannot be fed from a map")
    return geometry_encoder(boom)


def map_source_code(xmap: ExchangeMap) -> int:
    if "SOURCE_MAP" not in xmap.source_codes:
        raise KeyError(f"the PLC's program declares no SOURCE_MAP (its sources: {', '.join(xmap.source_codes)})")
    return xmap.source_codes["SOURCE_MAP"]


class MapFeed:
    def __init__(self, writer: Writer, tree_map: TreeMap, xmap: ExchangeMap, boom: Boom = Boom(), *,
                 lookahead_m: float = 1.0, antenna_ahead_m: float = 0.0, max_fix_age_s: float = 0.3,
                 reach_m: float = 3.0):
        if not (math.isfinite(lookahead_m) and lookahead_m >= 0):
            raise ValueError(f"lookahead_m must be a distance >= 0 m, got {lookahead_m}")
        if not (math.isfinite(max_fix_age_s) and max_fix_age_s > 0):
            raise ValueError(f"max_fix_age_s must be > 0 s, got {max_fix_age_s}")
        self.writer, self.boom = writer, boom
        self.lookup = MapLookup(tree_map, boom, reach_m)
        self.lookahead_m, self.antenna_ahead_m = lookahead_m, antenna_ahead_m
        self.max_fix_age_s = max_fix_age_s
        self.encode = encoder_for(xmap, boom)
        self.heartbeat = 0
        self.pushed = 0
        self.skipped_stale = 0
        self.configured = False

    def reconfigure(self) -> None:
        """Write the look-ahead again with the next pose (after the PLC link came back)."""
        self.configured = False

    def push(self, pose: Pose | None, speed_mps: float, now_s: float) -> np.ndarray | None:
        """One pose: the geometry written with the speed and a new heartbeat; None (nothing
        written) when the pose is absent or older than max_fix_age_s."""
        if pose is None or not (now_s - pose.t_s <= self.max_fix_age_s):
            self.skipped_stale += 1
            return None
        area = self.lookup.at(pose.east_m, pose.north_m, pose.heading_deg, lookahead_m=self.lookahead_m,
                              antenna_ahead_m=self.antenna_ahead_m)
        values = self.encode(area)
        self.heartbeat = (self.heartbeat + 1) & 0xFFFF
        values["cmd_speed_mps"] = speed_mps if math.isfinite(speed_mps) and speed_mps >= 0 else 0.0
        values["gw_heartbeat"] = self.heartbeat
        if not self.configured:
            values["cfg_lidar_ahead_m"] = self.lookahead_m
        self.writer.write(values)
        self.configured = True
        self.pushed += 1
        return area
