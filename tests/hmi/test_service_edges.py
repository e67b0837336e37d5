"""The HTTP service against hostile and broken clients: every bad request gets a 4xx that says
why, slow or stuck clients are cut off, open connections are capped, and the status is JSON
whatever the PLC holds (real sockets against the service and the soft PLC)."""
from __future__ import annotations

import json
import socket
import struct
import time

import pytest
from pymodbus.client import ModbusTcpClient

from gateway.http_api import MAX_CONNECTIONS, REQUEST_DEADLINE_S, SOCKET_TIMEOUT_S
from hmi_helpers import status


def _exchange(service, request: bytes, timeout: float = 10.0) -> tuple[int, dict | bytes, float]:
    """Send raw bytes, read to EOF: (status code, JSON body or raw, seconds until the answer)."""
    t0 = time.monotonic()
    with socket.create_connection(("127.0.0.1", service.port), timeout=timeout) as s:
        s.sendall(request)
        data = b""
        while chunk := s.recv(65536):
            data += chunk
    head, _, body = data.partition(b"\r\n\r\n")
    assert head, f"no answer to {request[:60]!r}"
    try:
        parsed = json.loads(body)
    except ValueError:
        parsed = body
    return int(head.split()[1]), parsed, time.monotonic() - t0


def _get(service, admin, target: str):
    cookie = next(iter(admin.jar))
    return _exchange(service, f"GET {target} HTTP/1.1\r\nHost: 127.0.0.1:{service.port}\r\n"
                              f"Cookie: {cookie.name}={cookie.value}\r\nConnection: close\r\n\r\n".encode())


@pytest.mark.parametrize("target, code, words", [
    ("/api/log?since=%C2%B2", 400, "since"),                       # int('²') would take it
    ("/api/log?since=" + "9" * 100, 400, "100 characters"),
    ("/api/log?since=" + "9" * 5000, 414, "at most 1024"),
    ("/api/log?since=1%00", 400, "control character"),
    ("/%00", 400, "control character"),
    ("/" + "a" * 300, 400, "not a file name"),
    ("/" + "a" * 2000, 414, "at most 1024"),
    ("/api/log?since=" + "1" * 18, 200, None),
])
def test_bad_targets_get_a_4xx_with_a_reason(service, admin, target, code, words):
    got, body, _ = _get(service, admin, target)
    assert got == code, body
    if words:
        assert words in body["error"]


def _post(service, admin, body: bytes, length: str | None = None, headers: str = "") -> tuple[int, dict, float]:
    cookie = next(iter(admin.jar))
    return _exchange(service, (f"POST /api/command HTTP/1.1\r\nHost: 127.0.0.1:{service.port}\r\n"
                               f"Cookie: {cookie.name}={cookie.value}\r\nX-CSRF-Token: {admin.csrf}\r\n"
                               f"Content-Type: application/json\r\nContent-Length: "
                               f"{len(body) if length is None else length}\r\n{headers}Connection: close\r\n\r\n"
                               ).encode() + body)


@pytest.mark.parametrize("body, words", [
    (b"[" * 3000 + b"]" * 3000, "nested 3000 deep"),
    (b'{"settings": {"valve_open_s": NaN}}', "NaN is not a JSON number"),
    (b'{"settings": {"valve_open_s": Infinity}}', "Infinity"),
    (b'{"mode": "\xff"}', "UTF-8"),
    (b'{"mode": "[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[["}', "mode"),     # brackets in a string do not nest
])
def test_bad_bodies_get_a_400_with_a_reason(field, service, admin, body, words):
    code, answer, _ = _post(service, admin, body)
    assert code == 400 and words in answer["error"], answer
    assert field.get("cmd_mode") == 0


def test_a_body_shorter_than_announced_times_out_with_408(service, admin):
    code, answer, took = _post(service, admin, b'{"mode":', length="100")
    assert code == 408 and "100 bytes announced" in answer["error"]
    assert SOCKET_TIMEOUT_S - 0.5 < took < SOCKET_TIMEOUT_S + 3
    for bad in ("-1", "1e3", "", "²"):
        code, answer, _ = _post(service, admin, b"{}", length=bad)
        assert code == 411, (bad, answer)


def test_a_trickling_client_is_cut_off_at_the_deadline(service):
    t0 = time.monotonic()
    with socket.create_connection(("127.0.0.1", service.port), timeout=REQUEST_DEADLINE_S + 10) as s:
        s.sendall(b"GET /api/status HTTP/1.1\r\n")
        closed = False
        while time.monotonic() - t0 < REQUEST_DEADLINE_S + 5:
            try:
                s.sendall(b"X")                  # one header byte a second: every read succeeds
                s.settimeout(1.0)
                if s.recv(1) == b"":
                    closed = True
                    break
            except socket.timeout:
                continue
            except OSError:
                closed = True
                break
    took = time.monotonic() - t0
    assert closed and REQUEST_DEADLINE_S - 1 < took < REQUEST_DEADLINE_S + 3, took


def test_open_connections_are_capped_and_freed(service, admin):
    idle = []
    try:
        for _ in range(MAX_CONNECTIONS):
            idle.append(socket.create_connection(("127.0.0.1", service.port), timeout=10))
        time.sleep(0.5)                           # every one accepted and holding a handler
        code, answer, took = _get(service, admin, "/api/session")
        assert code == 503 and "too many open connections" in answer["error"] and took < 2
    finally:
        for s in idle:
            s.close()
    deadline = time.monotonic() + 10
    while (code := _get(service, admin, "/api/session")[0]) != 200 and time.monotonic() < deadline:
        time.sleep(0.2)
    assert code == 200


def test_status_is_json_when_the_plc_holds_nan(field, service, admin):
    address = service.exchange["cfg_lidar_ahead_m"].modbus_address
    before = field.get("cfg_lidar_ahead_m")
    c = ModbusTcpClient("127.0.0.1", port=field.port)      # a second Modbus master, as in the issue
    assert c.connect()
    try:
        nan = struct.unpack(">HH", struct.pack(">f", float("nan")))
        assert not c.write_registers(address, list(nan)).isError()
        code, raw, _ = _get(service, admin, "/api/status")
        deadline = time.monotonic() + 5
        while "GW_NOT_FINITE" not in raw.get("alarms", []) and time.monotonic() < deadline:
            time.sleep(0.1)
            code, raw, _ = _get(service, admin, "/api/status")
        assert code == 200
        assert raw["settings"]["lidar_ahead_m"] is None and raw["not_finite"] == ["cfg_lidar_ahead_m"]
        assert "GW_NOT_FINITE" in raw["alarms"]
        text = admin.opener.open(service.url + "api/status").read().decode()
        json.loads(text, parse_constant=lambda name: pytest.fail(f"{name} in the status"))
        inf = struct.unpack(">HH", struct.pack(">f", float("inf")))
        assert not c.write_registers(address, list(inf)).isError()
        time.sleep(0.5)
        assert status(admin)["not_finite"] == ["cfg_lidar_ahead_m"]
    finally:
        c.write_registers(address, list(struct.unpack(">HH", struct.pack(">f", before))))
        c.close()
    deadline = time.monotonic() + 5
    while status(admin)["not_finite"] and time.monotonic() < deadline:
        time.sleep(0.1)
    assert status(admin)["not_finite"] == [] and "GW_NOT_FINITE" not in status(admin)["alarms"]
