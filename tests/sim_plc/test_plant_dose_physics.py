"""The plant's physics that the dose trim has to meet: nozzle flow against pressure and
wear, the pump's pressure sagging with the flow drawn, PWM nozzle solenoids with their
response, per-section flow; then the PLC's dose control on it, tree by tree."""
import math
import random

import pytest

from sim_plc.lab.dose import canopy_volume_m3, dose_figures, dose_pass
from sim_plc.lab.rig import LabRig, load_plc
from sim_plc.plant import Course, ParamError, PlantParams, SprayerPlant, Target
from sim_plc.plant.course import orchard_row

TICK = 0.001
QUIET = dict(speed_noise_rel=0.0, detect_latency_sd_s=0.0, valve_open_jitter_s=0.0, valve_close_jitter_s=0.0,
             pipe_drain_jitter_rel=0.0, flow_noise_rel=0.0)
EMPTY = Course((), 1000.0)


def steady(p: PlantParams, open_sections: int, seconds: float = 3.0, shut=None) -> SprayerPlant:
    plant = SprayerPlant(p, EMPTY, random.Random(1), TICK)
    cmd = [k < open_sections for k in range(10)]
    for _ in range(round(seconds / TICK)):
        plant.step(cmd, True, shut)
    return plant


def test_nozzle_flow_follows_the_square_root_of_pressure_and_the_wear():
    for bar in (4.0, 8.0):
        for wear in (1.0, 1.15):
            p = PlantParams(**QUIET, regulator_pressure_bar=bar, nozzle_wear=wear, line_loss_bar_per_lps2=0.0)
            plant = steady(p, 1)
            chart = p.nozzle_flow_lps * math.sqrt(bar / p.nozzle_ref_pressure_bar)
            assert plant.section_flow_lps[0] == pytest.approx(wear * chart, rel=1e-3)
            assert plant.section_flow_lps[1:] == [0.0] * 9


def test_the_pump_pressure_sags_as_more_sections_open():
    p = PlantParams(**QUIET, regulator_pressure_bar=8.0)
    pressures = [steady(p, n).supply_bar for n in (1, 5, 10)]
    assert pressures[0] > pressures[1] > pressures[2]
    q = steady(p, 10).total_flow_lps
    assert pressures[2] == pytest.approx(8.0 - p.line_loss_bar_per_lps2 * q * q, abs=0.01)


def test_pwm_solenoids_give_the_duty_plus_their_response_per_pulse():
    p = PlantParams(**QUIET, regulator_pressure_bar=4.0, line_loss_bar_per_lps2=0.0)
    full = steady(p, 1).section_flow_lps[0]
    plant = steady(p, 1)
    litres, n = 0.0, 5000
    for i in range(n):                       # 10 Hz, 30 ms open in each 100 ms
        shut = [False] * 10
        shut[0] = (i % 100) >= 30
        plant.step([True] + [False] * 9, True, shut)
        litres += plant.section_flow_lps[0] * TICK
    # each pulse lasts its command plus the close delay minus the open delay
    expected = full * n * TICK * (0.030 + p.pwm_close_delay_s - p.pwm_open_delay_s) / 0.100
    assert litres == pytest.approx(expected, rel=0.02)


def test_a_shut_nozzle_holds_its_pipe_pressure_and_sprays_nothing():
    p = PlantParams(**QUIET, regulator_pressure_bar=4.0)
    plant = steady(p, 1)
    shut = [True] + [False] * 9
    for _ in range(500):                     # the section valve closes behind a shut nozzle
        plant.step([False] * 10, True, shut)
    assert plant.section_flow_lps[0] == 0.0 and plant.spray_left == 0
    assert plant.pipe_bar[0] > 3.5


@pytest.mark.parametrize("name,value", [("nozzle_wear", 0.0), ("pwm_open_delay_s", -0.001)])
def test_unphysical_dose_physics_is_refused(name, value):
    with pytest.raises(ParamError, match=name):
        PlantParams(**{name: value})


def test_canopy_volume_counts_the_bands_the_boom_reaches():
    t = Target(0.0, 2.0, 0.6, 2.9, 1.0, "left", 0.7)
    assert canopy_volume_m3(t, 5) == pytest.approx(2.0 * 0.7 * (2.9 - 0.6))
    high = Target(0.0, 2.0, 0.6, 4.0, 1.0, "left", 0.7)     # above 3.5 m the boom does not reach
    assert canopy_volume_m3(high, 5) == pytest.approx(2.0 * 0.7 * (3.5 - 0.6))
    with pytest.raises(ParamError, match="depth_m"):
        SprayerPlant(PlantParams(), Course((Target(1.0, 1.0, 1, 2, 1.5, "left", 0.0),), 5.0), random.Random(1), TICK)


@pytest.mark.parametrize("kmh,bar,wear", [(6.0, 4.0, 1.0), (3.0, 8.0, 1.15)])
def test_the_dose_holds_tree_by_tree_at_speed_pressure_and_wear(kmh, bar, wear):
    """The issue's figures on a short row: within 5 % over the row, 10 % for 90 % of the trees."""
    row = orchard_row(random.Random("test-dose-row"), trees=14, spacing_m=2.0, canopy_m=1.7, canopy_sd_m=0.2)
    p = PlantParams(speed_mps=kmh / 3.6, regulator_pressure_bar=bar, nozzle_wear=wear)
    rig = LabRig(load_plc(), p, rng=random.Random(1))
    _, trees = dose_pass(rig, row, 0.033, random.Random(f"{kmh}-{bar}-{wear}"))
    f = dose_figures(trees, 0.033)
    assert f.trees == len(row.targets)
    assert abs(f.mean_error_pct) < 5.0, f
    assert f.within_10_pct >= 0.9, f
    trim = float(rig.get("st_trim"))
    assert (trim > 1.1) if wear > 1.0 else (0.9 < trim < 1.15), trim   # the trim found the wear
    assert not int(rig.get("st_alarms")) & int(rig.code("ALM_DOSE_SHORT"))
