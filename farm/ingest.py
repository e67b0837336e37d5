"""The ingest: subscribes to orchard/v1/+/+ and writes what arrives into the farm database.

Nothing acknowledged is lost: the MQTT session is persistent (a fixed client id, MQTT 5 with clean
start off and a session that does not expire), so the broker keeps what arrives while the ingest is
down, and every message is acknowledged (manual PUBACK) only after the transaction holding it has
committed; one the ingest saw but did not acknowledge before a crash or a dropped connection the
broker sends again, and the keys make the second copy a no-op. Messages are written in batches (one
statement per kind): a batch closes when no message came for LINGER_S, or at BATCH_MAX, or
MAX_WAIT_S after its first message, which keeps the delay from publish to commit well under a second.
A bad message is stored in `rejected` with the reason and counted; it never stops the ingest. Only
one ingest writes a database at a time (an advisory lock), since the flow rollup's upkeep assumes it.
"""
from __future__ import annotations

import logging
import queue
import threading
import time
from collections import Counter
from dataclasses import dataclass

import paho.mqtt.client as mqtt
import psycopg
from paho.mqtt.packettypes import PacketTypes
from paho.mqtt.properties import Properties

from farm import store
from farm.messages import SUBSCRIPTION, Message, Rejected, parse
from gateway.farmlink.broker import log_in, parse_broker, password

log = logging.getLogger("farm.ingest")

BATCH_MAX = 2000               # messages per transaction
LINGER_S = 0.005               # a quiet gap this long closes a batch
MAX_WAIT_S = 0.1               # ... and so does this age of its first message
RECEIVE_MAXIMUM = 4000         # unacknowledged messages the broker may have in flight to us (> BATCH_MAX)
SESSION_NEVER_EXPIRES = 0xFFFFFFFF
DB_RETRY_S = 1.0
LOCK_KEY = 0x696E6773          # "ings": pg_try_advisory_lock, one ingest per database
DEFAULT_CLIENT_ID = "farm-ingest"
PASSWORD_ENV = "FARM_MQTT_PASSWORD"


@dataclass
class _Received:
    generation: int            # which connection it came on: a PUBACK on a later one would ack another message
    topic: str
    payload: bytes
    mid: int
    qos: int


