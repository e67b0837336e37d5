"""The gateway live, end to end over the real protocols: a simulated UST-10LX
speaking SCIP 2.0, a GNSS receiver streaming NMEA over a socket, the sprayer
program in the soft PLC scanning in real time behind Modbus TCP, and the
gateway service with its live LiDAR feed as the one Modbus master."""

import numpy as np
import pytest

from gateway.gnss.serial_source import NmeaSerialSource
from gateway.lidar.ust import UstLidar
from gateway.live import LiveSensors
from gateway.plc.link import ModbusLink
from gateway.service import GatewayService
from sim_plc.gnss import TcpNmeaServer, TrackSamples, track_to_epochs
from sim_plc.orchard.scip_server import ScipServer
from sim_plc.simulated_sprayer import SimulatedSprayer
from test_lidar_feed import scan_with_canopy
from waiting import wait_for

SPEED = 1.5




@pytest.fixture
def field(tmp_path):
    # canopy on the right from 0.6 to 1.6 m, 1.0 m deep: sections 1 and 2 at 100 %
    scans = np.tile(scan_with_canopy(0.6, 1.6, 1.25, side=+1.0), (40, 1))
    t = np.arange(0, 60, 0.1)
    track = TrackSamples(t, 39.55 + t * SPEED / 111_000.0, np.full_like(t, -8.96), np.full_like(t, SPEED))
    epochs, _ = track_to_epochs(track)
    plc = SimulatedSprayer(drive_speed=False).start()
    plc.canopy = (False, False)                       # the optical sensors see nothing
    lidar_server = ScipServer(scans, port=0)
    lidar_server.start()
    gnss_server = TcpNmeaServer(epochs, speedup=1.0)   # 10 Hz as a receiver sends: the fix stays fresh
    service = GatewayService(lambda: ModbusLink(port=plc.port), tmp_path / "logbook.sqlite").start()
    gnss = NmeaSerialSource(gnss_server.url)
    gnss_server.start()
    live = LiveSensors(service, UstLidar("127.0.0.1", lidar_server.port), gnss, lidar_ahead_m=0.5).start()
    assert wait_for(lambda: service.status()["link"] == "up")
    service.command({"mode": "sensor", "source": "auto"})
    yield plc, service, live, lidar_server
    live.stop()
    service.stop()
    lidar_server.stop()
    gnss_server.stop()
    plc.stop()


def test_lidar_setpoints_reach_the_valves_with_the_gnss_speed(field):
    plc, service, live, _ = field
    bits = service.exchange.status_bits
    assert wait_for(lambda: plc.get("st_status") & bits["STS_SOURCE_LIDAR"]), live.counts
    assert wait_for(lambda: plc.get("do_sec_right_1") and plc.get("do_sec_right_2")), live.counts
    assert not plc.get("do_sec_right_3") and not plc.get("do_sec_left_1")
    assert plc.get("cmd_speed_mps") == pytest.approx(SPEED, abs=0.05)     # from NMEA, not the simulator
    assert plc.get("cfg_lidar_ahead_m") == pytest.approx(0.5)
    # the HMI's view, through the service's status scan
    assert wait_for(lambda: service.status().get("valves", {}).get("right", [])[:3] == [True, True, False])
    assert service.status()["source_active"] == "lidar"
    # scans keep becoming setpoints (how many by now depends on how fast the waits above were)
    assert wait_for(lambda: live.counts.written > 20 and live.counts.gnss_fixes > 5, timeout=5.0), live.counts


def test_losing_the_lidar_falls_back_to_the_optical_sensors(field):
    plc, service, live, lidar_server = field
    bits = service.exchange.status_bits
    assert wait_for(lambda: plc.get("do_sec_right_1"))
    lidar_server.stop()                                  # the LiDAR's cable is pulled
    assert wait_for(lambda: not plc.get("st_status") & bits["STS_SOURCE_LIDAR"], timeout=3.0)
    assert wait_for(lambda: not plc.get("do_sec_right_1"), timeout=1.0)   # optical sees no canopy
    assert wait_for(lambda: "ALM_GATEWAY_STALE" in service.status().get("alarms", []))


def test_gateway_command_runs_the_live_loop(tmp_path):
    import subprocess
    import sys
    scans = np.tile(scan_with_canopy(0.6, 1.6, 1.25, side=+1.0), (40, 1))
    with SimulatedSprayer() as plc:
        lidar_server = ScipServer(scans, port=0)
        lidar_server.start()
        try:
            out = subprocess.run(
                [sys.executable, "-m", "sprayer", "gateway", "--plc", f"127.0.0.1:{plc.port}",
                 "--lidar", f"127.0.0.1:{lidar_server.port}", "--port", "0", "--seconds", "2",
                 "--logbook", str(tmp_path / "book.sqlite")],
                capture_output=True, text=True, timeout=30)
        finally:
            lidar_server.stop()
        assert out.returncode == 0, out.stderr
        assert "HMI http://127.0.0.1:" in out.stdout
        written = int(out.stdout.split("written ")[1].split(",")[0])
        assert written > 20                              # about 40 scans/s for 2 s
        assert plc.get("gw_heartbeat") > 0


