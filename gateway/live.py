"""The gateway's live sensors: LiDAR scans (UST-10LX over SCIP 2.0) and the
GNSS ground speed (NMEA), turned into the PLC's LiDAR section setpoints at
the sensor's rate. Two threads: the GNSS one feeds every fix to the same
odometry filter the surveys smooth their logs with (gateway/geo/track.py's
LiveTrack, forward only), the LiDAR one writes a scan's setpoints with the
filtered speed and a new heartbeat.
No fresh GNSS fix means speed 0, so the PLC's sensor mode stands still
rather than trusting an old speed; a lost PLC link skips scans (counted)
until the link is back; a lost LiDAR is reconnected by its driver, and one
that is not there yet (powered after the gateway) is tried again every
LIDAR_RETRY_S until it answers.
"""
from __future__ import annotations

import math
import threading
from dataclasses import dataclass, field

from gateway.canopy.params import CanopyParams
from gateway.geo.track import LiveTrack
from gateway.gnss.serial_source import NmeaSerialSource
from gateway.lidar.ust import UstLidar
from gateway.lidar_feed import LidarFeed, Writer
from gateway.setpoints import Boom

LIDAR_RETRY_S = 2.0


@dataclass
class LiveCounts:
    scans: int = 0
    written: int = 0
    skipped_no_link: int = 0
    gnss_fixes: int = 0
    errors: list[str] = field(default_factory=list)


class LiveSensors:
    def __init__(self, writer: Writer, lidar: UstLidar, gnss: NmeaSerialSource | None,
                 params: CanopyParams = CanopyParams(), boom: Boom = Boom(), lidar_ahead_m: float = 0.0):
        self.writer, self.lidar, self.gnss = writer, lidar, gnss
        self.params, self.boom, self.lidar_ahead_m = params, boom, lidar_ahead_m
        self.counts = LiveCounts()
        self.track = LiveTrack()
        self._track_lock = threading.Lock()
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []

    def speed_mps(self) -> float:
        """The filtered ground speed; 0 without a fresh fix."""
        fix = self.gnss.current_fix() if self.gnss is not None else None
        if fix is None:
            return 0.0
        with self._track_lock:
            v = self.track.speed_mps
        return v if math.isfinite(v) else (fix.speed_mps or 0.0)

    def _gnss_loop(self) -> None:
        while not self._stop.is_set():
            try:
                assert self.gnss is not None        # the loop runs only with a receiver
                fixes = self.gnss.poll()
                with self._track_lock:
                    for f in fixes:
                        self.track.push(f)
                self.counts.gnss_fixes += len(fixes)
            except ConnectionError as exc:
                self.counts.errors.append(str(exc))
                self._stop.wait(1.0)

    def _note(self, message: str) -> None:
        self.counts.errors = (self.counts.errors + [message])[-20:]

    def _lidar_loop(self) -> None:
        while not self._stop.is_set():
            try:
                info = self.lidar.connect()
                feed = LidarFeed(self.writer, info.beams, info.angle_min, info.angle_increment,
                                 self.params, self.boom, self.lidar_ahead_m)
                for scan in self.lidar.stream():
                    if self._stop.is_set():
                        return
                    self.counts.scans += 1
                    try:
                        feed.push(scan.ranges, self.speed_mps())
                        self.counts.written += 1
                    except Exception as exc:  # the PLC link is down or busy: the PLC falls back to optical
                        self.counts.skipped_no_link += 1
                        self._note(f"scan {self.counts.scans}: {exc}")
                        feed.reconfigure()
            except Exception as exc:          # no LiDAR (yet, or any more): said, then tried again
                self._note(f"LiDAR: {exc}")
                self._stop.wait(LIDAR_RETRY_S)

    def start(self) -> "LiveSensors":
        loops = [self._lidar_loop] + ([self._gnss_loop] if self.gnss is not None else [])
        for loop in loops:
            t = threading.Thread(target=loop, name=f"gateway-{loop.__name__}", daemon=True)
            t.start()
            self._threads.append(t)
        return self

    def stop(self) -> None:
        self._stop.set()
        self.lidar.close()
        for t in self._threads:
            t.join(3)
        if self.gnss is not None:
            self.gnss.close()
