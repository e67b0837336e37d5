"""The demo and benchmark programs compile and behave: the demo's valve follows canopy and pressure."""
import io
from pathlib import Path

from sim_plc.runtime import SoftPLC
from sprayer.plc_example import run_demo

ROOT = Path(__file__).resolve().parents[2]


def test_demo_valve_follows_canopy_hold_and_pressure_cutoff():
    out = io.StringIO()
    rows = run_demo(seconds=3.2, out=out)
    by_t = {r[0]: r for r in rows}
    assert by_t[0.4][3] is True and by_t[0.4][4] is False      # pressure confirmed after 200 ms, no canopy yet
    assert by_t[0.5][4] is True                                 # canopy -> valve opens in the same scan
    assert by_t[1.8][4] is False                                # 300 ms TOF hold after canopy ends at 1.5 s
    assert by_t[2.0][3] is False                                # below 1.5 bar: cutoff
    assert rows[-1][5] > 0 and "FAULT" not in out.getvalue()


def test_bench_program_runs_without_fault():
    plc = SoftPLC.from_files([ROOT / "plc" / "examples" / "bench.st"])
    plc.set("%IW0", 8000)
    plc.set("%IX0.0", True)
    plc.scan(2000)
    assert plc.fault is None
    assert plc.get("instance0.guard.ok") is True
    assert float(plc.get("%MD0")) > 0.0


def test_bad_located_address_is_refused_with_position():
    import pytest
    from sim_plc.st import StError
    with pytest.raises(StError) as exc:
        SoftPLC.from_source("PROGRAM Main\n  VAR b AT %IX0.9 : BOOL; END_VAR\n  VAR m AT %MW2000 : INT; END_VAR\nEND_PROGRAM\n",
                            "loc.st")
    text = str(exc.value)
    assert "loc.st:2:12: bad address %IX0.9: bit number must be 0..7" in text
    assert "loc.st:3:12: address %MW2000 is beyond OpenPLC's buffers" in text
