"""The plant alone, in pure Python: valve delays, pipe fill and residual decay, sensors,
4-20 mA / 0-10 V signals, seeded jitter, and refusal of unphysical parameters."""
import math
import random
from dataclasses import replace

import pytest

from sim_plc.plant import Course, ParamError, PlantParams, SprayerPlant, Target, paper_course
from sim_plc.plant.signals import RAW_MAX, ma_counts, ma_raw, raw_ma, raw_volt, volt_counts, volt_raw
from sim_plc.plant.sprayer import gamma_draw

TICK = 0.001
QUIET = dict(speed_noise_rel=0.0, optical_noise_m=0.0, detect_latency_sd_s=0.0,
             valve_open_jitter_s=0.0, valve_close_jitter_s=0.0, pipe_drain_jitter_rel=0.0,
             flow_noise_rel=0.0)
EMPTY = Course((), 1000.0)


def quiet(**kw) -> PlantParams:
    return PlantParams(**{**QUIET, **kw})


def run(plant, seconds, sections, main=True):
    for _ in range(round(seconds / TICK)):
        plant.step(sections, main)


def pressurised(params):
    plant = SprayerPlant(params, EMPTY, random.Random(1), TICK)
    run(plant, 3.0, [False] * 10)
    return plant


def test_valve_sprays_after_its_opening_delay_and_the_pipe_fill():
    p = quiet(valve_open_delay_s=0.1, pipe_fill_tau_s=0.03)
    plant = pressurised(p)
    cmd = [False] * 10
    cmd[2] = True
    t0 = plant.t
    first = None
    for _ in range(1000):
        plant.step(cmd, True)
        if plant.spray_left & 0b100 and first is None:
            first = plant.t - t0
    pm = plant.manifold_bar
    expected = 0.1 + 0.03 * math.log(pm / (pm - p.spray_on_pressure_bar))
    assert first == pytest.approx(expected, abs=2 * TICK)
    assert plant.spray_left == 0b100 and plant.spray_right == 0
    # nothing flowed before the valve opened
    assert first > 0.1


def test_residual_pressure_decays_with_the_configured_time_constant():
    p = quiet(valve_close_delay_s=0.05, pipe_drain_tau_s=0.2)
    plant = pressurised(p)
    cmd = [False] * 10
    cmd[7] = True
    run(plant, 1.0, cmd)
    p0 = plant.pipe_bar[7]
    assert p0 > 1.6
    cmd[7] = False
    run(plant, 0.05, cmd)                  # the closing delay: the valve still feeds the pipe
    assert plant.pipe_bar[7] == pytest.approx(p0, rel=0.02)
    run(plant, 0.2, cmd)                   # one time constant after it closed
    assert plant.pipe_bar[7] == pytest.approx(p0 / math.e, rel=0.03)
    run(plant, 0.2, cmd)
    assert plant.pipe_bar[7] == pytest.approx(p0 / math.e ** 2, rel=0.03)


def test_spray_stops_when_the_residual_pressure_falls_below_the_threshold():
    p = quiet(valve_close_delay_s=0.08, pipe_drain_tau_s=0.16)
    plant = pressurised(p)
    cmd = [False] * 10
    cmd[0] = True
    run(plant, 1.0, cmd)
    p0 = plant.pipe_bar[0]
    cmd[0] = False
    t0 = plant.t
    while plant.spray_left & 1:
        plant.step(cmd, True)
    expected = 0.08 + 0.16 * math.log(p0 / p.spray_on_pressure_bar)
    assert plant.t - t0 == pytest.approx(expected, abs=2 * TICK)
    # below the check valve's pressure the nozzle gives nothing at all
    while plant.pipe_bar[0] > p.check_valve_bar:
        plant.step(cmd, True)
    plant.step(cmd, True)
    assert plant.total_flow_lps == 0.0


def test_a_command_shorter_than_the_opening_delay_never_opens_the_valve():
    plant = pressurised(quiet(valve_open_delay_s=0.1))
    cmd = [False] * 10
    cmd[1] = True
    run(plant, 0.05, cmd)
    cmd[1] = False
    run(plant, 0.5, cmd)
    assert plant.pipe_bar[1] == 0.0


def test_main_valve_closed_means_no_spray_but_the_supply_pressure_is_read():
    p = quiet()
    plant = SprayerPlant(p, EMPTY, random.Random(1), TICK)
    run(plant, 3.0, [True] * 10, main=False)
    assert plant.spray_left == 0 and plant.spray_right == 0
    assert raw_ma(plant.inputs.pressure) == pytest.approx(4 + 16 * p.regulator_pressure_bar / 10, abs=0.01)


