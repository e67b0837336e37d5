"""The logbook: the PLC's flow records and the gaps in them, in SQLite.
A record already stored is never duplicated (its sequence number is the
key), so a reader that restarts after a crash simply carries on."""
from __future__ import annotations

import sqlite3
import time
from dataclasses import astuple, fields
from pathlib import Path

from gateway.plc.flowlog import FlowRecord, Gap

SCHEMA = """
CREATE TABLE IF NOT EXISTS flow_log (
  plc_run INTEGER NOT NULL, seq INTEGER NOT NULL, time_ms INTEGER, flow_lph REAL, pressure_bar REAL,
  left_l REAL, right_l REAL, valves INTEGER, mode INTEGER, alarms INTEGER,
  PRIMARY KEY (plc_run, seq));
CREATE TABLE IF NOT EXISTS flow_gaps (
  plc_run INTEGER NOT NULL, first_missing INTEGER NOT NULL, last_missing INTEGER NOT NULL, noticed_at REAL,
  PRIMARY KEY (plc_run, first_missing));
"""
COLUMNS = [f.name for f in fields(FlowRecord)]


class Logbook:
    def __init__(self, path: Path | str):
        self.db = sqlite3.connect(str(path))
        self.db.executescript(SCHEMA)
        self.plc_run = 1

    def add(self, records: list[FlowRecord], gaps: list[Gap]) -> None:
        with self.db:
            self.db.executemany(
                f"INSERT OR IGNORE INTO flow_log (plc_run, {', '.join(COLUMNS)}) VALUES (?{', ?' * len(COLUMNS)})",
                [(self.plc_run, *astuple(r)) for r in records])
            # a gap that grew while the reader caught up replaces its first report
            self.db.executemany("INSERT OR REPLACE INTO flow_gaps VALUES (?, ?, ?, ?)",
                                [(self.plc_run, g.first_missing, g.last_missing, time.time()) for g in gaps])

    def last_seq(self) -> int:
        row = self.db.execute("SELECT MAX(seq) FROM flow_log WHERE plc_run = ?", (self.plc_run,)).fetchone()
        return int(row[0] or 0)

    def records(self) -> list[FlowRecord]:
        rows = self.db.execute(f"SELECT {', '.join(COLUMNS)} FROM flow_log WHERE plc_run = ? ORDER BY seq",
                               (self.plc_run,))
        return [FlowRecord(*r) for r in rows]

    def gaps(self) -> list[Gap]:
        rows = self.db.execute("SELECT first_missing, last_missing FROM flow_gaps WHERE plc_run = ? ORDER BY 1",
                               (self.plc_run,))
        return [Gap(*r) for r in rows]

    def close(self) -> None:
        self.db.close()
