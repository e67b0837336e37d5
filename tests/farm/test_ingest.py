"""The ingest between a real Mosquitto and a real PostgreSQL + PostGIS: replays stored once, litres
from cumulative counters, bad messages rejected with the path, and nothing lost across a crash."""
from __future__ import annotations

import os
import signal
import subprocess
import sys

import psycopg
import pytest

from farm.ingest import Ingest
from farm.migrate import migrate
from farm_helpers import DAY0, Publisher, count, flow, new_epoch, status, wait_count
from waiting import wait_until

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


@pytest.fixture
def db(farm_db):
    migrate(farm_db)
    return farm_db


@pytest.fixture
def running(mosquitto, db):
    with Ingest(mosquitto.url, db, client_id="ingest-under-test") as ingest:
        pub = Publisher(mosquitto.url)
        yield ingest, pub
        pub.close()


def rollup(dsn: str) -> dict:
    with psycopg.connect(dsn) as c:
        return {(b, p, s): round(v, 9) for b, p, s, v in
                c.execute("SELECT block, product, sprayer, sum(litres) FROM flow_daily GROUP BY 1, 2, 3")}


def rebuilt(dsn: str) -> dict:
    with psycopg.connect(dsn) as c:
        return {(b, p, s): round(v, 9) for b, p, s, v in
                c.execute("SELECT block, product, sprayer, sum(litres) FROM flow_litres GROUP BY 1, 2, 3")}


def test_replayed_messages_are_stored_once(running, db):
    ingest, pub = running
    epoch = new_epoch()
    docs = [flow("s1", epoch, i, 1, i, 2.0 * i, 1.0 * i, DAY0 + i) for i in range(1, 6)]
    docs.append(status("s1", epoch, 6, DAY0 + 6))
    for d in docs + docs[2:] + docs:          # a replay after a reconnect, and another
        pub.publish(d)
    wait_count(db, "flow", 5)
    wait_until(lambda: ingest.counts["duplicate"] == len(docs) + len(docs[2:]), what="the duplicates counted")
    assert count(db, "flow") == 5 and count(db, "status") == 1
    assert rollup(db) == {("B1", "copper", "s1"): 15.0}        # 5 x (2 + 1) l, not twice that
    with psycopg.connect(db) as c:
        assert c.execute("SELECT status->>'mode', last_at FROM sprayers").fetchone() == ("SENSOR", DAY0 + 6)


def test_litres_from_cumulative_counters_across_a_plc_restart_gaps_and_late_records(running, db):
    _, pub = running
    epoch = new_epoch()
    # run 1: seq 1..5 cumulative (left + right) 10, 25, 30, 42, 50; seq 4 arrives late, 6-7 never (a gap)
    run1 = {1: (6, 4), 2: (15, 10), 3: (18, 12), 4: (25, 17), 5: (30, 20), 8: (40, 30)}
    block_of = {1: "B1", 2: "B1", 3: "B1", 4: "B1", 5: "B2", 8: "B2"}
    docs = {seq: flow("s2", epoch, seq, 1, seq, left, right, DAY0 + seq, block=block_of[seq])
            for seq, (left, right) in run1.items()}
    for seq in (1, 2, 3, 5, 8):
        pub.publish(docs[seq])
    wait_count(db, "flow", 5)
    # without seq 4 yet: B1 = 30, B2 = (50 - 30) + (70 - 50)
    assert rollup(db) == {("B1", "copper", "s2"): 30.0, ("B2", "copper", "s2"): 40.0}
    pub.publish(docs[4])
    wait_count(db, "flow", 6)
    # seq 4 (B1) took 42 - 30 = 12 of what seq 5 (B2) had counted: B1 = 42, B2 = 8 + 20
    assert rollup(db) == {("B1", "copper", "s2"): 42.0, ("B2", "copper", "s2"): 28.0}
    # the PLC restarts: run 2 counts from 0 again (first record 3 l, then 3.5 more), no job set
    pub.publish(flow("s2", epoch, 20, 2, 1, 2.0, 1.0, DAY0 + 100, block=None, product=None))
    pub.publish(flow("s2", epoch, 21, 2, 2, 4.0, 2.5, DAY0 + 101, block=None, product=None))
    wait_count(db, "flow", 8)
    expected = {("B1", "copper", "s2"): 42.0, ("B2", "copper", "s2"): 28.0, (None, None, "s2"): 6.5}
    assert rollup(db) == expected
    assert rebuilt(db) == expected            # the incremental rollup agrees with one made from scratch


