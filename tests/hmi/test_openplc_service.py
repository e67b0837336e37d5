"""The gateway service against the real OpenPLC runtime (built from OPENPLC_SOURCE) running the
sprayer program that `sprayer plc deploy` put on it: over Modbus TCP and over S7 (python-snap7,
OpenPLC's snap7 server on port 102). Modes switched from the service's API, status and totals
read, the PLC's flow log read into the logbook. The blank_linux hardware layer holds every
input at 0 (e-stop chain open, no flow): the program still switches modes and logs."""
from __future__ import annotations

import os
import struct
import subprocess
import sys

import pytest
import snap7
from pymodbus.client import ModbusTcpClient

from gateway.plc.exchange_map import load
from gateway.plc.link import ModbusLink, S7Link
from gateway.service import GatewayService
from hmi_helpers import logged_in, make_accounts, post, status, wait_until
from sim_plc.matiec import runtime
from sprayer.commands.hmi import wait_link_up

USER, PASSWORD = "deployer", "bench-pass-7"


@pytest.fixture(scope="module")
def openplc(openplc_runtime_build):
    """The runtime with the sprayer program deployed and running; stopped after the module."""
    rt = runtime.OpenPlcRuntime(openplc_runtime_build).start(login=(USER, PASSWORD))
    try:
        r = subprocess.run([sys.executable, "-m", "sprayer.cli", "plc", "deploy", "--openplc", rt.url,
                            "--user", USER, "--modbus-port", str(rt.modbus_port)],
                           env={**os.environ, "OPENPLC_PASSWORD": PASSWORD}, capture_output=True, text=True,
                           timeout=300)
        assert r.returncode == 0, r.stderr
        yield rt
    finally:
        rt.stop()


def _set_total(port: int, name: str, litres: float) -> None:
    """Another Modbus master sets a %ML total (as OpenPLC's persistent storage restores one):
    the program takes it as its starting value on the next scan."""
    e = load()[name]
    regs = list(struct.unpack(">4H", struct.pack(">d", litres)))
    c = ModbusTcpClient("127.0.0.1", port=port)
    assert c.connect()
    try:
        assert not c.write_registers(e.modbus_address, regs).isError()
    finally:
        c.close()


def _drive(service: GatewayService) -> dict:
    """Both modes from the API as an operator; the status after, and the logbook's records."""
    otto = logged_in(service, "otto")
    s = wait_until(lambda: (st := status(otto)).get("build") and st, 10, "a first status")
    assert s["build"]["ok"] is True, s["build"]
    assert s["plc_running"] or wait_until(lambda: status(otto)["plc_running"], 5, "the PLC heartbeat")
    for mode in ("sensor", "conventional"):
        code, body = post(otto, {"mode": mode})
        assert code == 200, body
        wait_until(lambda: status(otto)["mode"] == mode, 5, f"the PLC in {mode} mode")
    conventional = service.vocab.modes["conventional"]
    wait_until(lambda: any(r["mode"] == conventional for r in service.log_since(0)["records"]), 10,
               "a flow-log record of conventional mode in the logbook")
    return status(otto)


def _service(connect, tmp_path):
    svc = GatewayService(connect, tmp_path / "logbook.sqlite")
    make_accounts(svc)
    return svc


def test_service_drives_the_real_runtime_over_modbus(openplc, tmp_path):
    _set_total(openplc.modbus_port, "tot_conv_left_l", 12.5)
    with _service(lambda: ModbusLink("127.0.0.1", openplc.modbus_port), tmp_path) as svc:
        assert wait_link_up(svc, 10), svc.status()
        s = _drive(svc)
        assert s["mode"] == "conventional" and s["mode_commanded"] == "conventional"
        assert "ALM_ESTOP" in s["alarms"]                     # blank_linux: the e-stop input reads 0
        assert s["totals_l"]["conventional"]["left"] == 12.5
        log = svc.log_since(0)
        seqs = [r["seq"] for r in log["records"]]
        assert seqs == sorted(seqs) and len(set(seqs)) == len(seqs)
        assert len(seqs) >= 2 and log["gaps"] == []


def test_openplc_s7_server_serves_mw_and_md_but_not_db1008(openplc):
    c = snap7.client.Client()
    c.connect("127.0.0.1", 0, 1, runtime.S7_PORT)
    try:
        hb = load()["st_heartbeat"]
        assert len(c.db_read(1002, 2 * int(hb.address[3:]), 2)) == 2
        bid = load()["st_build_id"]
        raw = bytes(c.db_read(1004, 4 * int(bid.address[3:]), 4))
        assert int.from_bytes(raw, "big") == load().build_id
        with pytest.raises(Exception):
            c.db_read(1008, 0, 8)                             # declared for %ML in oplc_snap7.cpp, never served
    finally:
        c.disconnect()


def test_service_drives_the_real_runtime_over_s7(openplc, tmp_path):
    _set_total(openplc.modbus_port, "tot_sensor_right_l", 3.75)
    with _service(lambda: S7Link("127.0.0.1", runtime.S7_PORT), tmp_path) as svc:
        assert wait_link_up(svc, 10), svc.status()
        s = _drive(svc)
        assert s["mode"] == "conventional"
        assert s["totals_l"]["sensor"]["right"] == 3.75        # read from its REAL copy in DB1004
        assert s["lamps"]["alarm"] is True and "ALM_ESTOP" in s["alarms"]   # %QX2.3 from the process image
        assert s["valves"]["main"] is False
        assert len(svc.log_since(0)["records"]) >= 3
