"""farm/services.py for real: a Mosquitto broker that carries QoS 1 messages and keeps those queued
for a persistent session across a restart, a PostgreSQL cluster with PostGIS, and nothing of
either left running after its context."""
import os
import queue
import re
from pathlib import Path

import paho.mqtt.client as mqtt
import psycopg
import pytest

from farm import services
from farm.services import Mosquitto, Postgres, ServiceUnavailable
from waiting import wait_until


def _client(broker: Mosquitto, client_id: str, clean: bool = True) -> mqtt.Client:
    c = mqtt.Client(mqtt.CallbackAPIVersion.VERSION2, client_id=client_id, clean_session=clean)
    c.connect(broker.host, broker.port)
    c.loop_start()
    return c


def _subscriber(broker: Mosquitto, client_id: str, topic: str, clean: bool = True) -> tuple[mqtt.Client, "queue.Queue[mqtt.MQTTMessage]"]:
    got: "queue.Queue[mqtt.MQTTMessage]" = queue.Queue()
    subscribed = queue.Queue()
    c = mqtt.Client(mqtt.CallbackAPIVersion.VERSION2, client_id=client_id, clean_session=clean)
    c.on_message = lambda _c, _u, msg: got.put(msg)
    c.on_connect = lambda cl, _u, _f, _rc, _p: cl.subscribe(topic, qos=1)
    c.on_subscribe = lambda _c, _u, _mid, codes, _p: subscribed.put(codes)
    c.connect(broker.host, broker.port)
    c.loop_start()
    codes = subscribed.get(timeout=5)
    assert [int(x.value) for x in codes] == [1], f"subscription not granted at QoS 1: {codes}"
    return c, got


def _stop(c: mqtt.Client) -> None:
    c.disconnect()
    c.loop_stop()


def _family(pid: int) -> set[int]:
    """pid and every process whose parent is in the set (PostgreSQL's backends and workers)."""
    family = {pid}
    grew = True
    while grew:
        grew = False
        for p in Path("/proc").iterdir():
            if p.name.isdigit() and int(p.name) not in family:
                try:
                    ppid = int((p / "stat").read_text().rsplit(")", 1)[1].split()[1])
                except (OSError, IndexError, ValueError):
                    continue
                if ppid in family:
                    family.add(int(p.name))
                    grew = True
    return family


