"""The dose law in the PLC: flow = dose x canopy cross-section x ground speed, made into
PWM duty with the nozzles' capacity at the measured pressure, trimmed by the flowmeter;
the alarm and the highest speed at which the dose holds; bad settings."""
import math

import pytest

from rig import Rig, const

SENSOR = 2
DOSE, CHART_LPS, CHART_BAR = 0.033, 0.025, 1.72


class Gateway:
    """A heartbeat every 100 ms and one cross-section on the left's lowest section."""

    def __init__(self, rig: Rig, area_m2: float):
        self.rig, self.beat = rig, 0
        rig.set("lidar_mask_left", 0b00001)
        rig.set("lidar_area_left_1", area_m2)

    def run(self, seconds: float) -> float:
        """Runs; returns the share of scans the left section 1 sprayed (valve open, nozzle released)."""
        on = scans = 0
        for _ in range(round(seconds / 0.1)):
            self.beat = (self.beat + 1) & 0xFFFF
            self.rig.set("gw_heartbeat", self.beat)
            for _ in range(10):
                self.rig.scan(1)
                on += self.rig.valves("left")[0] and not self.rig.get("do_pwm_left_1")
                scans += 1
        return on / scans


@pytest.fixture
def rig():
    r = Rig()
    r.ready(mode=SENSOR)
    r.set("cfg_dose_l_m3", DOSE)
    r.set("cfg_nozzle_flow_lps", CHART_LPS)
    r.set("cfg_nozzle_ref_bar", CHART_BAR)
    r.set("ai_flow", 0)                   # flowmeter wire break: the trim holds at 1
    return r


def expected_duty(area_m2: float, kmh: float, bar: float, trim: float = 1.0) -> float:
    return DOSE * area_m2 * kmh / 3.6 / (trim * CHART_LPS * math.sqrt(bar / CHART_BAR))


def test_duty_follows_dose_cross_section_speed_and_pressure(rig):
    gw = Gateway(rig, 0.3)
    gw.run(0.5)
    for kmh, bar in ((6.0, 3.0), (3.0, 3.0), (6.0, 6.0), (4.5, 8.0)):
        rig.set("cmd_speed_mps", kmh / 3.6)
        rig.pressure(bar)
        gw.run(0.5)                       # queue and pressure settle
        share = gw.run(3.0)
        assert share == pytest.approx(expected_duty(0.3, kmh, bar), abs=0.01), (kmh, bar)
    assert float(rig.get("st_trim")) == 1.0
    assert not rig.alarms() & const(rig, "ALM_DOSE_SHORT")


def test_target_flow_is_what_the_open_section_should_give(rig):
    gw = Gateway(rig, 0.3)
    gw.run(1.0)
    assert float(rig.get("st_target_flow_lph")) == pytest.approx(DOSE * 0.3 * 6.0 / 3.6 * 3600.0, rel=1e-3)


def test_a_dose_the_nozzles_cannot_give_raises_the_alarm_and_names_the_speed_that_holds_it(rig):
    gw = Gateway(rig, 0.9)                # at 6 km/h and 3 bar it needs 150 % of the nozzles
    gw.run(0.2)
    assert not rig.alarms() & const(rig, "ALM_DOSE_SHORT"), "a short spell is no alarm"
    assert gw.run(1.0) == 1.0             # saturated: fully open
    assert rig.alarms() & const(rig, "ALM_DOSE_SHORT")
    capacity = CHART_LPS * math.sqrt(3.0 / CHART_BAR)
    v_max = float(rig.get("st_max_speed_mps"))
    assert v_max == pytest.approx(capacity / (DOSE * 0.9), rel=1e-3)
    rig.set("cmd_speed_mps", 0.95 * v_max)  # slower than that: the dose holds again
    gw.run(1.0)
    assert not rig.alarms() & const(rig, "ALM_DOSE_SHORT")
    assert gw.run(2.0) == pytest.approx(0.95, abs=0.02)


def test_pressure_too_low_for_the_dose_is_the_same_alarm(rig):
    gw = Gateway(rig, 0.5)
    gw.run(1.0)
    assert not rig.alarms() & const(rig, "ALM_DOSE_SHORT")
    rig.pressure(1.6)                     # above the 1.5 bar cutoff, too low for this canopy
    gw.run(1.0)
    assert rig.alarms() & const(rig, "ALM_DOSE_SHORT")


@pytest.mark.parametrize("dose", [0.0, -0.033, 2.0, math.nan, math.inf])
def test_a_bad_dose_is_flagged_and_the_section_sprays_full(rig, dose):
    rig.set("cfg_dose_l_m3", dose)
    gw = Gateway(rig, 0.1)
    assert gw.run(1.0) == 1.0
    assert rig.alarms() & const(rig, "ALM_BAD_COMMAND")
    assert float(rig.get("st_max_speed_mps")) == 0.0


def test_trim_takes_up_worn_nozzles_and_stops_at_its_bound(rig):
    gw = Gateway(rig, 0.3)
    gw.run(1.0)
    def meter(wear: float) -> None:
        """What the meter reads of nozzles giving `wear` times their chart at the duty set."""
        rig.flow(wear * float(rig.get("st_target_flow_lph")) / float(rig.get("st_trim")))

    for _ in range(300):                  # 30 s of nozzles worn to 115 %
        meter(1.15)
        gw.run(0.1)
    assert float(rig.get("st_trim")) == pytest.approx(1.15, abs=0.02)
    assert gw.run(3.0) == pytest.approx(expected_duty(0.3, 6.0, 3.0, 1.15), abs=0.01)
    assert not rig.alarms() & const(rig, "ALM_TRIM_LIMIT")
    for _ in range(300):                  # a meter reading three times the target: bounded
        rig.flow(3.0 * float(rig.get("st_target_flow_lph")))
        gw.run(0.1)
    trim = float(rig.get("st_trim"))
    assert trim == pytest.approx(1.6, abs=1e-6)
    assert rig.alarms() & const(rig, "ALM_TRIM_LIMIT")
    for _ in range(100):                  # no windup: off the bound within 10 s of nozzles as charted
        meter(1.0)
        gw.run(0.1)
    assert float(rig.get("st_trim")) < 1.6
    assert not rig.alarms() & const(rig, "ALM_TRIM_LIMIT")
