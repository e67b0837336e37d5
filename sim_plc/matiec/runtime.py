"""The real OpenPLC v3 runtime and its web server, built once from OpenPLC's
source into the same cache as MatIEC (keyed by the source hash), and a
controller that starts and stops it.

The build follows background_installer.sh's `linux` path without its
downloads and without anything under /usr: MatIEC (the toolchain's), the
st_optimizer and glue_generator, OpenPLC's bundled libmodbus and snap7
installed under `prefix/` (programs link with an rpath into it), DNP3
swapped for its dummy, the blank_linux hardware layer, the web server's
own venv with the packages the installer pins (from PyPI), then
compile_program.sh on the blank program.

The runtime's ports are fixed in its source (web 8080, REST 8443, control
43628, S7 102): one runtime per machine. The controller takes a lock file
in the cache while its runtime runs and stops it by the process group it
started. The Modbus TCP port comes from the Settings table and is free.
"""
from __future__ import annotations

import fcntl
import os
import shutil
import signal
import socket
import sqlite3
import subprocess
import sys
import tarfile
import time
import urllib.request
from dataclasses import dataclass
from pathlib import Path

from sim_plc.matiec import toolchain

WEB_PORT = 8080            # webserver.py: app.run(port=8080)
REST_PORT = 8443           # webserver.py: app_restapi.run(port=8443), https
CONTROL_PORT = 43628       # core/interactive_server.cpp, openplc.py
S7_PORT = 102              # snap7 server in core/ (oplc_snap7.cpp)
FIXED_PORTS = {"web": WEB_PORT, "REST API": REST_PORT, "control": CONTROL_PORT, "S7": S7_PORT}
WEB_PACKAGES = ["flask==2.3.3", "werkzeug==2.3.7", "flask-login==0.6.2", "pyserial", "pymodbus==2.5.3",
                "Flask-WTF==1.2.2", "flask_jwt_extended", "flask_sqlalchemy", "python-dotenv"]
DNP3_FLAGS = " -lasiodnp3 -lasiopal -lopendnp3 -lopenpal"
_TOOLS = ("g++", "make", "autoreconf", "libtoolize", "pkg-config", "openssl")
# the state a deploy changes, kept pristine beside the tree and put back at every start
_STATE = ("openplc.db", "active_program", "st_files")


class OpenPlcRuntimeError(RuntimeError):
    """The runtime could not be built or started."""


@dataclass(frozen=True)
class RuntimeBuild:
    root: Path                  # cache entry
    webserver: Path             # OpenPLC_v3/webserver (run from here)
    python: Path                # the web server's venv
    prefix: Path                # libmodbus and snap7

    def env(self) -> dict[str, str]:
        """What the web server (and the compile_program.sh it runs) needs to find the bundled libraries."""
        lib, inc = str(self.prefix / "lib"), str(self.prefix / "include")
        env = {k: v for k, v in os.environ.items() if not k.startswith(("PYTHON", "VIRTUAL_ENV"))}
        env.update(PKG_CONFIG_PATH=str(self.prefix / "lib" / "pkgconfig"), LIBRARY_PATH=lib,
                   CPATH=inc, LD_RUN_PATH=lib, LD_LIBRARY_PATH=lib, PATH=f"{self.python.parent}:{env.get('PATH', '')}")
        return env


def unavailable_reason() -> str | None:
    reason = toolchain.unavailable_reason()
    if reason is not None:
        return reason
    missing = [t for t in _TOOLS if shutil.which(t) is None]
    if missing:
        return f"cannot build the OpenPLC runtime: {', '.join(missing)} not installed (scripts/install.sh installs them)"
    return None


def ensure(source: str | None = None, log=sys.stderr) -> RuntimeBuild:
    """The runtime built from `source` (default OPENPLC_SOURCE), built once per source."""
    tc = toolchain.ensure(source, log)           # MatIEC from the same source, cached
    src = Path(tc.source)
    root = toolchain.cache_dir() / f"runtime-{tc.key[:16]}"
    if not (root / "done").exists():
        root.parent.mkdir(parents=True, exist_ok=True)
        with open(root.parent / f".{root.name}.lock", "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            if not (root / "done").exists():
                _build(src, tc, root, log)
    web = next(root.glob("*/webserver"))
    return RuntimeBuild(root, web, root / "venv" / "bin" / "python3", root / "prefix")


def _run(cmd, cwd, log, env=None, step=""):
    print(f"openplc runtime: {step or ' '.join(map(str, cmd))}", file=log, flush=True)
    r = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, errors="replace", env=env)
    if r.returncode != 0:
        tail = "\n".join((r.stdout + r.stderr).splitlines()[-20:])
        raise OpenPlcRuntimeError(f"building the OpenPLC runtime failed at `{' '.join(map(str, cmd))}` in {cwd} "
                            f"(exit {r.returncode}):\n{tail}")
    return r


