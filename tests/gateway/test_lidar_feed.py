"""A scan through the gateway's LiDAR feed reaches the sprayer program over
real Modbus TCP and opens the sections whose bands see canopy."""

import numpy as np
import pytest

from gateway.canopy.params import CanopyParams
from gateway.lidar.scan import UST10LX_ANGLE_INCREMENT, UST10LX_ANGLE_MIN, UST10LX_BEAMS
from gateway.lidar_feed import LidarFeed
from gateway.plc.link import ModbusLink
from sim_plc.modbus_server import ModbusPlcServer
from sim_plc.plant.signals import ma_raw, volt_counts
from sim_plc.program import sprayer_sources
from sim_plc.runtime import SoftPLC

SOURCES = sprayer_sources()


def scan_with_canopy(z_lo: float, z_hi: float, lateral: float, side: float) -> np.ndarray:
    """Ranges of a UST-10LX 2.05 m up whose beams hit a vertical canopy face."""
    p = CanopyParams()
    phi = UST10LX_ANGLE_MIN + UST10LX_ANGLE_INCREMENT * np.arange(UST10LX_BEAMS)
    r = np.zeros(UST10LX_BEAMS, np.float32)
    with np.errstate(divide="ignore", invalid="ignore"):
        rr = lateral / np.abs(np.sin(phi))
    z = p.mount_height_m - rr * np.cos(phi)
    hit = (np.sign(np.sin(phi)) == side) & (z >= z_lo) & (z <= z_hi) & (rr < 10)
    r[hit] = rr[hit]
    return r


@pytest.fixture
def rig():
    plc = SoftPLC.from_files(SOURCES)
    with ModbusPlcServer(plc, port=0) as server:
        link = ModbusLink(port=server.port)
        # hardware: switch on, e-stop healthy, 3 bar, the optical sensors see nothing (10 V)
        at = {name: e.address for name, e in link.exchange.entries.items()}
        plc.set(at["di_main_switch"], True)
        plc.set(at["di_estop_ok"], True)
        plc.set(at["ai_pressure"], ma_raw(3.0, 10.0))
        plc.set(at["ai_optical_left"], volt_counts(10.0))
        plc.set(at["ai_optical_right"], volt_counts(10.0))
        link.write({"cmd_mode": 2, "cmd_source": 0})
        plc.advance(1.0)                                # the pressure guard's settle time
        yield plc, link
        link.close()


def test_scan_with_canopy_on_the_right_opens_the_right_sections(rig):
    plc, link = rig
    feed = LidarFeed(link, UST10LX_BEAMS, UST10LX_ANGLE_MIN, UST10LX_ANGLE_INCREMENT)
    ranges = scan_with_canopy(0.6, 1.6, 1.25, side=+1.0)   # 1.05 m deep: 100 %
    for _ in range(40):                                 # one second at 40 Hz
        sp = feed.push(ranges, 1.5)
        plc.advance(0.025)
    assert sp.mask_right == 0b011 and sp.mask_left == 0
    coils = link.read([f"do_sec_right_{k}" for k in range(1, 6)] + ["do_sec_left_1", "st_status"])
    assert [coils[f"do_sec_right_{k}"] for k in range(1, 6)] == [True, True, False, False, False]
    assert coils["do_sec_left_1"] is False
    assert coils["st_status"] & link.exchange.status_bits["STS_SOURCE_LIDAR"]


def test_when_the_feed_stops_the_plc_falls_back_to_optical(rig):
    plc, link = rig
    feed = LidarFeed(link, UST10LX_BEAMS, UST10LX_ANGLE_MIN, UST10LX_ANGLE_INCREMENT)
    for _ in range(20):
        feed.push(scan_with_canopy(0.6, 3.5, 1.2, side=-1.0), 1.5)
        plc.advance(0.025)
    assert link.read(["do_sec_left_5"])["do_sec_left_5"] is True
    plc.advance(0.5)                                    # gateway silent: optical sees nothing
    status = link.read(["st_status", "do_sec_left_5"])
    assert not status["st_status"] & link.exchange.status_bits["STS_SOURCE_LIDAR"]
    assert status["do_sec_left_5"] is False


def test_negative_lidar_offset_is_refused(rig):
    _, link = rig
    with pytest.raises(ValueError, match="lidar_ahead_m"):
        LidarFeed(link, UST10LX_BEAMS, UST10LX_ANGLE_MIN, UST10LX_ANGLE_INCREMENT, lidar_ahead_m=-1)


def test_a_thin_canopy_gets_a_proportionally_short_pwm_duty(rig):
    plc, link = rig
    # the dose law's settings (the flowmeter reads 0 here, so the trim holds at 1)
    link.write({"cfg_dose_l_m3": 0.033, "cfg_nozzle_flow_lps": 0.025, "cfg_nozzle_ref_bar": 1.72})
    feed = LidarFeed(link, UST10LX_BEAMS, UST10LX_ANGLE_MIN, UST10LX_ANGLE_INCREMENT)
    ranges = scan_with_canopy(0.6, 1.0, 1.9, side=+1.0)   # 0.4 m deep, 0.4 m of the 0.6 m band
    on = ticks = 0
    for i in range(120):                                   # 3 s at 40 Hz, 30 PWM periods
        sp = feed.push(ranges, 1.5)
        for _ in range(2 if i % 2 else 3):                 # 25 ms of 10 ms scans on average
            plc.scan(1)
            on += bool(plc.get("instance0.do_sec_right_1")) and not plc.get("instance0.do_pwm_right_1")
            ticks += 1
    area = sp.areas_right[0]
    assert area == pytest.approx(0.4 * 0.4, rel=0.1)
    # duty = dose x cross-section x speed / the nozzles' flow at 3 bar
    assert on / ticks == pytest.approx(0.033 * area * 1.5 / (0.025 * (3.0 / 1.72) ** 0.5), abs=0.02)