def _alive(pid: int) -> bool:
    try:
        state = (Path("/proc") / str(pid) / "stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def _uid(pid: int) -> int | None:
    """The process's effective uid; None when it has exited meanwhile (a short-lived worker)."""
    try:
        status = (Path("/proc") / str(pid) / "status").read_text()
    except OSError:
        return None
    return next(int(line.split()[2]) for line in status.splitlines() if line.startswith("Uid:"))


def test_qos1_round_trip_through_the_broker(mosquitto):
    assert mosquitto.url == f"mqtt://127.0.0.1:{mosquitto.port}"
    sub, got = _subscriber(mosquitto, "ingest-rt", "orchard/v1/+/flow")
    pub = _client(mosquitto, "sprayer-rt")
    info = pub.publish("orchard/v1/s01/flow", b'{"id": 1}', qos=1)
    info.wait_for_publish(timeout=5)
    assert info.is_published(), "no PUBACK from the broker"
    msg = got.get(timeout=5)
    assert (msg.topic, msg.payload, msg.qos) == ("orchard/v1/s01/flow", b'{"id": 1}', 1)
    _stop(pub)
    _stop(sub)


def test_messages_queued_for_a_persistent_session_survive_a_restart(mosquitto):
    sub, _ = _subscriber(mosquitto, "ingest-persist", "orchard/v1/#", clean=False)
    _stop(sub)  # away: the broker queues QoS 1 messages for the session
    pub = _client(mosquitto, "sprayer-persist")
    for i in range(1, 6):
        info = pub.publish("orchard/v1/s02/alarm", f'{{"id": {i}}}'.encode(), qos=1)
        info.wait_for_publish(timeout=5)
        assert info.is_published()
    _stop(pub)
    port, pid = mosquitto.port, mosquitto.pid
    mosquitto.stop()
    assert not _alive(pid)
    mosquitto.start()
    assert mosquitto.port == port and mosquitto.pid not in (None, pid)
    sub, got = _subscriber(mosquitto, "ingest-persist", "orchard/v1/#", clean=False)
    payloads = [got.get(timeout=5).payload for _ in range(5)]
    assert payloads == [f'{{"id": {i}}}'.encode() for i in range(1, 6)]
    _stop(sub)


def test_a_clean_session_gets_nothing_queued_so_the_persistence_test_means_something(mosquitto):
    sub, _ = _subscriber(mosquitto, "ingest-clean", "orchard/v1/#", clean=True)
    _stop(sub)
    pub = _client(mosquitto, "sprayer-clean")
    pub.publish("orchard/v1/s03/alarm", b"x", qos=1).wait_for_publish(timeout=5)
    _stop(pub)
    sub, got = _subscriber(mosquitto, "ingest-clean", "orchard/v1/#", clean=True)
    with pytest.raises(queue.Empty):
        got.get(timeout=0.5)
    _stop(sub)


def test_postgis_answers_in_a_fresh_database(farm_db, postgres):
    with psycopg.connect(farm_db) as conn:
        assert conn.execute("SELECT ST_AsText(ST_MakePoint(16.5, 48.25))").fetchone() == ("POINT(16.5 48.25)",)
        tables = conn.execute("SELECT tablename FROM pg_tables WHERE schemaname = 'public'").fetchall()
        assert tables == [("spatial_ref_sys",)], "a fresh database holds PostGIS's table only"
    assert farm_db.startswith(f"postgresql://orchard@127.0.0.1:{postgres.port}/")


def test_each_farm_db_is_its_own(farm_db, postgres):
    other = postgres.create_database("farm_other")
    with psycopg.connect(farm_db) as a:
        a.execute("CREATE TABLE t (x int)")
        a.commit()
    with psycopg.connect(other) as b:
        assert b.execute("SELECT to_regclass('public.t')").fetchone() == (None,)


def test_a_bad_database_name_is_refused(postgres):
    with pytest.raises(ValueError, match=re.escape("Robert'); DROP")):
        postgres.create_database("Robert'); DROP")


def test_servers_run_unprivileged_and_are_gone_after_the_context():
    try:
        broker, cluster = Mosquitto(), Postgres()
    except ServiceUnavailable as e:
        if os.environ.get("FARM_SERVICES_REQUIRED") == "1":
            pytest.fail(str(e))
        pytest.skip(str(e))
    with broker, cluster:
        cluster.create_database("farm_gone")
        conn = psycopg.connect(cluster.dsn)  # a backend of its own, left open on purpose
        pids = _family(broker.pid) | _family(cluster.pid)
        assert len(pids) >= 4, f"expected the broker, the postmaster and its workers: {pids}"
        if os.geteuid() == 0:
            assert 0 not in {_uid(p) for p in pids}, "a server runs as root"
        dirs = [broker.dir, cluster.dir]
    conn.close()
    wait_until(lambda: not any(_alive(p) for p in pids), 5, "every server process to exit")
    assert not any(d.exists() for d in dirs)


def test_missing_binaries_raise_service_unavailable(monkeypatch, tmp_path):
    with pytest.raises(ServiceUnavailable, match="mosquitto not found at /nonexistent/mosquitto"):
        Mosquitto(binary="/nonexistent/mosquitto")
    monkeypatch.setattr(services, "PG_BIN_DIRS", (str(tmp_path),))
    with pytest.raises(ServiceUnavailable, match=f"initdb/postgres not found in {tmp_path}"):
        Postgres()
