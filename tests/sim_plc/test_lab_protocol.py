"""The lab protocol on the real sprayer program in the soft PLC (no stand-in controller)."""
import math
import random
from dataclasses import replace

import numpy as np
import pytest

from sim_plc.lab.consumption import DOSE_L_M3, run_consumption, summarise_consumption
from sim_plc.lab.protocol import LagProtocol, calibration, run_lag_series
from sim_plc.lab.rig import LabRig, load_plc
from sim_plc.plant import Course, ParamError, PlantParams, Target

QUIET = PlantParams(speed_noise_rel=0.0, optical_noise_m=0.0, detect_latency_sd_s=0.0,
                    valve_open_jitter_s=0.0, valve_close_jitter_s=0.0, pipe_drain_jitter_rel=0.0,
                    flow_noise_rel=0.0)


@pytest.fixture(scope="module")
def default_runs():
    """The seed's protocol on the default plant, compensation off, then on with the
    delays measured off (as a technician would calibrate it)."""
    rig = LabRig(load_plc(), PlantParams())
    proto = LagProtocol()
    off = run_lag_series(rig, proto, compensate=False)
    open_s, close_s = calibration(off)
    on = run_lag_series(rig, proto, compensate=True, open_s=open_s, close_s=close_s)
    return off, on


def test_fixed_delays_through_the_plc_are_measured_to_one_scan():
    """No jitter anywhere: the measured delays are the plant's delays plus the PLC's own
    quantisation (it sees the sensor at its next scan), i.e. within one scan."""
    plc = load_plc(1.0)
    rig = LabRig(plc, replace(QUIET, speed_mps=5 / 3.6))
    series = run_lag_series(rig, LagProtocol(speeds_kmh=(5.0,), replications=2), compensate=False)
    start, stop = series.column("start_delay_s"), series.column("stop_delay_s")
    assert not np.isnan(start).any() and not np.isnan(stop).any()
    # the pipe fills from the manifold: three sections of one side open, so it is a little
    # below the regulator pressure; nominal_* uses the regulator pressure (1 ms difference)
    for measured, nominal in ((start, QUIET.nominal_start_delay_s()), (stop, QUIET.nominal_stop_delay_s())):
        assert np.all(measured >= nominal - 0.002)
        assert np.all(measured <= nominal + plc.tick_s + 0.002)
    assert series.misses() == 0


def test_default_plant_without_compensation_is_near_the_seed(default_runs):
    off, _ = default_runs
    start, stop = off.column("start_delay_s"), off.column("stop_delay_s")
    assert np.nanmean(start) == pytest.approx(0.32, abs=0.03)
    assert np.nanmean(stop) == pytest.approx(0.57, abs=0.03)
    assert np.nanstd(start) == pytest.approx(0.14, abs=0.03)
    # Table 4: the lag grows with speed, the delay does not
    lags = [np.nanmean(off.column("start_lag_m", s)) for s in off.speeds()]
    assert lags == sorted(lags) and lags[0] > 0.15 and lags[-1] > 0.4
    delays = [np.nanmean(off.column("start_delay_s", s)) for s in off.speeds()]
    assert max(delays) - min(delays) < 0.03
    assert len(off.events) == 3 * 35 * 5
    # every row names its paper: the gap before it, and the plant's latency for it
    gaps = {(e.target, None if math.isnan(e.gap_before_m) else round(e.gap_before_m, 3)) for e in off.events}
    assert gaps == {(0, None), (1, 0.5), (2, 1.0), (3, 1.5), (4, 2.0)}
    lat = off.column("latency_s")
    ok = ~np.isnan(start)
    assert np.corrcoef(lat[ok], start[ok])[0, 1] > 0.95


def test_compensation_cuts_the_mean_lag_to_within_5_cm_at_every_speed(default_runs):
    off, on = default_runs
    for s in on.speeds():
        for col in ("start_lag_m", "stop_lag_m"):
            lag = on.column(col, s)
            assert not np.isnan(lag).all()
            assert abs(np.nanmean(lag)) <= 0.05, (s, col, np.nanmean(lag))
            assert np.nanmean(off.column(col, s)) > 0.15
        # a paper is missed only in the latency tail (spread 0.15 s); compensation never adds misses
        assert on.misses(s) <= max(off.misses(s), 3)


def test_a_paper_never_sprayed_is_reported_as_a_miss_not_dropped():
    """Main switch off: the program never opens a valve, every paper is a miss."""
    rig = LabRig(load_plc(), QUIET)
    rig.set("di_main_switch", False)
    series = run_lag_series(rig, LagProtocol(speeds_kmh=(6.0,), replications=2), compensate=False)
    assert len(series.events) == 2 * 5
    assert series.misses() == 10
    assert np.isnan(series.column("start_delay_s")).all()


def test_consumption_trial_sensor_mode_saves_about_half():
    rig = LabRig(load_plc(), PlantParams())
    runs = run_consumption(rig, (5.0,), 1, settle_s=1.0)
    conv = next(r for r in runs if r.mode == "conventional")
    sens = next(r for r in runs if r.mode == "sensor")
    # the PLC's totalizer (flowmeter, 4-20 mA, integration) agrees with the nozzles
    assert conv.litres_plc == pytest.approx(conv.litres_plant, rel=0.02)
    assert sens.litres_plc == pytest.approx(sens.litres_plant, rel=0.02)
    summary = summarise_consumption(runs)[0]
    assert 35 < summary.reduction_pct < 65


def test_consumption_trial_dosed_holds_litres_per_m3_at_any_speed_where_fixed_flow_falls():
    rig = LabRig(load_plc(), PlantParams())
    runs = run_consumption(rig, (3.0, 6.0), 1, settle_s=1.0)
    by = {(r.speed_kmh, r.mode): r for r in runs}
    slow, fast = by[(3.0, "dose")], by[(6.0, "dose")]
    assert slow.l_per_m3 == pytest.approx(DOSE_L_M3, rel=0.05) and fast.l_per_m3 == pytest.approx(DOSE_L_M3, rel=0.05)
    assert slow.litres_plc == pytest.approx(slow.litres_plant, rel=0.03)        # the totalizer saw it
    # the fixed flow halves its dose when the speed doubles (seed 001 Table 9: 857 -> 501 ml)
    conv = by[(6.0, "conventional")].l_per_m3 / by[(3.0, "conventional")].l_per_m3
    assert 0.4 < conv < 0.6
    assert summarise_consumption(runs)[1].l_per_m3["dose"] == pytest.approx(fast.l_per_m3)


def test_bad_lab_input_is_refused_by_name():
    with pytest.raises(ParamError, match="speeds_kmh"):
        LagProtocol(speeds_kmh=(3.0, 0.0))
    with pytest.raises(ParamError, match="replications"):
        LagProtocol(replications=1)
    with pytest.raises(ParamError, match="task_ms"):
        load_plc(-1.0)
    rig = LabRig(load_plc(), QUIET)
    with pytest.raises(ParamError, match="open_s"):
        rig.configure(mode="sensor", compensate=True, open_s=-0.1, close_s=0.5)
    with pytest.raises(ParamError, match="speed_mps"):
        rig.drive_at(0.0)
    # a paper the PLC cannot see for one whole 10 ms scan at 6 km/h
    short = Course((Target(2.0, 0.012, 1.85, 2.15, 1.5),), 5.0)
    rig.drive_at(6 / 3.6)
    with pytest.raises(ParamError, match=r"targets\[0\]\.length"):
        rig.run_pass(short, random.Random(1))
    assert math.isclose(rig.tick_s, 0.01)
