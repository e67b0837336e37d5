"""Spraying by map live: two threads, as gateway/live.py has them. The GNSS one reads
NMEA as it comes and feeds every fix to the same odometry filter the LiDAR path uses
for its speed (LiveTrack); the feed one writes the geometry at the filter's pose at
a steady rate. No fresh fix (or standing still, no heading) means no pose: the feed writes
nothing and the PLC falls back to its optical sensors, as when the LiDAR is lost.
A lost PLC link skips writes (counted) until it is back."""
from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass, field

from gateway.geo.track import LiveTrack
from gateway.gnss.serial_source import NmeaSerialSource
from gateway.lidar_feed import Writer
from gateway.plc.exchange_map import ExchangeMap
from gateway.setpoints import Boom
from gateway.spraymap.feed import MapFeed, Pose
from gateway.spraymap.lookup import TreeMap

PUSH_PERIOD_S = 0.025     # as often as the LiDAR's scans (40 Hz)


@dataclass
class MapCounts:
    written: int = 0
    no_pose: int = 0
    skipped_no_link: int = 0
    gnss_fixes: int = 0
    errors: list[str] = field(default_factory=list)


class MapSensors:
    def __init__(self, writer: Writer, tree_map: TreeMap, gnss: NmeaSerialSource, xmap: ExchangeMap,
                 boom: Boom = Boom(), *, lookahead_m: float = 1.0, antenna_ahead_m: float = 0.0):
        self.gnss = gnss
        self.feed = MapFeed(writer, tree_map, xmap, boom, lookahead_m=lookahead_m,
                            antenna_ahead_m=antenna_ahead_m)
        self.track = LiveTrack()
        self.counts = MapCounts()
        self._track_lock = threading.Lock()
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []

    def _note(self, message: str) -> None:
        self.counts.errors = (self.counts.errors + [message])[-20:]

    def pose(self, now_s: float) -> Pose | None:
        """The filter's pose while the receiver's fix is fresh (its own max_age_s)."""
        if self.gnss.current_fix() is None:
            return None
        with self._track_lock:
            p = self.track.pose()
        return None if p is None else Pose(now_s, *p)

    def _gnss_loop(self) -> None:
        while not self._stop.is_set():
            try:
                fixes = self.gnss.poll()
            except ConnectionError as exc:
                self._note(str(exc))
                self._stop.wait(1.0)
                continue
            with self._track_lock:
                for f in fixes:
                    self.track.push(f)
            self.counts.gnss_fixes += len(fixes)

    def step(self, now_s: float) -> None:
        """One write: the geometry at the filtered pose, or nothing without one."""
        pose = self.pose(now_s)
        with self._track_lock:
            speed = self.track.speed_mps if pose is not None else 0.0
        try:
            written = self.feed.push(pose, speed if math.isfinite(speed) else 0.0, now_s)
        except Exception as exc:  # the PLC link is down or busy: the PLC falls back to optical
            self.counts.skipped_no_link += 1
            self._note(f"map feed: {exc}")
            self.feed.reconfigure()
            return
        if written is None:
            self.counts.no_pose += 1
        else:
            self.counts.written += 1

    def _feed_loop(self) -> None:
        while not self._stop.is_set():
            t0 = time.monotonic()
            self.step(t0)
            self._stop.wait(max(0.0, PUSH_PERIOD_S - (time.monotonic() - t0)))

    def start(self) -> "MapSensors":
        for loop in (self._gnss_loop, self._feed_loop):
            t = threading.Thread(target=loop, name=f"gateway-map-{loop.__name__}", daemon=True)
            t.start()
            self._threads.append(t)
        return self

    def stop(self) -> None:
        self._stop.set()
        for t in self._threads:
            t.join(3)
        self.gnss.close()
