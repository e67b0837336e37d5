"""HTTP and waiting helpers of the HMI tests."""
from __future__ import annotations

import json
import time
import urllib.error
import urllib.request

from gateway.service import GatewayService


def wait_until(predicate, timeout_s: float = 5.0, what: str = "condition"):
    deadline = time.monotonic() + timeout_s
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")
        time.sleep(0.05)


def http(url: str, body: bytes | None = None) -> tuple[int, dict | str]:
    """GET (or POST body) -> (status, parsed JSON or text)."""
    req = urllib.request.Request(url, data=body, headers={"Content-Type": "application/json"} if body else {})
    try:
        with urllib.request.urlopen(req, timeout=5) as r:
            code, raw, ctype = r.status, r.read(), r.headers.get("Content-Type", "")
    except urllib.error.HTTPError as e:
        code, raw, ctype = e.code, e.read(), e.headers.get("Content-Type", "")
    return code, json.loads(raw) if ctype.startswith("application/json") else raw.decode()


def post(service: GatewayService, command) -> tuple[int, dict]:
    body = command if isinstance(command, bytes) else json.dumps(command).encode()
    return http(service.url + "api/command", body)


def status(service: GatewayService) -> dict:
    code, body = http(service.url + "api/status")
    assert code == 200
    return body
