"""bench/bench_farm.py's load harness, run for a few seconds with 2 sprayers (a broker restart and
a link cut included): it finds nothing lost or doubled in a real run, and it does count a stored
record taken away as lost and one stored twice as doubled (so its zeros mean something)."""
import importlib.util
import os
import sys
from pathlib import Path

import pytest

from farm.services import ServiceUnavailable

ROOT = Path(__file__).resolve().parents[2]


def _bench():
    spec = importlib.util.spec_from_file_location("bench_farm", ROOT / "bench" / "bench_farm.py")
    module = importlib.util.module_from_spec(spec)
    # registered before it runs: its dataclasses look their module up by name
    sys.modules["bench_farm"] = module
    spec.loader.exec_module(module)
    return module


def test_the_harness_counts_what_a_real_run_lost_and_doubled(tmp_path):
    bench = _bench()
    # a stop the broker saves its queues on: what the harness counts must not depend on a SIGKILL's timing
    plan = bench.Plan.scaled(2, 10 / 60, drain_timeout_s=60.0, broker_signal="term")
    assert (plan.broker_at_s, plan.cut_at_s, plan.cut_s) == (2.0, 4.0, 2.0)
    seen = {}

    def tamper(result, conn):
        seen["first"] = result.tally
        key = conn.execute("SELECT sprayer, replace(epoch::text, '-', ''), id FROM flow ORDER BY at LIMIT 1").fetchone()
        conn.execute("DELETE FROM flow WHERE sprayer = %s AND replace(epoch::text, '-', '') = %s AND id = %s", key)
        # the same message stored again under another PLC record number: a doubled record
        columns = ", ".join(bench.FLOW_COLUMNS)
        conn.execute(f"INSERT INTO flow ({columns}) SELECT {columns.replace('seq', 'seq + 1000000')} FROM flow"
                     " ORDER BY at DESC LIMIT 1")
        conn.commit()
        seen["tampered"] = bench.tally(conn, result.sent)
        seen["key"] = (key[0], key[1], int(key[2]))

    try:
        result = bench.run_load(plan, tmp_path, progress=False, after=tamper)
    except ServiceUnavailable as e:
        if os.environ.get("FARM_SERVICES_REQUIRED") == "1":
            pytest.fail(str(e))
        pytest.skip(str(e))
    first = seen["first"]
    # 10 s of 2 sprayers at a record a second, the status every 10 s, one survey each
    assert first.sent["flow"] == 20 and first.sent["treemap"] == 2 and first.sent["status"] >= 2
    assert first.lost == [] and first.doubled == [] and first.unknown == [] and first.rejected == 0
    assert first.stored == first.sent
    assert first.rollup_records == first.flow_rows == 20
    assert first.litres_stored == pytest.approx(result.litres_sent, abs=1e-3)
    assert set(result.link_returns) == {"sprayer-01", "sprayer-02"} and result.broker_back_at is not None
    tampered = seen["tampered"]
    assert tampered.lost == [seen["key"]]
    assert len(tampered.doubled) == 1
    assert tampered.rollup_records == first.rollup_records + 1, "the rollup counts the doubled record too"
    text = bench.report_load(result)
    assert "lost 0, doubled 0" in text and "replay after the link returned" in text
    # the delay figure leaves out the messages that waited out the broker's stop or the cut
    cut_at, back_at = result.cuts["sprayer-01"]
    waited = [r for r in result.rows if r[1] == "sprayer-01" and cut_at + 0.1 < r[4] < back_at]
    assert waited and 0 < len(bench.undisturbed(result)) < len(result.rows) - len(waited)
    # while the link was cut messages waited; at the end none does; the plot of both is written
    t, waiting = bench.backlog_over_time(result)
    during = waiting[(t > cut_at - result.t0 + 0.5) & (t < back_at - result.t0)]
    assert during.size and during.min() > 0 and waiting[-1] == 0
    bench.plot_load(result, tmp_path / "load.png")
    assert (tmp_path / "load.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
