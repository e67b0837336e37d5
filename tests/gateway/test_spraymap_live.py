"""Spraying by map live: NMEA over a real socket, the odometry filter's pose looked up in
the tree map, the geometry written over Modbus TCP to the soft PLC running in real time;
when the receiver goes silent the PLC falls back to its optical sensors."""
import numpy as np
import pytest

from gateway.geo.utm import UtmFrame
from gateway.gnss.serial_source import NmeaSerialSource
from gateway.plc.link import ModbusLink
from gateway.spraymap.live import MapSensors
from gateway.spraymap.lookup import TreeMap
from sim_plc.gnss import TcpNmeaServer, TrackSamples, track_to_epochs
from sim_plc.simulated_sprayer import SimulatedSprayer
from waiting import wait_for

SPEED = 1.5
LAT0, LON0 = 39.55, -8.96


@pytest.fixture
def field():
    t = np.arange(0, 60, 0.1)                           # heading north at 1.5 m/s
    track = TrackSamples(t, LAT0 + t * SPEED / 111_000.0, np.full_like(t, LON0), np.full_like(t, SPEED))
    epochs, _ = track_to_epochs(track)
    e0, n0 = (float(v) for v in UtmFrame.for_position(LAT0, LON0).forward(LAT0, LON0))
    # one long canopy 2 m east of the track (on the right), 2.0 m high: bands 1-3 see it, 4-5 do not
    tmap = TreeMap(np.array([e0 + 2.0]), np.array([n0 + 40.0]), np.array([90.0]), np.array([2.0]),
                   np.array([[30.0, 40.0, 0.0]]))
    plc = SimulatedSprayer(drive_speed=False).start()
    plc.canopy = (False, False)                          # the optical sensors see nothing
    link = ModbusLink(port=plc.port)
    link.write({"cmd_mode": link.exchange.modes()["sensor"], "cmd_source": link.exchange.sources()["auto"]})
    server = TcpNmeaServer(epochs, speedup=1.0)               # at the receiver's own pace
    gnss = NmeaSerialSource(server.url)
    server.start()
    live = MapSensors(link, tmap, gnss, link.exchange, lookahead_m=0.5).start()
    yield plc, link, live, server
    live.stop()
    server.stop()
    link.close()
    plc.stop()


def test_the_map_opens_the_right_sections_and_falls_back_when_the_receiver_goes_silent(field):
    plc, link, live, server = field
    bits = link.exchange.status_bits
    assert wait_for(lambda: plc.get("st_status") & bits["STS_SOURCE_LIDAR"], timeout=10.0), live.counts
    assert wait_for(lambda: plc.get("do_sec_right_1") and plc.get("do_sec_right_2"), timeout=5.0), live.counts
    assert not plc.get("do_sec_right_5") and not plc.get("do_sec_left_1")
    assert plc.get("cmd_speed_mps") == pytest.approx(SPEED, abs=0.1)
    assert plc.get("cfg_lidar_ahead_m") == pytest.approx(0.5)
    pose = live.track.pose()
    assert pose is not None and (pose[2] < 2.0 or pose[2] > 358.0)     # heading north (grid)
    server.stop()                                        # the receiver's cable is pulled
    assert wait_for(lambda: not plc.get("st_status") & bits["STS_SOURCE_LIDAR"], timeout=5.0), live.counts
    assert wait_for(lambda: not plc.get("do_sec_right_1"), timeout=1.0)   # optical sees no canopy
    assert live.counts.no_pose > 0 and live.counts.written > 10


def test_gateway_command_sprays_by_map(tmp_path):
    import subprocess
    import sys
    t = np.arange(0, 60, 0.1)
    track = TrackSamples(t, LAT0 + t * SPEED / 111_000.0, np.full_like(t, LON0), np.full_like(t, SPEED))
    e0, n0 = (float(v) for v in UtmFrame.for_position(LAT0, LON0).forward(LAT0, LON0))
    (tmp_path / "trees.csv").write_text(
        "side,index,placed,lat_deg,lon_deg,east_m,north_m,start_m,end_m,length_m,t_center_s,lateral_m,"
        "height_m,volume_m3,volume_bottom_m3,volume_middle_m3,volume_top_m3,kind,note\n"
        f"right,0,True,{LAT0},{LON0},{e0 + 2.0},{n0 + 40.0},0,90,90,30,2,2.0,70,30,40,0,tree,\n")
    server = TcpNmeaServer(track_to_epochs(track)[0], speedup=1.0)
    with SimulatedSprayer(drive_speed=False) as plc:
        server.start()
        try:
            out = subprocess.run(
                [sys.executable, "-m", "sprayer", "gateway", "--plc", f"127.0.0.1:{plc.port}",
                 "--map", str(tmp_path / "trees.csv"), "--gnss", server.url, "--port", "0", "--seconds", "3",
                 "--logbook", str(tmp_path / "book.sqlite")],
                capture_output=True, text=True, timeout=40)
        finally:
            server.stop()
        assert out.returncode == 0, out.stderr
        assert "map " in out.stdout and "(1 trees)" in out.stdout
        written = int(out.stdout.split("written ")[1].split(",")[0])
        assert written > 20 and plc.get("gw_heartbeat") > 0, out.stdout
        assert plc.get("lidar_mask_right") == 0b111 and plc.get("lidar_mask_left") == 0


def test_gateway_command_refuses_a_map_without_gnss_or_a_bad_map(tmp_path, capsys):
    from sprayer.cli import main
    (tmp_path / "trees.csv").write_text("side,index,placed,east_m\nright,0,True,abc\n")
    assert main(["gateway", "--plc", "127.0.0.1:502", "--map", str(tmp_path / "trees.csv")]) == 2
    assert "--map needs --gnss" in capsys.readouterr().err
    assert main(["gateway", "--plc", "127.0.0.1:502", "--map", str(tmp_path / "trees.csv"),
                 "--gnss", "socket://127.0.0.1:9"]) == 2
    assert "placed tree 1 (right 0): east_m = 'abc' is not a number" in capsys.readouterr().err
    assert main(["gateway", "--plc", "127.0.0.1:502", "--map", str(tmp_path / "none.csv"),
                 "--gnss", "socket://127.0.0.1:9"]) == 2
    assert "none.csv: No such file" in capsys.readouterr().err
