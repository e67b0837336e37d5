"""TEMPORARY: a minimal Mosquitto fixture until helper 18c's farm.services / tests/farm_fixtures.py
is merged (then this file goes and the `mosquitto` fixture comes from tests/conftest.py).
Same API as the contract's: broker.host, .port, .url, stop(), start() on the same port."""
from __future__ import annotations

import os
import shutil
import socket
import subprocess
import tempfile
import time
from pathlib import Path

import pytest


class _Broker:
    def __init__(self) -> None:
        self.host = "127.0.0.1"
        with socket.socket() as s:
            s.bind((self.host, 0))
            self.port = s.getsockname()[1]
        self.dir = Path(tempfile.mkdtemp(prefix="mosq-"))
        self.dir.chmod(0o777)                   # mosquitto run as root drops to its own user
        (self.dir / "m.conf").write_text(f"listener {self.port} {self.host}\nallow_anonymous true\n"
                                         f"persistence true\npersistence_location {self.dir}/\n"
                                         "autosave_interval 1\n")
        self.proc: subprocess.Popen | None = None

    @property
    def url(self) -> str:
        return f"mqtt://{self.host}:{self.port}"

    def start(self) -> None:
        self.proc = subprocess.Popen(["mosquitto", "-c", str(self.dir / "m.conf")], stdout=subprocess.DEVNULL,
                                     stderr=subprocess.DEVNULL)
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline:
            try:
                socket.create_connection((self.host, self.port), 0.2).close()
                return
            except OSError:
                time.sleep(0.05)
        raise RuntimeError("mosquitto did not listen")

    def stop(self) -> None:
        if self.proc is not None:
            self.proc.terminate()
            self.proc.wait(10)
            self.proc = None


@pytest.fixture
def mosquitto():
    if shutil.which("mosquitto") is None:
        if os.environ.get("FARM_SERVICES_REQUIRED") == "1":
            pytest.fail("mosquitto not installed")
        pytest.skip("mosquitto not installed")
    b = _Broker()
    b.start()
    yield b
    b.stop()
    shutil.rmtree(b.dir, ignore_errors=True)
