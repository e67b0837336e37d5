"""Spraying by map through the soft PLC's Modbus server: the feed looks the survey's trees
up at each GNSS pose and the PLC opens the sections at the canopy; a stale or absent
position writes nothing and the PLC falls back to its optical sensors.

On main the program has no source MAP nor geometry registers yet: the feed writes the
per-section rate setpoints of today's LiDAR path (source AUTO). With the dose program's
exchange map it writes the cross-sections instead (test below, on a map extended by hand)."""
import dataclasses

import numpy as np
import pytest

from gateway.plc.exchange_map import load
from gateway.plc.link import ModbusLink
from gateway.setpoints import Boom
from gateway.spraymap.feed import MapFeed, Pose, encoder_for, map_source_code
from gateway.spraymap.lookup import TreeMap
from sim_plc.modbus_server import ModbusPlcServer
from sim_plc.plant.signals import ma_raw, volt_counts
from sim_plc.program import sprayer_sources
from sim_plc.runtime import SoftPLC

E0, N0 = 500_000.0, 4_300_000.0
SPEED = 1.5
STEP_S = 0.025


def trees_east_of_origin(n=3, spacing=3.0, lateral=2.0, height=2.5):
    """Trees every `spacing` m from x = 2 m along a track heading east (grid bearing 90), on its right."""
    x = 2.0 + spacing * np.arange(n)
    return TreeMap(E0 + x, np.full(n, N0 - lateral), np.full(n, 1.2), np.full(n, height),
                   np.tile([0.6, 0.9, 0.3], (n, 1)).astype(float))


@pytest.fixture
def plc_link():
    plc = SoftPLC.from_files(sprayer_sources())
    with ModbusPlcServer(plc, port=0) as server:
        link = ModbusLink(port=server.port)
        at = {name: e.address for name, e in link.exchange.entries.items()}
        plc.set(at["di_main_switch"], True)
        plc.set(at["di_estop_ok"], True)
        plc.set(at["ai_pressure"], ma_raw(3.0, 10.0))
        plc.set(at["ai_optical_left"], volt_counts(10.0))     # the optical sensors see nothing
        plc.set(at["ai_optical_right"], volt_counts(10.0))
        link.write({"cmd_mode": link.exchange.modes()["sensor"], "cmd_source": map_source_code(link.exchange)})
        plc.advance(1.0)                                       # the pressure guard's settle time
        yield plc, link
        link.close()


def drive(plc, link, feed, x_from, x_to, *, fresh=True):
    """Drive east at SPEED; the antenna (over the nozzles) gives a pose every STEP_S.
    Returns nozzle x and the right sections' valve outputs after each PLC step."""
    xs, outs = [], []
    t = 0.0
    names = [f"do_sec_right_{k}" for k in range(1, 6)]
    for x in np.arange(x_from, x_to, SPEED * STEP_S):
        pose = Pose(t if fresh else t - 5.0, E0 + x, N0, 90.0)
        feed.push(pose, SPEED, now_s=t)
        plc.advance(STEP_S)
        got = link.read(names)
        xs.append(x)
        outs.append([got[n] for n in names])
        t += STEP_S
    return np.array(xs), np.array(outs)


def test_the_plc_opens_the_sections_at_the_mapped_canopy_after_its_lookahead_queue(plc_link):
    plc, link = plc_link
    tmap = trees_east_of_origin()
    feed = MapFeed(link, tmap, link.exchange, lookahead_m=1.0)
    x, out = drive(plc, link, feed, -1.0, 10.0)
    assert feed.pushed == x.size and feed.skipped_stale == 0
    # bands 1-3 reach into the 2.5 m canopy (band 4 from 2.3 m: thin, band 5 above the top)
    assert not out[:, 4].any()
    starts = 2.0 + 3.0 * np.arange(3) - 0.6
    pwm_m = 0.1 * SPEED                                    # the rate is PWM at 10 Hz: on from a period's start
    for k in range(3):
        on = out[:, k].astype(bool)
        for c in starts:
            inside = x[on & (x > c - 1.2) & (x < c + 1.8)]
            # the section sprays this canopy from its start to its end, not a metre early: the PLC's
            # queue held the geometry, looked up 1 m ahead, until the nozzles got there
            assert inside.min() == pytest.approx(c + pwm_m / 2, abs=pwm_m / 2 + SPEED * STEP_S)
            assert inside.max() == pytest.approx(c + 1.2, abs=pwm_m + SPEED * STEP_S)
    # between the canopies (0.6 m before the next) every section is closed
    gap = (x > 3.0) & (x < 4.1)
    assert not out[gap].any()
    status = link.read(["st_status"])["st_status"]
    assert status & link.exchange.status_bits["STS_SOURCE_LIDAR"]


