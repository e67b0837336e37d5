"""Fix records and their assembly from the GGA, RMC and VTG sentences of one epoch.

A receiver sends several sentences per epoch (u-blox: RMC, VTG, GGA, ...). They
are joined by their UTC time (VTG has none and joins the open epoch). A joined
epoch becomes a Fix only if it is valid: GGA quality 1, 2, 4 or 5 (or a valid
RMC when no GGA came), RMC status A when an RMC came, and HDOP within limit.
Rejections are counted by reason, never silently dropped.
"""
from __future__ import annotations

import datetime as dt
import math
from collections import Counter
from collections.abc import Iterable
from dataclasses import dataclass, field

from gateway.gnss.nmea import Gga, NmeaError, Rmc, Sentence, Vtg, parse_sentence

# GGA quality: 1 GPS, 2 DGPS, 4 RTK fixed, 5 RTK float. 0 is no fix; 6 dead reckoning,
# 7 manual and 8 simulator are not measured positions.
USABLE_QUALITY = frozenset({1, 2, 4, 5})
DEFAULT_MAX_HDOP = 5.0
MAX_UNDATED_EPOCHS = 600  # a minute at 10 Hz waiting for a first RMC


@dataclass(frozen=True)
class Fix:
    """One valid GNSS position; t_s is UTC POSIX seconds."""

    t_s: float
    lat_deg: float
    lon_deg: float
    alt_m: float | None = None
    quality: int = 1
    num_sats: int | None = None
    hdop: float | None = None
    speed_mps: float | None = None
    course_deg: float | None = None
    sigma_m: float | None = None      # horizontal 1 sigma per axis, when the receiver reports it


@dataclass
class NmeaStats:
    """What happened to every line and epoch: parsed, dropped (by reason), fixes made."""

    lines: int = 0
    sentences: int = 0
    fixes: int = 0
    dropped: Counter = field(default_factory=Counter)

    def count(self, reason: str) -> None:
        self.dropped[reason] += 1

    def as_dict(self) -> dict:
        return {"lines": self.lines, "sentences": self.sentences, "fixes": self.fixes,
                "dropped": dict(sorted(self.dropped.items()))}


@dataclass
class _Epoch:
    time_of_day_s: float
    gga: Gga | None = None
    rmc: Rmc | None = None
    vtg: Vtg | None = None


