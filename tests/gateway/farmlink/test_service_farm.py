"""The gateway service with its farm link: the soft PLC in real time behind Modbus TCP, the gateway
as its master, Mosquitto as the farm's broker. Flow records, the job (set over the HTTP API by an
operator), commands and status reach the broker; with the broker unreachable the PLC thread polls
at its rate and the outbox keeps everything."""
from __future__ import annotations

import json
import socket
import sqlite3
import time
import urllib.error
import urllib.request
from http.cookiejar import CookieJar

import pytest

from farmlink_helpers import Collector
from gateway.commands import CommandError, Forbidden
from gateway.farmlink.link import FarmOptions
from gateway.farmlink.messages import Job
from gateway.farmlink.publisher import PublisherSettings
from gateway.farmlink.schemas import problems
from gateway.plc.link import ModbusLink
from gateway.service import GatewayService
from sim_plc.simulated_sprayer import SimulatedSprayer
from waiting import wait_until

SETTINGS = PublisherSettings(window=10, reconnect_min_s=1, reconnect_max_s=1, status_period_s=1.0)


class CountingLink:
    """A real Modbus link that notes when each status scan read it (the PLC thread's rate)."""

    def __init__(self, link: ModbusLink, polls: list[float]):
        self.link, self.polls = link, polls

    def read(self, names):
        names = list(names)
        if "st_heartbeat" in names:
            self.polls.append(time.monotonic())
        return self.link.read(names)

    def write(self, values):
        self.link.write(values)

    def close(self):
        self.link.close()


@pytest.fixture(scope="module")
def sim():
    with SimulatedSprayer() as s:
        yield s


def unsent_older_than(path, age_s: float) -> int:
    db = sqlite3.connect(str(path))
    try:
        return db.execute("SELECT count(*) FROM farm_outbox WHERE sent_at IS NULL AND at < ?",
                          (time.time() - age_s,)).fetchone()[0]
    finally:
        db.close()


def kinds(msgs):
    return [d["schema"].split(".")[1].split("/")[0] for d in msgs]


def test_flow_job_commands_and_status_reach_the_farm(sim, mosquitto, tmp_path):
    from gateway.commands import Actor
    sub = Collector(mosquitto)
    farm = FarmOptions(mosquitto.url, "sp-svc", Job("B1", "copper"), SETTINGS)
    with GatewayService(lambda: ModbusLink("127.0.0.1", sim.port), tmp_path / "logbook.sqlite", farm=farm,
                        poll_s=0.1) as svc:
        svc.set_job({"block": "B1", "product": "copper"})
        wait_until(lambda: len(sub.messages("flow")) >= 2, timeout_s=10, what="two flow records at the farm")
        otto = Actor("otto", "operator", "127.0.0.1")
        assert svc.set_job({"block": "B2", "product": "sulfur"}, otto) == {"block": "B2", "product": "sulfur"}
        with pytest.raises(Forbidden):
            svc.set_job({"block": "B3"}, Actor("vera", "viewer", "127.0.0.1"))
        with pytest.raises(CommandError, match="job.block"):
            svc.set_job({"block": 7}, otto)
        wait_until(lambda: any(d["block"] == "B2" for d in sub.messages("flow")), timeout_s=10,
                   what="a flow record of the new job")
        wait_until(lambda: len(sub.messages("status")) >= 1, timeout_s=10, what="a status message")
        # records keep coming (one a second, a status a second): the backlog is drained when nothing
        # put more than a second ago waits, not when a count happens to fall between a put and its ack
        wait_until(lambda: unsent_older_than(tmp_path / "logbook.sqlite", 1.0) == 0, timeout_s=10,
                   what="the outbox drained")
        s = svc.status()
    assert s["farm_link"]["state"] == "connected" and s["farm_link"]["last_ack_at"] is not None
    assert s["job"] == {"block": "B2", "product": "sulfur"}
    msgs = sub.messages()
    assert all(problems(k, d) == [] for k, d in zip(kinds(msgs), msgs))
    flows = sub.messages("flow")
    assert [d["seq"] for d in flows] == sorted(d["seq"] for d in flows)
    jobs = [(d["user"], d["accepted"], d["detail"]) for d in sub.messages("command") if d["action"] == "job"]
    assert jobs[-3:] == [("otto", True, {"block": "B2", "product": "sulfur"}),
                         ("vera", False, {"block": "B3"}), ("otto", False, {"block": 7})]
    first_b2 = next(d["id"] for d in sub.messages("command") if d["detail"] == {"block": "B2", "product": "sulfur"})
    assert all(d["block"] == "B2" for d in flows if d["id"] > first_b2)
    st = sub.messages("status")[-1]
    assert st["link"] == "up" and st["mode"] == "OFF"
    sub.close()


