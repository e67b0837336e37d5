"""Live NMEA from a u-blox receiver over a serial line, a pty or a socket (serial_for_url).

`poll()` reads what has arrived and returns the new fixes; `current_fix()` is the
newest fix only while it is fresh: a fix older than `max_age_s` (host clock, from
its arrival) is not a fix.
"""
from __future__ import annotations

import time
from typing import Callable, Iterator

import serial

from gateway.gnss.fix import DEFAULT_MAX_HDOP, Fix, FixAssembler, NmeaStats
from gateway.gnss.nmea import MAX_SENTENCE_CHARS

DEFAULT_BAUD = 38400  # u-blox M8/M9 factory rate is 9600 or 38400; set what the receiver uses
DEFAULT_MAX_AGE_S = 1.5


class NmeaSerialSource:
    def __init__(self, url: str, baudrate: int = DEFAULT_BAUD, timeout_s: float = 0.2,
                 max_hdop: float = DEFAULT_MAX_HDOP, max_age_s: float = DEFAULT_MAX_AGE_S,
                 clock: Callable[[], float] = time.monotonic):
        try:
            self._port = serial.serial_for_url(url, baudrate=baudrate, timeout=timeout_s)
        except (serial.SerialException, ValueError) as exc:
            raise ConnectionError(f"GNSS port {url}: {exc}") from exc
        self.url = url
        self.max_age_s = max_age_s
        self._clock = clock
        self._asm = FixAssembler(max_hdop=max_hdop)
        self._buf = b""
        self._last: Fix | None = None
        self._last_at = 0.0                 # clock time _last came (read only with _last)

    @property
    def stats(self) -> NmeaStats:
        return self._asm.stats

    def poll(self) -> list[Fix]:
        """Read for at most one timeout and return the fixes completed meanwhile."""
        try:
            chunk = self._port.read(max(1, self._port.in_waiting))
        except serial.SerialException as exc:
            raise ConnectionError(f"GNSS port {self.url}: {exc}") from exc
        self._buf += chunk
        fixes: list[Fix] = []
        while b"\n" in self._buf:
            line, self._buf = self._buf.split(b"\n", 1)
            if line.strip():
                fixes += self._asm.feed_line(line.decode("ascii", errors="replace"))
        if len(self._buf) > 4 * MAX_SENTENCE_CHARS:
            # No line end in sight: line noise, not a sentence.
            self._asm.stats.count("malformed")
            self._buf = b""
        if fixes:
            self._last, self._last_at = fixes[-1], self._clock()
        return fixes

    def fixes(self, duration_s: float | None = None, max_fixes: int | None = None) -> Iterator[Fix]:
        """Fixes as they arrive, until `duration_s` passes or `max_fixes` came."""
        end = None if duration_s is None else self._clock() + duration_s
        n = 0
        while (end is None or self._clock() < end) and (max_fixes is None or n < max_fixes):
            for fix in self.poll():
                yield fix
                n += 1
                if max_fixes is not None and n >= max_fixes:
                    return

    def current_fix(self) -> Fix | None:
        """The newest fix, or None when there is none or it is older than max_age_s."""
        if self._last is None or self._clock() - self._last_at > self.max_age_s:
            return None
        return self._last

    def close(self) -> None:
        self._port.close()

    def __enter__(self) -> "NmeaSerialSource":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
