"""The farm server under load, for real: simulated sprayers publish through the gateway's own farm
link (gateway/farmlink/: logbook outbox, paho publisher) to Mosquitto, into the farm's ingest
(`sprayer farm ingest`, its own process) and PostgreSQL + PostGIS, all on loopback.

    .venv/bin/python bench/bench_farm.py                      # both parts below, the issue's figures
    .venv/bin/python bench/bench_farm.py --part load --minutes 1 --sprayers 10
    .venv/bin/python bench/bench_farm.py --part season --records 1000000

Part "load": N sprayers at their real rates (a flow-log record every LOG_PERIOD_MS of the PLC
program, the status every 10 s, alarms raised and cleared, a command per pass, an as-applied record
per pass, a survey tree map per sprayer), each through a link that can be cut (farm/linkcut.py). On
the way the broker is killed (SIGKILL by default, as the issue asks; --broker-signal term for the
SIGTERM of a restart) and started again, and every link is cut for 60 s (all at once, or --cut staggered).
Prints records sent / stored, lost, doubled, the delay from `at` to the ingest's commit (over the
messages recorded while their link and the broker were up and no replay of theirs was under way;
and over all), and how long the replay took after the link (and the broker) came back.

Part "season": about 10 million flow records of 50 sprayers loaded straight into the ingest's
tables (COPY, the rollup kept by the ingest's own trigger), then the per-block litres query
(farm.queries.litres_per_block) timed over repeated runs.
"""
from __future__ import annotations

import argparse
import heapq
import math
import os
import random
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections import Counter, defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator, Sequence

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import psycopg  # noqa: E402

from farm.linkcut import LinkCut  # noqa: E402
from farm.services import Mosquitto, Postgres  # noqa: E402

KINDS = ("status", "flow", "alarm", "command", "asapplied", "treemap")
# kind -> the ingest's table; every one carries the message's (sprayer, epoch, id), `at`, ingested_at
TABLES = {"status": "status", "flow": "flow", "alarm": "alarms", "command": "commands",
          "asapplied": "passes", "treemap": "surveys"}

# the sprayer's work, at its real pace
SPEED_MPS = 1.6                # 5.8 km/h along the row
ROW_LENGTH_M = 200.0
TURN_S = 20.0                  # headland turn: main valve shut
TREE_SPACING_M = 1.5
ROW_SPACING_M = 4.0
SIDE_LPH = 300.0               # each side's flow while spraying
PRESSURE_BAR = 6.0
ALARM_AT_S, ALARM_FOR_S = 30.0, 3.0   # a pressure dip once a pass
SURVEY_ROWS = 4
BASE_LAT, BASE_LON = 46.50, 11.35     # an orchard valley
M_PER_DEG_LAT = 111_320.0


def log_period_s() -> float:
    """The PLC program's flow-log period (plc/lib/sprayer.st, LOG_PERIOD_MS)."""
    text = (ROOT / "plc" / "lib" / "sprayer.st").read_text()
    m = re.search(r"LOG_PERIOD_MS\s*:\s*UDINT\s*:=\s*(\d+)", text)
    if m is None:
        raise RuntimeError("plc/lib/sprayer.st: LOG_PERIOD_MS not found")
    return int(m.group(1)) / 1000.0


def percentiles(values: Sequence[float], ps: Sequence[float] = (50, 95, 99)) -> list[float]:
    if len(values) == 0:
        return [math.nan for _ in ps]
    return [float(v) for v in np.percentile(np.asarray(values, dtype=float), ps)]


# ------------------------------------------------------------------ the plan of a run

@dataclass(frozen=True)
class Plan:
    sprayers: int = 50
    duration_s: float = 300.0
    faults: bool = True
    broker_at_s: float = 60.0
    broker_down_s: float = 5.0
    broker_signal: str = "kill"        # kill | term
    cut_at_s: float = 120.0
    cut_s: float = 60.0
    cut_mode: str = "all"              # all | staggered
    drain_timeout_s: float = 180.0

    @staticmethod
    def scaled(sprayers: int, minutes: float, **kw: Any) -> "Plan":
        """The faults placed as in the 5-minute run (broker at 1/5, links at 2/5), the cut no longer
        than a fifth of the run, so a shorter run still has a quiet start and a quiet end."""
        d = minutes * 60.0
        base: dict[str, Any] = {"broker_at_s": 0.2 * d, "cut_at_s": 0.4 * d, "cut_s": min(60.0, 0.2 * d),
                "broker_down_s": min(5.0, 0.05 * d)}
        base.update({k: v for k, v in kw.items() if v is not None})
        return Plan(sprayers=sprayers, duration_s=d, **base)

    def cut_start(self, i: int) -> float:
        if self.cut_mode == "staggered":
            return self.cut_at_s + i * self.cut_s / max(1, self.sprayers)
        return self.cut_at_s

    def describe(self) -> str:
        if not self.faults:
            return "no faults"
        sig = "SIGTERM" if self.broker_signal == "term" else "SIGKILL"
        cut = (f"all at once at {self.cut_at_s:.0f} s" if self.cut_mode == "all" else
               f"staggered from {self.cut_at_s:.0f} s to {self.cut_start(self.sprayers - 1):.0f} s")
        return (f"broker stopped ({sig}) at {self.broker_at_s:.0f} s for {self.broker_down_s:.0f} s; "
                f"every link cut for {self.cut_s:.0f} s, {cut}")