def _build(src: Path, tc: toolchain.Toolchain, root: Path, log) -> None:
    missing = [t for t in _TOOLS if shutil.which(t) is None]
    if missing:
        raise OpenPlcRuntimeError(f"cannot build the OpenPLC runtime: {', '.join(missing)} not installed")
    t0 = time.monotonic()
    print(f"openplc runtime: building from {src} into {root} (about a minute, once per source)", file=log, flush=True)
    # built in place (paths into the prefix and the venv are absolute); `done` marks it whole
    stage = root
    if stage.exists():
        shutil.rmtree(stage)
    stage.mkdir(parents=True)
    try:
        if src.is_file():
            with tarfile.open(src) as tar:
                tar.extractall(stage, filter="data")
        else:
            shutil.copytree(toolchain._tree_top(src), stage / toolchain._tree_top(src).name, symlinks=True)
        top = toolchain._tree_top(stage)
        web, core, prefix = top / "webserver", top / "webserver" / "core", stage / "prefix"
        jobs = f"-j{os.cpu_count() or 2}"
        shutil.copy2(tc.iec2c, web / "iec2c")
        _run(["g++", "st_optimizer.cpp", "-o", web / "st_optimizer"], top / "utils" / "st_optimizer_src", log)
        _run(["g++", "-std=c++11", "glue_generator.cpp", "-o", core / "glue_generator"],
             top / "utils" / "glue_generator_src", log)
        # without DNP3: the dummy in its place, its libraries off the link lines
        (core / "dnp3.cpp").rename(core / "dnp3.disabled")
        (core / "dnp3_dummy.disabled").rename(core / "dnp3_dummy.cpp")
        script = web / "scripts" / "compile_program.sh"
        script.write_text(script.read_text().replace(DNP3_FLAGS, ""))
        (web / "scripts" / "ethercat").write_text("\n")
        modbus = top / "utils" / "libmodbus_src"
        _run(["./autogen.sh"], modbus, log)
        _run(["./configure", f"--prefix={prefix}", "--disable-static"], modbus, log)
        _run(["make", jobs, "install"], modbus, log)
        (prefix / "lib").mkdir(parents=True, exist_ok=True)
        (prefix / "include").mkdir(parents=True, exist_ok=True)
        _run(["make", jobs, "install", f"LibInstall={prefix / 'lib'}"], top / "utils" / "snap7_src" / "build" / "linux", log)
        _run(["./change_hardware_layer.sh", "blank_linux"], web / "scripts", log)
        _run([sys.executable, "-m", "venv", stage / "venv"], stage, log)
        _run([stage / "venv" / "bin" / "python3", "-m", "pip", "install", "-q", *WEB_PACKAGES], stage, log,
             step="pip install " + " ".join(WEB_PACKAGES))
        build = RuntimeBuild(stage, web, stage / "venv" / "bin" / "python3", prefix)
        _run(["./scripts/compile_program.sh", "blank_program.st"], web, log, env=build.env())
        pristine = stage / "pristine"
        pristine.mkdir()
        for name in _STATE:
            (shutil.copytree if (web / name).is_dir() else shutil.copy2)(web / name, pristine / name)
        (stage / "done").write_text(f"{src}\n")
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise
    print(f"openplc runtime: ready in {root} ({time.monotonic() - t0:.0f} s)", file=log, flush=True)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _port_in_use(port: int) -> bool:
    with socket.socket() as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind(("0.0.0.0", port))
        except OSError:
            return True
    return False


