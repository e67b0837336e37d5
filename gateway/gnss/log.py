"""Reader for a log of raw NMEA sentences, one a line (what a receiver sent, as recorded).

Text before the '$' of a line (a logger's time stamp) is ignored; undecodable bytes
make the sentence fail its checksum and it is dropped and counted.
"""
from __future__ import annotations

import datetime as dt
from dataclasses import dataclass
from pathlib import Path

from gateway.gnss.fix import DEFAULT_MAX_HDOP, Fix, FixAssembler, NmeaStats


@dataclass(frozen=True)
class NmeaLog:
    path: Path
    fixes: list[Fix]
    stats: NmeaStats


def read_nmea_log(path: str | Path, max_hdop: float = DEFAULT_MAX_HDOP,
                  date: dt.date | None = None) -> NmeaLog:
    """All valid fixes of an NMEA log; bad lines are counted in `stats`, not fatal."""
    path = Path(path)
    asm = FixAssembler(max_hdop=max_hdop, date=date)
    fixes: list[Fix] = []
    with path.open("r", encoding="ascii", errors="replace", newline="") as fh:
        for raw in fh:
            if not raw.strip():
                continue
            start = raw.find("$")
            fixes += asm.feed_line(raw[start:] if start >= 0 else raw)
    fixes += asm.flush()
    return NmeaLog(path=path, fixes=fixes, stats=asm.stats)