# ------------------------------------------------------------------ one simulated sprayer

class SimSprayer:
    """A gateway reduced to what the farm link sees: its logbook (with the outbox), the recorder,
    the publisher, and a link to the broker that can be cut. The logbook is written only from
    the thread that made it (the driver's)."""

    def __init__(self, i: int, n: int, folder: Path, broker: Mosquitto, t0: float, alarm_bits: dict[str, int]) -> None:
        from gateway.farmlink.messages import Job
        from gateway.farmlink.publisher import Publisher
        from gateway.farmlink.recorder import FarmRecorder
        from gateway.logbook import Logbook
        self.i = i
        self.name = f"sprayer-{i + 1:02d}"
        self.block = f"B{i % 20 + 1:02d}"
        self.product = ("copper", "sulphur", "captan")[i % 3]
        self.path = folder / f"{self.name}.sqlite"
        self.link = LinkCut(broker.host, broker.port)
        self.link.start()
        self.recorder = FarmRecorder(self.name, alarm_bits, Job(self.block, self.product))
        self.book = Logbook(self.path, farm=self.recorder)
        self.alarm_mask = alarm_bits.get("ALM_PRESSURE_LOW", 4)
        self.publisher = Publisher(self.path, self.recorder, self.link.url, status=self.status)
        self.epoch = self.publisher.epoch
        self.t0 = t0
        self.phase = i / n                 # spreads the sprayers' records over the period
        self.seq = 0
        self.left_l = self.right_l = 0.0
        self.litres_sent = 0.0
        self.pass_no = 0
        self.pass_litres = 0.0
        self._state: dict[str, Any] = {"link": "up", "mode": "sensor", "speed_kmh": 0.0, "flow_lpm": 0.0,
                                       "pressure_bar": 0.0, "alarms": [], "source_active": "lidar"}
        self._lock = threading.Lock()

    def status(self) -> dict[str, Any]:
        with self._lock:
            return dict(self._state)

    # where the sprayer is in its cycle of pass + turn
    def _cycle(self, t: float) -> tuple[int, float, bool]:
        pass_s = ROW_LENGTH_M / SPEED_MPS
        cycle = pass_s + TURN_S
        k = int((t + self.phase * cycle) // cycle)
        into = (t + self.phase * cycle) % cycle
        return k, into, into < pass_s

    def flow(self, now: float, period_s: float) -> None:
        from gateway.plc.flowlog import FlowRecord
        t = now - self.t0
        _, into, spraying = self._cycle(t)
        alarm = spraying and ALARM_AT_S <= into < ALARM_AT_S + ALARM_FOR_S
        if spraying:
            dl = SIDE_LPH / 3600.0 * period_s
            self.left_l += dl
            self.right_l += dl
            self.litres_sent += 2 * dl
            self.pass_litres += 2 * dl
        self.seq += 1
        flow = 2 * SIDE_LPH if spraying else 0.0
        valves = 0x9F1F if spraying else 0
        self.book.add([FlowRecord(self.seq, int(t * 1000) + 1000, flow, PRESSURE_BAR if spraying else 0.3,
                                  round(self.left_l, 6), round(self.right_l, 6), valves, 2,
                                  self.alarm_mask if alarm else 0)], [], received_at=now)
        with self._lock:
            self._state.update(speed_kmh=SPEED_MPS * 3.6 if spraying else 4.0, flow_lpm=flow / 60.0,
                               pressure_bar=PRESSURE_BAR if spraying else 0.3,
                               alarms=["ALM_PRESSURE_LOW"] if alarm else [])
        self.publisher.notify()

    def command(self, now: float) -> None:
        self.book.add_command("command", {"mode": "sensor", "trim": 1.0}, True, None,
                              user=f"operator-{self.i + 1}", role="operator", client="127.0.0.1", at=now)
        self.publisher.notify()

    def _trees(self, row: int, both_sides: bool = True) -> list[tuple[str, str, float, float]]:
        """(tree id, side, lat, lon) along one row of this sprayer's block."""
        lat0 = BASE_LAT + (self.i * 40 + row) * ROW_SPACING_M / M_PER_DEG_LAT
        m_per_deg_lon = M_PER_DEG_LAT * math.cos(math.radians(BASE_LAT))
        out = []
        for k in range(int(ROW_LENGTH_M / TREE_SPACING_M)):
            lon = BASE_LON + k * TREE_SPACING_M / m_per_deg_lon
            for side, dl in (("left", 0.5), ("right", -0.5)) if both_sides else (("left", 0.5),):
                out.append((f"{self.block}-r{row}-t{k + 1}-{side[0]}", side, lat0 + dl * ROW_SPACING_M / M_PER_DEG_LAT, lon))
        return out

    def asapplied(self, now: float) -> None:
        from gateway.farmlink.messages import AppliedTree, PassInfo, asapplied_body
        pass_s = ROW_LENGTH_M / SPEED_MPS
        trees = self._trees(self.pass_no)
        rng = random.Random(hash((self.name, self.pass_no)))
        applied = []
        for tree, side, lat, lon in trees:
            vol = rng.uniform(0.8, 2.5)
            litres = self.pass_litres / len(trees)
            applied.append(AppliedTree(tree, side, lat, lon, vol, litres, litres / vol))
        info = PassInfo(f"{self.name}-p{self.pass_no}", self.block, self.product, f"r{self.pass_no}",
                        now - pass_s, now, ROW_LENGTH_M, ROW_SPACING_M)
        assert self.book.outbox is not None
        self.recorder.record(self.book.outbox, "asapplied", asapplied_body(info, applied, self.pass_litres, 0.0), at=now)
        self.pass_no += 1
        self.pass_litres = 0.0
        self.publisher.notify()

    def treemap(self, now: float) -> None:
        from gateway.farmlink.messages import MappedTree, treemap_body
        rng = random.Random(self.name)
        trees = []
        for row in range(SURVEY_ROWS):
            for tree, side, lat, lon in self._trees(row):
                v = rng.uniform(0.8, 2.5)
                trees.append(MappedTree(tree, side, f"r{row}", lat, lon, v, rng.uniform(2.5, 3.5), (v / 3, v / 3, v / 3)))
        assert self.book.outbox is not None
        self.recorder.record(self.book.outbox, "treemap", treemap_body(f"{self.name}-survey", self.block, now, trees), at=now)
        self.publisher.notify()

    def backlog(self) -> int:
        assert self.book.outbox is not None
        return self.book.outbox.backlog()

    def sent(self) -> list[tuple[int, str, float]]:
        """Every message this gateway put in its outbox: (id, kind, at)."""
        rows = self.book.db.execute("SELECT id, topic, at FROM farm_outbox ORDER BY id").fetchall()
        return [(int(i), t.rsplit("/", 1)[1], float(at)) for i, t, at in rows]

    def close(self) -> None:
        self.publisher.stop()
        self.link.close()
        self.book.db.close()


# ------------------------------------------------------------------ the farm server side

class IngestProcess:
    """`sprayer farm ingest` in a process of its own (the farm server is another machine)."""

    def __init__(self, broker_url: str, dsn: str, log_path: Path) -> None:
        self.log_path = log_path
        self._log = open(log_path, "ab")
        # `python -m sprayer` from the repository's root: this checkout's code, as the bench's own
        self.proc = subprocess.Popen([sys.executable, "-m", "sprayer", "farm", "ingest", "--broker", broker_url, "--db", dsn],
                                     stdout=self._log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, cwd=ROOT)

    def wait_connected(self, timeout_s: float = 30.0) -> None:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            if self.proc.poll() is not None:
                raise RuntimeError(f"the ingest exited with {self.proc.returncode}:\n{self.tail()}")
            if "MQTT session" in self.log_path.read_text(errors="replace"):
                return
            time.sleep(0.1)
        raise RuntimeError(f"the ingest had no MQTT session after {timeout_s} s:\n{self.tail()}")

    def tail(self, n: int = 15) -> str:
        return "\n".join(self.log_path.read_text(errors="replace").splitlines()[-n:])

    def counts(self) -> dict[str, int]:
        """The ingest's own counts from its last report line ("kind N, ..."; duplicate = replays seen)."""
        lines = [ln for ln in self.log_path.read_text(errors="replace").splitlines() if ln.startswith(("ingest:", "stopped:"))]
        return {k: int(v) for k, v in re.findall(r"(\w+) (\d+)", lines[-1])} if lines else {}

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(30)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self._log.close()


# ------------------------------------------------------------------ counting

@dataclass
class Tally:
    sent: Counter[str] = field(default_factory=Counter)        # per kind
    stored: Counter[str] = field(default_factory=Counter)      # distinct sent messages found, per kind
    lost: list[tuple[str, str, int]] = field(default_factory=list)      # (sprayer, epoch, id)
    doubled: list[tuple[str, str, int]] = field(default_factory=list)   # stored more than once
    unknown: list[tuple[str, str, int]] = field(default_factory=list)   # stored, never sent
    rollup_records: int = 0        # flow_daily's count of flow records
    flow_rows: int = 0
    litres_stored: float = 0.0     # flow_daily's litres
    rejected: int = 0              # messages the ingest kept in `rejected` (failed their schema)

    @property
    def rollup_doubled(self) -> int:
        return self.rollup_records - self.flow_rows


def stored_rows(conn: psycopg.Connection) -> list[tuple[str, str, str, int, float, float]]:
    """(kind, sprayer, epoch as 32 hex, id, at, ingested_at as Unix s) of every stored message."""
    parts = [f"SELECT '{kind}', sprayer, replace(epoch::text, '-', ''), id, at, extract(epoch FROM ingested_at)::float8 "
             f"FROM {table}" for kind, table in TABLES.items()]
    return [(k, s, e, int(i), float(a), float(t)) for k, s, e, i, a, t in conn.execute(" UNION ALL ".join(parts)).fetchall()]


def tally(conn: psycopg.Connection, sent: dict[tuple[str, str, int], tuple[str, float]]) -> Tally:
    """What was sent (sprayer, epoch, id) -> (kind, at), against what the farm database holds."""
    out = Tally()
    for kind, _ in sent.values():
        out.sent[kind] += 1
    seen: Counter[tuple[str, str, int]] = Counter()
    for _kind, s, e, i, _at, _t in stored_rows(conn):
        seen[(s, e, i)] += 1
    for key, (kind, _) in sent.items():
        if key in seen:
            out.stored[kind] += 1
        else:
            out.lost.append(key)
    out.doubled = sorted(k for k, n in seen.items() if n > 1)
    out.unknown = sorted(k for k in seen if k not in sent)
    row = conn.execute("SELECT coalesce(sum(records), 0)::bigint, coalesce(sum(litres), 0) FROM flow_daily").fetchone()
    assert row is not None
    out.rollup_records, out.litres_stored = int(row[0]), float(row[1])
    for name, sql in (("flow_rows", "SELECT count(*) FROM flow"), ("rejected", "SELECT count(*) FROM rejected")):
        row = conn.execute(sql).fetchone()
        setattr(out, name, int(row[0]) if row else 0)
    return out


# ------------------------------------------------------------------ the load run

@dataclass
class LoadResult:
    plan: Plan
    tally: Tally
    litres_sent: float
    t0: float
    rows: list[tuple[str, str, str, int, float, float]]
    link_returns: dict[str, float]          # sprayer -> Unix s its link came back
    broker_back_at: float | None
    drained_in_s: float
    dsn: str = ""
    ingest_counts: dict[str, int] = field(default_factory=dict)
    sent: dict[tuple[str, str, int], tuple[str, float]] = field(default_factory=dict)   # (sprayer, epoch, id) -> (kind, at)
    cuts: dict[str, tuple[float, float]] = field(default_factory=dict)   # sprayer -> (cut, back), Unix s
    broker_down: tuple[float, float] | None = None
    notes: list[str] = field(default_factory=list)


def _schedule(sprayers: list[SimSprayer], plan: Plan, period_s: float) -> Iterator[tuple[float, int, str]]:
    """(seconds from start, sprayer, what) for the whole run, in time order."""
    heap: list[tuple[float, int, str]] = []
    pass_s = ROW_LENGTH_M / SPEED_MPS
    cycle = pass_s + TURN_S
    for s in sprayers:
        heapq.heappush(heap, (s.phase * period_s, s.i, "flow"))
        # a survey finishes now and then: one per sprayer, spread over the run
        heapq.heappush(heap, ((s.i + 0.5) / len(sprayers) * plan.duration_s, s.i, "treemap"))
        # where the sprayer's cycle stands at 0 s (SimSprayer._cycle): a command as each pass starts,
        # the pass's as-applied record as it ends
        into = (s.phase * cycle) % cycle
        heapq.heappush(heap, ((cycle - into) % cycle, s.i, "command"))
        heapq.heappush(heap, (pass_s - into if into < pass_s else cycle - into + pass_s, s.i, "asapplied"))
    while heap:
        t, i, what = heapq.heappop(heap)
        if t >= plan.duration_s:
            continue
        yield t, i, what
        nxt = {"flow": period_s, "command": cycle, "asapplied": cycle, "treemap": math.inf}[what]
        if math.isfinite(nxt):
            heapq.heappush(heap, (t + nxt, i, what))


class Faults(threading.Thread):
    """Stops and starts the broker and cuts the links at the plan's times."""

    def __init__(self, plan: Plan, broker: Mosquitto, sprayers: list[SimSprayer], t0_mono: float) -> None:
        super().__init__(name="faults", daemon=True)
        self.plan, self.broker, self.sprayers, self.t0 = plan, broker, sprayers, t0_mono
        self.broker_back_at: float | None = None
        self.broker_stopped_at: float | None = None
        self.cut_at: dict[int, float] = {}
        self.events: list[str] = []
        self.stop_event = threading.Event()

    def _at(self, s: float) -> bool:
        return not self.stop_event.wait(max(0.0, self.t0 + s - time.monotonic()))

    def run(self) -> None:
        p = self.plan
        todo: list[tuple[float, str, int]] = [(p.broker_at_s, "broker", -1)]
        todo += [(p.cut_start(s.i), "cut", s.i) for s in self.sprayers]
        for t, what, i in sorted(todo):
            if not self._at(t):
                return
            if what == "broker":
                self.broker_stopped_at = time.time()
                self.broker.stop(kill=p.broker_signal == "kill")
                self.events.append(f"{time.monotonic() - self.t0:6.1f} s broker stopped")
                if not self._at(t + p.broker_down_s):
                    return
                self.broker.start()
                self.broker_back_at = time.time()
                self.events.append(f"{time.monotonic() - self.t0:6.1f} s broker started")
            else:
                self.cut_at[i] = time.time()
                self.sprayers[i].link.cut(p.cut_s)


def _wait_drained(conn: psycopg.Connection, sprayers: list[SimSprayer], timeout_s: float) -> float:
    """Seconds until every outbox is empty and the database holds every message sent."""
    start = time.monotonic()
    while time.monotonic() - start < timeout_s:
        if sum(s.backlog() for s in sprayers) == 0:
            want = sum(len(s.sent()) for s in sprayers)
            have = 0
            for t in TABLES.values():
                row = conn.execute(f"SELECT count(*) FROM {t}").fetchone()
                have += int(row[0]) if row else 0
            if have >= want:
                return time.monotonic() - start
        time.sleep(0.5)
    return math.nan


def run_load(plan: Plan, folder: Path, progress: bool = True, keep: bool = False,
             after: Any = None) -> LoadResult:
    """One load run in `folder` (sqlite files, logs); `after(result, conn)` runs before the services
    stop (the harness test's hook). keep leaves nothing running but prints where the files are."""
    from farm.migrate import migrate
    from gateway.plc.exchange_map import load
    period_s = log_period_s()
    alarm_bits = dict(load().alarm_bits)
    with Mosquitto() as broker, Postgres(durable=True) as pg:
        dsn = pg.create_database("farm_bench")
        migrate(dsn)
        ingest = IngestProcess(broker.url, dsn, folder / "ingest.log")
        sprayers: list[SimSprayer] = []
        faults: Faults | None = None
        try:
            ingest.wait_connected()
            t0 = time.time()
            t0_mono = time.monotonic()
            sprayers = [SimSprayer(i, plan.sprayers, folder, broker, t0, alarm_bits) for i in range(plan.sprayers)]
            for s in sprayers:
                s.publisher.start()
            if plan.faults:
                faults = Faults(plan, broker, sprayers, t0_mono)
                faults.start()
            last_print = 0.0
            for t, i, what in _schedule(sprayers, plan, period_s):
                delay = t0_mono + t - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
                s = sprayers[i]
                now = time.time()
                if what == "flow":
                    s.flow(now, period_s)
                elif what == "command":
                    s.command(now)
                elif what == "asapplied":
                    s.asapplied(now)
                else:
                    s.treemap(now)
                if progress and t - last_print >= 10:
                    last_print = t
                    backlog = sum(x.backlog() for x in sprayers)
                    cut = sum(x.link.is_cut for x in sprayers)
                    print(f"  {t:5.0f} s: outbox backlog {backlog:6d}, links cut {cut:2d}, "
                          f"broker {'up' if broker.pid else 'DOWN'}", flush=True)
            if faults is not None:
                faults.join(plan.cut_s + plan.broker_down_s + 5)
            with psycopg.connect(dsn) as conn:
                drained = _wait_drained(conn, sprayers, plan.drain_timeout_s)
                sent: dict[tuple[str, str, int], tuple[str, float]] = {}
                for s in sprayers:
                    for oid, kind, at in s.sent():
                        sent[(s.name, s.epoch, oid)] = (kind, at)
                result = LoadResult(plan, tally(conn, sent), sum(s.litres_sent for s in sprayers), t0,
                                    stored_rows(conn),
                                    {s.name: s.link.returned_at for s in sprayers if s.link.returned_at is not None},
                                    faults.broker_back_at if faults else None, drained, dsn, sent=sent)
                if faults is not None:
                    result.notes += faults.events
                    result.cuts = {sprayers[i].name: (at, result.link_returns.get(sprayers[i].name, math.nan))
                                   for i, at in faults.cut_at.items()}
                    if faults.broker_stopped_at is not None and faults.broker_back_at is not None:
                        result.broker_down = (faults.broker_stopped_at, faults.broker_back_at)
                if after is not None:
                    after(result, conn)
        finally:
            if faults is not None:
                faults.stop_event.set()
            for s in sprayers:
                s.close()
            ingest.stop()
        result.ingest_counts = ingest.counts()
    return result


def replay_times(result: LoadResult) -> tuple[dict[str, float], float | None]:
    """Per sprayer, seconds from its link's return until the last message recorded before the return
    was stored; and the same for the broker's restart (all sprayers)."""
    by_sprayer: dict[str, float] = {}
    last_before: dict[str, float] = defaultdict(lambda: -math.inf)
    for _k, s, _e, _i, at, ing in result.rows:
        back = result.link_returns.get(s)
        if back is not None and at < back:
            last_before[s] = max(last_before[s], ing)
    for s, back in result.link_returns.items():
        by_sprayer[s] = max(0.0, last_before[s] - back)
    broker = None
    if result.broker_back_at is not None:
        before = [ing for _k, _s, _e, _i, at, ing in result.rows if at < result.broker_back_at]
        broker = max(0.0, max(before) - result.broker_back_at) if before else None
    return by_sprayer, broker


def disturbed_spans(r: LoadResult) -> dict[str | None, list[tuple[float, float]]]:
    """Per sprayer (None: every sprayer), the spans (Unix s) in which a record waited for a fault:
    from the broker's stop until its replay was stored, from the link's cut until its replay was
    stored."""
    spans: dict[str | None, list[tuple[float, float]]] = defaultdict(list)
    if not r.plan.faults:
        return spans
    replays, broker = replay_times(r)
    if r.broker_down is not None:
        spans[None].append((r.broker_down[0], r.broker_down[1] + (broker or 0.0)))
    for s, (cut, back) in r.cuts.items():
        spans[s].append((cut, back + replays[s] if s in replays else math.inf))
    return spans


def undisturbed(r: LoadResult) -> list[tuple[str, float]]:
    """(kind, delay) of the messages recorded while their sprayer's link and the broker were up and
    no replay of theirs was under way: the delay of the farm link at work."""
    spans = disturbed_spans(r)
    return [(k, ing - at) for k, s, _e, _i, at, ing in r.rows
            if not any(a <= at <= b for a, b in spans[None] + spans.get(s, []))]


def report_load(r: LoadResult) -> str:
    t = r.tally
    sent, stored = sum(t.sent.values()), sum(t.stored.values())
    everything = [ing - at for _k, _s, _e, _i, at, ing in r.rows]
    kinds = undisturbed(r)
    quiet = [d for _k, d in kinds]
    lines = [f"farm load: {r.plan.sprayers} sprayers for {r.plan.duration_s / 60:.1f} min; {r.plan.describe()}",
             f"  records sent {sent:,}, stored {stored:,}: lost {len(t.lost)}, doubled {len(t.doubled)}; "
             f"stored but never sent {len(t.unknown)}, rejected {t.rejected}; "
             f"the ingest saw {r.ingest_counts.get('duplicate', '?')} duplicates (replays)",
             "  by kind (stored/sent): " + ", ".join(f"{k} {t.stored[k]:,}/{t.sent[k]:,}" for k in KINDS if t.sent[k]),
             f"  flow rollup: {t.rollup_records:,} records for {t.flow_rows:,} flow rows (doubled {t.rollup_doubled}); "
             f"litres sent {r.litres_sent:,.3f}, in the rollup {t.litres_stored:,.3f}"]
    q, a = percentiles(quiet), percentiles(everything)
    lines.append(f"  delay, ingest commit - at: link and broker up p50 {q[0] * 1e3:.0f} ms, p95 {q[1] * 1e3:.0f} ms, "
                 f"p99 {q[2] * 1e3:.0f} ms ({len(quiet):,} messages); all p50 {a[0]:.2f} s, p95 {a[1]:.2f} s, "
                 f"p99 {a[2]:.2f} s, max {max(everything, default=math.nan):.1f} s")
    by_kind = ", ".join(f"{k} {percentiles([d for kk, d in kinds if kk == k], (99,))[0] * 1e3:.0f} ms"
                        for k in KINDS if any(kk == k for kk, _ in kinds))
    lines.append(f"  link and broker up, p99 by kind: {by_kind}")
    if r.plan.faults:
        replays, broker = replay_times(r)
        rp = percentiles(list(replays.values()), (50, 100))
        lines.append(f"  replay after the link returned: p50 {rp[0]:.1f} s, max {rp[1]:.1f} s ({len(replays)} links); "
                     f"after the broker's restart: {'-' if broker is None else f'{broker:.1f}'} s")
    lines.append(f"  drained {r.drained_in_s:.1f} s after the last record")
    if t.lost:
        lines.append(f"  lost, first ones: {t.lost[:5]}")
    if t.doubled:
        lines.append(f"  doubled, first ones: {t.doubled[:5]}")
    lines += [f"  {n}" for n in r.notes]
    return "\n".join(lines)


def backlog_over_time(r: LoadResult, step_s: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """(seconds from start, messages recorded but not yet in the farm database) every step_s."""
    at = np.sort(np.array([a for *_x, a, _i in r.rows], dtype=float))
    ing = np.sort(np.array([i for *_x, _a, i in r.rows], dtype=float))
    if at.size == 0:
        return np.zeros(0), np.zeros(0)
    t = np.arange(r.t0, max(ing[-1], at[-1]) + step_s, step_s)
    return t - r.t0, np.searchsorted(at, t, side="right") - np.searchsorted(ing, t, side="right")


def plot_load(r: LoadResult, path: Path) -> None:
    """Above, each message's delay against when it was recorded; below, how many messages were
    recorded but not yet stored; the broker's stop and the cuts shaded in both."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, (ax, bx) = plt.subplots(2, 1, figsize=(9, 6), sharex=True, height_ratios=(2, 1))
    spans = sorted(r.cuts.values())
    for a in (ax, bx):
        if r.broker_down is not None:
            a.axvspan(r.broker_down[0] - r.t0, r.broker_down[1] - r.t0, color="#f4c7c3", label="broker stopped")
        if spans:
            a.axvspan(spans[0][0] - r.t0, max(b for _a, b in spans) - r.t0, color="#fce8b2", label="links cut")
    for kind, colour in (("flow", "#1f5fa8"), ("status", "#6aa84f"), ("asapplied", "#c0392b"),
                         ("treemap", "#8e44ad"), ("alarm", "#e67e22"), ("command", "#333333")):
        pts = [(at - r.t0, max(ing - at, 1e-3)) for k, _s, _e, _i, at, ing in r.rows if k == kind]
        if pts:
            x, y = zip(*pts)
            ax.scatter(x, y, s=2, color=colour, label=kind)
    ax.set_yscale("log")
    ax.set_ylabel("ingest commit - at (s)")
    ax.set_title(f"{r.plan.sprayers} sprayers, {len(r.rows):,} messages, lost {len(r.tally.lost)}, "
                 f"doubled {len(r.tally.doubled)}", fontsize=10)
    ax.legend(fontsize=7, loc="upper left", markerscale=4)
    t, waiting = backlog_over_time(r)
    bx.plot(t, waiting, color="#1f5fa8", lw=1)
    bx.set_ylabel("not yet stored")
    bx.set_xlabel("recorded at (s from start)")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


# ------------------------------------------------------------------ the season's query

FLOW_COLUMNS = ("sprayer", "epoch", "plc_run", "seq", "id", "at", "time_ms", "flow_lph", "pressure_bar",
                "left_l", "right_l", "valves", "mode", "alarms", "block", "product")


def season_chunks(records: int, sprayers: int = 50, days: int = 120, seed: int = 1) -> Iterator[tuple[str, int]]:
    """A season of flow records as COPY text, one chunk per (sprayer, spraying day): each day one PLC
    run, a record a second, one block and product; (text, rows)."""
    rng = random.Random(seed)
    per_sprayer = records // sprayers
    day_s = 4 * 3600                           # a spraying day's records, about 4 h of spraying
    day_count = max(1, min(days, math.ceil(per_sprayer / day_s)))
    season_start = 1_775_000_000.0             # April 2026
    blocks = [f"B{b:02d}" for b in range(1, 41)]
    products = ("copper", "sulphur", "captan", "mancozeb", "kaolin")
    for s in range(sprayers):
        name = f"sprayer-{s + 1:02d}"
        epoch = f"{rng.getrandbits(128):032x}"
        spray_days = sorted(rng.sample(range(days), day_count))
        left = per_sprayer
        oid = 0
        for run, day in enumerate(spray_days, start=1):
            n = min(left, math.ceil(per_sprayer / day_count))
            if n <= 0:
                break
            left -= n
            block, product = rng.choice(blocks), rng.choice(products)
            start = season_start + day * 86400 + 6 * 3600
            lines = []
            cum = 0.0
            for seq in range(1, n + 1):
                oid += 1
                spraying = (seq % 145) < 125
                dl = 600.0 / 3600.0 if spraying else 0.0
                cum += dl / 2
                lines.append(f"{name}\t{epoch}\t{run}\t{seq}\t{oid}\t{start + seq:.3f}\t{seq * 1000}\t"
                             f"{600.0 if spraying else 0.0}\t{6.0 if spraying else 0.3}\t{cum:.4f}\t{cum:.4f}\t"
                             f"{40735 if spraying else 0}\t2\t0\t{block}\t{product}\n")
            yield "".join(lines), n


def run_season(records: int, repeats: int, folder: Path, progress: bool = True) -> str:
    from farm.migrate import migrate
    from farm.queries import litres_per_block
    settings = {"shared_buffers": "1GB", "work_mem": "64MB", "maintenance_work_mem": "512MB",
                "max_wal_size": "8GB", "checkpoint_timeout": "30min"}
    out = []
    with Postgres(durable=True, settings=settings) as pg:
        dsn = pg.create_database("farm_season")
        migrate(dsn)
        t = time.monotonic()
        loaded = 0
        with psycopg.connect(dsn) as conn:
            for i, (text, n) in enumerate(season_chunks(records)):
                with conn.cursor().copy(f"COPY flow ({', '.join(FLOW_COLUMNS)}) FROM STDIN") as copy:
                    copy.write(text)
                conn.commit()
                loaded += n
                if progress and i % 100 == 0:
                    print(f"  loaded {loaded:,} flow records in {time.monotonic() - t:.0f} s", flush=True)
            load_s = time.monotonic() - t
        with psycopg.connect(dsn, autocommit=True) as conn:
            conn.execute("VACUUM ANALYZE flow")
            conn.execute("VACUUM ANALYZE flow_daily")
            size = conn.execute("SELECT pg_size_pretty(pg_total_relation_size('flow'))").fetchone()
            rollup_rows = conn.execute("SELECT count(*) FROM flow_daily").fetchone()
            times = []
            answer: dict[str | None, float] = {}
            for _ in range(repeats):
                q = time.perf_counter()
                answer = litres_per_block(conn)
                times.append(time.perf_counter() - q)
            p50, p99 = percentiles(times, (50, 99))
            # the same answer straight from the flow records, once: the check, and why the rollup
            q = time.perf_counter()
            direct: dict[str | None, float] = dict(conn.execute("SELECT block, sum(litres) FROM flow_litres GROUP BY block").fetchall())
            direct_s = time.perf_counter() - q
        worst = max(abs(answer.get(b, 0.0) - v) for b, v in direct.items())
        out.append(f"farm season: {loaded:,} flow records of 50 sprayers ({size[0] if size else '?'} with its index), "
                   f"loaded by COPY with the ingest's rollup trigger in {load_s:.0f} s "
                   f"({loaded / load_s:,.0f} records/s); rollup {rollup_rows[0] if rollup_rows else '?'} rows")
        out.append(f"  per-block litres (farm.queries.litres_per_block, whole season, {len(answer)} blocks): "
                   f"p50 {p50 * 1e3:.1f} ms, p99 {p99 * 1e3:.1f} ms over {repeats} runs")
        out.append(f"  the same from the flow records themselves: {direct_s * 1e3:.0f} ms; "
                   f"largest difference {worst:.6f} l")
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--part", choices=("load", "season", "all"), default="all")
    ap.add_argument("--sprayers", type=int, default=50)
    ap.add_argument("--minutes", type=float, default=5.0)
    ap.add_argument("--no-faults", action="store_true", help="no broker restart, no link cuts")
    ap.add_argument("--broker-signal", choices=("kill", "term"), default="kill")
    ap.add_argument("--cut", choices=("all", "staggered"), default="all", help="the links cut all at once or one after the other")
    ap.add_argument("--cut-s", type=float, help="how long each link is cut (default 60 s, at most a fifth of the run)")
    ap.add_argument("--records", type=int, default=10_000_000, help="flow records of the season")
    ap.add_argument("--repeats", type=int, default=200, help="runs of the season's query")
    ap.add_argument("--keep", action="store_true", help="keep the sqlite files and logs")
    ap.add_argument("--out", type=Path, default=Path("out/bench_farm"), help="where bench_farm_load.png goes")
    args = ap.parse_args(argv)
    folder = Path(tempfile.mkdtemp(prefix="bench-farm-"))
    try:
        if args.part in ("load", "all"):
            plan = Plan.scaled(args.sprayers, args.minutes, broker_signal=args.broker_signal, cut_mode=args.cut,
                               cut_s=args.cut_s, faults=not args.no_faults)
            print(f"farm load: {plan.describe()}", flush=True)
            result = run_load(plan, folder)
            print(report_load(result), flush=True)
            args.out.mkdir(parents=True, exist_ok=True)
            plot_load(result, args.out / "bench_farm_load.png")
            print(f"wrote {args.out / 'bench_farm_load.png'}", flush=True)
        if args.part in ("season", "all"):
            print(run_season(args.records, args.repeats, folder), flush=True)
    finally:
        if args.keep:
            print(f"files kept in {folder}")
        else:
            shutil.rmtree(folder, ignore_errors=True)
    return 0


if __name__ == "__main__":
    os.environ.setdefault("PYTHONUNBUFFERED", "1")
    sys.exit(main())