class OpenPlcRuntime:
    """One running OpenPLC web server (and, once started, its PLC runtime) from a cached build.

    start() takes the machine-wide lock (its ports are fixed), puts back the pristine state
    (database with the factory login, blank program), sets the Modbus port, starts
    `webserver.py` in its own process group and waits for the web UI; stop() ends that group."""

    def __init__(self, build: RuntimeBuild, modbus_port: int | None = None, lock_timeout: float = 600.0):
        self.build = build
        self.modbus_port = modbus_port or free_port()
        self.lock_timeout = lock_timeout
        self.proc: subprocess.Popen | None = None
        self._lock = None
        self.log_path = build.root / "webserver.log"

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{WEB_PORT}"

    def _take_lock(self) -> None:
        self._lock = open(toolchain.cache_dir() / ".openplc-runtime.lock", "w")
        deadline = time.monotonic() + self.lock_timeout
        while True:
            try:
                fcntl.flock(self._lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
                return
            except BlockingIOError:
                if time.monotonic() > deadline:
                    self._lock.close()
                    self._lock = None
                    raise OpenPlcRuntimeError("another OpenPLC runtime holds the machine-wide lock "
                                        f"({toolchain.cache_dir() / '.openplc-runtime.lock'})")
                time.sleep(0.5)

    def _reset_state(self) -> None:
        web, pristine = self.build.webserver, self.build.root / "pristine"
        for name in _STATE:
            target = web / name
            if target.is_dir():
                shutil.rmtree(target)
            elif target.exists():
                target.unlink()
            (shutil.copytree if (pristine / name).is_dir() else shutil.copy2)(pristine / name, target)
        for stale in ("persistent.file", "mbconfig.cfg"):
            (web / stale).unlink(missing_ok=True)
        # the hardware layer a hardware-in-the-loop run switched to psm goes back to blank_linux
        core, scripts = web / "core", web / "scripts"
        shutil.copy2(core / "hardware_layers" / "blank.cpp", core / "hardware_layer.cpp")
        (scripts / "openplc_platform").write_text("linux\n")
        (scripts / "openplc_driver").write_text("blank_linux\n")
        shutil.copy2(core / "psm" / "main.original", core / "psm" / "main.py")
        # the psm layer starts its script with ../.venv/bin/python3, where OpenPLC's installer puts the venv
        venv = web.parent / ".venv"
        if not venv.exists():
            venv.symlink_to(self.build.python.parent.parent, target_is_directory=True)
        with sqlite3.connect(web / "openplc.db") as db:
            for key, value in (("Modbus_port", str(self.modbus_port)), ("Enip_port", "disabled"),
                               ("Dnp3_port", "disabled"), ("snap7", "true"), ("Start_run_mode", "false"),
                               ("Pstorage_polling", "disabled")):
                db.execute("UPDATE Settings SET Value = ? WHERE Key = ?", (value, key))

    def set_login(self, user: str, password: str) -> None:
        """Replace the factory login (before start())."""
        with sqlite3.connect(self.build.webserver / "openplc.db") as db:
            db.execute("UPDATE Users SET username = ?, password = ?", (user, password))

    def start(self, timeout: float = 60.0, login: tuple[str, str] | None = None) -> "OpenPlcRuntime":
        self._take_lock()
        try:
            busy = [f"{what} {port}" for what, port in FIXED_PORTS.items() if _port_in_use(port)]
            if busy:
                raise OpenPlcRuntimeError(f"cannot start OpenPLC: port(s) fixed in its source are in use: {', '.join(busy)}")
            self._reset_state()
            if login:
                self.set_login(*login)
            out = open(self.log_path, "w")
            self.proc = subprocess.Popen([str(self.build.python), "webserver.py"], cwd=self.build.webserver,
                                         env=self.build.env(), stdout=out, stderr=subprocess.STDOUT,
                                         start_new_session=True)
            out.close()
            deadline = time.monotonic() + timeout
            while True:
                if self.proc.poll() is not None:
                    raise OpenPlcRuntimeError(f"OpenPLC's web server exited ({self.proc.returncode}): {self.log_tail()}")
                try:
                    with urllib.request.urlopen(self.url + "/login", timeout=2) as r:
                        if r.status == 200:
                            return self
                except OSError:
                    pass
                if time.monotonic() > deadline:
                    raise OpenPlcRuntimeError(f"OpenPLC's web server did not answer on {self.url} in {timeout:.0f} s: "
                                        f"{self.log_tail()}")
                time.sleep(0.3)
        except BaseException:
            self.stop()
            raise

    def log_tail(self, lines: int = 15) -> str:
        try:
            return "\n".join(self.log_path.read_text(errors="replace").splitlines()[-lines:])
        except OSError:
            return ""

    def plc_running(self) -> bool:
        """True while the PLC runtime (core/openplc) answers on its control port."""
        try:
            with socket.create_connection(("127.0.0.1", CONTROL_PORT), timeout=0.5):
                return True
        except OSError:
            return False

    def stop(self, timeout: float = 10.0) -> None:
        """End the web server and the PLC runtime it started (one process group, ours)."""
        if self.proc is not None:
            pgid = self.proc.pid                    # start_new_session: the group is the server's pid
            for sig, wait in ((signal.SIGTERM, timeout), (signal.SIGKILL, 5.0)):
                try:
                    os.killpg(pgid, sig)
                except ProcessLookupError:
                    break
                try:
                    self.proc.wait(wait)
                except subprocess.TimeoutExpired:
                    continue
                # the runtime child may outlive the server by a moment
                deadline = time.monotonic() + wait
                while time.monotonic() < deadline:
                    try:
                        os.killpg(pgid, 0)
                    except ProcessLookupError:
                        break
                    time.sleep(0.1)
                else:
                    continue
                break
            self.proc = None
        if self._lock is not None:
            self._lock.close()
            self._lock = None

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.stop()