def test_transmitters_read_the_pipe_model_in_4_20_ma():
    p = quiet()
    plant = pressurised(p)
    assert raw_ma(plant.inputs.flow) == pytest.approx(4.0, abs=0.001)
    cmd = [True] * 5 + [False] * 5
    run(plant, 3.0, cmd)
    q = plant.total_flow_lps
    # five nozzles at about the regulator pressure
    assert q == pytest.approx(5 * p.nozzle_flow_lps * math.sqrt(plant.pipe_bar[0] / p.nozzle_ref_pressure_bar))
    assert raw_ma(plant.inputs.flow) == pytest.approx(4 + 16 * q / p.flow_fs_lps, abs=0.01)
    supply = p.regulator_pressure_bar - p.line_loss_bar_per_lps2 * q * q
    assert raw_ma(plant.inputs.pressure) == pytest.approx(4 + 16 * supply / 10, abs=0.01)


def test_optical_and_height_sensors_see_a_target_ahead_of_the_nozzles():
    p = quiet(speed_mps=1.0, sensor_ahead_m=1.0, detect_latency_s=0.2)
    tg = Target(3.0, 0.6, 1.85, 2.15, 1.5, "right")
    plant = SprayerPlant(p, Course((tg,), 6.0), random.Random(1), TICK)
    seen = []
    for _ in range(5000):
        plant.step([False] * 10, True)
        assert plant.inputs.optical_left == RAW_MAX
        if plant.inputs.optical_right != RAW_MAX:
            seen.append(plant.x)
            assert raw_volt(plant.inputs.optical_right) == pytest.approx(1.5 / 3 * 10, abs=1e-3)
            assert raw_volt(plant.inputs.height_right) == pytest.approx(2.15 / 5 * 10, abs=1e-3)
        else:
            assert plant.inputs.height_right == 0
    # the sensor rides 1 m ahead and reports 0.2 s (0.2 m) late
    assert seen[0] == pytest.approx(3.0 - 1.0 + 0.2, abs=2e-3)
    assert seen[-1] == pytest.approx(3.6 - 1.0 + 0.2, abs=2e-3)


def test_optical_beam_misses_a_target_above_or_below_it():
    p = quiet(speed_mps=1.0, optical_height_m=1.0)
    tg = Target(2.0, 0.6, 1.85, 2.15, 1.5, "left")
    plant = SprayerPlant(p, Course((tg,), 6.0), random.Random(1), TICK)
    heights = set()
    for _ in range(4000):
        plant.step([False] * 10, True)
        assert plant.inputs.optical_left == RAW_MAX
        heights.add(plant.inputs.height_left)
    assert max(heights) > 0        # the height sensor still sees it


def test_each_target_passage_draws_its_own_latency_first():
    p = PlantParams()
    course = paper_course()
    a = SprayerPlant(p, course, random.Random(5), TICK)
    b = SprayerPlant(p, course, random.Random(5), TICK)
    assert a.latencies == b.latencies and len(a.latencies) == len(course.targets)
    assert len(set(a.latencies)) == len(a.latencies)
    run(a, 1.0, [True] * 10)          # different draws afterwards do not change them
    assert a.latencies == b.latencies


def test_speed_noise_is_seeded_and_averages_to_the_set_speed():
    p = PlantParams(speed_mps=5 / 3.6)
    a = SprayerPlant(p, EMPTY, random.Random(7), TICK)
    b = SprayerPlant(p, EMPTY, random.Random(7), TICK)
    c = SprayerPlant(p, EMPTY, random.Random(8), TICK)
    for plant in (a, b, c):
        run(plant, 20.0, [False] * 10)
    assert a.x == b.x
    assert a.x != c.x
    assert a.x / 20.0 == pytest.approx(5 / 3.6, rel=0.02)


def test_gamma_draw_has_the_requested_mean_and_spread():
    rng = random.Random(3)
    xs = [gamma_draw(rng, 0.21, 0.13) for _ in range(20000)]
    mean = sum(xs) / len(xs)
    sd = math.sqrt(sum((x - mean) ** 2 for x in xs) / len(xs))
    assert mean == pytest.approx(0.21, rel=0.03)
    assert sd == pytest.approx(0.13, rel=0.05)
    assert min(xs) > 0
    assert gamma_draw(rng, 0.1, 0.0) == 0.1


