"""The gateway's live duty: every LiDAR scan becomes per-section setpoints
written to the PLC, with the ground speed and a heartbeat, so FB_Sprayer
follows the LiDAR while the gateway is alive and falls back to its optical
sensors when it is not."""
from __future__ import annotations

import math

import numpy as np

from gateway.canopy.params import CanopyParams
from gateway.canopy.projection import ScanProjector, beam_trig
from typing import Mapping, Protocol

from gateway.setpoints import Boom, SectionSetpoints, section_setpoints, trunk_centres

CENTRE_SMOOTHING = 0.05      # weight of a scan's trunk in the running row centre (about 20 scans with trunks)


class Writer(Protocol):
    def write(self, values: Mapping[str, float]) -> None: ...


class LidarFeed:
    """`writer` is a PlcLink or anything with its write(); the LiDAR's offset ahead of
    the nozzles is written with the first scan and again after reconfigure()."""

    def __init__(self, writer: Writer, beams: int, angle_min: float, angle_increment: float,
                 params: CanopyParams = CanopyParams(), boom: Boom = Boom(), lidar_ahead_m: float = 0.0):
        if not (lidar_ahead_m >= 0.0 and math.isfinite(lidar_ahead_m)):
            raise ValueError(f"lidar_ahead_m must be a distance >= 0 m, got {lidar_ahead_m}")
        self.writer, self.params, self.boom = writer, params, boom
        self.lidar_ahead_m = lidar_ahead_m
        self.projector = ScanProjector(*beam_trig(beams, angle_min, angle_increment, params), params)
        self.heartbeat = 0
        self.pushed = 0
        # each side's tree centre line, followed from the trunks as they pass (the canopy's depth is
        # measured to it); until a trunk is seen, the configured one
        self.centres = dict.fromkeys(("left", "right"), params.row_center_m)
        self._trunk_seen: set[str] = set()
        self.configured = False

    def reconfigure(self) -> None:
        """Write the configuration again with the next scan (after the PLC link came back)."""
        self.configured = False

    def push(self, ranges: np.ndarray, speed_mps: float) -> SectionSetpoints:
        """One scan: compute its setpoints and write them, the speed and a new heartbeat."""
        rows, right, lateral = self.projector.cells(ranges)
        for side, c in trunk_centres(rows, right, lateral, self.params).items():
            if math.isfinite(c):
                w = CENTRE_SMOOTHING if side in self._trunk_seen else 1.0    # the first trunk is taken as seen
                self.centres[side] += w * (c - self.centres[side])
                self._trunk_seen.add(side)
        sp = section_setpoints(rows, right, lateral, self.params, self.boom, dict(self.centres))
        self.heartbeat = (self.heartbeat + 1) & 0xFFFF
        values = sp.as_plc_values()
        values["cmd_speed_mps"] = speed_mps if math.isfinite(speed_mps) and speed_mps >= 0 else 0.0
        values["gw_heartbeat"] = self.heartbeat
        if not self.configured:
            values["cfg_lidar_ahead_m"] = self.lidar_ahead_m
        self.writer.write(values)
        self.configured = True
        self.pushed += 1
        return sp
