"""`sprayer plc deploy` against the real OpenPLC runtime built from OPENPLC_SOURCE: the sprayer
program deployed, started and checked over Modbus TCP; every failure a one-line error and a
non-zero exit, and a PLC never started after a failed (or unfinished) compile."""
from __future__ import annotations

import http.server
import os
import subprocess
import sys
import threading

import pytest

from gateway.plc.exchange_map import load
from gateway.plc.link import ModbusLink
from sim_plc.matiec import runtime
from sim_plc.modbus_server import ModbusPlcServer
from sim_plc.program import load_sprayer

USER, PASSWORD = "deployer", "bench-pass-7"
TINY = """PROGRAM tiny_main
  VAR
    st_version AT %MW10 : UINT;
    st_heartbeat AT %MW11 : UINT;
    st_build_id AT %MD34 : UDINT;
  END_VAR
  VAR CONSTANT
    BUILD_ID : UDINT := 16#00000000;
  END_VAR
  st_version := 16#0203;
  st_heartbeat := st_heartbeat + 1;
  st_build_id := BUILD_ID;
END_PROGRAM

CONFIGURATION Config0
  RESOURCE Res0 ON PLC
    TASK main_task(INTERVAL := T#10ms, PRIORITY := 0);
    PROGRAM instance0 WITH main_task : tiny_main;
  END_RESOURCE
END_CONFIGURATION
"""
# iec2c takes it and our checker too; OpenPLC's C build does not (O_TRUNC is a libc macro)
BROKEN = TINY.replace("tiny_main", "broken_main").replace(
    "  END_VAR\n  VAR CONSTANT", "  END_VAR\n  VAR\n    o_trunc : INT;\n  END_VAR\n  VAR CONSTANT", 1).replace(
    "  st_version := 16#0203;", "  o_trunc := o_trunc + 1;\n  st_version := 16#0203;")


def deploy(url: str, *args: str, password: str = PASSWORD, user: str = USER) -> subprocess.CompletedProcess:
    env = {**os.environ, "OPENPLC_PASSWORD": password}
    return subprocess.run([sys.executable, "-m", "sprayer.cli", "plc", "deploy", "--openplc", url, "--user", user,
                           *args], env=env, capture_output=True, text=True, timeout=300)


def one_line_error(r: subprocess.CompletedProcess) -> str:
    assert r.returncode != 0, r.stdout
    last = r.stderr.strip().splitlines()[-1]
    assert last.startswith("deploy: error: "), r.stderr
    return last


@pytest.fixture(scope="module")
def plc(openplc_runtime_build):
    rt = runtime.OpenPlcRuntime(openplc_runtime_build).start(login=(USER, PASSWORD))
    try:
        yield rt
    finally:
        rt.stop()


def test_factory_login_is_refused_unless_allowed():
    r = deploy("http://127.0.0.1:9", user="openplc", password="openplc")
    assert "factory login openplc/openplc" in one_line_error(r) and "--allow-default-login" in r.stderr
    r = deploy("http://127.0.0.1:9", "--allow-default-login", user="openplc", password="openplc")
    assert "cannot reach OpenPLC" in one_line_error(r)          # allowed: it went on to the network


def test_unreachable_and_wrong_urls_are_named(tmp_path):
    assert "cannot reach OpenPLC at http://127.0.0.1:9" in one_line_error(deploy("http://127.0.0.1:9"))
    assert "not an http(s):// URL" in one_line_error(deploy("plc.local:8080"))

    class Hello(http.server.BaseHTTPRequestHandler):
        def do_GET(self):
            self.send_response(200)
            self.end_headers()
            self.wfile.write(b"<html>a printer</html>")

        def log_message(self, *a):
            pass
    srv = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Hello)
    threading.Thread(target=srv.serve_forever, daemon=True).start()
    try:
        line = one_line_error(deploy(f"http://127.0.0.1:{srv.server_address[1]}"))
        assert "is not an OpenPLC web server" in line
    finally:
        srv.shutdown()
        srv.server_close()