class FixAssembler:
    """Feed parsed sentences in arrival order; get Fix records as epochs complete."""

    def __init__(self, max_hdop: float = DEFAULT_MAX_HDOP, date: dt.date | None = None):
        self.max_hdop = max_hdop
        self.stats = NmeaStats()
        self._date = date
        self._date_tod: float | None = None  # time of day of the RMC that gave _date
        self._open: _Epoch | None = None
        self._undated: list[_Epoch] = []

    def feed_line(self, line: str) -> list[Fix]:
        """Parse a raw line; a bad one is counted under its reason and yields nothing."""
        self.stats.lines += 1
        try:
            sentence = parse_sentence(line)
        except NmeaError as exc:
            self.stats.count(exc.reason)
            return []
        if sentence is None:
            self.stats.count("ignored_type")
            return []
        self.stats.sentences += 1
        return self.feed(sentence)

    def feed(self, s: Sentence) -> list[Fix]:
        out: list[Fix] = []
        if isinstance(s, Vtg):
            if self._open is None:
                self.stats.count("vtg_without_epoch")
            else:
                self._open.vtg = s
            return out
        if s.time_of_day_s is None:
            self.stats.count("no_time")
            return out
        if self._open is not None and self._open.time_of_day_s != s.time_of_day_s:
            out += self._close()
        if self._open is None:
            self._open = _Epoch(s.time_of_day_s)
        ep = self._open
        if isinstance(s, Gga):
            if ep.gga is not None:
                out += self._close()
                self._open = ep = _Epoch(s.time_of_day_s)
            ep.gga = s
        else:
            if ep.rmc is not None:
                out += self._close()
                self._open = ep = _Epoch(s.time_of_day_s)
            ep.rmc = s
            if s.date is not None:
                self._date, self._date_tod = s.date, s.time_of_day_s
        if ep.gga is not None and ep.rmc is not None and ep.vtg is not None:
            out += self._close()
        return out

    def flush(self) -> list[Fix]:
        """Close the open epoch; epochs still without a date are counted as such."""
        out = self._close()
        for _ in self._undated:
            self.stats.count("no_date")
        self._undated.clear()
        return out

    def _close(self) -> list[Fix]:
        ep, self._open = self._open, None
        if ep is None:
            return []
        if self._date is None:
            # GGA carries no date: hold the epoch until an RMC tells it (for a while).
            self._undated.append(ep)
            if len(self._undated) > MAX_UNDATED_EPOCHS:
                self._undated.pop(0)
                self.stats.count("no_date")
            return []
        out = []
        for pending in self._undated + [ep]:
            fix = self._to_fix(pending)
            if fix is not None:
                out.append(fix)
        self._undated.clear()
        return out

    def _day_of(self, ep: _Epoch) -> dt.date:
        """The epoch's own RMC date, else the last date seen, moved a day when the two
        times of day are more than 12 h apart (the epoch is across midnight from it)."""
        if ep.rmc is not None and ep.rmc.date is not None:
            return ep.rmc.date
        assert self._date is not None       # _close holds an epoch until a date is known
        if self._date_tod is None:
            return self._date
        if ep.time_of_day_s > self._date_tod + 43200.0:
            return self._date - dt.timedelta(days=1)
        if ep.time_of_day_s < self._date_tod - 43200.0:
            return self._date + dt.timedelta(days=1)
        return self._date

    def _to_fix(self, ep: _Epoch) -> Fix | None:
        gga, rmc, vtg = ep.gga, ep.rmc, ep.vtg
        if rmc is not None and not rmc.valid:
            self.stats.count("no_fix")  # status V: the receiver itself says the data are void
            return None
        if gga is not None:
            if gga.quality not in USABLE_QUALITY:
                self.stats.count("no_fix" if gga.quality == 0 else "unusable_quality")
                return None
            if gga.hdop is not None and not gga.hdop <= self.max_hdop:   # NaN too
                self.stats.count("high_hdop")
                return None
            lat, lon = gga.lat_deg, gga.lon_deg
        else:
            assert rmc is not None          # an epoch opens on a GGA or an RMC
            lat, lon = rmc.lat_deg, rmc.lon_deg
        if lat is None or lon is None:
            self.stats.count("no_position")
            return None
        if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):    # NaN too: sentences not from parse_sentence
            self.stats.count("out_of_range")
            return None
        day = self._day_of(ep)
        midnight = dt.datetime(day.year, day.month, day.day, tzinfo=dt.timezone.utc).timestamp()
        speed = course = None
        if vtg is not None and vtg.mode != "N":
            speed, course = vtg.speed_mps, vtg.course_deg
        if rmc is not None:
            speed = speed if speed is not None else rmc.speed_mps
            course = course if course is not None else rmc.course_deg
        if not all(v is None or math.isfinite(v) for v in (speed, course, gga.alt_m if gga else None)):
            self.stats.count("not_finite")
            return None
        self.stats.fixes += 1
        return Fix(
            t_s=midnight + ep.time_of_day_s,
            lat_deg=lat,
            lon_deg=lon,
            alt_m=gga.alt_m if gga else None,
            quality=gga.quality if gga else 1,
            num_sats=gga.num_sats if gga else None,
            hdop=gga.hdop if gga else None,
            speed_mps=speed,
            course_deg=course,
        )


def fixes_from_lines(lines: Iterable[str], max_hdop: float = DEFAULT_MAX_HDOP,
                     date: dt.date | None = None) -> tuple[list[Fix], NmeaStats]:
    """Every fix in an iterable of raw lines, with the statistics of what was dropped."""
    asm = FixAssembler(max_hdop=max_hdop, date=date)
    fixes: list[Fix] = []
    for line in lines:
        if line.strip():
            fixes += asm.feed_line(line)
    fixes += asm.flush()
    return fixes, asm.stats
