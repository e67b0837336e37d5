"""The gateway writes nothing to a PLC that runs another build of the program than its
exchange map is for: the reason is in /api/status and in the refused command, and the
operator sees it as an alarm. The soft PLC runs the sprayer program (build id stamped by
`sprayer plc build`); the service is given a map for another build."""
from __future__ import annotations

import dataclasses

import pytest

from gateway.plc.exchange_map import load
from gateway.plc.link import ModbusLink
from gateway.commands import BUILD_ALARM
from gateway.service import GatewayService
from hmi_helpers import logged_in, make_accounts, post, status, wait_until
from sprayer.commands.hmi import wait_link_up


@pytest.fixture
def stale_service(sim, tmp_path):
    other = dataclasses.replace(load(), build_id=(load().build_id + 1) % (1 << 32))
    with GatewayService(lambda: ModbusLink("127.0.0.1", sim.port, exchange=other),
                        tmp_path / "logbook.sqlite", exchange=other) as svc:
        make_accounts(svc)
        assert wait_link_up(svc), svc.status()
        yield svc


def test_map_carries_the_build_id_the_program_publishes(sim):
    link = ModbusLink("127.0.0.1", sim.port)
    try:
        assert link.read(["st_build_id"])["st_build_id"] == load().build_id
    finally:
        link.close()


def test_service_refuses_to_write_to_another_build_and_says_why(sim, stale_service, admin):
    otto = logged_in(stale_service, "otto")
    s = wait_until(lambda: (st := status(otto)).get("build") and st, what="a status with the build check")
    assert s["build"]["ok"] is False
    assert s["build"]["plc"] == f"16#{load().build_id:08X}"
    assert s["build"]["map"] == f"16#{(load().build_id + 1) % (1 << 32):08X}"
    assert BUILD_ALARM in s["alarms"]
    assert "another version of the program" in s["build"]["refusal"]
    before = ModbusLink("127.0.0.1", sim.port)
    try:
        was = before.read(["cmd_mode"])["cmd_mode"]
        want = "conventional" if was != 1 else "sensor"
        code, body = post(otto, {"mode": want})
        assert code == 503 and "build" in body["error"] and "nothing is written" in body["error"]
        assert before.read(["cmd_mode"])["cmd_mode"] == was          # the PLC kept its mode
    finally:
        before.close()


def test_service_with_the_right_map_reports_the_build_ok(service, admin):
    s = wait_until(lambda: (st := status(admin)).get("build") and st, what="a status with the build check")
    assert s["build"] == {"map": f"16#{load().build_id:08X}", "plc": f"16#{load().build_id:08X}",
                          "ok": True, "refusal": None}
    assert BUILD_ALARM not in s["alarms"]
