"""The outbox: every message for the farm, in the gateway's own SQLite logbook.

A row is written in the same transaction as what it reports (a flow record, a command), so
nothing recorded is ever missing from it. `id` strictly increases (AUTOINCREMENT: never reused,
even after pruning) and with the file's epoch (32 hex, made once with the table) names a message
for the farm's ingest. `sent_at` stays NULL until the broker acknowledged the message (PUBACK);
unsent rows are sent in id order; sent rows are kept for a while, then pruned.
The file is switched to WAL so that the publisher's reads and acknowledgements do not hold up
the PLC thread's writes for longer than a commit.
"""
from __future__ import annotations

import json
import secrets
import sqlite3
import time
from dataclasses import dataclass
from typing import Any, Mapping

from gateway.farmlink.messages import message, topic

SCHEMA = """
CREATE TABLE IF NOT EXISTS farm_epoch (
  one INTEGER PRIMARY KEY CHECK (one = 1), epoch TEXT NOT NULL, created_at REAL NOT NULL);
CREATE TABLE IF NOT EXISTS farm_outbox (
  id INTEGER PRIMARY KEY AUTOINCREMENT, topic TEXT NOT NULL, payload TEXT NOT NULL, at REAL NOT NULL, sent_at REAL);
CREATE INDEX IF NOT EXISTS farm_outbox_unsent ON farm_outbox (id) WHERE sent_at IS NULL;
CREATE INDEX IF NOT EXISTS farm_outbox_sent ON farm_outbox (sent_at) WHERE sent_at IS NOT NULL;
"""


@dataclass(frozen=True)
class Row:
    id: int
    topic: str
    payload: bytes


class Outbox:
    """The outbox on one connection (the logbook's, or the publisher's own). put() joins the
    caller's transaction; the other writers commit their own."""

    def __init__(self, db: sqlite3.Connection):
        self.db = db
        if db.in_transaction:
            raise RuntimeError("Outbox: open it outside a transaction (its tables are made with a commit)")
        db.execute("PRAGMA journal_mode=WAL")
        db.executescript(SCHEMA)
        with db:
            db.execute("INSERT OR IGNORE INTO farm_epoch VALUES (1, ?, ?)", (secrets.token_hex(16), time.time()))
        self.epoch: str = db.execute("SELECT epoch FROM farm_epoch").fetchone()[0]

    def put(self, kind: str, sprayer: str, at: float, body: Mapping[str, Any]) -> int:
        """Append one message (in the caller's transaction); its outbox id."""
        cur = self.db.execute("INSERT INTO farm_outbox (topic, payload, at) VALUES (?, '', ?)",
                              (topic(sprayer, kind), at))
        oid = cur.lastrowid
        assert oid is not None                    # an INSERT into a rowid table always gives one
        doc = message(kind, sprayer, self.epoch, oid, at, body)
        self.db.execute("UPDATE farm_outbox SET payload = ? WHERE id = ?",
                        (json.dumps(doc, allow_nan=False, separators=(",", ":")), oid))
        return oid

    def unsent(self, after_id: int = 0, limit: int = 100) -> list[Row]:
        """The oldest unsent messages after `after_id`, in id order."""
        rows = self.db.execute("SELECT id, topic, payload FROM farm_outbox WHERE sent_at IS NULL AND id > ? "
                               "ORDER BY id LIMIT ?", (after_id, limit))
        return [Row(i, t, p.encode()) for i, t, p in rows]

    def mark_sent(self, ids: list[int], at: float | None = None) -> None:
        when = time.time() if at is None else at
        with self.db:
            self.db.executemany("UPDATE farm_outbox SET sent_at = ? WHERE id = ? AND sent_at IS NULL",
                                [(when, i) for i in ids])

    def backlog(self) -> int:
        return int(self.db.execute("SELECT COUNT(*) FROM farm_outbox WHERE sent_at IS NULL").fetchone()[0])

    def last_ack_at(self) -> float | None:
        row = self.db.execute("SELECT MAX(sent_at) FROM farm_outbox WHERE sent_at IS NOT NULL").fetchone()
        return None if row[0] is None else float(row[0])

    def prune(self, sent_before: float) -> int:
        """Forget messages acknowledged before `sent_before`; how many."""
        with self.db:
            cur = self.db.execute("DELETE FROM farm_outbox WHERE sent_at IS NOT NULL AND sent_at < ?", (sent_before,))
        return cur.rowcount
