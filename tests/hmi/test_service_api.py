"""The gateway service's JSON API against the soft PLC over Modbus TCP (urllib, no browser)."""
from __future__ import annotations

import os
import socket
import subprocess
import sys

import pytest

from gateway.plc.exchange_map import load
from gateway.plc.link import ModbusLink
from gateway.commands import Vocabulary
from gateway.service import GatewayService
from sim_plc.simulated_sprayer import FieldScript, SimulatedSprayer

from hmi_helpers import Client, http, logged_in, make_accounts, post, status, wait_until


def test_command_codes_come_from_the_exchange_map():
    exchange = load()
    assert exchange.modes() == {"off": 0, "conventional": 1, "sensor": 2}      # FB_Sprayer's MODE_ constants
    assert exchange.sources() == {"auto": 0, "optical": 1, "map": 2}
    vocab = Vocabulary.from_map(exchange)
    assert vocab.modes == exchange.modes() and vocab.sources == exchange.sources()
    assert vocab.sections == {side: [f"do_sec_{side}_{k}" for k in range(1, 6)] for side in ("left", "right")}
    assert vocab.totals[("conventional", "left")] == "tot_conv_left_l"
    assert vocab.totals[("sensor", "right")] == "tot_sensor_right_l"
    assert set(vocab.settings) == {"sensor_ahead_m", "lidar_ahead_m", "valve_open_s", "valve_close_s",
                                   "nozzle_flow_lps", "nozzle_ref_bar"}        # the dose is a command of its own


def test_status_shows_what_the_plc_does_in_edge_units(field, admin):
    f = FieldScript()
    # the PLC's pressure guard lets the pressure settle 0.5 s after start-up
    s = wait_until(lambda: (x := status(admin))["plc_running"] and "STS_PRESSURE_OK" in x["status"] and x,
                   what="a running PLC with good pressure")
    assert s["link"] == "up" and s["link_error"] is None
    assert s["mode"] == "off" and s["source"] == "optical" and s["compensate"] is False
    assert s["valves"] == {"left": [False] * 5, "right": [False] * 5, "main": False}
    assert s["pressure_bar"] == pytest.approx(f.pump_bar, abs=0.02)          # every section shut
    assert s["flow_lpm"] == pytest.approx(0.0, abs=0.05)
    assert s["speed_kmh"] == pytest.approx(f.speed_mps * 3.6, abs=0.01)
    assert s["alarms"] == [] and "STS_MAIN_SWITCH" in s["status"] and "STS_SPRAYING" not in s["status"]
    assert set(s["totals_l"]) == {"conventional", "sensor"}
    assert all(set(v) == {"left", "right"} for v in s["totals_l"].values())
    assert 0 <= s["age_s"] < 1.0


def test_command_reaches_the_plc_and_status_follows(field, admin):
    f = FieldScript()
    code, body = post(admin, {"mode": "conventional", "compensate": True,
                                "settings": {"sensor_ahead_m": 0.4, "valve_open_s": 0.25}})
    assert code == 200, body
    assert body["written"] == {"cmd_mode": 1, "cmd_compensate": 1, "cfg_sensor_ahead_m": 0.4, "cfg_valve_open_s": 0.25}
    wait_until(lambda: field.get("st_mode") == 1, what="st_mode = 1 in the PLC")
    s = wait_until(lambda: (x := status(admin))["valves"]["main"] and x, what="the main valve open")
    assert s["mode"] == "conventional" and s["compensate"] is True
    assert s["valves"]["left"] == [True] * 5 and s["valves"]["right"] == [True] * 5
    assert s["lamps"] == {"left": True, "right": True, "alarm": False}
    assert s["settings"]["sensor_ahead_m"] == pytest.approx(0.4) and s["settings"]["valve_open_s"] == pytest.approx(0.25)
    assert s["flow_lpm"] == pytest.approx(10 * f.section_lph / 60.0, rel=0.01)
    assert s["pressure_bar"] == pytest.approx(f.pump_bar - 10 * f.drop_bar_per_section, abs=0.02)
    before = s["totals_l"]["conventional"]["left"]
    wait_until(lambda: status(admin)["totals_l"]["conventional"]["left"] > before + 0.01, what="litres counted")
    assert post(admin, {"settings": {"sensor_ahead_m": 0, "valve_open_s": 0}})[0] == 200


