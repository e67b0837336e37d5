"""ROS bags as recorded from urg_node: sensor_msgs/LaserScan, read with `rosbags` (no ROS needed).

One reader for ROS 1 .bag files (urg_node on Noetic, most published orchard data sets) and
ROS 2 bag folders (sqlite3 or MCAP storage): the same topics and messages. Scans come from
the first LaserScan topic (or the one named). The distance along the track at each scan is
the odometry (gateway.geo.odometry) of the bag's NavSatFix fixes, weighted by their
covariance and helped by the receiver's velocity (geometry_msgs/TwistStamped, /vel as
nmea_navsat_driver publishes it); with a velocity topic and no fixes, the integral of its
speed. Times are the messages' header stamps, on the same clock as the fixes.

ROS marks a missing return as NaN/inf or outside [range_min, range_max]; here
it becomes 0. A message that does not deserialise, or whose beam count or
angles differ from the first scan's, is skipped and counted.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any, Callable

import numpy as np

from gateway.geo.track import Track
from gateway.gnss.bag import NAVSATFIX, TWIST, fix_from_navsatfix, join_velocity, open_any_reader, stamp_s, \
    velocity_of
from gateway.lidar.plainlog import MAX_PROBLEMS, LogError, finish_log
from gateway.lidar.scan import ScanLog, distance_from_speed

LASERSCAN = "sensor_msgs/msg/LaserScan"
ROS1_MAGIC = b"#ROSBAG V2.0"


def is_ros1_bag(path: Path) -> bool:
    try:
        with Path(path).open("rb") as f:
            return f.read(len(ROS1_MAGIC)) == ROS1_MAGIC
    except OSError:
        return False


def read_bag(path: str | Path, topic: str | None = None, progress: Callable[[int], object] | None = None) -> ScanLog:
    path = Path(path)
    kind = "ROS 2 bag" if path.is_dir() else "ROS 1 bag"
    try:
        reader = open_any_reader(path)
        reader.open()
    except Exception as e:     # rosbags raises its own errors for missing/corrupt metadata and storage
        raise LogError(f"{path}: not a readable {kind} ({e})") from e
    try:
        scans = [c for c in reader.connections if c.msgtype == LASERSCAN and (topic is None or c.topic == topic)]
        if not scans:
            raise LogError(f"{path}: no {LASERSCAN} topic{f' named {topic}' if topic else ''} in the bag")
        scan_topic = scans[0].topic
        conns = [c for c in reader.connections if c.topic == scan_topic or c.msgtype in (NAVSATFIX, TWIST)]
        t, rows = [], []
        problems: list[str] = []
        vel_t, vel = [], []
        fixes = []
        skipped = 0
        geometry = None
        record = 0
        for conn, _, raw in reader.messages(connections=conns):
            try:
                msg: Any = reader.deserialize(raw, conn.msgtype)    # a dataclass of the bag's message type
            except Exception as e:   # any decoding failure is a corrupt record
                if conn.topic == scan_topic:
                    record += 1
                skipped += 1
                if len(problems) < MAX_PROBLEMS:
                    problems.append(f"{path}: {conn.topic} record {record}: does not deserialise ({e})")
                continue
            if conn.msgtype == TWIST:
                vel_t.append(stamp_s(msg))
                vel.append(velocity_of(msg))
            elif conn.msgtype == NAVSATFIX:
                fix = fix_from_navsatfix(msg)
                if not isinstance(fix, str):
                    fixes.append(fix)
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
                t.append(stamp_s(msg))
                rows.append(r)
                if progress:
                    progress(1)
    finally:
        reader.close()
    if geometry is None:
        raise LogError(f"{path}: {scan_topic} holds no readable scan")
    t_arr = np.array(t)
    distance, speed = _odometry_at(t_arr, fixes, np.array(vel_t), np.array(vel).reshape(-1, 2))
    return finish_log(path, t_arr, np.stack(rows), float(geometry[1]), float(geometry[2]), distance, speed,
                      skipped, problems)


def _odometry_at(t: np.ndarray, fixes: list, vel_t: np.ndarray, vel: np.ndarray
                 ) -> tuple[np.ndarray | None, np.ndarray | None]:
    """Distance and speed at the scan times: the smoothed GNSS track, else the velocity topic's speed."""
    fixes.sort(key=lambda f: f.t_s)
    if len(fixes) >= 2:
        track = Track.from_fixes(join_velocity(fixes, vel_t, vel))
        d = track.distance_at(t)
        return d - d[0] if d.size else d, np.interp(t, track.t_s, track.speed_mps)
    if len(vel_t) >= 2:
        order = np.argsort(vel_t)
        speed = np.interp(t, vel_t[order], vel[order, 0])
        return distance_from_speed(t, speed), speed
    return None, None
