"""The lab on a process pool: the same results as one process, unit for unit; the sweep's
CSV and heat maps; the MatIEC engine behind the soft PLC's interface in the closed loop."""
import csv

import pytest

from sim_plc.lab.consumption import MODES
from sim_plc.lab.protocol import LagProtocol
from sim_plc.lab.rig import PlcSpec
from sim_plc.lab.run import run_lab
from sim_plc.lab.sweep import SweepGrid, best_point, run_sweep
from sim_plc.plant.params import ParamError


def _same(a, b) -> bool:
    return repr(a) == repr(b)          # NaN fields (a first paper's gap) compare by their text


def test_two_workers_give_what_one_gives(tmp_path):
    proto = LagProtocol(speeds_kmh=(3.0, 6.0), replications=2, seed=7)
    counted = {1: 0, 2: 0}
    res = {}
    for w in (1, 2):
        def tick(n, w=w):
            counted[w] += n
        res[w] = run_lab(tmp_path / f"w{w}", proto, consumption_reps=1, task_ms=10, workers=w, progress=tick)
    one, two = res[1], res[2]
    assert _same(one.off.events, two.off.events) and _same(one.on.events, two.on.events)
    assert _same(one.consumption, two.consumption)
    assert one.tables_md == two.tables_md and one.sim_s == two.sim_s
    # every pass reported once: 2 settings x 2 speeds x 2 passes, and 2 speeds x the 3 consumption modes
    assert counted[1] == counted[2] == 2 * 2 * 2 + 2 * len(MODES)
    assert (tmp_path / "w1" / "lag_events.csv").read_text() == (tmp_path / "w2" / "lag_events.csv").read_text()
    # a different seed draws other plants: the comparison above could have failed
    other = run_lab(tmp_path / "s8", LagProtocol(speeds_kmh=(3.0, 6.0), replications=2, seed=8),
                    consumption_reps=0, task_ms=10, workers=2)
    assert not _same(one.off.events, other.off.events)


def test_sweep_writes_csv_and_heat_maps_with_the_best_point(tmp_path):
    grid = SweepGrid(open_delay_s=(0.05, 0.3), close_delay_s=(0.55,), lookahead_m=(1.0,), speed_kmh=(6.0,),
                     task_ms=(10,), replications=2)
    results = run_sweep(tmp_path, PlcSpec(), grid, workers=2)
    rows = list(csv.DictReader((tmp_path / "sweep.csv").open()))
    assert len(rows) == 2 and [float(r["open_delay_s"]) for r in rows] == [0.05, 0.3]
    assert sum(int(r["best"]) for r in rows) == 1
    best = best_point(results)
    # opening 0.25 s earlier moves the start of the spray by about 0.25 s x 1.67 m/s = 0.42 m
    shift = results[0].start_lag_m - results[1].start_lag_m
    assert 0.25 < abs(shift) < 0.6
    assert best.worst_lag_m == min(r.worst_lag_m for r in results)
    png = (tmp_path / "sweep_lag.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10000


@pytest.mark.parametrize("kw, word", [({"speed_kmh": ()}, "speed_kmh"), ({"lookahead_m": (1.0, -1.0)}, "lookahead_m"),
                                      ({"task_ms": (1.5,)}, "task_ms"), ({"replications": 1}, "replications")])
def test_bad_sweep_axes_are_refused_by_name(kw, word):
    with pytest.raises(ParamError, match=word):
        SweepGrid(**kw)


def test_unknown_engine_is_refused():
    with pytest.raises(ParamError, match="engine"):
        PlcSpec("iec2c")
    with pytest.raises(ParamError, match="st_text"):
        PlcSpec("matiec")