def test_a_malformed_message_is_rejected_with_its_path_and_the_next_good_one_stored(running, db):
    ingest, pub = running
    epoch = new_epoch()
    bad = flow("s3", epoch, 1, 1, 1, 1.0, 1.0, DAY0)
    bad["left_l"] = "lots"
    pub.publish(bad)
    pub.publish(b"{not json", topic="orchard/v1/s3/flow")
    pub.publish(flow("s3", epoch, 2, 1, 2, 2.0, 2.0, DAY0 + 1), topic="orchard/v1/s3/weather")
    pub.publish(flow("s9", epoch, 3, 1, 3, 2.0, 2.0, DAY0 + 1), topic="orchard/v1/s3/flow")
    huge = flow("s3", epoch, 4, 1, 4, 2.0, 2.0, DAY0 + 1)
    huge["seq"] = 2 ** 70
    pub.publish(huge)
    pub.publish(flow("s3", epoch, 5, 1, 5, 3.0, 2.0, DAY0 + 2))
    wait_count(db, "flow", 1)
    wait_until(lambda: count(db, "rejected") == 5, what="5 rejected")
    with psycopg.connect(db) as c:
        rows = c.execute("SELECT topic, payload, error FROM rejected ORDER BY n").fetchall()
        stored = c.execute("SELECT seq FROM flow").fetchall()
    errors = [e for _, _, e in rows]
    assert errors[0].startswith("$.left_l: 'lots' is not of type 'number'")
    assert errors[1].startswith("payload: not JSON")
    assert "kind 'weather' is not one of" in errors[2]
    assert errors[3] == "$.sprayer: 's9' is not the topic's sprayer 's3'"
    assert errors[4] == f"$.seq: {2 ** 70} does not fit 64 bits"
    assert bytes(rows[1][1]) == b"{not json"                         # kept as it came
    assert stored == [(5,)]
    assert ingest.counts["rejected"] == 5 and ingest.counts["flow"] == 1


def _start_ingest(url: str, dsn: str, log) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "sprayer", "farm", "ingest", "--broker", url, "--db", dsn,
                             "--client-id", "crash-test", "--report-s", "0.5"],
                            cwd=ROOT, stdout=log, stderr=subprocess.STDOUT)


def test_an_ingest_killed_and_restarted_stores_what_the_broker_kept(mosquitto, db, tmp_path):
    log_path = tmp_path / "ingest.log"
    epoch = new_epoch()
    docs = [flow("s4", epoch, i, 1, i, 1.0 * i, 0.5 * i, DAY0 + i) for i in range(1, 601)]
    with open(log_path, "ab") as log:
        proc = _start_ingest(mosquitto.url, db, log)
        try:
            wait_until(lambda: "MQTT session" in log_path.read_text(), 20, "the ingest's MQTT session")
            pub = Publisher(mosquitto.url)
            for d in docs[:300]:
                pub.publish(d)
            os.kill(proc.pid, signal.SIGKILL)           # mid-stream: some seen but not committed, or not acked
            proc.wait(10)
            stored_at_kill = count(db, "flow")
            for d in docs[300:]:                          # while the ingest is down: the broker keeps them
                pub.publish(d)
            pub.close()
            assert count(db, "flow") == stored_at_kill
            proc = _start_ingest(mosquitto.url, db, log)
            wait_count(db, "flow", 600, 30)
        finally:
            proc.send_signal(signal.SIGTERM)
            proc.wait(15)
    assert count(db, "flow") == 600
    assert rollup(db) == {("B1", "copper", "s4"): 900.0}            # 600 x 1.5 l, cumulative
    assert "stopped:" in log_path.read_text()


def test_the_ingest_logs_in_over_tls_and_a_missing_password_is_refused_before_connecting(db, tmp_path, monkeypatch):
    from farm.services import Mosquitto, ServiceUnavailable
    from farm_fixtures import service_unavailable
    from gateway.tls import self_signed
    cert, key = self_signed(tmp_path / "tls", ["127.0.0.1"])
    try:
        broker = Mosquitto(users={"ingest": "i-secret", "s1": "s-secret"}, tls=(cert, key))
    except ServiceUnavailable as e:
        service_unavailable(e)
    url = f"mqtts://ingest@127.0.0.1:{broker.port}"
    with pytest.raises(ValueError, match=r"needs its password in \$FARM_MQTT_PASSWORD"):
        Ingest(url, db)
    monkeypatch.setenv("FARM_MQTT_PASSWORD", "i-secret")
    with broker, Ingest(url, db, ca_file=str(cert)):
        import paho.mqtt.client as mqtt
        pub = mqtt.Client(mqtt.CallbackAPIVersion.VERSION2, client_id="s1-gateway")
        pub.username_pw_set("s1", "s-secret")
        pub.tls_set(ca_certs=str(cert))
        pub.connect("127.0.0.1", broker.port)
        pub.loop_start()
        epoch = new_epoch()
        import json
        for i in range(1, 4):
            pub.publish("orchard/v1/s1/flow", json.dumps(flow("s1", epoch, i, 1, i, 1.0 * i, 0.0, DAY0 + i)),
                        qos=1).wait_for_publish(5)
        wait_count(db, "flow", 3)
        pub.disconnect()
        pub.loop_stop()
