"""A sprayer to the farm's database, every part real: the sprayer program scanning in the soft PLC
behind Modbus TCP, the gateway service polling it with its farm link on, the broker running the
shipped orchard.conf/.acl (TLS, a password per sprayer), the farm's ingest and PostgreSQL + PostGIS.
What the gateway's logbook holds is what the farm holds, once each, also across a broker restart."""
from __future__ import annotations

import sqlite3

import psycopg
import pytest

from farm.ingest import PASSWORD_ENV as INGEST_PASSWORD_ENV
from farm.ingest import Ingest
from farm.migrate import migrate
from farm.queries import litres_per_block
from farm_helpers import shipped_broker
from gateway.farmlink.link import FarmOptions
from gateway.farmlink.messages import Job
from gateway.farmlink.publisher import PASSWORD_ENV, PublisherSettings
from gateway.plc.link import ModbusLink
from gateway.service import GatewayService
from sim_plc.simulated_sprayer import SimulatedSprayer
from waiting import wait_until

USERS = {"ingest": "ingest-e2e-pw", "sp-e2e": "sprayer-e2e-pw"}
SETTINGS = PublisherSettings(window=20, reconnect_min_s=1, reconnect_max_s=1, status_period_s=1.0)


def logbook_flow(path) -> list[tuple[int, float]]:
    db = sqlite3.connect(str(path))
    try:
        return [(s, left + right) for s, left, right in db.execute("SELECT seq, left_l, right_l FROM flow_log ORDER BY seq")]
    finally:
        db.close()


def farm_flow(dsn: str) -> list[tuple[int, str | None]]:
    with psycopg.connect(dsn) as c:
        return c.execute("SELECT seq, block FROM flow WHERE sprayer = 'sp-e2e' ORDER BY seq").fetchall()


@pytest.fixture
def db(farm_db):
    migrate(farm_db)
    return farm_db


def test_what_the_gateway_logged_is_what_the_farm_stored_once_across_a_broker_restart(db, tmp_path, monkeypatch):
    monkeypatch.setenv(PASSWORD_ENV, USERS["sp-e2e"])
    monkeypatch.setenv(INGEST_PASSWORD_ENV, USERS["ingest"])
    logbook = tmp_path / "logbook.sqlite"
    with shipped_broker(tmp_path, USERS) as (broker, ca), SimulatedSprayer() as sim:
        farm = FarmOptions(f"mqtts://sp-e2e@127.0.0.1:{broker.port}", "sp-e2e", Job("B7", "copper"), SETTINGS,
                           ca_file=ca)
        with Ingest(f"mqtts://ingest@127.0.0.1:{broker.port}", db, ca_file=str(ca)), \
                GatewayService(lambda: ModbusLink("127.0.0.1", sim.port), logbook, farm=farm, poll_s=0.1) as svc:
            svc.set_job({"block": "B7", "product": "copper"})
            wait_until(lambda: "build" in svc.status(), timeout_s=20, what="a first scan of the PLC (its build id)")
            svc.command({"mode": "conventional"})
            wait_until(lambda: len(farm_flow(db)) >= 3, timeout_s=20, what="flow records in the farm's database")
            broker.stop()                          # the farm's broker restarts: the gateway keeps logging
            stored = len(logbook_flow(logbook))
            wait_until(lambda: len(logbook_flow(logbook)) >= stored + 3, timeout_s=20,
                       what="records logged while the broker is down")
            assert svc.status()["farm_link"]["state"] == "connecting"
            broker.start()
            wait_until(lambda: svc.status()["farm_link"]["state"] == "connected", timeout_s=20,
                       what="the gateway back on the broker")
            svc.command({"mode": "off"})
            logged = logbook_flow(logbook)
            wait_until(lambda: len(farm_flow(db)) >= len(logged), timeout_s=30,
                       what=f"all {len(logged)} logged records in the farm's database")
        rows = farm_flow(db)
    final = dict(logbook_flow(logbook))                         # seq -> cumulative litres since the PLC started
    seqs = [s for s, _ in rows]
    assert seqs[:len(logged)] == [s for s, _ in logged]          # every one logged, once, in order
    assert len(seqs) == len(set(seqs)) and set(seqs) <= set(final)   # no double, none made up
    assert {b for _, b in rows} == {"B7"}
    assert logged[0][0] == 1                                     # the run's first record: litres from 0
    assert final[seqs[-1]] > 0, "the sprayer sprayed nothing: the test shows no litres"
    with psycopg.connect(db) as c:
        per_block = litres_per_block(c)
        commands = c.execute('SELECT action, "user", accepted, detail FROM commands WHERE sprayer = %s '
                             'ORDER BY id', ("sp-e2e",)).fetchall()
        statuses = c.execute("SELECT count(*) FROM status WHERE sprayer = 'sp-e2e'").fetchone()[0]
    assert per_block == {"B7": pytest.approx(final[seqs[-1]], rel=1e-6)}
    assert [(a, u, ok, d) for a, u, ok, d in commands][:3] == [
        ("job", "local", True, {"block": "B7", "product": "copper"}),
        ("command", "local", True, {"mode": "conventional"}), ("command", "local", True, {"mode": "off"})]
    assert statuses >= 1
