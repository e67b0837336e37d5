"""Delay and lag measurement on synthetic spray traces and on the plant with known delays."""
import math
import random

import numpy as np
import pytest

from sim_plc.lab.measure import measure_targets, section_bits, spray_intervals
from sim_plc.plant import Course, PlantParams, SprayerPlant, Target, paper_course

DT = 0.001


def trace(targets, v, start_delays, stop_delays, length, dt=DT, bit=1):
    """Spray on from (lead + start delay) to (trail + stop delay) of each target."""
    t = np.arange(1, int(length / v / dt) + 1) * dt
    x = v * t
    on = np.zeros(len(t), dtype=bool)
    for tg, ds, de in zip(targets, start_delays, stop_delays):
        on |= (t >= tg.x_start / v + ds) & (t < tg.x_end / v + de)
    return t, x, np.where(on, bit, 0).astype(np.int64)


def paper(x0, length=0.6):
    return Target(x0, length, 1.85, 2.15, 1.5)


def test_known_delays_are_measured_to_one_scan():
    tg = [paper(1.0), paper(3.0), paper(5.5)]
    v = 1.4
    ds, de = [0.31, 0.2, -0.05], [0.55, 0.6, 0.02]
    t, x, m = trace(tg, v, ds, de, 8.0)
    evs, spurious = measure_targets(t, x, m, tg, [1, 1, 1])
    assert spurious == 0
    for ev, a, b in zip(evs, ds, de):
        assert ev.sprayed and not ev.start_bridged and not ev.stop_bridged
        assert ev.start_delay_s == pytest.approx(a, abs=DT)
        assert ev.stop_delay_s == pytest.approx(b, abs=DT)
        assert ev.start_lag_m == pytest.approx(a * v, abs=v * DT)
        assert ev.stop_lag_m == pytest.approx(b * v, abs=v * DT)


def test_a_target_never_sprayed_is_a_miss_not_dropped():
    tg = [paper(1.0), paper(3.0)]
    t, x, m = trace(tg[:1], 1.0, [0.3], [0.5], 6.0)
    evs, _ = measure_targets(t, x, m, tg, [1, 1])
    assert len(evs) == 2
    assert evs[0].sprayed
    assert not evs[1].sprayed and math.isnan(evs[1].start_delay_s) and math.isnan(evs[1].stop_lag_m)


def test_spray_that_runs_on_into_the_next_target_is_bridged():
    tg = [paper(1.0), paper(1.9)]          # 0.3 m gap, stop lag longer than that
    t, x, m = trace(tg, 1.0, [0.3, 0.3], [0.6, 0.5], 5.0)
    evs, _ = measure_targets(t, x, m, tg, [1, 1])
    assert evs[0].stop_bridged and math.isnan(evs[0].stop_delay_s)
    assert evs[1].start_bridged and math.isnan(evs[1].start_delay_s)
    assert evs[0].start_delay_s == pytest.approx(0.3, abs=DT)
    assert evs[1].stop_delay_s == pytest.approx(0.5, abs=DT)


def test_spray_in_a_gap_is_counted_and_breaks_on_a_target_are_counted():
    tg = [paper(1.0, 1.0)]
    t = np.arange(1, 6001) * DT
    x = t.copy()
    on = ((t > 1.2) & (t < 1.5)) | ((t > 1.6) & (t < 2.3)) | ((t > 4.0) & (t < 4.2))
    evs, spurious = measure_targets(t, x, on.astype(np.int64), tg, [1])
    assert spurious == 1
    assert evs[0].breaks == 1
    assert evs[0].start_delay_s == pytest.approx(0.2, abs=1.5 * DT)
    assert evs[0].stop_delay_s == pytest.approx(0.3, abs=1.5 * DT)


def test_spray_that_starts_after_the_nozzle_left_the_paper_is_timed_but_a_miss():
    tg = [paper(1.0), paper(4.0)]
    t, x, m = trace(tg, 1.0, [0.8, 0.3], [1.0, 0.5], 7.0)   # 0.8 s late: the paper is 0.6 m
    evs, spurious = measure_targets(t, x, m, tg, [1, 1])
    assert spurious == 0
    assert not evs[0].sprayed and evs[0].start_delay_s == pytest.approx(0.8, abs=DT)
    assert evs[0].stop_delay_s == pytest.approx(1.0, abs=DT)
    assert evs[1].sprayed and evs[1].start_delay_s == pytest.approx(0.3, abs=DT)


