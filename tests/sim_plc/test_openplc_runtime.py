"""The real OpenPLC v3 runtime built from OPENPLC_SOURCE (cached, no DNP3, bundled libmodbus
and snap7 under a prefix) and the controller that starts and stops its web server."""
from __future__ import annotations

import os
import socket
import urllib.request

import pytest

from sim_plc.matiec import runtime


def test_build_links_the_bundled_libraries_from_its_prefix_not_usr(openplc_runtime_build):
    b = openplc_runtime_build
    assert (b.root / "done").exists()
    assert (b.prefix / "lib" / "libmodbus.so").exists() and (b.prefix / "lib" / "libsnap7.so").exists()
    binary = (b.webserver / "core" / "openplc").read_bytes()
    assert str(b.prefix / "lib").encode() in binary                     # the rpath
    assert not (b.webserver / "core" / "dnp3.cpp").exists()             # DNP3 swapped for its dummy
    assert "-lopendnp3" not in (b.webserver / "scripts" / "compile_program.sh").read_text()
    assert (b.webserver / "scripts" / "openplc_driver").read_text().strip() == "blank_linux"


def test_runtime_serves_its_web_ui_and_stops_every_process(openplc_runtime_build):
    rt = runtime.OpenPlcRuntime(openplc_runtime_build).start()
    pid = rt.proc.pid
    try:
        with urllib.request.urlopen(rt.url + "/login", timeout=5) as r:
            assert r.status == 200 and b"csrf_token" in r.read()
        with pytest.raises(runtime.OpenPlcRuntimeError, match="lock"):
            runtime.OpenPlcRuntime(openplc_runtime_build, lock_timeout=0.5).start()   # one per machine
    finally:
        rt.stop()
    with pytest.raises(ProcessLookupError):
        os.killpg(pid, 0)                                               # the whole group is gone
    with pytest.raises(OSError):
        socket.create_connection(("127.0.0.1", runtime.WEB_PORT), timeout=1).close()


def test_a_busy_fixed_port_is_named_and_nothing_is_left_running(openplc_runtime_build):
    with socket.socket() as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        s.bind(("0.0.0.0", runtime.CONTROL_PORT))
        s.listen()
        rt = runtime.OpenPlcRuntime(openplc_runtime_build)
        with pytest.raises(runtime.OpenPlcRuntimeError, match=f"control {runtime.CONTROL_PORT}"):
            rt.start()
        assert rt.proc is None
    rt2 = runtime.OpenPlcRuntime(openplc_runtime_build, lock_timeout=1).start()   # the lock was given back
    rt2.stop()
