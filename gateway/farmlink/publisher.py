"""The publisher: sends the outbox to the farm's MQTT broker (paho-mqtt 2.x), QoS 1, in id order.

One thread of its own (with its own SQLite connection) feeds paho at most `window` unacknowledged
messages at a time (paho's max_inflight_messages is the same window, so a long backlog streams
without waiting for each PUBACK, yet in order); paho's network thread only notes each PUBACK's
message id, and the feeder marks those rows sent. The session is persistent (clean_session False,
a client id made of the sprayer and the outbox epoch): paho itself resends what was in flight
when a connection broke, and reconnects with back-off; on a new process the feeder starts again
at the oldest unsent row. Nothing here runs in, or waits for, the gateway's PLC thread.
It also puts the status into the outbox every status_period_s, and prunes rows acknowledged
more than keep_sent_s ago.
"""
from __future__ import annotations

import collections
import sqlite3
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping

import paho.mqtt.client as mqtt
from paho.mqtt.enums import CallbackAPIVersion

from gateway.farmlink.broker import log_in, parse_broker, password
from gateway.farmlink.outbox import Outbox
from gateway.farmlink.recorder import FarmRecorder

PASSWORD_ENV = "SPRAYER_FARM_PASSWORD"   # the password of the URL's user (never in the URL itself)
WINDOW = 100                   # messages in flight
KEEP_SENT_S = 7 * 86400.0      # acknowledged rows kept a week (what was sent, for a look back)
STATUS_PERIOD_S = 10.0
PRUNE_PERIOD_S = 600.0
TICK_S = 0.05                  # the feeder's longest sleep: how soon a new row goes out
BACKLOG_PERIOD_S = 1.0         # the backlog count is refreshed this often (a COUNT over unsent rows)
KEEPALIVE_S = 15
RECONNECT_MIN_S, RECONNECT_MAX_S = 1, 30


@dataclass(frozen=True)
class PublisherSettings:
    window: int = WINDOW
    keep_sent_s: float = KEEP_SENT_S
    status_period_s: float = STATUS_PERIOD_S
    reconnect_min_s: int = RECONNECT_MIN_S
    reconnect_max_s: int = RECONNECT_MAX_S
    keepalive_s: int = KEEPALIVE_S


