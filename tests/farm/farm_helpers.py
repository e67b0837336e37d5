"""Messages as a sprayer's gateway sends them (valid by gateway/farmlink/schemas), a QoS 1 publisher
that waits for each PUBACK, and reading the farm database back."""
from __future__ import annotations

import contextlib
import json
import re
import time
import uuid
from pathlib import Path
from typing import Iterator, Mapping

import paho.mqtt.client as mqtt
import psycopg

from farm.services import Mosquitto, ServiceUnavailable
from farm_fixtures import service_unavailable
from gateway.farmlink.broker import parse_broker
from gateway.tls import self_signed
from waiting import wait_until

CONF_DIR = Path(__file__).resolve().parents[2] / "farm" / "mosquitto"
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
        broker = parse_broker(url)
        self.client = mqtt.Client(mqtt.CallbackAPIVersion.VERSION2, client_id=client_id)
        self.client.connect(broker.host, broker.port)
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


# ------------------------------------------------------------ a small farm whose figures are known by hand
T1 = 1_780_012_800.0              # 2026-05-29 00:00:00 UTC
DAY1, DAY2 = "2026-05-29", "2026-05-30"
LAT, LON = 46.0, 11.0


def known_farm() -> list[tuple[str, dict]]:
    """(topic, document) of a small farm: 2 sprayers, 2 blocks, 2 products, 2 days; see test_queries."""
    e1, e2 = "a" * 32, "b" * 32
    docs = [
        # s1 on B1 with copper on day 1: cumulative 10 then 25 l -> 25 l
        flow("s1", e1, 1, 1, 1, 4.0, 6.0, T1 + 3600, "B1", "copper"),
        flow("s1", e1, 2, 1, 2, 10.0, 15.0, T1 + 3660, "B1", "copper"),
        # s2 on B2 with sulphur on day 1: 5 then 10 l -> 10 l
        flow("s2", e2, 1, 1, 1, 2.0, 3.0, T1 + 7200, "B2", "sulphur"),
        flow("s2", e2, 2, 1, 2, 5.0, 5.0, T1 + 7260, "B2", "sulphur"),
        # s1 on B1 with sulphur on day 2, same PLC run: 45 - 25 -> 20 l
        flow("s1", e1, 3, 1, 3, 20.0, 25.0, T1 + 86400 + 3600, "B1", "sulphur"),
        asapplied("s1", e1, 4, "p1", "B1", "copper", T1 + 3600, 100.0, 4.0, [
            tree("T1", LAT, LON, 2.0, litres=2.4, l_per_m3=1.2),
            tree("T2", LAT + 0.00005, LON, 1.0, litres=0.4, l_per_m3=0.4)]),
        asapplied("s1", e1, 5, "p2", "B1", "sulphur", T1 + 86400 + 3600, 50.0, 4.0, [
            tree("T1", LAT, LON, 2.0, litres=1.6, l_per_m3=0.8)]),
        asapplied("s2", e2, 3, "p3", "B2", "sulphur", T1 + 7200, 80.0, 5.0, []),
        treemap("s1", e1, 6, "old", "B1", T1 - 86400, [
            tree("T1", LAT, LON, 1.5), tree("T2", LAT + 0.00005, LON, 0.8), tree("T3", LAT + 0.0001, LON, 0.5)]),
        treemap("s1", e1, 7, "new", "B1", T1, [
            tree("T1", LAT, LON, 2.0, row="R1", height_m=3.1, sections_m3=[0.5, 1.0, 0.5]),
            tree("T2", LAT + 0.00005, LON, 1.0, row="R1")]),
    ]
    return [(f"orchard/v1/{d['sprayer']}/{d['schema'].split('.')[1].split('/')[0]}", d) for d in docs]


def load_known_farm(dsn: str) -> None:
    from farm.messages import Message, parse
    from farm.store import write
    parsed = [parse(t, json.dumps(d).encode()) for t, d in known_farm()]
    assert all(isinstance(p, Message) for p in parsed), parsed
    with psycopg.connect(dsn) as c:
        write(c, parsed)          # type: ignore[arg-type]


@contextlib.contextmanager
def shipped_broker(tmp_path: Path, users: Mapping[str, str]) -> Iterator[tuple[Mosquitto, Path]]:
    """A real Mosquitto running the repository's farm/mosquitto/orchard.conf and orchard.acl (its
    /etc paths pointed at the broker's own dir, its port at a free one on 127.0.0.1) with these
    users; yields (broker, the CA file its self-signed certificate is)."""
    cert, key = self_signed(tmp_path / "tls", ["127.0.0.1"])
    try:
        m = Mosquitto(users=users, tls=(cert, key), acl=CONF_DIR / "orchard.acl")
    except ServiceUnavailable as e:
        service_unavailable(e)
        raise
    made = {"certfile": m.dir / cert.name, "keyfile": m.dir / key.name, "password_file": m.dir / "passwd",
            "acl_file": m.dir / "orchard.acl"}
    conf = (CONF_DIR / "orchard.conf").read_text()
    assert set(re.findall(r"^(certfile|keyfile|password_file|acl_file) /etc/mosquitto/", conf, re.M)) == set(made)
    for key_name, path in made.items():
        conf = re.sub(rf"^{key_name} .*$", f"{key_name} {path}", conf, flags=re.M)
    conf = re.sub(r"^listener 8883$", f"listener {m.port} 127.0.0.1", conf, flags=re.M)
    m.config.write_text(conf + f"persistence true\npersistence_location {m.dir}/\nlog_dest file {m.log}\n")
    with m:
        yield m, cert
