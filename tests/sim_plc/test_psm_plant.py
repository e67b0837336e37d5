"""The plant behind OpenPLC's psm layer, spoken to with the very requests psm.cpp sends
(webserver/core/hardware_layers/psm.cpp), over a real socket."""
from __future__ import annotations

import json
import socket
import struct
import threading
import time

import pytest

from gateway.plc.exchange_map import load
from sim_plc.hil import psm_plant
from sim_plc.matiec.runtime import free_port
from sprayer import hil

# psm.cpp's requests, byte for byte (tid 1, unit 0)
READ_DIG_INP = bytes([0, 1, 0, 0, 0, 6, 0, 2, 0, 0, 0x01, 0x90])           # 400 discrete inputs
READ_ANA_INP = bytes([0, 1, 0, 0, 0, 6, 0, 4, 0, 0, 0, 25])                 # 25 input registers from 0
STOP_PSM = bytes([0, 1, 0, 0, 0, 6, 0, 6, 0, 50, 0, 127])


def write_dig_out(coil_bytes: bytes) -> bytes:
    body = coil_bytes.ljust(50, b"\0")
    return bytes([0, 1, 0, 0, 0, 57, 0, 15, 0, 0, 0x01, 0x90, 50]) + body


def exchange(sock: socket.socket, request: bytes) -> bytes:
    sock.sendall(request)
    head = sock.recv(7)
    length = struct.unpack(">H", head[4:6])[0]
    body = b""
    while len(body) < length - 1:
        body += sock.recv(1024)
    return head + body


@pytest.fixture
def plant_server(tmp_path):
    config = hil.plant_config(load(), hil.hil_params(), free_port(), tmp_path / "pid")
    config["psm_port"] = free_port()
    done = threading.Thread(target=psm_plant.serve, args=(config,), daemon=True)
    done.start()
    deadline = time.monotonic() + 10
    while True:
        try:
            socket.create_connection(("127.0.0.1", config["control_port"]), timeout=0.5).close()
            break
        except OSError:
            assert time.monotonic() < deadline, "the psm plant did not listen"
            time.sleep(0.05)
    yield config, done
    if done.is_alive():
        try:
            hil.request(config["control_port"], {"cmd": "quit"}, timeout=5)
        except OSError:
            pass
        done.join(5)


def test_answers_are_what_psm_cpp_checks(plant_server):
    config, done = plant_server
    with socket.create_connection(("127.0.0.1", config["psm_port"]), timeout=5) as s:
        dig = exchange(s, READ_DIG_INP)
        assert dig[7] == 2 and dig[8] == 50                    # psm.cpp: buffer[8] < 50 is an error
        inputs = dig[9:59]
        e = load().entries
        assert inputs[0] & 0b011 == 0b011                      # %IX0.0 main switch and %IX0.1 e-stop chain healthy
        assert e["di_main_switch"].address == "%IX0.0" and e["di_estop_ok"].address == "%IX0.1"
        ana = exchange(s, READ_ANA_INP)
        assert ana[7] == 4 and ana[8] == 50
        regs = struct.unpack(">25H", ana[9:59])
        optical = int(e["ai_optical_left"].address[3:])
        assert regs[optical] == 65535                          # nothing in view: full scale
        ack = exchange(s, write_dig_out(bytes([0b11111, 0b11111, 0b1])))
        assert ack[7] == 15 and ack[10:12] == b"\x01\x90"      # psm.cpp: buffer[10..11] echo the count
        bad = exchange(s, bytes([0, 9, 0, 0, 0, 6, 0, 3, 0, 0, 0, 1]))   # FC 3: not a psm request
        assert bad[7] == 0x83 and bad[8] == psm_plant.ILLEGAL_FUNCTION and bad[:2] == b"\x00\x09"
        s.sendall(STOP_PSM)                                    # psm.cpp does not wait for this answer
    done.join(5)
    assert not done.is_alive(), "psm's kill signal (127 in register 50) did not stop the plant"