def test_the_map_source_is_a_command_and_the_status_names_it(field, admin):
    code, body = post(admin, {"source": "map"})
    assert code == 200 and body["written"] == {"cmd_source": 2}, body
    try:
        s = wait_until(lambda: (x := status(admin))["source"] == "map" and x, what="source map in the status")
        # no map feed writes geometry here (no gateway heartbeat): the PLC follows the optical sensors
        assert s["source_active"] == "optical"
    finally:
        assert post(admin, {"source": "optical"})[0] == 200


@pytest.mark.parametrize("body, field_name", [
    ({"mode": "turbo"}, "mode"),
    ({"mode": 2}, "mode"),
    ({"source": "lidar"}, "source"),
    ({"compensate": 1}, "compensate"),
    ({"speed": 3.0}, "speed"),
    ({"settings": {"valve_open_s": 9.0}}, "settings.valve_open_s"),
    ({"settings": {"sensor_ahead_m": -0.1}}, "settings.sensor_ahead_m"),
    ({"settings": {"sensor_ahead_m": "1"}}, "settings.sensor_ahead_m"),
    ({"settings": {"pump_bar": 1.0}}, "settings.pump_bar"),
    ({"settings": []}, "settings"),
    ({"mode": "sensor", "compensate": "yes"}, "compensate"),   # one bad field: nothing is written
    ({"dose": -0.033}, "dose"),
    ({"dose": 0}, "dose"),
    ({"dose": 5.0}, "dose"),
    ({"dose": "0.033"}, "dose"),
    ({"dose": True}, "dose"),
    ({"mode": "sensor", "dose": 1e9}, "dose"),
    ({"settings": {"nozzle_ref_bar": 0.0}}, "settings.nozzle_ref_bar"),
    ({}, "body"),
    ([], "body"),
    (b"{mode: sensor", "body"),
])
def test_bad_command_is_refused_naming_the_field_and_writes_nothing(field, admin, body, field_name):
    code, answer = post(admin, body)
    assert code == 400
    assert answer["field"] == field_name
    assert field_name.split(".")[-1] in answer["error"]
    assert field.get("cmd_mode") == 0 and field.get("cmd_compensate") == 0
    assert field.get("cfg_valve_open_s") == 0.0 and field.get("cfg_sensor_ahead_m") == 0.0


def test_the_dose_reaches_the_plc_and_the_status_shows_it(field, admin):
    code, body = post(admin, {"dose": 0.033})
    assert code == 200, body
    assert body["written"] == {"cfg_dose_l_m3": 0.033}
    # the field is shared by the tests (another may have left its dose): wait for this one
    s = wait_until(lambda: (x := status(admin))["dose_l_m3"] == pytest.approx(0.033) and x,
                   what="the dose 0.033 in the status")
    assert s["trim"] == pytest.approx(1.0, abs=0.5) and s["max_speed_kmh"] is None    # not dosing: none
    code, answer = post(admin, {"dose": -1})
    assert code == 400 and "would spray nothing" in answer["error"]
    assert field.get("cfg_dose_l_m3") == pytest.approx(0.033)                        # the good one stays