def test_without_a_broker_the_plc_thread_keeps_its_rate_and_the_outbox_keeps_everything(sim, tmp_path):
    # a broker that accepts the TCP connection and never answers: the worst a link can do
    hole = socket.socket()
    hole.bind(("127.0.0.1", 0))
    hole.listen(8)
    polls: list[float] = []
    farm = FarmOptions(f"mqtt://127.0.0.1:{hole.getsockname()[1]}", "sp-down", None, SETTINGS)
    try:
        with GatewayService(lambda: CountingLink(ModbusLink("127.0.0.1", sim.port), polls),
                            tmp_path / "logbook.sqlite", farm=farm, poll_s=0.1) as svc:
            wait_until(lambda: svc.status()["link"] == "up", what="the PLC link up")
            t0 = time.monotonic()
            time.sleep(4.0)
            window = [t for t in polls if t >= t0]
            s = svc.status()
            backlog_seen = wait_until(lambda: (b := svc.status()["farm_link"]["backlog"]) and b >= 3 and b,
                                      what="the backlog growing")
    finally:
        hole.close()
    gaps = [b - a for a, b in zip(window, window[1:])]
    assert len(window) >= 4.0 / 0.1 * 0.5, f"{len(window)} status scans in 4 s at a 0.1 s period"
    assert max(gaps) < 1.0, f"the PLC thread stalled {max(gaps):.2f} s"
    assert s["farm_link"]["state"] == "connecting" and s["farm_link"]["last_ack_at"] is None
    assert s["log"]["records_stored"] >= 3                   # the flow log went on into the logbook
    assert backlog_seen >= 3


def test_an_operator_sets_the_job_over_the_http_api(sim, mosquitto, tmp_path):
    farm = FarmOptions(mosquitto.url, "sp-http", None, SETTINGS)
    with GatewayService(lambda: ModbusLink("127.0.0.1", sim.port), tmp_path / "logbook.sqlite", farm=farm) as svc:
        svc.accounts.create("otto", "operator-pass-1", "operator")
        opener = urllib.request.build_opener(urllib.request.HTTPCookieProcessor(CookieJar()))

        def post(path, body, csrf=None):
            h = {"Content-Type": "application/json", "Origin": svc.url.rstrip("/")}
            if csrf:
                h["X-CSRF-Token"] = csrf
            req = urllib.request.Request(svc.url + path, json.dumps(body).encode(), h)
            try:
                with opener.open(req, timeout=10) as r:
                    return r.status, json.loads(r.read())
            except urllib.error.HTTPError as e:
                return e.code, json.loads(e.read())
        code, session = post("api/login", {"name": "otto", "password": "operator-pass-1"})
        assert code == 200, session
        assert post("api/job", {"block": "B9", "product": "copper"}, session["csrf"]) == \
            (200, {"ok": True, "job": {"block": "B9", "product": "copper"}})
        code, err = post("api/job", {"block": ""}, session["csrf"])
        assert code == 400 and err["field"] == "job" and "job.block" in err["error"]
        assert svc.status()["job"] == {"block": "B9", "product": "copper"}
        log = svc.command_log()["commands"]
        assert [(c["action"], c["user"], c["accepted"]) for c in log[-2:]] == [("job", "otto", True),
                                                                                ("job", "otto", False)]
    # the job outlives a restart of the gateway: the command log's last accepted job
    svc2 = GatewayService(lambda: ModbusLink("127.0.0.1", sim.port), tmp_path / "logbook.sqlite", farm=farm)
    try:
        assert svc2.farm is not None and svc2.farm.recorder.job == Job("B9", "copper")
    finally:
        svc2.stop()


def test_the_gateway_command_publishes_to_the_farm_and_says_what_it_sent(sim, mosquitto, tmp_path):
    import subprocess
    import sys

    import numpy as np

    from gateway.lidar.scan import UST10LX_BEAMS
    from sim_plc.orchard.scip_server import ScipServer
    sub = Collector(mosquitto, client_id="cli-sub")
    lidar = ScipServer(np.full((40, UST10LX_BEAMS), 5.0, np.float32), port=0)      # an open field
    lidar.start()
    try:
        out = subprocess.run(
            [sys.executable, "-m", "sprayer", "gateway", "--plc", f"127.0.0.1:{sim.port}",
             "--lidar", f"127.0.0.1:{lidar.port}", "--port", "0", "--seconds", "4",
             "--logbook", str(tmp_path / "book.sqlite"), "--farm", mosquitto.url, "--sprayer-id", "sp-cli",
             "--block", "B4", "--product", "sulfur"],
            capture_output=True, text=True, timeout=60)
    finally:
        lidar.stop()
    assert out.returncode == 0, out.stderr
    assert f"farm link: {mosquitto.url} as sp-cli" in out.stdout and "block B4, product sulfur" in out.stdout
    sent = int(out.stdout.split("farm link: ")[-1].split(" sent")[0])
    flows = wait_until(lambda: sub.messages("flow") or None, what="flow records of sp-cli")
    assert sent >= len(flows) >= 1 and {d["block"] for d in flows} == {"B4"}
    sub.close()


def test_the_gateway_command_refuses_farm_options_that_cannot_work(capsys, monkeypatch):
    from sprayer.cli import main
    base = ["gateway", "--plc", "127.0.0.1:502", "--lidar", "127.0.0.1:10940"]
    assert main(base + ["--sprayer-id", "sp-1"]) == 2
    assert "give --farm too" in capsys.readouterr().err
    assert main(base + ["--farm", "mqtt://127.0.0.1:1883"]) == 2
    assert "--farm needs --sprayer-id" in capsys.readouterr().err
    assert main(base + ["--farm", "mqtt://127.0.0.1:1883", "--sprayer-id", "sp/1"]) == 2
    assert "--sprayer-id: sprayer id 'sp/1'" in capsys.readouterr().err
    monkeypatch.delenv("SPRAYER_FARM_PASSWORD", raising=False)
    assert main(base + ["--farm", "mqtts://sp-1@127.0.0.1", "--sprayer-id", "sp-1"]) == 2
    assert "needs its password in $SPRAYER_FARM_PASSWORD" in capsys.readouterr().err
