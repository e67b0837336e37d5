"""ROS 2 bags as recorded from urg_node: sensor_msgs/msg/LaserScan, read with `rosbags` (no ROS needed).

Scans come from the first LaserScan topic (or the one named). The odometry
for placing trees along the track comes, in order of preference, from a
geometry_msgs/msg/TwistStamped speed topic (/vel, as nmea_navsat_driver
publishes) or from the NavSatFix positions; times are the messages' header
stamps, on the same clock as the bag's GNSS fixes.

ROS marks a missing return as NaN/inf or outside [range_min, range_max]; here
it becomes 0. A message that does not deserialise, or whose beam count or
angles differ from the first scan's, is skipped and counted.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore

from gateway.lidar.plainlog import MAX_PROBLEMS, LogError, finish_log
from gateway.lidar.scan import ScanLog

LASERSCAN = "sensor_msgs/msg/LaserScan"
NAVSATFIX = "sensor_msgs/msg/NavSatFix"
TWIST = "geometry_msgs/msg/TwistStamped"
EARTH_RADIUS_M = 6_371_000.0


def _stamp(msg) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def read_bag(path: str | Path, topic: str | None = None, progress=None) -> ScanLog:
    path = Path(path)
    store = get_typestore(Stores.ROS2_HUMBLE)
    try:
        reader = Reader(path)
        reader.open()
    except Exception as e:     # rosbags raises its own errors for missing/corrupt metadata and storage
        raise LogError(f"{path}: not a readable ROS 2 bag ({e})") from e
    try:
        scans = [c for c in reader.connections if c.msgtype == LASERSCAN and (topic is None or c.topic == topic)]
        if not scans:
            raise LogError(f"{path}: no {LASERSCAN} topic{f' named {topic}' if topic else ''} in the bag")
        scan_topic = scans[0].topic
        conns = [c for c in reader.connections if c.topic == scan_topic or c.msgtype in (NAVSATFIX, TWIST)]
        t, rows, problems = [], [], []
        vel_t, vel = [], []
        fix_t, fix = [], []
        skipped = 0
        geometry = None
        record = 0
        for conn, _, raw in reader.messages(connections=conns):
            try:
                msg = store.deserialize_cdr(raw, conn.msgtype)
            except Exception as e:   # any decoding failure is a corrupt record
                if conn.topic == scan_topic:
                    record += 1
                skipped += 1
                if len(problems) < MAX_PROBLEMS:
                    problems.append(f"{path}: {conn.topic} record {record}: does not deserialise ({e})")
                continue
            if conn.msgtype == TWIST:
                vel_t.append(_stamp(msg))
                vel.append(float(np.hypot(msg.twist.linear.x, msg.twist.linear.y)))
            elif conn.msgtype == NAVSATFIX:
                if msg.status.status >= 0:
                    fix_t.append(_stamp(msg))
                    fix.append((msg.latitude, msg.longitude))
            else:
                record += 1
                r = np.array(msg.ranges, np.float32)   # a writable copy
                g = (len(r), round(msg.angle_min, 9), round(msg.angle_increment, 12))
                if geometry is None:
                    geometry = g
                if g != geometry:
                    skipped += 1
                    if len(problems) < MAX_PROBLEMS:
                        problems.append(f"{path}: {conn.topic} record {record}: {len(r)} beams from "
                                        f"{msg.angle_min:.4f} rad, expected {geometry[0]} from {geometry[1]:.4f}")
                    continue
                bad = ~np.isfinite(r) | (r < msg.range_min) | (r > msg.range_max)
                r[bad] = 0.0
                t.append(_stamp(msg))
                rows.append(r)
                if progress:
                    progress(1)
    finally:
        reader.close()
    if geometry is None:
        raise LogError(f"{path}: {scan_topic} holds no readable scan")
    t_arr = np.array(t)
    speed = _speed_at(t_arr, np.array(vel_t), np.array(vel), np.array(fix_t), np.array(fix).reshape(-1, 2))
    return finish_log(path, t_arr, np.stack(rows), float(geometry[1]), float(geometry[2]), None, speed,
                   skipped, problems)


def _speed_at(t: np.ndarray, vel_t: np.ndarray, vel: np.ndarray, fix_t: np.ndarray,
              fix: np.ndarray) -> np.ndarray | None:
    """Ground speed at the scan times, from a speed topic or else from successive fixes."""
    if len(vel_t) >= 2:
        return np.interp(t, vel_t, vel)
    if len(fix_t) >= 2:
        lat, lon = np.deg2rad(fix[:, 0]), np.deg2rad(fix[:, 1])
        # short steps: local equirectangular distances are exact to well under a millimetre
        dn = np.diff(lat) * EARTH_RADIUS_M
        de = np.diff(lon) * EARTH_RADIUS_M * np.cos(0.5 * (lat[1:] + lat[:-1]))
        v = np.hypot(dn, de) / np.diff(fix_t)
        return np.interp(t, 0.5 * (fix_t[1:] + fix_t[:-1]), v)
    return None
