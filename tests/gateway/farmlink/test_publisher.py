"""The publisher against a real Mosquitto broker (127.0.0.1, an ephemeral port, persistence on):
every record once and in order; the broker stopped and restarted mid-stream; the gateway process
killed mid-stream and restarted. Nothing recorded is lost; duplicates may reach the wire."""
from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

from farmlink_helpers import Collector, first_seen_ids, rec
from gateway.farmlink.messages import Job
from gateway.farmlink.publisher import PASSWORD_ENV, Publisher, PublisherSettings
from gateway.farmlink.recorder import FarmRecorder
from gateway.farmlink.schemas import problems
from gateway.logbook import Logbook
from gateway.plc.exchange_map import load
from waiting import wait_until

BITS = load().alarm_bits
FAST = PublisherSettings(window=8, reconnect_min_s=1, reconnect_max_s=1, status_period_s=0.5)
HERE = Path(__file__).resolve().parent


def sent_ids(path) -> set[int]:
    db = sqlite3.connect(str(path))
    try:
        return {r[0] for r in db.execute("SELECT id FROM farm_outbox WHERE sent_at IS NOT NULL")}
    finally:
        db.close()


def test_a_bad_broker_or_a_missing_password_is_refused_before_the_thread_starts(tmp_path, monkeypatch):
    farm = FarmRecorder("sp-1", BITS, Job("B1", "copper"))
    path = tmp_path / "logbook.sqlite"
    for bad in ("127.0.0.1:1883", "http://x:1", "mqtt://x:99999", "mqtt://x:1/topic", "mqtt://sp-1:pw@x"):
        with pytest.raises(ValueError, match="--farm"):
            Publisher(path, farm, bad)
    monkeypatch.delenv(PASSWORD_ENV, raising=False)
    with pytest.raises(ValueError, match=rf"user 'sp-1' needs its password in \${PASSWORD_ENV}"):
        Publisher(path, farm, "mqtts://sp-1@127.0.0.1:8883")


def test_over_tls_with_a_password_the_records_arrive(tmp_path, monkeypatch):
    from farm.services import Mosquitto, ServiceUnavailable
    from farm_fixtures import service_unavailable
    from gateway.tls import self_signed
    cert, key = self_signed(tmp_path / "tls", ["127.0.0.1"])
    try:
        broker = Mosquitto(users={"sp-tls": "tls-pw", "reader": "reader-pw"}, tls=(cert, key))
    except ServiceUnavailable as e:
        service_unavailable(e)
    path = tmp_path / "logbook.sqlite"
    farm = FarmRecorder("sp-tls", BITS, Job("B1", "copper"))
    book = Logbook(path, farm=farm)
    book.add([rec(s) for s in range(1, 6)], [])
    monkeypatch.setenv(PASSWORD_ENV, "tls-pw")
    with broker:
        with Publisher(path, farm, f"mqtts://sp-tls@127.0.0.1:{broker.port}", settings=FAST, ca_file=cert) as pub:
            wait_until(lambda: pub.state()["backlog"] == 0 and pub.state()["state"] == "connected",
                       what="the backlog sent over TLS")
        monkeypatch.setenv(PASSWORD_ENV, "not-it")
        with Publisher(path, farm, f"mqtts://sp-tls@127.0.0.1:{broker.port}", settings=FAST, ca_file=cert) as pub:
            book.add([rec(6)], [])
            wait_until(lambda: "refused" in (pub.state()["error"] or ""), what=f"the wrong password refused ({pub.state()})")
            assert pub.state()["state"] == "connecting"
    assert len(sent_ids(path)) == 5                    # the record given with the wrong password stays unsent
    book.close()


def test_every_record_arrives_once_in_order_and_is_marked_sent(mosquitto, tmp_path):
    sub = Collector(mosquitto)
    path = tmp_path / "logbook.sqlite"
    farm = FarmRecorder("sp-1", BITS, Job("B1", "copper"))
    book = Logbook(path, farm=farm)
    status = {"link": "up", "mode": "sensor", "alarms": []}
    with Publisher(path, farm, mosquitto.url, status=lambda: status, settings=FAST) as pub:
        for seq in range(1, 301):
            book.add([rec(seq, alarms=BITS["ALM_ESTOP"] if 100 <= seq < 200 else 0)], [])
            if seq % 10 == 0:
                pub.notify()
        flows = sub.wait_seqs(300)
        wait_until(lambda: len(sub.messages("status")) >= 1, what="a status message")
        wait_until(lambda: pub.state()["backlog"] == 0, what="an empty backlog")
        state = pub.state()
    assert [d["seq"] for d in flows] == list(range(1, 301))          # once each, in order
    everything = sub.messages()
    ids = [d["id"] for d in everything]
    assert ids == sorted(ids) and len(set(ids)) == len(ids)            # all kinds, one id order
    for d in everything:
        kind = d["schema"].split(".")[1].split("/")[0]
        assert problems(kind, d) == [], d
    alarms = [(d["name"], d["raised"]) for d in sub.messages("alarm")]
    assert alarms == [("ALM_ESTOP", True), ("ALM_ESTOP", False)]
    assert state["state"] == "connected" and state["last_ack_at"] is not None
    assert sent_ids(path) >= set(ids)
    book.close()
    sub.close()


