"""Messages as a sprayer's gateway sends them (valid by gateway/farmlink/schemas), a QoS 1 publisher
that waits for each PUBACK, and reading the farm database back."""
from __future__ import annotations

import json
import time
import uuid

import paho.mqtt.client as mqtt
import psycopg

from farm.ingest import broker_address
from waiting import wait_until

DAY0 = 1_780_000_000.0            # 2026-05-28 20:26:40 UTC


def envelope(kind: str, sprayer: str, epoch: str, id_: int, at: float) -> dict:
    return {"schema": f"orchard.{kind}/1", "sprayer": sprayer, "epoch": epoch, "id": id_, "at": at}


def new_epoch() -> str:
    return uuid.uuid4().hex


def flow(sprayer: str, epoch: str, id_: int, plc_run: int, seq: int, left_l: float, right_l: float,
         at: float, block: str | None = "B1", product: str | None = "copper") -> dict:
    return {**envelope("flow", sprayer, epoch, id_, at), "plc_run": plc_run, "seq": seq, "time_ms": seq * 1000,
            "flow_lph": 600.0, "pressure_bar": 8.0, "left_l": left_l, "right_l": right_l, "valves": 0x801F,
            "mode": 2, "alarms": 0, "block": block, "product": product}


def status(sprayer: str, epoch: str, id_: int, at: float) -> dict:
    return {**envelope("status", sprayer, epoch, id_, at), "link": "up", "mode": "SENSOR", "alarms": [],
            "block": "B1", "product": "copper"}


def tree(name: str, lat: float, lon: float, volume: float, side: str = "left", **extra) -> dict:
    return {"tree": name, "side": side, "lat_deg": lat, "lon_deg": lon, "volume_m3": volume, **extra}


def asapplied(sprayer: str, epoch: str, id_: int, pass_id: str, block: str, product: str, started_at: float,
              length_m: float, row_spacing_m: float, trees: list[dict]) -> dict:
    return {**envelope("asapplied", sprayer, epoch, id_, started_at + 60), "pass_id": pass_id, "block": block,
            "product": product, "row": "R1", "started_at": started_at, "ended_at": started_at + 60,
            "length_m": length_m, "row_spacing_m": row_spacing_m, "area_m2": length_m * row_spacing_m,
            "litres": sum(t["litres"] for t in trees), "off_target_l": 0.0, "trees": trees}


def treemap(sprayer: str, epoch: str, id_: int, survey_id: str, block: str, surveyed_at: float,
            trees: list[dict]) -> dict:
    return {**envelope("treemap", sprayer, epoch, id_, surveyed_at), "survey_id": survey_id, "block": block,
            "surveyed_at": surveyed_at, "trees": trees}


class Publisher:
    """One gateway's MQTT client: publish() returns once the broker acknowledged (QoS 1)."""

    def __init__(self, url: str, client_id: str = "test-gateway"):
        host, port = broker_address(url)
        self.client = mqtt.Client(mqtt.CallbackAPIVersion.VERSION2, client_id=client_id)
        self.client.connect(host, port)
        self.client.loop_start()

    def publish(self, doc: dict | bytes, topic: str | None = None) -> None:
        payload = doc if isinstance(doc, bytes) else json.dumps(doc).encode()
        if topic is None:
            assert isinstance(doc, dict)
            topic = f"orchard/v1/{doc['sprayer']}/{doc['schema'].split('.')[1].split('/')[0]}"
        info = self.client.publish(topic, payload, qos=1)
        info.wait_for_publish(10)
        assert info.is_published(), f"no PUBACK for {topic}"

    def close(self) -> None:
        self.client.disconnect()
        self.client.loop_stop()


def count(dsn: str, table: str) -> int:
    with psycopg.connect(dsn) as c:
        return c.execute(f"SELECT count(*) FROM {table}").fetchone()[0]


def wait_count(dsn: str, table: str, n: int, timeout_s: float = 10.0) -> None:
    wait_until(lambda: count(dsn, table) >= n, timeout_s, f"{n} rows in {table}")
    time.sleep(0.3)          # and nothing more comes (a double would show here)
