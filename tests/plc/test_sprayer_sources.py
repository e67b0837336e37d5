"""SENSOR mode sources: LiDAR section data while the gateway's heartbeat is
fresh, optical fallback within 0.5 s, setpoint sanitising."""
import math

import pytest

from rig import Rig, const

SENSOR = 2


class Gateway:
    """Plays the gateway: a heartbeat every 100 ms and LiDAR section data."""

    def __init__(self, rig: Rig):
        self.rig = rig
        self.beat = 0
        self.alive = True

    def lidar(self, side: str, mask: int, areas=(0.6,) * 5) -> None:
        self.rig.set(f"lidar_mask_{side}", mask)
        for k, area in enumerate(areas, start=1):
            self.rig.set(f"lidar_area_{side}_{k}", area)

    def run(self, seconds: float) -> None:
        for _ in range(round(seconds / 0.1)):
            if self.alive:
                self.beat = (self.beat + 1) & 0xFFFF
                self.rig.set("gw_heartbeat", self.beat)
            self.rig.run(0.1)


@pytest.fixture
def rig():
    r = Rig()
    r.ready(mode=SENSOR)
    return r


def test_lidar_source_used_only_while_heartbeat_is_fresh(rig):
    gw = Gateway(rig)
    assert not rig.status() & const(rig, "STS_SOURCE_LIDAR"), "a heartbeat never seen is not fresh"
    gw.lidar("right", 0b00110)
    gw.run(0.5)
    assert rig.status() & const(rig, "STS_SOURCE_LIDAR")
    assert rig.valves("right") == (False, True, True, False, False)
    assert rig.open_count("left") == 0


def test_heartbeat_lost_falls_back_to_optical_within_half_a_second_and_returns(rig):
    gw = Gateway(rig)
    gw.lidar("left", 0b11111)
    rig.optical("left", None)            # optical sees nothing: fallback closes the left side
    gw.run(0.5)
    assert rig.open_count("left") == 5
    gw.alive = False
    elapsed = 0.0
    while rig.status() & const(rig, "STS_SOURCE_LIDAR"):
        rig.scan(1)
        elapsed += rig.plc.tick_s
        assert elapsed < 0.5, "fallback to the optical sensors took 0.5 s or more"
    assert rig.open_count("left") == 0
    assert rig.alarms() & const(rig, "ALM_GATEWAY_STALE")
    gw.alive = True
    gw.run(0.3)
    assert rig.status() & const(rig, "STS_SOURCE_LIDAR")
    assert rig.open_count("left") == 5


def test_frozen_heartbeat_value_is_never_fresh(rig):
    rig.set("gw_heartbeat", 1234)       # written once, never changed
    Gateway(rig).lidar("left", 0b11111)
    rig.run(2.0)
    assert not rig.status() & const(rig, "STS_SOURCE_LIDAR")
    assert rig.open_count("left") == 0


def test_optical_only_command_ignores_fresh_lidar(rig):
    gw = Gateway(rig)
    rig.set("cmd_source", 1)
    gw.lidar("left", 0b11111)
    gw.run(0.5)
    assert not rig.status() & const(rig, "STS_SOURCE_LIDAR")
    assert rig.open_count("left") == 0


@pytest.mark.parametrize("bad", [math.nan, -5.0, 250.0])
def test_out_of_range_cross_sections_are_clamped_and_flagged(rig, bad):
    gw = Gateway(rig)
    rig.set("cfg_dose_l_m3", 0.033)
    rig.set("cfg_nozzle_flow_lps", 0.025)
    rig.set("cfg_nozzle_ref_bar", 1.72)
    gw.lidar("left", 0b00001, areas=(bad, 0.6, 0.6, 0.6, 0.6))
    gw.run(0.5)
    assert rig.alarms() & const(rig, "ALM_SETPOINT_CLAMPED")
    # above the limit is clamped to the largest canopy (more than the nozzles give: steady open);
    # NaN and negative to none (the section valve follows the mask, its nozzles stay shut)
    sprayed = 0
    for _ in range(100):                 # ten PWM periods, the heartbeat going on
        if _ % 10 == 0:
            gw.beat += 1
            rig.set("gw_heartbeat", gw.beat)
        rig.scan(1)
        sprayed += rig.valves("left")[0] and not rig.get("do_pwm_left_1")
    assert sprayed == (100 if bad > 100.0 else 0)


def test_map_source_follows_the_gateway_geometry_and_falls_back_as_the_lidar_does(rig):
    gw = Gateway(rig)
    rig.set("cmd_source", const(rig, "SOURCE_MAP"))
    for name, value in (("cfg_dose_l_m3", 0.033), ("cfg_nozzle_flow_lps", 0.025), ("cfg_nozzle_ref_bar", 1.72)):
        rig.set(name, value)             # dosed, so that a refused command would show as ALM_BAD_COMMAND
    rig.optical("right", None)           # the optical sensors see nothing: only the map opens sections
    gw.lidar("right", 0b00011)
    gw.run(0.5)
    assert rig.status() & const(rig, "STS_SOURCE_LIDAR")
    assert rig.valves("right") == (True, True, False, False, False)
    assert not rig.alarms() & const(rig, "ALM_BAD_COMMAND")
    gw.alive = False                     # the map feed stops (no position): optical within half a second
    gw.run(0.5)
    assert not rig.status() & const(rig, "STS_SOURCE_LIDAR")
    assert rig.open_count("right") == 0
    assert rig.alarms() & const(rig, "ALM_GATEWAY_STALE")


def test_a_source_the_program_does_not_know_is_a_bad_command(rig):
    rig.set("cmd_source", 3)
    Gateway(rig).run(0.3)
    assert rig.alarms() & const(rig, "ALM_BAD_COMMAND")
    assert not rig.status() & const(rig, "STS_SOURCE_LIDAR")
