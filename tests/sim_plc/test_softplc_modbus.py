"""Modbus TCP against the soft PLC as a client sees OpenPLC: `sprayer plc run` in a subprocess, and a server thread."""
import os
import socket
import struct
import subprocess
import sys

import pytest
from pymodbus.client import ModbusTcpClient

from sim_plc.modbus_server import ModbusPlcServer
from sim_plc.runtime import SoftPLC
from waiting import wait_for

PROGRAM = """
PROGRAM Main
  VAR
    setpoint AT %MW3 : INT;     (* written by the gateway *)
    rate AT %MD1 : REAL;        (* l/s, written by the gateway *)
  END_VAR
  VAR
    doubled AT %QW0 : INT;
    valve AT %QX0.2 : BOOL;
    total AT %MD2 : REAL;
    big AT %ML0 : LINT;
  END_VAR
  VAR
    button AT %IX0.1 : BOOL;
  END_VAR
  doubled := setpoint * 2;
  valve := setpoint > 10;
  total := rate * 2.0;
  big := -5;
END_PROGRAM
CONFIGURATION Config0
  RESOURCE Res0 ON PLC
    TASK main (INTERVAL := T#5ms, PRIORITY := 0);
    PROGRAM instance0 WITH main : Main;
  END_RESOURCE
END_CONFIGURATION
"""


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]




def f32_regs(x: float) -> list[int]:
    raw = struct.unpack(">I", struct.pack(">f", x))[0]
    return [raw >> 16, raw & 0xFFFF]


def regs_f32(regs) -> float:
    return struct.unpack(">f", struct.pack(">I", (regs[0] << 16) | regs[1]))[0]