def test_spray_that_leads_the_paper_belongs_to_it():
    tg = [paper(1.0), paper(2.6), paper(4.2)]    # 1 m gaps: a window opens 0.5 m early
    t, x, m = trace(tg, 1.0, [-0.3, 0.0, -0.45], [-0.2, 0.1, 0.0], 7.0)
    evs, spurious = measure_targets(t, x, m, tg, [1, 1, 1])
    assert spurious == 0
    assert [round(e.start_lag_m, 2) for e in evs] == [-0.3, 0.0, -0.45]
    assert [round(e.stop_lag_m, 2) for e in evs] == [-0.2, 0.1, 0.0]
    assert all(e.sprayed for e in evs)


def test_spray_still_on_at_the_end_is_not_a_stop():
    tg = [paper(1.0)]
    t = np.arange(1, 3001) * DT
    on = t > 1.25
    evs, _ = measure_targets(t, t.copy(), on.astype(np.int64), tg, [1])
    assert evs[0].stop_bridged and math.isnan(evs[0].stop_delay_s)
    s, e, t_on, t_off = spray_intervals(t, on)
    assert e[0] == -1 and math.isinf(t_off[0])


def test_only_the_sections_that_cover_the_target_count():
    tg = [paper(1.0)]
    t, x, m = trace(tg, 1.0, [0.3], [0.5], 3.0, bit=0b001)  # lowest section only
    evs, _ = measure_targets(t, x, m, tg, [0b100])
    assert not evs[0].sprayed
    heights = PlantParams().section_heights_m
    assert section_bits(tg[0], heights, 0.6) == 0b00100
    assert section_bits(Target(0, 1, 0.6, 2.9, 1.5), heights, 0.6) == 0b01111


def test_plant_with_fixed_delays_and_no_jitter_measures_them_to_one_scan():
    """A scripted command at the nozzle's crossing of each edge (no PLC): what is
    measured is exactly the plant's valve + pipe delays."""
    p = PlantParams(speed_noise_rel=0.0, optical_noise_m=0.0, detect_latency_sd_s=0.0,
                    valve_open_jitter_s=0.0, valve_close_jitter_s=0.0, pipe_drain_jitter_rel=0.0,
                    flow_noise_rel=0.0, speed_mps=5 / 3.6)
    course = paper_course((1.0, 2.0), sides=("left",))
    tick = 0.001
    plant = SprayerPlant(p, Course((), 50.0), random.Random(1), tick)
    for _ in range(2000):
        plant.step([False] * 10, True)      # pump and manifold up
    plant.new_pass(course, random.Random(2))
    ts, xs, ms = [], [], []
    cmd = [False] * 10
    while plant.x < course.length_m + 1.0:      # on until the last spray has stopped
        cmd[2] = any(tg.x_start <= plant.x < tg.x_end for tg in course.targets)
        plant.step(cmd, True)
        ts.append(plant.t)
        xs.append(plant.x)
        ms.append(plant.spray_left)
    bits = [section_bits(tg, p.section_heights_m, p.section_band_m) for tg in course.targets]
    evs, spurious = measure_targets(np.array(ts), np.array(xs), np.array(ms), list(course.targets), bits)
    q = p.nozzle_flow_lps * math.sqrt(p.regulator_pressure_bar / p.nozzle_ref_pressure_bar)
    pm = p.regulator_pressure_bar - p.line_loss_bar_per_lps2 * q * q   # one nozzle open
    start = p.valve_open_delay_s + p.pipe_fill_tau_s * math.log(pm / (pm - p.spray_on_pressure_bar))
    stop = p.valve_close_delay_s + p.pipe_drain_tau_s * math.log(pm / p.spray_on_pressure_bar)
    assert spurious == 0
    for ev in evs:
        # the plant is discrete: the command follows the crossing by up to one step, the valve
        # and the spray threshold are seen at the end of a step; within two steps in all
        assert ev.start_delay_s == pytest.approx(start, abs=2 * tick)
        assert ev.stop_delay_s == pytest.approx(stop, abs=2 * tick)