def test_broker_stopped_mid_stream_nothing_is_lost_and_only_acked_rows_are_marked_sent(mosquitto, tmp_path):
    sub = Collector(mosquitto)
    path = tmp_path / "logbook.sqlite"
    farm = FarmRecorder("sp-2", BITS)
    book = Logbook(path, farm=farm)
    pub = Publisher(path, farm, mosquitto.url, settings=FAST).start()
    for seq in range(1, 101):
        book.add([rec(seq)], [])
        time.sleep(0.002)
    sub.wait_seqs(100)
    mosquitto.stop()
    wait_until(lambda: pub.state()["state"] == "connecting", what="the publisher seeing the broker gone")
    acked_before = sent_ids(path)
    for seq in range(101, 401):                                        # recorded while the broker is gone
        book.add([rec(seq)], [])
    time.sleep(1.0)
    assert sent_ids(path) == acked_before                             # nothing acked, nothing marked
    wait_until(lambda: pub.state()["backlog"] >= 300, what="the backlog counting the unsent rows")
    mosquitto.start()
    flows = sub.wait_seqs(400, timeout_s=30)
    wait_until(lambda: pub.state()["backlog"] == 0, timeout_s=10, what="the backlog replayed")
    pub.stop()
    assert first_seen_ids(flows) == sorted(first_seen_ids(flows))     # replayed in id order
    assert sorted({d["seq"] for d in flows}) == list(range(1, 401))
    got = {d["id"] for d in sub.messages()}
    assert sent_ids(path) <= got                                      # marked sent: the broker had it
    book.close()
    sub.close()


def test_gateway_killed_mid_stream_and_restarted_loses_nothing(mosquitto, tmp_path):
    sub = Collector(mosquitto)
    path = tmp_path / "logbook.sqlite"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(HERE.parents[2]), os.environ.get("PYTHONPATH", "")])}

    def start(first: int, count: int) -> subprocess.Popen:
        return subprocess.Popen([sys.executable, str(HERE / "sim_gateway.py"), str(path), mosquitto.url, "sp-3",
                                 str(first), str(count), "0.01"], stdout=subprocess.PIPE, text=True, env=env)
    proc = start(1, 100_000)
    try:
        for line in proc.stdout:                          # kill it while it records and publishes
            if int(line) >= 150:
                break
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
    finally:
        if proc.poll() is None:
            proc.kill()
    book = Logbook(path)
    stored = book.last_seq()
    book.close()
    assert stored >= 150
    proc = start(stored + 1, 100)
    try:
        flows = sub.wait_seqs(stored + 100, timeout_s=30)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
    assert sorted({d["seq"] for d in flows}) == list(range(1, stored + 101))   # everything stored arrived
    assert first_seen_ids(flows) == sorted(first_seen_ids(flows))
    assert len({d["epoch"] for d in flows}) == 1                     # one file, one epoch across the restart
    sub.close()


def test_a_long_backlog_replays_in_order_once_the_broker_is_there(mosquitto, tmp_path):
    sub = Collector(mosquitto)
    mosquitto.stop()
    path = tmp_path / "logbook.sqlite"
    farm = FarmRecorder("sp-4", BITS)
    book = Logbook(path, farm=farm)
    pub = Publisher(path, farm, mosquitto.url, settings=PublisherSettings(window=50, reconnect_min_s=1,
                                                                           reconnect_max_s=1)).start()
    for start in range(1, 801, 100):
        book.add([rec(s) for s in range(start, start + 100)], [])
    # the backlog is counted once a second: wait for the count of all 800, the broker still down
    wait_until(lambda: pub.state()["backlog"] == 800, what="the backlog of 800 counted")
    assert pub.state()["state"] == "connecting"
    mosquitto.start()
    flows = sub.wait_seqs(800, timeout_s=30)
    wait_until(lambda: pub.state()["backlog"] == 0, what="the backlog replayed")
    pub.stop()
    assert first_seen_ids(flows) == sorted(first_seen_ids(flows))
    assert sorted({d["seq"] for d in flows}) == list(range(1, 801))
    book.close()
    sub.close()


def test_a_publisher_thread_does_not_hold_the_writer(mosquitto, tmp_path):
    """While the publisher sends a backlog, the logbook's writes go on at their pace."""
    path = tmp_path / "logbook.sqlite"
    farm = FarmRecorder("sp-5", BITS)
    book = Logbook(path, farm=farm)
    for start in range(1, 2001, 500):
        book.add([rec(s) for s in range(start, start + 500)], [])
    worst = 0.0
    with Publisher(path, farm, mosquitto.url, settings=FAST):
        for seq in range(2001, 2201):
            t0 = time.monotonic()
            book.add([rec(seq)], [])
            worst = max(worst, time.monotonic() - t0)
    # SQLite would make a held-up writer wait up to its 5 s busy timeout, then fail
    assert worst < 1.0, f"a logbook write waited {worst:.2f} s for the publisher"
    book.close()