class Ingest:
    """Run with run(stop_event) in the calling thread, or start()/stop() (a thread), or `with`."""

    def __init__(self, broker_url: str, dsn: str, client_id: str = DEFAULT_CLIENT_ID,
                 ca_file: str | None = None):
        """broker_url: mqtt://[NAME@]HOST[:PORT] or mqtts://...; NAME's password from $FARM_MQTT_PASSWORD."""
        self.broker = parse_broker(broker_url, "--broker")
        self.host, self.port = self.broker.host, self.broker.port
        self.ca_file = ca_file
        password(self.broker, PASSWORD_ENV, ca_file)        # a missing password fails here, not in the thread
        self.dsn = dsn
        self.client_id = client_id
        self.counts: Counter[str] = Counter()
        self.connected = threading.Event()
        self._queue: queue.Queue[_Received] = queue.Queue()
        self._generation = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._error: BaseException | None = None

    # ------------------------------------------------------------ as a thread
    def start(self) -> "Ingest":
        self._thread = threading.Thread(target=self._run_catching, name="farm-ingest", daemon=True)
        self._thread.start()
        return self

    def _run_catching(self) -> None:
        try:
            self.run(self._stop)
        except BaseException as exc:
            self._error = exc
            self.connected.set()
            raise

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(30)
        if self._error is not None:
            raise RuntimeError(f"the ingest failed: {self._error}") from self._error

    def __enter__(self) -> "Ingest":
        self.start()
        if not self.connected.wait(20):
            self.stop()
            raise TimeoutError(f"ingest: no MQTT session with {self.host}:{self.port} within 20 s")
        if self._error is not None:
            self.stop()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # ------------------------------------------------------------ the loop
    def run(self, stop: threading.Event) -> None:
        conn = self._connect_db(stop)
        if conn is None:
            return
        client = self._client()
        client.loop_start()
        try:
            while not stop.is_set():
                batch = self._take(stop)
                if batch:
                    conn = self._store(conn, batch, stop)
        finally:
            client.disconnect()
            client.loop_stop()
            conn.close()

    def _connect_db(self, stop: threading.Event) -> psycopg.Connection | None:
        while not stop.is_set():
            try:
                conn = psycopg.connect(self.dsn)
            except psycopg.OperationalError as exc:
                log.warning("database unreachable (%s): retrying in %.0f s", str(exc).strip(), DB_RETRY_S)
                stop.wait(DB_RETRY_S)
                continue
            # session-level and taken outside the transactions the batches run in
            conn.autocommit = True
            if not conn.execute("SELECT pg_try_advisory_lock(%s)", (LOCK_KEY,)).fetchone()[0]:   # type: ignore[index]
                conn.close()
                raise RuntimeError("another ingest is writing this database (its advisory lock is held)")
            conn.autocommit = False
            return conn
        return None

    def _client(self) -> mqtt.Client:
        client = mqtt.Client(mqtt.CallbackAPIVersion.VERSION2, client_id=self.client_id,
                             protocol=mqtt.MQTTv5, manual_ack=True)
        client.reconnect_delay_set(1, 2)
        log_in(client, self.broker, PASSWORD_ENV, self.ca_file)

        def on_connect(c: mqtt.Client, _u: object, _f: object, reason: object, _p: object) -> None:
            if getattr(reason, "is_failure", False):
                log.warning("broker refused the session: %s", reason)
                return
            self._generation += 1
            c.subscribe(SUBSCRIPTION, qos=1)
            self.connected.set()
            log.info("MQTT session with %s:%d (connection %d)", self.host, self.port, self._generation)

        def on_message(_c: mqtt.Client, _u: object, msg: mqtt.MQTTMessage) -> None:
            self._queue.put(_Received(self._generation, msg.topic, bytes(msg.payload), msg.mid, msg.qos))

        client.on_connect = on_connect
        client.on_message = on_message
        props = Properties(PacketTypes.CONNECT)
        props.SessionExpiryInterval = SESSION_NEVER_EXPIRES
        props.ReceiveMaximum = RECEIVE_MAXIMUM
        client.connect_async(self.host, self.port, keepalive=10, clean_start=False, properties=props)
        self._mqtt = client
        return client

    def _take(self, stop: threading.Event) -> list[_Received]:
        try:
            first = self._queue.get(timeout=0.2)
        except queue.Empty:
            return []
        batch = [first]
        deadline = time.monotonic() + MAX_WAIT_S
        while len(batch) < BATCH_MAX:
            wait = min(LINGER_S, deadline - time.monotonic())
            if wait <= 0:
                break
            try:
                batch.append(self._queue.get(timeout=wait))
            except queue.Empty:
                break
        return batch

    def _store(self, conn: psycopg.Connection, batch: list[_Received], stop: threading.Event) -> psycopg.Connection:
        """Write and commit the batch (retrying across database outages), then acknowledge it."""
        parsed = [parse(r.topic, r.payload) for r in batch]
        good = [p for p in parsed if isinstance(p, Message)]
        bad = [p for p in parsed if isinstance(p, Rejected)]
        while True:
            try:
                counts = self._write(conn, good, bad)
                break
            except psycopg.OperationalError as exc:
                log.warning("database lost (%s): reconnecting", str(exc).strip())
                conn.close()
                new = self._connect_db(stop)
                if new is None:
                    raise RuntimeError("stopped with a batch unwritten (the broker sends it again)") from exc
                conn = new
        self.counts.update(counts)
        for b in bad:
            log.warning("rejected %s: %s", b.topic, b.error)
        generation = self._generation
        for r in batch:
            if r.qos > 0 and r.generation == generation:
                self._mqtt.ack(r.mid, r.qos)
        return conn

    def _write(self, conn: psycopg.Connection, good: list[Message], bad: list[Rejected]) -> Counter[str]:
        try:
            with conn.transaction():
                return store.write(conn, good, bad)
        except psycopg.OperationalError:
            raise
        except psycopg.Error as exc:
            # a document the schema let through but the database refuses: find it, keep the rest
            log.warning("batch refused by the database (%s): storing one by one", str(exc).strip())
        counts: Counter[str] = Counter()
        with conn.transaction():
            for m in good:
                try:
                    with conn.transaction():
                        counts.update(store.write(conn, [m]))
                except psycopg.OperationalError:
                    raise
                except psycopg.Error as exc:
                    reason = f"database: {str(exc).strip().splitlines()[0]}"
                    bad.append(Rejected(m.topic, m.payload, reason))
            counts.update(store.write(conn, [], bad))
        return counts
