"""TEMPORARY (issue 18b): minimal `postgres`, `farm_db` and `mosquitto` fixtures until helper 18c's
tests/farm_fixtures.py is merged; delete this file then. Loopback, ephemeral ports, postgres as the
Debian `postgres` user when run as root."""
from __future__ import annotations

import os
import shutil
import socket
import subprocess
import tempfile
import time
import uuid
from pathlib import Path

import psycopg
import pytest

PG_BIN = Path("/usr/lib/postgresql/15/bin")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _as_user(cmd: list[str]) -> list[str]:
    return ["runuser", "-u", "postgres", "--", *cmd] if os.getuid() == 0 else cmd


def _wait_port(port: int, timeout: float = 20.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            socket.create_connection(("127.0.0.1", port), 0.2).close()
            return
        except OSError:
            time.sleep(0.05)
    raise TimeoutError(f"nothing listens on 127.0.0.1:{port}")


class _Postgres:
    def __init__(self) -> None:
        self.dir = Path(tempfile.mkdtemp(prefix="farm-pg-"))
        os.chmod(self.dir, 0o777)
        data = self.dir / "data"
        subprocess.run(_as_user([str(PG_BIN / "initdb"), "-D", str(data), "-U", "postgres", "-A", "trust",
                                 "--no-sync"]), check=True, capture_output=True)
        self.port = _free_port()
        self.proc = subprocess.Popen(_as_user([str(PG_BIN / "postgres"), "-D", str(data), "-h", "127.0.0.1",
                                               "-p", str(self.port), "-k", str(self.dir), "-c", "fsync=off"]),
                                     stdout=subprocess.DEVNULL, stderr=open(self.dir / "log", "wb"))
        _wait_port(self.port)
        self.dsn = f"postgresql://postgres@127.0.0.1:{self.port}/postgres"
        deadline = time.monotonic() + 20
        while True:
            try:
                psycopg.connect(self.dsn).close()
                break
            except psycopg.OperationalError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.1)

    def create_database(self, name: str) -> str:
        with psycopg.connect(self.dsn, autocommit=True) as c:
            c.execute(f'CREATE DATABASE "{name}"')
        dsn = f"postgresql://postgres@127.0.0.1:{self.port}/{name}"
        with psycopg.connect(dsn, autocommit=True) as c:
            c.execute("CREATE EXTENSION postgis")
        return dsn

    def stop(self) -> None:
        self.proc.terminate()
        self.proc.wait(20)
        shutil.rmtree(self.dir, ignore_errors=True)


class _Mosquitto:
    def __init__(self) -> None:
        self.dir = Path(tempfile.mkdtemp(prefix="farm-mq-"))
        self.port = _free_port()
        self.host = "127.0.0.1"
        (self.dir / "mosquitto.conf").write_text(
            f"listener {self.port} 127.0.0.1\nallow_anonymous true\npersistence true\n"
            f"persistence_location {self.dir}/\nuser root\nmax_queued_messages 0\n")
        self.proc: subprocess.Popen | None = None
        self.start()

    @property
    def url(self) -> str:
        return f"mqtt://127.0.0.1:{self.port}"

    def start(self) -> None:
        self.proc = subprocess.Popen(["mosquitto", "-c", str(self.dir / "mosquitto.conf")],
                                     stdout=subprocess.DEVNULL, stderr=open(self.dir / "log", "ab"))
        _wait_port(self.port)

    def stop(self) -> None:
        if self.proc is not None:
            self.proc.terminate()
            self.proc.wait(10)
            self.proc = None


@pytest.fixture(scope="session")
def postgres():
    pg = _Postgres()
    yield pg
    pg.stop()


@pytest.fixture
def farm_db(postgres):
    return postgres.create_database("t" + uuid.uuid4().hex[:12])


@pytest.fixture
def mosquitto():
    mq = _Mosquitto()
    yield mq
    mq.stop()
    shutil.rmtree(mq.dir, ignore_errors=True)