class Publisher:
    """start() / stop(); state() for the status. `status` (optional) gives the gateway's status
    (GatewayService.status()) for the status message. `url`: mqtt://[NAME@]HOST[:PORT] or mqtts://
    (TLS, verified against ca_file or the system's CAs); NAME's password from $SPRAYER_FARM_PASSWORD."""

    def __init__(self, logbook_path: Path | str, recorder: FarmRecorder, url: str, *,
                 status: Callable[[], Mapping[str, Any]] | None = None,
                 settings: PublisherSettings = PublisherSettings(), ca_file: Path | str | None = None):
        self.broker = parse_broker(url, "--farm")
        self.host, self.port = self.broker.host, self.broker.port
        self.ca_file = ca_file
        password(self.broker, PASSWORD_ENV, ca_file)        # a missing password fails here, not in the thread
        if settings.window < 1:
            raise ValueError(f"publisher window {settings.window}: at least 1 message in flight")
        self.url = url
        self.path = Path(logbook_path)
        self.recorder = recorder
        self.status_source = status
        self.settings = settings
        db = sqlite3.connect(str(self.path))    # the epoch (and a bad path) known before the thread starts
        try:
            self.epoch = Outbox(db).epoch
        finally:
            db.close()
        self.client_id = f"orchard-{recorder.sprayer}-{self.epoch[:12]}"
        self._acks: collections.deque[int] = collections.deque()      # PUBACKed mids, from paho's thread
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._state: dict[str, Any] = {"state": "connecting", "backlog": None, "last_ack_at": None,
                                       "broker": url, "error": None, "sent": 0}
        self._thread: threading.Thread | None = None

    # ------------------------------------------------------------ lifecycle
    def start(self) -> "Publisher":
        self._thread = threading.Thread(target=self._run, name=f"farmlink-{self.recorder.sprayer}", daemon=True)
        self._thread.start()
        return self

    def stop(self, timeout_s: float = 5.0) -> None:
        self._stop.set()
        self._wake.set()
        if self._thread is not None:
            self._thread.join(timeout_s)

    def __enter__(self) -> "Publisher":
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def state(self) -> dict[str, Any]:
        """state (connecting, connected, stopped), backlog (unsent rows), last_ack_at (Unix s),
        broker, error (the last problem), sent (messages acknowledged since start)."""
        with self._lock:
            return dict(self._state)

    def notify(self) -> None:
        """A row was put: send it now rather than at the next tick."""
        self._wake.set()

    def _set(self, **kv: Any) -> None:
        with self._lock:
            self._state.update(kv)

    # ------------------------------------------------------------ paho's thread
    def _on_connect(self, _c: mqtt.Client, _u: object, _flags: object, rc: Any, _p: object = None) -> None:
        if rc.is_failure:
            self._set(state="connecting", error=f"broker {self.url} refused the connection: {rc}")
        else:
            self._set(state="connected", error=None)
        self._wake.set()

    def _on_disconnect(self, _c: mqtt.Client, _u: object, _flags: object, rc: Any, _p: object = None) -> None:
        with self._lock:
            # a refused CONNACK is followed by a disconnect: its reason (not authorized) is what to show
            lost = rc.is_failure and self._state["state"] == "connected"
            self._state.update(state="stopped" if self._stop.is_set() else "connecting",
                               **({"error": f"broker {self.url}: connection lost ({rc})"} if lost else {}))

    def _on_publish(self, _c: mqtt.Client, _u: object, mid: int, _rc: object, _p: object) -> None:
        # called under paho's own message lock: note the mid and let the feeder do the rest
        self._acks.append(mid)
        self._wake.set()

    def _client(self) -> mqtt.Client:
        s = self.settings
        c = mqtt.Client(CallbackAPIVersion.VERSION2, client_id=self.client_id, clean_session=False,
                        protocol=mqtt.MQTTv311)
        c.max_inflight_messages_set(s.window)
        c.max_queued_messages_set(0)                # the outbox is the queue; paho never drops one
        c.reconnect_delay_set(s.reconnect_min_s, s.reconnect_max_s)
        c.on_connect, c.on_disconnect, c.on_publish = self._on_connect, self._on_disconnect, self._on_publish
        log_in(c, self.broker, PASSWORD_ENV, self.ca_file)
        return c

    # ------------------------------------------------------------ the feeder
    def _run(self) -> None:
        db = sqlite3.connect(str(self.path), timeout=30.0)
        outbox = Outbox(db)
        client = self._client()
        client.connect_async(self.host, self.port, self.settings.keepalive_s)
        client.loop_start()                         # paho's thread: connect, retry with back-off, resend
        inflight: dict[int, int] = {}               # mid -> outbox id, handed to paho and not acknowledged
        cursor = 0                                  # highest outbox id handed to paho
        now = time.monotonic()
        next_status = now + min(1.0, self.settings.status_period_s)
        next_prune = now
        next_backlog = now
        try:
            while True:
                stopping = self._stop.is_set()
                self._wake.clear()
                try:
                    self._ack(outbox, inflight)
                    now = time.monotonic()
                    if stopping:
                        break
                    if now >= next_backlog:
                        self._set(backlog=outbox.backlog())
                        next_backlog = now + BACKLOG_PERIOD_S
                    if self.status_source is not None and now >= next_status:
                        self.recorder.status(outbox, self.status_source())
                        next_status = now + self.settings.status_period_s
                    if self.state()["state"] == "connected" and len(inflight) < self.settings.window:
                        for row in outbox.unsent(cursor, self.settings.window - len(inflight)):
                            info = client.publish(row.topic, row.payload, qos=1)
                            inflight[info.mid] = row.id
                            cursor = row.id
                    if now >= next_prune:
                        outbox.prune(time.time() - self.settings.keep_sent_s)
                        next_prune = now + PRUNE_PERIOD_S
                except sqlite3.Error as exc:        # a locked or full disk: said, then tried again
                    self._set(error=f"outbox {self.path}: {exc}")
                self._wake.wait(TICK_S)
            # a short grace for the PUBACKs of what is in flight, so a clean stop leaves little to resend
            deadline = time.monotonic() + 1.0
            while inflight and time.monotonic() < deadline and self.state()["state"] == "connected":
                self._wake.wait(0.05)
                self._wake.clear()
                self._ack(outbox, inflight)
        finally:
            client.disconnect()
            client.loop_stop()
            self._set(state="stopped", backlog=outbox.backlog())
            db.close()

    def _ack(self, outbox: Outbox, inflight: dict[int, int]) -> None:
        mids = []
        while self._acks:
            mids.append(self._acks.popleft())
        ids = [inflight.pop(m) for m in mids if m in inflight]
        if ids:
            outbox.mark_sent(ids)
            with self._lock:
                self._state["last_ack_at"] = time.time()
                self._state["sent"] += len(ids)
