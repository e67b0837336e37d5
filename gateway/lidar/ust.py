"""Driver for the Hokuyo UST-10LX over Ethernet (SCIP 2.0, TCP port 10940 by default).

Handshake: QT (stop whatever the sensor was doing), VV and PP (identity and
scan geometry), BM (laser on). Then GD for one scan or MD for a stream. A
frame with a bad check code or cut short is skipped and counted; a lost
connection is re-opened (handshake and MD again) up to `reconnect_attempts`
times in a row. Everything that makes the link unusable is a
LidarConnectionError: a corrupt or impossible handshake, a frame that does not
end within `timeout_s` or `MAX_FRAME_BYTES`, `MAX_BAD_IN_A_ROW` unusable frames.
"""
from __future__ import annotations

import socket
import time
from dataclasses import dataclass
from typing import Iterator

import numpy as np

from gateway.lidar import scip
from gateway.lidar.scan import Scan

DEFAULT_PORT = 10940
MAX_FRAMES_BEFORE_ANSWER = 400   # stream frames still in flight after a command (10 s at 40 Hz)
MAX_FRAME_BYTES = 1 << 16        # a UST-10LX MD frame is 3.3 KB; without an end by then it is not SCIP
MAX_BAD_IN_A_ROW = 40            # corrupt or foreign frames in a row before the link is given up (1 s at 40 Hz)
MAX_STEPS = 9999                 # GD / MD carry the first and last step in 4 digits


class LidarConnectionError(ConnectionError):
    pass


@dataclass(frozen=True)
class SensorInfo:
    model: str
    dmin_mm: int
    dmax_mm: int
    ares: int          # steps in 360 deg
    amin: int          # first step measured
    amax: int          # last step measured
    afrt: int          # step straight ahead (the sensor's x axis)
    scan_rpm: int
    version: dict[str, str]

    def __post_init__(self) -> None:
        """Refuse a geometry no scan can be decoded with (it would divide by zero or give no beams)."""
        if self.ares <= 0:
            raise ValueError(f"ARES {self.ares}: steps in 360 deg must be positive")
        if not 0 <= self.amin <= self.amax <= min(self.ares - 1, MAX_STEPS):
            raise ValueError(f"AMIN {self.amin} .. AMAX {self.amax}: need 0 <= AMIN <= AMAX < "
                             f"ARES {self.ares} (and <= {MAX_STEPS})")
        if not 0 <= self.afrt < self.ares:
            raise ValueError(f"AFRT {self.afrt}: outside 0 .. ARES {self.ares}")
        if not 0 <= self.dmin_mm < self.dmax_mm:
            raise ValueError(f"DMIN {self.dmin_mm} .. DMAX {self.dmax_mm}: need 0 <= DMIN < DMAX")
        if self.scan_rpm <= 0:
            raise ValueError(f"SCAN {self.scan_rpm}: the scan rate must be positive")

    @property
    def beams(self) -> int:
        return self.amax - self.amin + 1

    @property
    def angle_increment(self) -> float:
        return 2.0 * np.pi / self.ares

    @property
    def angle_min(self) -> float:
        return (self.amin - self.afrt) * self.angle_increment

    @property
    def rate_hz(self) -> float:
        return self.scan_rpm / 60.0