def test_gateway_command_runs_over_s7(tmp_path):
    """`sprayer gateway --s7`: the same live loop through the PLC's S7 server (an S7-1200's, here the soft PLC's)."""
    import subprocess
    import sys

    from sim_plc.s7_server import S7PlcServer
    scans = np.tile(scan_with_canopy(0.6, 1.6, 1.25, side=+1.0), (40, 1))
    with SimulatedSprayer() as plc, S7PlcServer(plc.plc, port=0) as s7:
        lidar_server = ScipServer(scans, port=0)
        lidar_server.start()
        try:
            out = subprocess.run(
                [sys.executable, "-m", "sprayer", "gateway", "--s7", "--plc", f"127.0.0.1:{s7.port}",
                 "--lidar", f"127.0.0.1:{lidar_server.port}", "--port", "0", "--seconds", "2",
                 "--logbook", str(tmp_path / "book.sqlite")],
                capture_output=True, text=True, timeout=30)
        finally:
            lidar_server.stop()
        assert out.returncode == 0, out.stderr
        assert f"PLC 127.0.0.1:{s7.port} (S7)" in out.stdout
        assert int(out.stdout.split("written ")[1].split(",")[0]) > 20
        assert plc.get("gw_heartbeat") > 0


def test_gateway_command_refuses_a_bad_address(capsys):
    from sprayer.cli import main
    assert main(["gateway", "--plc", "plc.local:http", "--lidar", "127.0.0.1:10940"]) == 2
    assert "--plc 'plc.local:http'" in capsys.readouterr().err
    assert main(["gateway", "--plc", "127.0.0.1:502", "--lidar", "127.0.0.1:10940", "--lidar-ahead", "-1"]) == 2
    assert "--lidar-ahead -1.0" in capsys.readouterr().err


def test_a_lidar_powered_after_the_gateway_is_picked_up(tmp_path, monkeypatch):
    import socket

    import gateway.live
    monkeypatch.setattr(gateway.live, "LIDAR_RETRY_S", 0.2)
    with socket.socket() as s:                       # a port nobody listens on yet
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    with SimulatedSprayer() as plc:
        service = GatewayService(lambda: ModbusLink(port=plc.port), tmp_path / "book.sqlite").start()
        live = LiveSensors(service, UstLidar("127.0.0.1", port, timeout_s=0.5), None).start()
        try:
            assert wait_for(lambda: any("LiDAR" in e for e in live.counts.errors))
            assert live.counts.written == 0
            lidar_server = ScipServer(np.tile(scan_with_canopy(0.6, 1.6, 1.25, +1.0), (40, 1)), port=port)
            lidar_server.start()
            try:
                assert wait_for(lambda: live.counts.written > 10)
            finally:
                lidar_server.stop()
        finally:
            live.stop()
            service.stop()


def test_the_live_speed_is_the_odometry_filters():
    from gateway.geo.track import LiveTrack
    from gateway.gnss.fix import fixes_from_lines
    from sim_plc.gnss.track import with_receiver
    from sim_plc.orchard.receiver import DGPS
    t = np.arange(0, 30, 0.1)
    truth = TrackSamples(t, 39.55 + t * SPEED / 111_000.0, np.full_like(t, -8.96), np.full_like(t, SPEED))
    epochs, _ = track_to_epochs(with_receiver(truth, DGPS, seed=3))     # 0.3 m of noise, noisy Doppler
    fixes, _ = fixes_from_lines([line for ep in epochs for line in ep.lines])
    offline = LiveTrack()
    for f in fixes:
        offline.push(f)
    server = TcpNmeaServer(epochs)      # the whole track at once: the last fix is then fresh and known
    gnss = NmeaSerialSource(server.url)
    server.start()
    live = LiveSensors(None, UstLidar("127.0.0.1", 9), gnss).start()   # no LiDAR yet: GNSS alone
    try:
        assert wait_for(lambda: live.counts.gnss_fixes == len(fixes), timeout=10.0), live.counts
        v = live.speed_mps()
        assert v == offline.speed_mps               # the filter's, on the same fixes
        assert abs(v - SPEED) < 0.1 and v != fixes[-1].speed_mps   # near the truth, not the raw Doppler
        assert live.track.distance_m > 0.0 and live.track.out_of_order == 0
    finally:
        live.stop()
        server.stop()