def test_valves_opened_by_coil_writes_raise_flow_and_pressure(plant_server):
    config, _ = plant_server
    e = load().entries
    flow = int(e["ai_flow"].address[3:])
    pressure = int(e["ai_pressure"].address[3:])
    with socket.create_connection(("127.0.0.1", config["psm_port"]), timeout=5) as s:
        def registers():
            return struct.unpack(">25H", exchange(s, READ_ANA_INP)[9:59])
        main = psm_plant.address(e["do_main_valve"].address)
        closed = bytearray(50)
        closed[main.index] |= 1 << main.bit                    # pump on, main valve open, every section shut
        for _ in range(30):                                    # 0.3 s of 10 ms scans
            exchange(s, write_dig_out(bytes(closed)))
            time.sleep(0.01)
        shut = registers()
        opened = bytearray(closed)
        for side in ("left", "right"):
            for k in range(1, 6):
                a = psm_plant.address(e[f"do_sec_{side}_{k}"].address)
                opened[a.index] |= 1 << a.bit
        for _ in range(100):
            exchange(s, write_dig_out(bytes(opened)))
            time.sleep(0.01)
        spraying = registers()
    assert spraying[flow] > shut[flow] + 1000, (shut[flow], spraying[flow])
    assert spraying[pressure] > 0


def test_a_scan_reads_the_plant_as_it_is_when_it_reads_not_as_at_the_last_write(plant_server):
    """A real sensor is read at the scan's start: the inputs served are the plant's at the read,
    so the valves opened by one coil write show in the flow 0.4 s later with no write between."""
    config, _ = plant_server
    e = load().entries
    flow = int(e["ai_flow"].address[3:])
    coils = bytearray(50)
    for name in ["do_main_valve"] + [f"do_sec_{side}_{k}" for side in ("left", "right") for k in range(1, 6)]:
        a = psm_plant.address(e[name].address)
        coils[a.index] |= 1 << a.bit
    with socket.create_connection(("127.0.0.1", config["psm_port"]), timeout=5) as s:
        before = struct.unpack(">25H", exchange(s, READ_ANA_INP)[9:59])[flow]
        exchange(s, write_dig_out(bytes(coils)))
        time.sleep(0.4)
        after = struct.unpack(">25H", exchange(s, READ_ANA_INP)[9:59])[flow]
    assert after > before + 1000, (before, after)


def test_a_pass_without_a_scanning_plc_is_refused_in_words(plant_server, tmp_path):
    config, _ = plant_server
    answer = hil.request(config["control_port"], {"cmd": "pass", "speed_mps": 1.4, "out": str(tmp_path / "p.npz"),
                                                  "timeout_s": 0.5}, timeout=10)
    assert not answer["ok"] and "no coil writes" in answer["error"]
    answer = hil.request(config["control_port"], {"cmd": "fly"}, timeout=10)
    assert not answer["ok"] and "unknown request" in answer["error"]


def test_the_psm_script_answers_at_once_and_hands_over_to_the_plant(tmp_path):
    """psm.cpp connects once, 2 s after starting the script: the script binds before the plant's imports."""
    import subprocess
    import sys
    control, psm = free_port(), free_port()
    config = tmp_path / "plant.json"
    config.write_text(json.dumps(hil.plant_config(load(), hil.hil_params(), control, tmp_path / "pid")))
    script = tmp_path / "main.py"
    script.write_text(hil.psm_script(config, control, sys.executable, psm_port=psm))
    proc = subprocess.Popen([sys.executable, "-u", str(script)])
    try:
        deadline = time.monotonic() + 1.0
        while True:                            # listening within a second (a socket, no imports yet)
            try:
                s = socket.create_connection(("127.0.0.1", psm), timeout=10)
                break
            except OSError:
                assert time.monotonic() < deadline, "the psm script did not bind its port within 1 s"
                time.sleep(0.02)
        with s:
            assert exchange(s, READ_DIG_INP)[8] == 50   # answered by the plant once it is up
        assert int((tmp_path / "pid").read_text()) == proc.pid   # execve: the same process became the plant
        assert hil.request(control, {"cmd": "quit"}, timeout=10)["ok"]
        assert proc.wait(10) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