def test_heading_west_the_same_trees_are_on_the_left(plc_link):
    plc, link = plc_link
    feed = MapFeed(link, trees_east_of_origin(n=1), link.exchange, lookahead_m=0.0)
    feed.push(Pose(0.0, E0 + 2.0, N0, 270.0), SPEED, now_s=0.0)
    plc.advance(0.1)
    feed.push(Pose(0.1, E0 + 2.0, N0, 270.0), SPEED, now_s=0.1)
    plc.advance(0.1)
    got = link.read(["do_sec_left_2", "do_sec_right_2", "lidar_mask_left", "lidar_mask_right"])
    assert got["do_sec_left_2"] and not got["do_sec_right_2"]
    assert got["lidar_mask_right"] == 0 and got["lidar_mask_left"] & 0b111 == 0b111


def test_a_stale_or_absent_position_writes_nothing_and_the_plc_falls_back_to_optical(plc_link):
    plc, link = plc_link
    feed = MapFeed(link, trees_east_of_origin(n=1), link.exchange, lookahead_m=0.0, max_fix_age_s=0.3)
    for i in range(8):
        feed.push(Pose(i * STEP_S, E0 + 2.0, N0, 90.0), SPEED, now_s=i * STEP_S)
        plc.advance(STEP_S)
    assert link.read(["do_sec_right_2"])["do_sec_right_2"] is True
    beat = link.read(["gw_heartbeat"])["gw_heartbeat"]
    for i in range(20):                                   # 0.5 s: the fix is 1 s old, then none at all
        now = 0.2 + i * STEP_S
        assert feed.push(Pose(now - 1.0, E0 + 2.0, N0, 90.0) if i < 10 else None, SPEED, now_s=now) is None
        plc.advance(STEP_S)
    got = link.read(["gw_heartbeat", "st_status", "do_sec_right_2"])
    assert got["gw_heartbeat"] == beat and feed.skipped_stale == 20
    assert not got["st_status"] & link.exchange.status_bits["STS_SOURCE_LIDAR"]
    assert got["do_sec_right_2"] is False                  # optical sees nothing: closed


def test_the_feed_writes_cross_sections_and_asks_for_the_map_source():
    xmap = load()
    assert map_source_code(xmap) == xmap.source_codes["SOURCE_MAP"] == 2      # FB_Sprayer's constant
    area = np.zeros((2, 5))
    area[1, :3] = [0.3, 0.6, 0.003]                        # the last: 5 mm deep, below MIN_DEPTH_M
    written = encoder_for(xmap, Boom())(area)
    assert written["lidar_area_right_1"] == 0.3 and written["lidar_area_right_2"] == 0.6
    assert written["lidar_area_right_3"] == 0.0 and written["lidar_mask_right"] == 0b011
    assert written["lidar_mask_left"] == 0 and all(written[f"lidar_area_left_{k}"] == 0.0 for k in range(1, 6))
    # a program without the geometry registers or the map source is refused by name, not fed rates
    old = dataclasses.replace(xmap, entries={n: e for n, e in xmap.entries.items() if not n.startswith("lidar_area_")},
                              source_codes={k: v for k, v in xmap.source_codes.items() if k != "SOURCE_MAP"})
    with pytest.raises(KeyError, match="lidar_area_left_1"):
        encoder_for(old, Boom())
    with pytest.raises(KeyError, match="no SOURCE_MAP"):
        map_source_code(old)


def test_a_negative_lookahead_is_refused(plc_link):
    _, link = plc_link
    with pytest.raises(ValueError, match="lookahead_m"):
        MapFeed(link, trees_east_of_origin(), link.exchange, lookahead_m=-0.5)