@pytest.fixture
def plc_run(tmp_path):
    lib = tmp_path / "lib.st"
    lib.write_text("(* library file: nothing but a comment *)\n")
    main = tmp_path / "main.st"
    main.write_text(PROGRAM)
    port = free_port()
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen([sys.executable, "-m", "sprayer", "plc", "run", str(lib), str(main), "--port", str(port),
                             "--seconds", "60"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    line = proc.stdout.readline()
    assert f"127.0.0.1:{port}" in line, line + proc.stderr.read()
    yield port
    proc.terminate()
    proc.wait(10)


def test_round_trip_with_plc_run_subprocess(plc_run):
    c = ModbusTcpClient("127.0.0.1", port=plc_run)
    assert c.connect()
    try:
        # the rate first: a scan that has seen the setpoint (doubled = 42) has seen the rate too
        assert not c.write_registers(2048 + 2, f32_regs(1.25)).isError()
        assert not c.write_register(1024 + 3, 21).isError()
        assert wait_for(lambda: c.read_holding_registers(0, count=1).registers == [42])
        assert c.read_coils(0, count=3).bits[:3] == [False, False, True]
        assert c.read_holding_registers(1024 + 3, count=1).registers == [21]     # reads back what it wrote
        assert regs_f32(c.read_holding_registers(2048 + 4, count=2).registers) == 2.5
        assert c.read_holding_registers(4096, count=4).registers == [0xFFFF] * 3 + [0xFFFB]
        # the unit id is ignored
        assert c.read_holding_registers(0, count=1, device_id=17).registers == [42]
        # a write to what the program assigns is overwritten on the next scan
        c.write_register(0, 7)
        assert wait_for(lambda: c.read_holding_registers(0, count=1).registers == [42])
        # beyond the map: exception 2; other function codes: exception 1
        r = c.read_holding_registers(8192, count=1)
        assert r.isError() and r.exception_code == 2
        r = c.read_input_registers(1024, count=1)
        assert r.isError() and r.exception_code == 2
        r = c.diag_read_diagnostic_register()
        assert r.isError() and r.exception_code == 1
        # an unmapped slot inside the map reads 0
        assert c.read_holding_registers(1024 + 100, count=1).registers == [0]
    finally:
        c.close()


def test_plc_run_refuses_broken_file(tmp_path):
    bad = tmp_path / "bad.st"
    bad.write_text("PROGRAM Main\n  VAR x : INT; END_VAR\n  x := y;\nEND_PROGRAM\n")
    r = subprocess.run([sys.executable, "-m", "sprayer", "plc", "run", str(bad), "--port", "0", "--seconds", "1"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 1
    assert f"{bad}:3:8: undeclared variable y" in r.stderr


STOP_PROGRAM = """
PROGRAM Main
  VAR d AT %MW0 : INT := 1; beat AT %MW1 : UINT; END_VAR
  VAR q AT %QX0.0 : BOOL; x AT %QW1 : INT; END_VAR
  q := TRUE;
  beat := beat + 1;
  x := 100 / d;
END_PROGRAM
"""


def test_plc_in_stop_answers_reads_and_refuses_writes():
    plc = SoftPLC.from_source(STOP_PROGRAM, "f.st")
    plc.scan(3)
    with ModbusPlcServer(plc, port=0) as srv:
        c = ModbusTcpClient("127.0.0.1", port=srv.port)
        assert c.connect()
        try:
            assert c.read_coils(0, count=1).bits[0] is True
            assert c.read_holding_registers(1, count=1).registers == [100]
            assert c.read_holding_registers(1025, count=1).registers == [3]
            c.write_register(1024, 0)
            plc.scan(5)
            assert plc.fault is not None and plc.fault.line == 7
            # STOP: reads answered, outputs off, the heartbeat frozen where the fault left it
            assert c.read_coils(0, count=1).bits[0] is False
            assert c.read_holding_registers(1, count=1).registers == [0]
            assert c.read_holding_registers(1025, count=1).registers == [4]
            assert c.read_holding_registers(1024, count=1).registers == [0]
            # writes: exception 4, and nothing changes
            r = c.write_register(1024, 5)
            assert r.isError() and r.exception_code == 4
            r = c.write_registers(1024, [5, 6])
            assert r.isError() and r.exception_code == 4
            r = c.write_coil(0, True)
            assert r.isError() and r.exception_code == 4
            r = c.write_coils(0, [True, True])
            assert r.isError() and r.exception_code == 4
            assert plc.get("%MW0") == 0 and plc.get("%QX0.0") is False
            # an address beyond the map is still exception 2 in STOP
            r = c.read_holding_registers(8192, count=1)
            assert r.isError() and r.exception_code == 2
            plc.warm_restart()
            assert not c.write_register(1024, 2).isError()
            plc.scan()
            assert c.read_holding_registers(1, count=1).registers == [50]
        finally:
            c.close()


def _raw(sock: socket.socket, pdu: bytes, tid: int = 1) -> bytes:
    """One Modbus TCP request (MBAP header + PDU); the answer's PDU."""
    sock.sendall(struct.pack(">HHHB", tid, 0, len(pdu) + 1, 1) + pdu)
    head = b""
    while len(head) < 7:
        head += sock.recv(7 - len(head))
    got_tid, proto, length, _unit = struct.unpack(">HHHB", head)
    assert (got_tid, proto) == (tid, 0)
    body = b""
    while len(body) < length - 1:
        body += sock.recv(length - 1 - len(body))
    return body


def _exception(answer: bytes, fc: int) -> int | None:
    if answer[0] == fc | 0x80:
        return answer[1]
    assert answer[0] == fc, answer
    return None


@pytest.mark.parametrize("pdu, code", [
    # quantity 0 and one above the maximum: 3, before the address is looked at
    (struct.pack(">BHH", 1, 0, 0), 3), (struct.pack(">BHH", 1, 0, 2001), 3), (struct.pack(">BHH", 1, 0, 2000), None),
    (struct.pack(">BHH", 2, 0, 0), 3), (struct.pack(">BHH", 2, 0, 2001), 3), (struct.pack(">BHH", 2, 0, 2000), None),
    (struct.pack(">BHH", 3, 0, 0), 3), (struct.pack(">BHH", 3, 0, 126), 3), (struct.pack(">BHH", 3, 0, 125), None),
    (struct.pack(">BHH", 4, 0, 0), 3), (struct.pack(">BHH", 4, 0, 126), 3), (struct.pack(">BHH", 4, 0, 125), None),
    (struct.pack(">BHH", 3, 65535, 0), 3),
    (struct.pack(">BHH", 3, 8190, 5), 2),
    # FC 5: 0000 and FF00 only
    (struct.pack(">BHH", 5, 0, 0x1234), 3), (struct.pack(">BHH", 5, 0, 0x0001), 3), (struct.pack(">BHH", 5, 0, 0x00FF), 3),
    (struct.pack(">BHH", 5, 0, 0xFF00), None), (struct.pack(">BHH", 5, 0, 0x0000), None),
    (struct.pack(">BHH", 5, 9000, 0xFF00), 2),
    # FC 15: 1..1968 coils, byte count = ceil(quantity / 8)
    (struct.pack(">BHHB", 15, 0, 1969, 247) + bytes(247), 3),
    (struct.pack(">BHHB", 15, 0, 1968, 246) + bytes(246), None),
    (struct.pack(">BHHB", 15, 0, 0, 0), 3),
    (struct.pack(">BHHB", 15, 0, 9, 1) + bytes(1), 3),
    (struct.pack(">BHHB", 15, 8000, 1968, 246) + bytes(246), 2),
    # FC 16: 1..123 registers, byte count = 2 x quantity
    (struct.pack(">BHHB", 16, 1024, 124, 248) + bytes(248), 3),
    (struct.pack(">BHHB", 16, 1024, 123, 246) + bytes(246), None),
    (struct.pack(">BHHB", 16, 1024, 0, 0), 3),
    (struct.pack(">BHHB", 16, 1024, 2, 3) + bytes(3), 3),
], ids=lambda v: v[:5].hex() if isinstance(v, bytes) else f"exc{v}")
def test_exception_codes_follow_the_modbus_spec(pdu, code):
    plc = SoftPLC.from_source(PROGRAM, "m.st")
    with ModbusPlcServer(plc, port=0) as srv, socket.create_connection(("127.0.0.1", srv.port), timeout=5) as s:
        assert _exception(_raw(s, pdu), pdu[0]) == code
        # the connection still serves a good request afterwards
        assert _exception(_raw(s, struct.pack(">BHH", 3, 0, 1), tid=2), 3) is None


def test_fc5_value_other_than_on_off_writes_nothing():
    plc = SoftPLC.from_source(PROGRAM, "m.st")
    with ModbusPlcServer(plc, port=0) as srv, socket.create_connection(("127.0.0.1", srv.port), timeout=5) as s:
        assert _exception(_raw(s, struct.pack(">BHH", 5, 2, 0x0001)), 5) == 3
        assert plc.get("%QX0.2") is False
        assert _raw(s, struct.pack(">BHH", 5, 2, 0xFF00), tid=2) == struct.pack(">BHH", 5, 2, 0xFF00)
        assert plc.get("%QX0.2") is True


def test_fc6_on_half_of_an_md_keeps_the_other_half():
    plc = SoftPLC.from_source("PROGRAM Main\n VAR v AT %MD5 : DINT := 16#12345678; END_VAR\n VAR n : INT; END_VAR\n"
                              " n := n + 1;\nEND_PROGRAM\n")    # a body that leaves v alone (MatIEC wants one)
    with ModbusPlcServer(plc, port=0) as srv:
        c = ModbusTcpClient("127.0.0.1", port=srv.port)
        assert c.connect()
        try:
            assert c.read_holding_registers(2048 + 10, count=2).registers == [0x1234, 0x5678]
            c.write_register(2048 + 11, 0x0001)
            assert plc.get("%MD5") == 0x12340001
            c.write_registers(2048 + 10, [0xFFFF, 0xFFFF])
            assert plc.get("instance0.v") == -1
        finally:
            c.close()
