"""Hardware in the loop on the real OpenPLC runtime: `sprayer plc hil` puts the plant model behind
OpenPLC's psm layer, deploys the sprayer program, drives a paper course in real time and sets its
lags beside the soft PLC's for the same course (they agree within a scan's travel plus jitter)."""
from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from sim_plc.matiec import runtime

USER, PASSWORD = "bench", "hil-bench-4"


@pytest.fixture
def plc(openplc_runtime_build):
    rt = runtime.OpenPlcRuntime(openplc_runtime_build).start(login=(USER, PASSWORD))
    try:
        yield rt
    finally:
        rt.stop()                      # also ends the plant: it runs in the runtime's process group


def test_a_pass_on_the_real_runtime_agrees_with_the_soft_plc(plc, tmp_path):
    out = tmp_path / "hil"
    r = subprocess.run([sys.executable, "-m", "sprayer.cli", "plc", "hil", "--openplc", plc.url, "--user", USER,
                        "--modbus-port", str(plc.modbus_port), "--speeds", "5", "--out", str(out)],
                       env={**os.environ, "OPENPLC_PASSWORD": PASSWORD}, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr + plc.log_tail(40)
    (row,) = json.loads((out / "hil_lags.json").read_text())
    assert row["missed"] == 0 and row["agrees"]
    # not a scan behind: a plant that served the inputs of the previous scan's write lagged by ~a scan's travel
    for edge in ("start", "stop"):
        assert abs(row[f"plc_{edge}_m"] - row[f"soft_{edge}_m"]) < 0.5 * row["tolerance_m"], row
    assert row["scans"] > 300                   # a ~7 m course at 5 km/h in 10 ms scans, each one psm exchange
    assert 9.0 < row["scan_p50_ms"] < 11.0      # the runtime keeps its 10 ms task
    assert 0.2 < row["plc_start_m"] < 0.8 and 0.4 < row["plc_stop_m"] < 1.2   # the lab's lags, not zero
    assert (out / "hil_lags.png").stat().st_size > 5000
    assert not plc.plc_running()                # the run stops the PLC it started
    plc.stop()                                  # the cached tree is left as built, for the next user of the cache
    assert (plc.build.webserver / "scripts" / "openplc_driver").read_text().strip() == "blank_linux"
