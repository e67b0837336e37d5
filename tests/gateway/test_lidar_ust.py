"""The UST-10LX driver against the simulated sensor on a real socket, and hokuyolx against the same socket."""
from __future__ import annotations

import socket

import numpy as np
import pytest

from gateway.lidar.ust import LidarConnectionError, UstLidar
from sim_plc.orchard.scip_server import Faults, ScipServer


def _ranges(scans: int = 60) -> np.ndarray:
    rng = np.random.default_rng(3)
    r = np.round(rng.uniform(0.1, 9.0, (scans, 1081)), 3).astype(np.float32)
    r[:, 500:520] = 0.0            # no echo
    r[:, 0] = np.arange(scans) / 100 + 1.0   # tags the scan index
    return r


def _index(scan) -> int:
    return int(round((scan.ranges[0] - 1.0) * 100))


def test_handshake_reports_the_ust10lx_geometry():
    with ScipServer(_ranges(), realtime=False) as srv:
        with UstLidar("127.0.0.1", srv.port, timeout_s=2) as lidar:
            info = lidar.info
            assert info.model == "UST-10LX" and lidar.beams == 1081
            assert lidar.angle_min == pytest.approx(np.deg2rad(-135))
            assert lidar.angle_increment == pytest.approx(np.deg2rad(0.25))
            assert info.rate_hz == 40
        assert srv.commands[:4] == ["QT", "VV", "PP", "BM"]


def test_stream_decodes_every_scan_exactly():
    r = _ranges()
    with ScipServer(r, realtime=False) as srv:
        lidar = UstLidar("127.0.0.1", srv.port)
        lidar.connect()
        scans = list(lidar.stream(25))
        lidar.close()
    assert [_index(s) for s in scans] == list(range(25))
    for s in scans:
        np.testing.assert_allclose(s.ranges, r[_index(s)], atol=1e-6)
        assert (s.ranges[500:520] == 0).all()
    t = np.array([s.t_s for s in scans])
    assert (np.diff(t) >= 0).all()
    assert any(c.startswith("MD0000108001") for c in srv.commands)


def test_corrupt_frames_are_skipped_and_counted_and_a_dropped_link_is_reopened():
    r = _ranges()
    faults = Faults(bad_check_scans={3, 11}, truncated_scans={6}, drop_after_scans=15)
    with ScipServer(r, realtime=False, faults=faults) as srv:
        lidar = UstLidar("127.0.0.1", srv.port, reconnect_delay_s=0.05)
        lidar.connect()
        scans = list(lidar.stream(30))
        lidar.close()
    got = [_index(s) for s in scans]
    assert len(got) == 30
    assert not {3, 6, 11} & set(got)
    assert lidar.skipped == 3 and len(lidar.problems) == 3
    assert any("bad check code" in p for p in lidar.problems)
    assert lidar.reconnects == 1
    assert got == sorted(got)                       # the run goes on after the reconnect
    assert srv.commands.count("PP") == 2            # the handshake was redone


def test_single_scan_with_gd():
    r = _ranges()
    with ScipServer(r, realtime=False) as srv, UstLidar("127.0.0.1", srv.port) as lidar:
        a, b = lidar.get_scan(), lidar.get_scan()
    assert (_index(a), _index(b)) == (0, 1)
    np.testing.assert_allclose(b.ranges, r[1], atol=1e-6)


def test_no_sensor_is_a_clear_error():
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    with pytest.raises(LidarConnectionError, match=f"127.0.0.1:{port}"):
        UstLidar("127.0.0.1", port, timeout_s=0.5).connect()


def test_an_independent_scip_client_reads_the_simulator():
    """hokuyolx (PyPI) speaks SCIP 2.0 to the UST series: time sync, PP, BM, GD and MD all work."""
    import hokuyolx
    r = _ranges()
    with ScipServer(r, realtime=True) as srv:
        laser = hokuyolx.HokuyoLX(addr=("127.0.0.1", srv.port), timeout=3)
        try:
            assert laser.model == "UST-10LX" and laser.amax == 1080 and laser.aforw == 540
            assert laser.scan_freq == 40
            _, first = laser.get_dist()
            np.testing.assert_array_equal(first, np.where(r[0] > 0, np.round(r[0] * 1000), 65533))
            streamed = [scan for scan, _, _ in laser.iter_dist(4)]
            for scan in streamed:
                k = int(round((scan[0] / 1000 - 1.0) * 100))
                np.testing.assert_array_equal(scan, np.where(r[k] > 0, np.round(r[k] * 1000), 65533))
            assert len(streamed) == 4
        finally:
            laser.close()


def test_live_scans_from_the_simulated_orchard_give_the_trees_of_the_log():
    """Simulator -> SCIP socket -> driver -> streaming pipeline: the same trees as the recorded log."""
    from dataclasses import replace

    from gateway.canopy.pipeline import StreamingCanopy, process_log
    from gateway.lidar.scan import ScanLog
    from sim_plc.orchard.model import OrchardConfig
    from sim_plc.orchard.run import RunConfig, simulate_scans
    from sim_plc.orchard.track import Drive

    cfg = replace(RunConfig(), orchard=replace(OrchardConfig(), trees=5, missing_left=(), missing_right=(2,),
                                               post_after_tree=-1), drive=Drive(speed_variation=0.0))
    sim = simulate_scans(cfg)
    recorded = process_log(ScanLog(sim.t_s, sim.ranges, distance_m=sim.distance_m))
    assert len(recorded.side("left")) == 5 and len(recorded.side("right")) == 4
    with ScipServer(sim.ranges, realtime=False, loop=False) as srv, UstLidar("127.0.0.1", srv.port) as lidar:
        stream = StreamingCanopy(lidar.beams, lidar.angle_min, lidar.angle_increment)
        live = []
        for k, scan in enumerate(lidar.stream(len(sim.ranges))):
            live += stream.push(scan.t_s, scan.ranges, k * cfg.drive.speed_mps / 40.0)   # odometry: constant speed
        live += stream.flush()
    assert sorted((t.side, t.index) for t in live) == sorted((t.side, t.index) for t in recorded.trees)
    for got in live:
        want = next(t for t in recorded.trees if (t.side, t.index) == (got.side, got.index))
        assert abs(got.start_m - want.start_m) < 1e-6 and abs(got.end_m - want.end_m) < 1e-6
        assert abs(got.volume_m3 - want.volume_m3) < 1e-3 * want.volume_m3
