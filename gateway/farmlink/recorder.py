"""What the gateway records for the farm, put into the outbox inside the logbook's own transactions:
each flow record the logbook stores, the alarms its alarm word raised and cleared, each row of the
command log, the status at a low rate, and whatever else a caller hands over (as-applied passes,
survey tree maps). It knows the sprayer's id and its current job (shared by every thread:
the PLC thread's logbook, the HTTP threads', the publisher's)."""
from __future__ import annotations

import json
import sqlite3
import threading
import time
from typing import Any, Mapping, Sequence

from gateway.farmlink.alarmtext import alarm_text
from gateway.farmlink.messages import (Job, alarm_body, alarm_changes, check_sprayer_id, command_body, flow_body,
                                       status_body)
from gateway.farmlink.outbox import Outbox
from gateway.plc.flowlog import FlowRecord

JOB_ACTION = "job"            # the command log's action for a change of job


class FarmRecorder:
    def __init__(self, sprayer: str, alarm_bits: Mapping[str, int], job: Job = Job()):
        self.sprayer = check_sprayer_id(sprayer)
        self.alarm_bits = dict(alarm_bits)
        self._job = job
        self._lock = threading.Lock()

    @property
    def job(self) -> Job:
        with self._lock:
            return self._job

    def set_job(self, job: Job) -> None:
        with self._lock:
            self._job = job

    def flow(self, outbox: Outbox, plc_run: int, records: Sequence[FlowRecord], alarms_before: int,
             at: float) -> None:
        """New flow records (each stored just now, in this transaction) and the alarm changes they show;
        alarms_before is the alarm word of the newest record stored before them (0: none)."""
        job = self.job
        word = alarms_before
        for r in records:
            outbox.put("flow", self.sprayer, at, flow_body(plc_run, r, job))
            for name, raised in alarm_changes(word, int(r.alarms), self.alarm_bits):
                outbox.put("alarm", self.sprayer, at, alarm_body(plc_run, name, raised, alarm_text(name)))
            word = int(r.alarms)

    def command(self, outbox: Outbox, command_id: int, at: float, user: str | None, role: str | None,
                client: str | None, action: str, detail: object, accepted: bool, reason: str | None) -> None:
        outbox.put("command", self.sprayer, at, command_body(command_id, user, role, client, action, detail,
                                                             accepted, reason))

    def status(self, outbox: Outbox, status: Mapping[str, Any], at: float | None = None) -> int:
        """One status message in its own transaction; its outbox id."""
        with outbox.db:
            return outbox.put("status", self.sprayer, time.time() if at is None else at,
                              status_body(status, self.job))

    def record(self, outbox: Outbox, kind: str, body: Mapping[str, Any], at: float | None = None) -> int:
        """Any other message (asapplied, treemap) in its own transaction; its outbox id."""
        with outbox.db:
            return outbox.put(kind, self.sprayer, time.time() if at is None else at, body)


def last_job(db: sqlite3.Connection) -> Job | None:
    """The job of the newest accepted job command in the command log (None: never set)."""
    row = db.execute("SELECT detail FROM commands WHERE action = ? AND accepted = 1 ORDER BY id DESC LIMIT 1",
                     (JOB_ACTION,)).fetchone()
    if row is None:
        return None
    detail = json.loads(row[0])
    return Job(detail.get("block"), detail.get("product")) if isinstance(detail, dict) else None


def parse_job(body: object) -> Job:
    """{"block": ..., "product": ...} (either may be null or left out: none) as a Job; ValueError says why not."""
    if not isinstance(body, dict):
        raise ValueError("job: a JSON object with block and product")
    unknown = [k for k in body if k not in ("block", "product")]
    if unknown:
        raise ValueError(f"job: unknown field {unknown[0]!r} (known: block, product)")
    for key in ("block", "product"):
        v = body.get(key)
        if v is not None and (not isinstance(v, str) or not 1 <= len(v.strip()) <= 128):
            raise ValueError(f"job.{key}: {v!r} is not a name of 1 to 128 characters (or null: none)")
    return Job(body.get("block") and body["block"].strip(), body.get("product") and body["product"].strip())
