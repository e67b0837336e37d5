"""GNSS fixes from a ROS bag (ROS 1 .bag, ROS 2 sqlite3 or MCAP): sensor_msgs/NavSatFix on a topic
(default /fix), with the receiver's velocity (geometry_msgs/TwistStamped, as nmea_navsat_driver
publishes it on /vel: linear x east, y north) joined to the fix of the same stamp.

The accuracy of a fix is its position_covariance (when its type says it is known), else its
status mapped to the GGA quality scale (for the odometry's error budget).
"""
from __future__ import annotations

import math
from collections import Counter
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from gateway.gnss.fix import Fix

if TYPE_CHECKING:   # imported where used: reading a bag is the only job that needs rosbags
    from rosbags.highlevel import AnyReader

NAVSATFIX = "sensor_msgs/msg/NavSatFix"
TWIST = "geometry_msgs/msg/TwistStamped"
# NavSatStatus: -1 no fix, 0 fix, 1 SBAS, 2 GBAS; mapped to the GGA quality scale.
_STATUS_TO_QUALITY = {0: 1, 1: 2, 2: 4}
COVARIANCE_TYPE_UNKNOWN = 0
MAX_VEL_OFFSET_S = 0.05   # a velocity message belongs to the fix stamped within this


def stamp_s(msg: Any) -> float:     # rosbags messages: dataclasses made from the bag's types
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def open_any_reader(path: Path) -> AnyReader:
    """rosbags' AnyReader on a ROS 1 .bag file or a ROS 2 bag folder (types from the bag, else Humble)."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    return AnyReader([Path(path)], default_typestore=get_typestore(Stores.ROS2_HUMBLE))


def fix_from_navsatfix(msg: Any) -> Fix | str:
    """A Fix, or the reason the message is no fix ("no_fix", "no_position")."""
    quality = _STATUS_TO_QUALITY.get(int(msg.status.status))
    if quality is None:
        return "no_fix"
    lat, lon = float(msg.latitude), float(msg.longitude)
    if not (abs(lat) <= 90.0 and abs(lon) <= 180.0):
        return "no_position"
    sigma = None
    cov = np.asarray(msg.position_covariance, float)
    if int(msg.position_covariance_type) != COVARIANCE_TYPE_UNKNOWN and cov.size == 9:
        horizontal = 0.5 * (cov[0] + cov[4])      # east and north variances (ENU)
        if math.isfinite(horizontal) and horizontal > 0:
            sigma = math.sqrt(horizontal)
    return Fix(t_s=stamp_s(msg), lat_deg=lat, lon_deg=lon, alt_m=float(msg.altitude), quality=quality,
               sigma_m=sigma)


def velocity_of(msg: Any) -> tuple[float, float]:
    """(speed m/s, true course deg) of a TwistStamped in ENU."""
    ve, vn = float(msg.twist.linear.x), float(msg.twist.linear.y)
    return math.hypot(ve, vn), math.degrees(math.atan2(ve, vn)) % 360.0


def join_velocity(fixes: list[Fix], vel_t: np.ndarray, vel: np.ndarray) -> list[Fix]:
    """Each fix with the speed and course of the velocity message stamped with it (if any)."""
    if not len(vel_t) or not fixes:
        return fixes
    order = np.argsort(vel_t)
    vt, v = np.asarray(vel_t, float)[order], np.asarray(vel, float).reshape(-1, 2)[order]
    out = []
    for f in fixes:
        k = int(np.clip(np.searchsorted(vt, f.t_s), 1, len(vt) - 1)) if len(vt) > 1 else 0
        j = k if len(vt) == 1 or abs(vt[k] - f.t_s) <= abs(vt[k - 1] - f.t_s) else k - 1
        if abs(vt[j] - f.t_s) <= MAX_VEL_OFFSET_S:
            f = Fix(f.t_s, f.lat_deg, f.lon_deg, f.alt_m, f.quality, f.num_sats, f.hdop,
                    float(v[j, 0]), float(v[j, 1]), f.sigma_m)
        out.append(f)
    return out


def read_bag_fixes(bag: str | Path, topic: str = "/fix") -> tuple[list[Fix], Counter]:
    """Valid fixes of `topic` in header-stamp time (with the velocity topic's speed), and a count
    of the messages dropped."""
    bag = Path(bag)
    dropped: Counter = Counter()
    fixes: list[Fix] = []
    vel_t, vel = [], []
    with open_any_reader(bag) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        if not conns:
            topics = sorted({c.topic for c in reader.connections})
            raise ValueError(f"{bag}: no topic {topic} (topics: {', '.join(topics) or 'none'})")
        conns += [c for c in reader.connections if c.msgtype == TWIST]
        for conn, _, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            if conn.msgtype == TWIST:
                vel_t.append(stamp_s(msg))
                vel.append(velocity_of(msg))
                continue
            fix = fix_from_navsatfix(msg)
            if isinstance(fix, str):
                dropped[fix] += 1
            else:
                fixes.append(fix)
    fixes.sort(key=lambda f: f.t_s)
    return join_velocity(fixes, np.array(vel_t), np.array(vel)), dropped