def test_password_comes_from_a_file_or_the_environment(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "OPENPLC_PASSWORD"}
    r = subprocess.run([sys.executable, "-m", "sprayer.cli", "plc", "deploy", "--openplc", "http://127.0.0.1:9"],
                       env=env, capture_output=True, text=True)
    assert "--password-file FILE or set OPENPLC_PASSWORD" in one_line_error(r)
    r = subprocess.run([sys.executable, "-m", "sprayer.cli", "plc", "deploy", "--openplc", "http://127.0.0.1:9",
                        "--password", "x"], env=env, capture_output=True, text=True)
    assert r.returncode == 2                                     # no password option on the command line
    secret = tmp_path / "pw"
    secret.write_text(PASSWORD + "\n")
    r = subprocess.run([sys.executable, "-m", "sprayer.cli", "plc", "deploy", "--openplc", "http://127.0.0.1:9",
                        "--password-file", str(secret)], env=env, capture_output=True, text=True)
    assert "cannot reach OpenPLC" in one_line_error(r)          # the file's password was taken


def test_bad_login_is_refused(plc):
    line = one_line_error(deploy(plc.url, "--modbus-port", str(plc.modbus_port), password="wrong"))
    assert f"refused the login of {USER!r}: bad user or password" in line
    assert not plc.plc_running()


def test_deploy_puts_the_sprayer_program_on_the_plc_and_checks_it_runs(plc):
    r = deploy(plc.url, "--modbus-port", str(plc.modbus_port))
    assert r.returncode == 0, r.stderr
    bid = load().build_id
    assert f"running: sprayer_main, build 16#{bid:08X}, version 1.0" in r.stdout
    assert plc.plc_running()
    link = ModbusLink("127.0.0.1", plc.modbus_port)
    try:
        values = link.read(["st_build_id", "st_heartbeat"])
        assert values["st_build_id"] == bid
    finally:
        link.close()


def test_a_program_that_does_not_compile_is_never_started(plc, tmp_path):
    bad = tmp_path / "broken.st"
    bad.write_text(BROKEN)
    r = deploy(plc.url, "--modbus-port", str(plc.modbus_port), str(bad))
    line = one_line_error(r)
    assert "does not compile on the OpenPLC" in line and "the PLC was not started" in line
    mapped = [ln for ln in r.stderr.splitlines() if ln.startswith(f"{bad}:")]
    assert mapped and "OpenPLC C build" in mapped[0], r.stderr          # the compiler's line, in the project file
    assert not plc.plc_running()                                         # OpenPLC's old binary was not started


def test_another_build_answering_on_modbus_is_an_error(plc, tmp_path):
    tiny = tmp_path / "tiny.st"
    tiny.write_text(TINY)
    soft = load_sprayer()
    soft.scan(1)                                   # the sprayer program: another build than tiny's
    server = ModbusPlcServer(soft, port=0).start()
    try:
        line = one_line_error(deploy(plc.url, "--modbus-port", str(server.port), str(tiny)))
    finally:
        server.stop()
    assert f"the PLC runs build 16#{load().build_id:08X}, not this build" in line
    assert "16#00000000" not in tiny.read_text()   # the deploy stamped tiny's own id


def test_a_plc_silent_on_modbus_after_start_is_an_error(plc, tmp_path):
    tiny = tmp_path / "tiny.st"
    tiny.write_text(TINY)
    line = one_line_error(deploy(plc.url, "--modbus-port", str(runtime.free_port()), "--modbus-timeout", "2", str(tiny)))
    assert "does not answer on Modbus TCP" in line


def test_a_compile_that_does_not_finish_in_time_starts_nothing(plc):
    r = deploy(plc.url, "--modbus-port", str(plc.modbus_port), "--compile-timeout", "1")
    line = one_line_error(r)
    assert "did not finish in 1 s" in line and "the PLC was not started" in line
    assert not plc.plc_running()