def test_signal_scaling_follows_the_io_contract():
    assert ma_raw(0.0, 10.0) == 10923
    assert ma_raw(10.0, 10.0) == 54613
    assert ma_raw(50.0, 10.0) == round(20.5 / 24 * 65535)   # saturates at 20.5 mA, not a fault
    assert volt_raw(3.0, 3.0) == 65535 and volt_raw(-1.0, 3.0) == 0
    assert volt_raw(1.5, 3.0) == round(0.5 * 65535)


def test_default_calibration_is_near_the_seed():
    p = PlantParams()
    assert p.nominal_start_delay_s() == pytest.approx(0.32, abs=0.03)
    assert p.nominal_stop_delay_s() == pytest.approx(0.57, abs=0.03)


@pytest.mark.parametrize("field, value", [
    ("valve_open_delay_s", -0.1), ("valve_close_delay_s", -0.01), ("detect_latency_s", -0.2),
    ("speed_mps", 0.0), ("speed_mps", -1.0), ("pipe_drain_tau_s", 0.0), ("nozzle_flow_lps", float("nan")),
    ("spray_on_fraction", 1.5), ("nozzles_per_section", 0),
])
def test_unphysical_parameters_are_refused_by_name(field, value):
    with pytest.raises(ParamError, match=field):
        PlantParams(**{field: value})


def test_unsorted_section_heights_are_refused():
    with pytest.raises(ParamError, match="section_heights_m"):
        PlantParams(section_heights_m=(1.0, 0.5))


def test_a_target_shorter_than_a_scans_travel_is_refused():
    p = PlantParams(speed_mps=2.0)
    short = Course((Target(1.0, 0.015, 1.8, 2.2, 1.5),), 3.0)
    with pytest.raises(ParamError, match=r"targets\[0\]\.length"):
        SprayerPlant(p, short, random.Random(1), 0.01)
    SprayerPlant(p, short, random.Random(1), 0.001)   # fine at a 1 ms scan


def test_overlapping_targets_and_bad_sides_are_refused():
    p = PlantParams()
    with pytest.raises(ParamError, match=r"targets\[1\]\.x_start"):
        SprayerPlant(p, Course((Target(1.0, 1.0, 1, 2, 1.5), Target(1.5, 1.0, 1, 2, 1.5)), 5.0),
                     random.Random(1), TICK)
    with pytest.raises(ParamError, match=r"targets\[0\]\.side"):
        SprayerPlant(p, Course((Target(1.0, 1.0, 1, 2, 1.5, "up"),), 5.0), random.Random(1), TICK)
    with pytest.raises(ParamError, match="gaps_m"):
        paper_course((0.5, -1.0))
    with pytest.raises(ParamError, match="step_s"):
        SprayerPlant(p, EMPTY, random.Random(1), 0.0)


def test_paper_course_follows_the_seed():
    c = paper_course()
    assert [round(t.length, 3) for t in c.targets] == [0.6] * 5
    gaps = [round(b.x_start - a.x_end, 3) for a, b in zip(c.targets, c.targets[1:])]
    assert gaps == [0.5, 1.0, 1.5, 2.0]
    assert all(t.z_low == pytest.approx(1.85) and t.z_high == pytest.approx(2.15) for t in c.targets)
    assert c.length_m > c.targets[-1].x_end
    assert [t.side for t in c.targets] == ["left", "right", "left", "right", "left"]
    assert {t.side for t in paper_course(sides=("right",)).targets} == {"right"}


def test_replace_keeps_validation():
    with pytest.raises(ParamError, match="speed_mps"):
        replace(PlantParams(), speed_mps=0.0)


def test_signals_written_out_give_what_the_count_functions_give():
    """ma_raw / volt_raw compute ma_counts / volt_counts inline: the same counts everywhere,
    clipping included."""
    rng = random.Random(4)
    values = [rng.uniform(-40.0, 40.0) for _ in range(20000)] + [0.0, -0.0, 1e-300, 3.0, 10.0, 20.5, 1e300, -1e300]
    for v in values:
        for fs in (0.5, 3.0, 10.0, 20.0):
            frac = v / fs
            assert ma_raw(v, fs) == ma_counts(4.0 + 16.0 * (0.0 if frac < 0.0 else 1.03125 if frac > 1.03125 else frac))
            assert volt_raw(v, fs) == volt_counts(10.0 * v / fs)
