"""Reads the PLC's flow log through its exchange-map window: asks for each
record it has not seen, and when the PLC's ring has overwritten records the
reader missed (a long disconnection), reports the gap instead of inventing
them. The PLC answers a request within a scan; the reader waits for the
window to carry the sequence number it asked for."""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

from gateway.plc.link import PlcLink, PlcLinkError

VALID, GONE, FUTURE = 1, 2, 3
# one contiguous block of the map (%MD22-%MD33): read in one request, never torn across scans
WINDOW = ("log_head_seq", "log_oldest_seq", "log_win_seq", "log_win_status", "log_win_time_ms",
          "log_win_flow_lph", "log_win_pressure_bar", "log_win_left_l", "log_win_right_l",
          "log_win_valves", "log_win_mode", "log_win_alarms")


@dataclass(frozen=True)
class FlowRecord:
    seq: int
    time_ms: int          # PLC uptime at the record
    flow_lph: float
    pressure_bar: float
    left_l: float         # litres sprayed on the left since the PLC started
    right_l: float
    valves: int           # bits 0-4 left, 8-12 right, 15 main valve
    mode: int
    alarms: int


@dataclass(frozen=True)
class Gap:
    first_missing: int
    last_missing: int


# how far the PLC's uptime may fall behind the wall clock before a resumed
# reader decides the PLC restarted (a log period, request time, clock drift)
RESTART_SLACK_MS = 6000


class FlowLogReader:
    """step() makes one exchange with the PLC and never waits, so it can run in a
    loop that also scans the PLC; poll() repeats it until the reader has caught up.

    resume = (seq, time_ms, received_at) of the newest record already stored
    (Logbook.resume_point()). The reader then first checks the PLC is still in
    the same run: a PLC whose newest record is older than that one, or whose
    uptime has not moved on with the wall clock since it was received,
    restarted meanwhile; on_restart() is called and reading begins at 1."""

    def __init__(self, link: PlcLink, last_seq: int = 0, answer_timeout_s: float = 1.0,
                 resume: tuple[int, int, float] | None = None, on_restart: Callable[[], object] | None = None,
                 clock: Callable[[], float] = time.time):
        self.link = link
        self.last_seq = resume[0] if resume else last_seq   # newest record already stored
        self.pending: int | None = None   # request written, answer not yet seen
        self.answer_timeout_s = answer_timeout_s
        self.head = 0
        self.last_gap: Gap | None = None
        self.resume, self.on_restart, self.clock = resume, on_restart, clock
        self.verifying: int | None = None  # the head record asked for to check the run
        self.restarts = 0

    def _restarted(self) -> None:
        self.restarts += 1
        self.last_seq = 0
        self.resume = None
        if self.on_restart is not None:
            self.on_restart()

    def _verify(self, w: dict) -> bool:
        """The same-run check of a resumed reader; True once it is done."""
        assert self.resume is not None      # only a resumed reader verifies
        seq, time_ms, received_at = self.resume
        head = w["log_head_seq"]
        if self.verifying is None:
            if head < seq:
                self._restarted()
                return True
            self.link.write({"log_req_seq": head})
            self.verifying = head
            return False
        if w["log_win_seq"] != self.verifying or w["log_win_status"] == 0:
            return False
        expected = time_ms + (self.clock() - received_at) * 1000.0 - RESTART_SLACK_MS
        if w["log_win_status"] == VALID and w["log_win_time_ms"] < expected:
            self._restarted()
        self.resume = self.verifying = None
        return True

    def _gap(self, first: int, last: int, gaps: list[Gap]) -> None:
        """Report a gap; one that continues the previous gap (the ring moved on while we
        caught up) is reported as the previous one grown, under the same first_missing."""
        if self.last_gap is not None and first == self.last_gap.last_missing + 1:
            first = self.last_gap.first_missing
            if gaps and gaps[-1].first_missing == first:
                gaps.pop()
        self.last_gap = Gap(first, last)
        gaps.append(self.last_gap)

    def _ask(self, w: dict, gaps: list[Gap]) -> None:
        head, oldest = w["log_head_seq"], w["log_oldest_seq"]
        if head < self.last_seq:              # the PLC restarted: its sequence began again
            self.last_seq = 0
        seq = self.last_seq + 1
        if seq > head:
            return
        if seq < oldest:                      # overwritten before we could read them
            self._gap(seq, oldest - 1, gaps)
            self.last_seq = oldest - 1
            seq = oldest
        self.link.write({"log_req_seq": seq})
        self.pending = seq

    def step(self) -> tuple[list[FlowRecord], list[Gap]]:
        records: list[FlowRecord] = []
        gaps: list[Gap] = []
        w = self.link.read(WINDOW)
        self.head = w["log_head_seq"]
        if self.resume is not None and not self._verify(w):
            return records, gaps
        seq = self.pending
        if seq is not None:
            if w["log_win_seq"] != seq or w["log_win_status"] == 0:
                return records, gaps          # the PLC has not scanned since we asked
            self.pending = None
            if w["log_win_status"] == VALID:
                records.append(FlowRecord(w["log_win_seq"], w["log_win_time_ms"], w["log_win_flow_lph"],
                                          w["log_win_pressure_bar"], w["log_win_left_l"], w["log_win_right_l"],
                                          w["log_win_valves"], w["log_win_mode"], w["log_win_alarms"]))
                self.last_seq = seq
            elif w["log_win_status"] == GONE:  # overwritten while we asked
                self._gap(seq, w["log_oldest_seq"] - 1, gaps)
                self.last_seq = w["log_oldest_seq"] - 1
        self._ask(w, gaps)
        return records, gaps

    def caught_up(self) -> bool:
        return self.resume is None and self.pending is None and self.last_seq >= self.head

    def poll(self) -> tuple[list[FlowRecord], list[Gap]]:
        """Everything new since the last poll (blocking: the PLC scans meanwhile)."""
        records: list[FlowRecord] = []
        gaps: list[Gap] = []
        deadline = time.monotonic() + self.answer_timeout_s
        while True:
            r, g = self.step()
            records += r
            for gap in g:                     # a grown gap replaces its earlier form
                gaps = [x for x in gaps if x.first_missing != gap.first_missing] + [gap]
            if r or g:
                deadline = time.monotonic() + self.answer_timeout_s
            if self.caught_up():
                return records, gaps
            if time.monotonic() > deadline:
                raise PlcLinkError(f"PLC did not answer flow-log request {self.pending} "
                                   f"within {self.answer_timeout_s} s")
            time.sleep(0.002)