class UstLidar:
    """A UST-series sensor (or anything speaking its SCIP 2.0) at host:port."""

    def __init__(self, host: str = "192.168.0.10", port: int = DEFAULT_PORT, timeout_s: float = 2.0,
                 reconnect_attempts: int = 5, reconnect_delay_s: float = 0.2):
        self.host, self.port = host, port
        self.timeout_s = timeout_s
        self.reconnect_attempts = reconnect_attempts
        self.reconnect_delay_s = reconnect_delay_s
        self.sock: socket.socket | None = None
        self.buf = bytearray()
        self._searched = 0          # bytes of buf already searched for a frame's end
        self.info: SensorInfo | None = None
        self.skipped = 0            # corrupt frames skipped
        self.reconnects = 0
        self.problems: list[str] = []
        self._wrap = 0
        self._last_ts = -1
        self._offset: float | None = None

    # ScanSource interface
    @property
    def beams(self) -> int:
        return self._need_info().beams

    @property
    def angle_min(self) -> float:
        return self._need_info().angle_min

    @property
    def angle_increment(self) -> float:
        return self._need_info().angle_increment

    def __iter__(self) -> Iterator[Scan]:
        return self.stream()

    # connection
    def connect(self) -> SensorInfo:
        self.close()
        try:
            self.sock = socket.create_connection((self.host, self.port), timeout=self.timeout_s)
        except OSError as e:
            raise LidarConnectionError(f"LiDAR at {self.host}:{self.port}: cannot connect ({e})") from e
        try:
            return self._handshake()
        except LidarConnectionError:
            self.close()      # never stream on a link whose handshake failed
            raise
        except OSError as e:
            self.close()
            raise LidarConnectionError(f"LiDAR at {self.host}:{self.port}: handshake failed ({e})") from e

    def _handshake(self) -> SensorInfo:
        self.buf.clear()
        self._searched = 0
        self._offset = None
        self._request("QT")
        version = self._info("VV")
        pp = self._info("PP")
        try:
            dmin, dmax, ares, amin, amax, afrt, scan = (int(pp[k]) for k in ("DMIN", "DMAX", "ARES", "AMIN", "AMAX",
                                                                             "AFRT", "SCAN"))
        except KeyError as e:
            raise LidarConnectionError(f"LiDAR at {self.host}:{self.port}: PP answer lacks {e}") from e
        except ValueError as e:
            raise LidarConnectionError(f"LiDAR at {self.host}:{self.port}: PP answer: {e}") from e
        try:
            self.info = SensorInfo(pp.get("MODL", "?"), dmin, dmax, ares, amin, amax, afrt, scan, version)
        except ValueError as e:
            raise LidarConnectionError(f"LiDAR at {self.host}:{self.port}: PP geometry refused: {e}") from e
        self._request("BM", ok=("00", "02"))
        return self.info

    def close(self) -> None:
        if self.sock is not None:
            try:
                self.sock.sendall(b"QT\n")
            except OSError:
                pass
            self.sock.close()
            self.sock = None

    def __enter__(self) -> "UstLidar":
        self.connect()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # measurements
    def get_scan(self) -> Scan:
        """One scan with GD (the laser must be on: connect() does that)."""
        info = self._need_info()
        cmd = f"GD{info.amin:04d}{info.amax:04d}01"
        self._request("BM", ok=("00", "02"))     # after a stream's QT the laser is off
        for _ in range(MAX_BAD_IN_A_ROW):
            resp = self._request(cmd, ok=("00",))
            try:
                return self._scan(resp)
            except scip.ScipError as e:
                self._skip(f"GD: {e}")
        raise LidarConnectionError(f"LiDAR at {self.host}:{self.port}: {MAX_BAD_IN_A_ROW} GD answers in a row "
                                   f"were corrupt, last: {self.problems[-1] if self.problems else '?'}")

    def stream(self, scans: int = 0) -> Iterator[Scan]:
        """Scans from MD; `scans` = 0 streams until the caller stops. Survives lost connections."""
        if self.info is None:
            self.connect()
        got, failures = 0, 0
        while scans == 0 or got < scans:
            try:
                for scan in self._md():
                    got += 1
                    failures = 0
                    yield scan
                    if scans and got >= scans:
                        break
            except (OSError, LidarConnectionError) as e:
                failures += 1
                if failures > self.reconnect_attempts:
                    raise LidarConnectionError(
                        f"LiDAR at {self.host}:{self.port}: lost after {failures - 1} reconnect(s): {e}") from e
                time.sleep(self.reconnect_delay_s)
                try:
                    self.connect()
                    self.reconnects += 1
                except LidarConnectionError:
                    continue
        self._request("QT")

    def _md(self) -> Iterator[Scan]:
        """Endless MD stream (count 00); the caller stops it with QT."""
        info = self._need_info()
        cmd = f"MD{info.amin:04d}{info.amax:04d}01000"
        self._request(cmd, ok=("00",))
        prefix = cmd[:-2]
        bad, why = 0, ""
        while True:
            if bad >= MAX_BAD_IN_A_ROW:
                raise LidarConnectionError(f"LiDAR at {self.host}:{self.port}: {bad} MD frames in a row "
                                           f"corrupt or not MD data, last: {why}")
            raw = self._next_frame()
            try:
                resp = scip.parse_frame(raw)
                if not resp.echo.startswith(prefix):
                    bad, why = bad + 1, f"answer to {resp.echo[:20]!r}"   # a late answer to something else
                    continue
                if resp.status != scip.STATUS_STREAMING:
                    raise scip.ScipError(f"MD stream status {resp.status!r}")
                scan = self._scan(resp)
            except scip.ScipError as e:
                bad, why = bad + 1, f"MD: {e}"
                self._skip(why)
                continue
            bad = 0
            yield scan

    # internals
    def _need_info(self) -> SensorInfo:
        if self.info is None:
            raise LidarConnectionError("LiDAR not connected: call connect() first")
        return self.info

    def _skip(self, why: str) -> None:
        self.skipped += 1
        if len(self.problems) < 20:
            self.problems.append(why)

    def _scan(self, resp: scip.Response) -> Scan:
        info = self._need_info()
        ts, mm = scip.parse_measurement(resp, info.beams)
        r = mm.astype(np.float32) / np.float32(1000.0)
        r[(mm < info.dmin_mm) | (mm > info.dmax_mm)] = 0.0    # error codes and no echo
        return Scan(self._host_time(ts), r)

    def _host_time(self, ts_ms: int) -> float:
        """Sensor time (24-bit ms, wraps every 4.66 h) on the host clock, offset fixed at the first scan."""
        if self._last_ts >= 0 and ts_ms < self._last_ts - (1 << 23):
            self._wrap += 1 << 24
        self._last_ts = ts_ms
        t = (ts_ms + self._wrap) / 1000.0
        if self._offset is None:
            self._offset = time.time() - t
        return t + self._offset

    def _send(self, line: str) -> None:
        if self.sock is None:
            raise LidarConnectionError("LiDAR not connected")
        self.sock.sendall(line.encode("ascii") + b"\n")

    def _next_frame(self) -> bytes:
        """The next frame, which must end (LF LF) within timeout_s and MAX_FRAME_BYTES."""
        assert self.sock is not None
        deadline = time.monotonic() + self.timeout_s
        while True:
            # search only the new bytes (one back: the LF LF may straddle two reads)
            end = self.buf.find(b"\n\n", max(0, self._searched - 1))
            if end >= 0:
                raw = bytes(self.buf[:end])
                del self.buf[:end + 2]
                self._searched = 0
                return raw
            self._searched = len(self.buf)
            if len(self.buf) > MAX_FRAME_BYTES:
                raise LidarConnectionError(f"LiDAR at {self.host}:{self.port}: {len(self.buf)} bytes without "
                                           f"the end of a frame (limit {MAX_FRAME_BYTES}): not SCIP")
            left = deadline - time.monotonic()
            if left <= 0:
                raise LidarConnectionError(f"LiDAR at {self.host}:{self.port}: no complete frame in "
                                           f"{self.timeout_s} s ({len(self.buf)} bytes of one pending)")
            self.sock.settimeout(left)
            try:
                data = self.sock.recv(65536)
            except socket.timeout as e:
                raise LidarConnectionError(f"LiDAR at {self.host}:{self.port}: no complete frame in "
                                           f"{self.timeout_s} s ({len(self.buf)} bytes of one pending)") from e
            if not data:
                raise LidarConnectionError(f"LiDAR at {self.host}:{self.port}: connection closed")
            self.buf += data

    def _info(self, cmd: str) -> dict[str, str]:
        """A VV / PP answer as key -> value; a corrupt one fails the handshake (stream() reconnects)."""
        try:
            return scip.parse_info(self._request(cmd, ok=("00",)))
        except scip.ScipError as e:
            raise LidarConnectionError(f"LiDAR at {self.host}:{self.port}: {cmd} answer: {e}") from e

    def _request(self, cmd: str, ok: tuple[str, ...] | None = None) -> scip.Response:
        self._send(cmd)
        for _ in range(MAX_FRAMES_BEFORE_ANSWER):
            raw = self._next_frame()
            try:
                resp = scip.parse_frame(raw)
            except scip.ScipError as e:
                self._skip(f"{cmd}: {e}")
                continue
            if resp.echo != cmd:
                continue     # stream data still in flight, or an answer to an earlier command
            if ok is not None and resp.status not in ok:
                raise LidarConnectionError(f"LiDAR at {self.host}:{self.port}: {cmd} answered status {resp.status}")
            return resp
        raise LidarConnectionError(f"LiDAR at {self.host}:{self.port}: no answer to {cmd} "
                                   f"in {MAX_FRAMES_BEFORE_ANSWER} frames")
