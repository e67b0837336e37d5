"""What the farm-link tests share: a subscriber that collects what the broker delivers (its own
persistent QoS 1 session, so it also gets what was published while it was away), and flow records."""
from __future__ import annotations

import json
import threading

import paho.mqtt.client as mqtt
from paho.mqtt.enums import CallbackAPIVersion

from gateway.plc.flowlog import FlowRecord
from waiting import wait_until


def rec(seq: int, alarms: int = 0) -> FlowRecord:
    return FlowRecord(seq, seq * 1000, 300.0, 5.0, 0.1 * seq, 0.2 * seq, 0x801F, 2, alarms)


class Collector:
    def __init__(self, broker, pattern: str = "orchard/v1/#", client_id: str = "farm-test-sub"):
        self.lock = threading.Lock()
        self.got: list[tuple[str, dict]] = []
        self.connected = threading.Event()
        c = mqtt.Client(CallbackAPIVersion.VERSION2, client_id=client_id, clean_session=False,
                        protocol=mqtt.MQTTv311)
        c.reconnect_delay_set(1, 1)

        def on_connect(client, _u, _f, rc, _p=None):
            client.subscribe(pattern, qos=1)
            self.connected.set()

        def on_message(_c, _u, msg):
            with self.lock:
                self.got.append((msg.topic, json.loads(msg.payload)))
        c.on_connect, c.on_message = on_connect, on_message
        c.connect_async(broker.host, broker.port, 5)
        c.loop_start()
        self.client = c
        assert self.connected.wait(10), "the test subscriber did not connect"

    def messages(self, kind: str | None = None) -> list[dict]:
        with self.lock:
            return [d for t, d in self.got if kind is None or t.endswith("/" + kind)]

    def wait_seqs(self, n: int, timeout_s: float = 20.0) -> list[dict]:
        """The flow messages once seq 1..n have all arrived (duplicates allowed)."""
        return wait_until(lambda: (f := self.messages("flow")) and {d["seq"] for d in f} >= set(range(1, n + 1))
                          and f, timeout_s, what=f"flow records 1..{n} at the subscriber")

    def close(self) -> None:
        self.client.disconnect()
        self.client.loop_stop()


def first_seen_ids(msgs: list[dict]) -> list[int]:
    """Outbox ids in the order they first arrived (a duplicate is a resend, not a new message)."""
    seen: set[int] = set()
    out = []
    for d in msgs:
        if d["id"] not in seen:
            seen.add(d["id"])
            out.append(d["id"])
    return out
