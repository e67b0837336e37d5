"""The logbook: the PLC's flow records and the gaps in them, and what people asked of the
sprayer, in SQLite.
A record already stored is never duplicated (its sequence number is the
key within one PLC run), so a reader that restarts after a crash simply
carries on; when the PLC itself restarted (its numbering began again) the
records go to a new plc_run instead of being dropped as duplicates.
Every command, login and account change, accepted or refused, is a row of
`commands`: when, who (and in which role, from which address), what, and why
it was refused.
With a FarmRecorder (the farm link), each stored record and command also goes into the outbox
in the same transaction (gateway/farmlink/)."""
from __future__ import annotations

import json
import sqlite3
import time
from dataclasses import astuple, dataclass, fields
from pathlib import Path

from gateway.farmlink.outbox import Outbox
from gateway.farmlink.recorder import FarmRecorder
from gateway.plc.flowlog import FlowRecord, Gap

SCHEMA = """
CREATE TABLE IF NOT EXISTS flow_log (
  plc_run INTEGER NOT NULL, seq INTEGER NOT NULL, time_ms INTEGER, flow_lph REAL, pressure_bar REAL,
  left_l REAL, right_l REAL, valves INTEGER, mode INTEGER, alarms INTEGER, received_at REAL,
  PRIMARY KEY (plc_run, seq));
CREATE TABLE IF NOT EXISTS flow_gaps (
  plc_run INTEGER NOT NULL, first_missing INTEGER NOT NULL, last_missing INTEGER NOT NULL, noticed_at REAL,
  PRIMARY KEY (plc_run, first_missing));
CREATE TABLE IF NOT EXISTS commands (
  id INTEGER PRIMARY KEY AUTOINCREMENT, at REAL NOT NULL, user TEXT, role TEXT, client TEXT,
  action TEXT NOT NULL, detail TEXT, accepted INTEGER NOT NULL, reason TEXT);
"""
COLUMNS = [f.name for f in fields(FlowRecord)]


@dataclass(frozen=True)
class CommandEntry:
    """One thing a person asked: `user` None when nobody was logged in; `detail` as it was asked
    (passwords left out by the caller); `reason` why it was refused, None when accepted."""
    id: int
    at: float
    user: str | None
    role: str | None
    client: str | None
    action: str
    detail: object
    accepted: bool
    reason: str | None


class Logbook:
    def __init__(self, path: Path | str, farm: FarmRecorder | None = None):
        self.db = sqlite3.connect(str(path))
        self.db.executescript(SCHEMA)
        self.farm = farm
        self.outbox = Outbox(self.db) if farm is not None else None
        row = self.db.execute("SELECT MAX(r) FROM (SELECT MAX(plc_run) AS r FROM flow_log "
                              "UNION ALL SELECT MAX(plc_run) FROM flow_gaps)").fetchone()
        self.plc_run = int(row[0] or 1)

    def new_run(self) -> None:
        """The PLC restarted: what comes now is another run of its numbering."""
        if self.last_seq() or self.gaps():
            self.plc_run += 1

    def add(self, records: list[FlowRecord], gaps: list[Gap], received_at: float | None = None) -> None:
        at = time.time() if received_at is None else received_at
        with self.db:
            before = self._last_alarms() if self.farm is not None else 0
            insert = (f"INSERT OR IGNORE INTO flow_log (plc_run, {', '.join(COLUMNS)}, received_at) "
                      f"VALUES (?{', ?' * len(COLUMNS)}, ?)")
            new = [r for r in records if self.db.execute(insert, (self.plc_run, *astuple(r), at)).rowcount]
            if self.farm is not None and self.outbox is not None and new:
                self.farm.flow(self.outbox, self.plc_run, new, before, at)
            # a gap that grew while the reader caught up replaces its first report
            self.db.executemany("INSERT OR REPLACE INTO flow_gaps VALUES (?, ?, ?, ?)",
                                [(self.plc_run, g.first_missing, g.last_missing, time.time()) for g in gaps])

    def _last_alarms(self) -> int:
        """The alarm word of the newest stored record, of any run (0: none yet)."""
        row = self.db.execute("SELECT alarms FROM flow_log ORDER BY plc_run DESC, seq DESC LIMIT 1").fetchone()
        return int(row[0] or 0) if row is not None else 0

    def last_seq(self) -> int:
        row = self.db.execute("SELECT MAX(seq) FROM flow_log WHERE plc_run = ?", (self.plc_run,)).fetchone()
        return int(row[0] or 0)

    def resume_point(self) -> tuple[int, int, float] | None:
        """(seq, PLC time_ms, received_at) of the newest record of the current run."""
        row = self.db.execute("SELECT seq, time_ms, received_at FROM flow_log WHERE plc_run = ? "
                              "ORDER BY seq DESC LIMIT 1", (self.plc_run,)).fetchone()
        return None if row is None else (int(row[0]), int(row[1]), float(row[2]))

    def records(self) -> list[FlowRecord]:
        rows = self.db.execute(f"SELECT {', '.join(COLUMNS)} FROM flow_log WHERE plc_run = ? ORDER BY seq",
                               (self.plc_run,))
        return [FlowRecord(*r) for r in rows]

    def gaps(self) -> list[Gap]:
        rows = self.db.execute("SELECT first_missing, last_missing FROM flow_gaps WHERE plc_run = ? ORDER BY 1",
                               (self.plc_run,))
        return [Gap(*r) for r in rows]

    def add_command(self, action: str, detail: object, accepted: bool, reason: str | None = None, *,
                    user: str | None = None, role: str | None = None, client: str | None = None,
                    at: float | None = None) -> None:
        when = time.time() if at is None else at
        text = json.dumps(detail, default=repr)
        with self.db:
            cur = self.db.execute("INSERT INTO commands (at, user, role, client, action, detail, accepted, reason) "
                                  "VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
                                  (when, user, role, client, action, text, int(accepted), reason))
            if self.farm is not None and self.outbox is not None:
                assert cur.lastrowid is not None       # an INSERT into a rowid table always gives one
                self.farm.command(self.outbox, cur.lastrowid, when, user, role, client, action, json.loads(text),
                                  accepted, reason)

    def commands(self, since_id: int = 0) -> list[CommandEntry]:
        rows = self.db.execute("SELECT id, at, user, role, client, action, detail, accepted, reason FROM commands "
                               "WHERE id > ? ORDER BY id", (since_id,))
        return [CommandEntry(i, at, u, r, c, a, json.loads(d), bool(ok), why)
                for i, at, u, r, c, a, d, ok, why in rows]

    def close(self) -> None:
        self.db.close()