def test_log_serves_the_flow_records_after_a_sequence_number(field, admin):
    code, first = admin.get("api/log?since=0")
    assert code == 200
    log = wait_until(lambda: (x := admin.get("api/log?since=0")[1])["records"][1:] and x,
                     timeout_s=4.0, what="two flow-log records in the logbook")
    seqs = [r["seq"] for r in log["records"]]
    assert seqs == list(range(seqs[0], seqs[0] + len(seqs)))
    assert {"flow_lph", "pressure_bar", "valves", "mode", "alarms"} <= set(log["records"][0])
    code, later = admin.get(f"api/log?since={seqs[0]}")
    assert code == 200 and [r["seq"] for r in later["records"]][:len(seqs) - 1] == seqs[1:]
    assert later["next_since"] == later["records"][-1]["seq"]
    code, bad = admin.get("api/log?since=-3")
    assert code == 400 and bad["field"] == "since"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_link_down_is_reported_and_retried_until_the_plc_answers(tmp_path):
    port = _free_port()
    connect = lambda: ModbusLink("127.0.0.1", port, timeout=0.5)    # noqa: E731
    with GatewayService(connect, tmp_path / "book.sqlite", retry_s=0.2) as svc:
        make_accounts(svc)
        op = logged_in(svc, "otto")
        s = wait_until(lambda: (x := status(op))["link"] == "down" and x, what="link down")
        assert f"127.0.0.1:{port}" in s["link_error"] and s["plc_running"] is False and "mode" not in s
        code, answer = post(op, {"mode": "sensor"})
        assert code == 503 and "down" in answer["error"]
        with SimulatedSprayer(port=port) as plc:                     # the PLC comes up later
            s = wait_until(lambda: (x := status(op))["plc_running"] and x, what="the link back up")
            assert s["link"] == "up" and s["mode"] == "off"
            assert post(op, {"mode": "conventional"})[0] == 200
            wait_until(lambda: plc.get("st_mode") == 1, what="the command through the new link")
        s = wait_until(lambda: (x := status(op))["link"] == "down" and x, what="link down again")
        assert s["link_error"] and "valves" not in s                 # no stale values shown as current


def test_pages_and_unknown_paths(service, admin):
    code, page = http(service.url)
    assert code == 200 and "Orchard sprayer" in page and "hmi.js" in page
    for path in ("../pyproject.toml", "%2e%2e/%2e%2e/pyproject.toml", "nothing.html"):
        code, answer = http(service.url + path)
        assert code == 404, path
    code, answer = admin.get("api/nothing")
    assert code == 404 and "no such API" in answer["error"]


def test_sprayer_hmi_command_serves_a_simulated_sprayer(tmp_path):
    env = dict(os.environ, SPRAYER_ADMIN_PASSWORD="first-admin-pw")
    proc = subprocess.Popen([sys.executable, "-m", "sprayer", "hmi", "--simulate", "--port", "0", "--seconds", "4",
                             "--admin", "chief"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        line = proc.stdout.readline()
        assert line.startswith("HMI: http://127.0.0.1:"), (line, proc.stderr.read() if proc.poll() else "")
        url = line.split()[1]
        assert http(url + "api/status")[0] == 401                 # nobody logged in: nothing to see
        c = Client(url)
        assert c.login("chief", "first-admin-pw")[0] == 200
        s = wait_until(lambda: (x := c.get("api/status")[1])["plc_running"] and x, what="the CLI's PLC running")
        assert s["source"] == "optical" and s["pressure_bar"] > 1.5 and s["speed_kmh"] > 1.0
        assert proc.wait(10) == 0
    finally:
        if proc.poll() is None:
            proc.kill()


def test_sprayer_hmi_without_an_account_prints_a_one_time_setup_link():
    env = {k: v for k, v in os.environ.items() if k != "SPRAYER_ADMIN_PASSWORD"}
    proc = subprocess.Popen([sys.executable, "-m", "sprayer", "hmi", "--simulate", "--port", "0", "--seconds", "4"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        url = proc.stdout.readline().split()[1]
        setup = proc.stdout.readline()
        assert "#setup=" in setup, setup
        link = next(w for w in setup.split() if "#setup=" in w)
        token = link.split("#setup=")[1]
        assert link.startswith(url)
        c = Client(url)
        code, body = c.post("api/setup", {"token": "wrong" + token, "name": "chief", "password": "first-admin-pw"})
        assert code == 403 and body["field"] == "token"
        code, body = c.post("api/setup", {"token": token, "name": "chief", "password": "first-admin-pw"})
        assert code == 200 and body["role"] == "admin"
        c.csrf = body["csrf"]
        assert c.get("api/session")[1]["user"] == "chief"
        # the link is spent
        code, body = c.post("api/setup", {"token": token, "name": "other", "password": "other-admin-pw"})
        assert code == 403
        assert proc.wait(10) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
