"""The farm's two engines started for real on loopback: a Mosquitto broker and a PostgreSQL +
PostGIS cluster, each in a temp dir of its own, on an ephemeral 127.0.0.1 port, stopped by pid.

Used by the tests (tests/farm_fixtures.py) and the benchmark (bench/bench_farm.py); a farm server
itself runs Debian's packaged services. PostgreSQL refuses to run as root (and Mosquitto would
drop to its own user), so when we are root both run as an unprivileged system user."""
from __future__ import annotations

import atexit
import os
import pwd
import re
import shutil
import signal
import socket
import subprocess
import tempfile
import time
from pathlib import Path
from types import TracebackType
from typing import Mapping, Self, TypedDict

MOSQUITTO_BIN = "/usr/sbin/mosquitto"
PG_BIN_DIRS = ("/usr/lib/postgresql/15/bin", "/usr/lib/postgresql/16/bin", "/usr/lib/postgresql/17/bin")
HOST = "127.0.0.1"
_NAME = re.compile(r"[a-z_][a-z0-9_]{0,62}")


class ServiceUnavailable(RuntimeError):
    """A service cannot be started here: its binaries (or an extension) are not installed."""


class ServiceFailed(RuntimeError):
    """A service was there but did not come up; the message carries the end of its log."""


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on right now (the kernel's pick)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((HOST, 0))
        return int(s.getsockname()[1])


def _accepts(port: int) -> bool:
    try:
        with socket.create_connection((HOST, port), timeout=0.2):
            return True
    except OSError:
        return False


def _service_user(preferred: str) -> pwd.struct_passwd | None:
    """Whom to run a server as: None (ourselves) unless we are root, then `preferred` (the
    Debian package's own user) or nobody; FARM_SERVICE_USER overrides."""
    if os.geteuid() != 0:
        return None
    for name in (os.environ.get("FARM_SERVICE_USER"), preferred, "nobody"):
        if name:
            try:
                return pwd.getpwnam(name)
            except KeyError:
                continue
    raise ServiceUnavailable(f"running as root and neither user {preferred!r} nor 'nobody' exists to run the server as")


def _tail(path: Path, lines: int = 20) -> str:
    try:
        return "\n".join(path.read_text(errors="replace").splitlines()[-lines:])
    except OSError:
        return "(no log)"


class _AsUser(TypedDict, total=False):
    user: int
    group: int
    extra_groups: list[int]


class _Server:
    """One server process in a temp dir of its own, run as `user`, stopped by its pid."""

    what = "server"

    def __init__(self, user: pwd.struct_passwd | None, prefix: str) -> None:
        self.user = user
        self.dir = Path(tempfile.mkdtemp(prefix=prefix))
        if user is not None:
            os.chown(self.dir, user.pw_uid, user.pw_gid)
        self.log = self.dir / "server.log"
        self.proc: subprocess.Popen[bytes] | None = None
        atexit.register(self.close)

    @property
    def pid(self) -> int | None:
        return self.proc.pid if self.proc is not None and self.proc.poll() is None else None

    def _spawn(self, argv: list[str], env: Mapping[str, str] | None = None) -> None:
        log = open(self.log, "ab")
        if self.user is not None:
            os.chown(self.log, self.user.pw_uid, self.user.pw_gid)
        try:
            self.proc = subprocess.Popen(
                argv, stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT, cwd=self.dir,
                env={**os.environ, **(env or {})}, **self._as_user)
        finally:
            log.close()

    @property
    def _as_user(self) -> _AsUser:
        if self.user is None:
            return {}
        return {"user": self.user.pw_uid, "group": self.user.pw_gid, "extra_groups": []}

    def _run(self, argv: list[str]) -> None:
        """A helper command (initdb) as the service user; its output goes to the log."""
        with open(self.log, "ab") as log:
            done = subprocess.run(argv, stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT,
                                  cwd=self.dir, check=False, **self._as_user)
        if done.returncode != 0:
            raise ServiceFailed(f"{argv[0]} exited with {done.returncode}:\n{_tail(self.log)}")

    def _wait_up(self, ready: object, timeout_s: float) -> None:
        end = time.monotonic() + timeout_s
        while True:
            assert self.proc is not None
            if self.proc.poll() is not None:
                raise ServiceFailed(f"{self.what} exited with {self.proc.returncode} on start:\n{_tail(self.log)}")
            if callable(ready) and ready():
                return
            if time.monotonic() > end:
                self.stop(kill=True)
                raise ServiceFailed(f"{self.what} not ready after {timeout_s} s:\n{_tail(self.log)}")
            time.sleep(0.02)

    def stop(self, kill: bool = False, timeout_s: float = 15.0) -> None:
        """Stops the process by its pid: SIGTERM-like graceful shutdown (Mosquitto saves its
        persistence, PostgreSQL does a fast shutdown), or SIGKILL with kill=True; SIGKILL too when
        a graceful stop takes longer than timeout_s."""
        proc, self.proc = self.proc, None
        if proc is None or proc.poll() is not None:
            return
        proc.send_signal(signal.SIGKILL if kill else self._stop_signal)
        try:
            proc.wait(timeout_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()

    _stop_signal = signal.SIGTERM

    def close(self) -> None:
        self.stop()
        shutil.rmtree(self.dir, ignore_errors=True)
        atexit.unregister(self.close)

    def __enter__(self) -> Self:
        try:
            self.start()
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None) -> None:
        self.close()

    def start(self) -> None:
        raise NotImplementedError


class Mosquitto(_Server):
    """A Mosquitto broker on 127.0.0.1:port, anonymous, persistence on (QoS 1 messages queued for a
    persistent session survive stop()/start(), which reuses the port)."""

    what = "mosquitto"

    def __init__(self, port: int | None = None, max_queued_messages: int = 1_000_000, binary: str = MOSQUITTO_BIN,
                 users: Mapping[str, str] | None = None, tls: tuple[Path, Path] | None = None,
                 acl: Path | None = None) -> None:
        """users: name -> password, and then no anonymous client; tls: (cert, key) PEM files,
        and then the listener speaks TLS only (mqtts://); acl: a mosquitto acl_file."""
        if not os.access(binary, os.X_OK):
            raise ServiceUnavailable(f"mosquitto not found at {binary} (Debian package 'mosquitto')")
        super().__init__(_service_user("mosquitto"), "farm-mosquitto-")
        self.binary = binary
        self.host = HOST
        self.port = port or free_port()
        self.tls = tls is not None
        self.config = self.dir / "mosquitto.conf"
        access = "allow_anonymous true\n"
        if users:
            access = f"allow_anonymous false\npassword_file {self._password_file(users)}\n"
        if tls is not None:
            access += "".join(f"{k} {self._readable_copy(Path(v))}\n" for k, v in zip(("certfile", "keyfile"), tls))
        if acl is not None:
            access += f"acl_file {self._readable_copy(Path(acl))}\n"
        # The default queue limit (1000 per client) would drop QoS 1 messages silently for a
        # subscriber that is away for a while: here nothing may be lost.
        self.config.write_text(
            f"listener {self.port} {HOST}\n"
            f"{access}"
            "persistence true\n"
            f"persistence_location {self.dir}/\n"
            f"max_queued_messages {max_queued_messages}\n"
            "max_inflight_messages 100\n"
            f"log_dest file {self.log}\n"
            "log_type error\nlog_type warning\nlog_type notice\n"
            "connection_messages false\n")

    def _readable_copy(self, src: Path) -> Path:
        """A copy in the broker's own dir: it may run as another user who cannot read the original."""
        dst = self.dir / src.name
        shutil.copyfile(src, dst)
        if self.user is not None:
            os.chown(dst, self.user.pw_uid, self.user.pw_gid)
        os.chmod(dst, 0o600)
        return dst

    def _password_file(self, users: Mapping[str, str]) -> Path:
        tool = Path(self.binary).with_name("mosquitto_passwd")
        if not tool.exists():
            tool = Path("/usr/bin/mosquitto_passwd")
        path = self.dir / "passwd"
        for i, (name, password) in enumerate(users.items()):
            done = subprocess.run([str(tool), *(["-c"] if i == 0 else []), "-b", str(path), name, password],
                                  capture_output=True, text=True, check=False)
            if done.returncode != 0:
                raise ServiceFailed(f"mosquitto_passwd for {name!r}: {done.stderr.strip() or done.returncode}")
        if self.user is not None:
            os.chown(path, self.user.pw_uid, self.user.pw_gid)
        os.chmod(path, 0o600)
        return path

    @property
    def url(self) -> str:
        return f"{'mqtts' if self.tls else 'mqtt'}://{self.host}:{self.port}"

    def start(self, timeout_s: float = 10.0) -> None:
        if self.pid is not None:
            return
        self._spawn([self.binary, "-c", str(self.config)])
        self._wait_up(lambda: _accepts(self.port), timeout_s)


def _pg_bin() -> Path:
    for d in PG_BIN_DIRS:
        if all(os.access(Path(d) / b, os.X_OK) for b in ("initdb", "postgres")):
            return Path(d)
    raise ServiceUnavailable(f"PostgreSQL's initdb/postgres not found in {', '.join(PG_BIN_DIRS)} (Debian package 'postgresql')")


class Postgres(_Server):
    """A fresh PostgreSQL cluster in a temp dir on 127.0.0.1:port (TCP only, trust auth for the
    superuser `orchard`); create_database() makes a database with PostGIS in it.

    durable=False (tests) turns fsync and synchronous commit off; settings adds postgresql.conf
    lines (e.g. {"shared_buffers": "512MB"})."""

    what = "postgres"
    _stop_signal = signal.SIGINT  # PostgreSQL's "fast" shutdown: roll back sessions, checkpoint, exit
    superuser = "orchard"

    def __init__(self, port: int | None = None, durable: bool = False, settings: Mapping[str, str] | None = None) -> None:
        self.bin = _pg_bin()
        super().__init__(_service_user("postgres"), "farm-postgres-")
        self.host = HOST
        self.port = port or free_port()
        self.data = self.dir / "data"
        self.durable = durable
        self.settings = dict(settings or {})
        self._template_made = False

    @property
    def dsn(self) -> str:
        return self.dsn_for("postgres")

    def dsn_for(self, database: str) -> str:
        return f"postgresql://{self.superuser}@{self.host}:{self.port}/{database}"

    def start(self, timeout_s: float = 30.0) -> None:
        if self.pid is not None:
            return
        if not (self.data / "PG_VERSION").exists():
            self._run([str(self.bin / "initdb"), "-D", str(self.data), "-U", self.superuser,
                       "--auth=trust", "-E", "UTF8", "--locale=C", "--no-sync"])
            conf = {"listen_addresses": f"'{HOST}'", "port": str(self.port), "unix_socket_directories": "''",
                    "logging_collector": "off", "max_connections": "200"}
            if not self.durable:
                conf.update(fsync="off", synchronous_commit="off", full_page_writes="off")
            conf.update(self.settings)
            with open(self.data / "postgresql.conf", "a") as f:
                f.writelines(f"{k} = {v}\n" for k, v in conf.items())
        self._spawn([str(self.bin / "postgres"), "-D", str(self.data)])
        self._wait_up(self._answers, timeout_s)

    def _answers(self) -> bool:
        import psycopg
        try:
            with psycopg.connect(self.dsn, connect_timeout=1):
                return True
        except psycopg.OperationalError:
            return False

    def create_database(self, name: str) -> str:
        """A new empty database `name` with CREATE EXTENSION postgis done; returns its dsn.
        Copied from a template made once per cluster (creating PostGIS takes a second or so)."""
        import psycopg
        if not _NAME.fullmatch(name):
            raise ValueError(f"database name {name!r}: lower-case letters, digits and _ only, up to 63")
        with psycopg.connect(self.dsn, autocommit=True) as conn:
            if not self._template_made:
                conn.execute("CREATE DATABASE farm_template")
                with psycopg.connect(self.dsn_for("farm_template"), autocommit=True) as tconn:
                    try:
                        tconn.execute("CREATE EXTENSION postgis")
                    except (psycopg.errors.UndefinedFile, psycopg.errors.FeatureNotSupported) as e:
                        raise ServiceUnavailable(f"PostGIS is not installed for this PostgreSQL "
                                                 f"(Debian package 'postgresql-15-postgis-3'): {e}") from e
                conn.execute("ALTER DATABASE farm_template WITH IS_TEMPLATE true")
                self._template_made = True
            conn.execute(f'CREATE DATABASE "{name}" TEMPLATE farm_template')
        return self.dsn_for(name)
