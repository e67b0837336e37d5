"""GNSS fixes from a ROS 2 bag: sensor_msgs/NavSatFix on a topic (default /fix)."""
from __future__ import annotations

from collections import Counter
from pathlib import Path

from gateway.gnss.fix import Fix

# NavSatStatus: -1 no fix, 0 fix, 1 SBAS, 2 GBAS; mapped to the GGA quality scale.
_STATUS_TO_QUALITY = {0: 1, 1: 2, 2: 4}


def read_bag_fixes(bag_dir: str | Path, topic: str = "/fix") -> tuple[list[Fix], Counter]:
    """Valid fixes of `topic` in header-stamp time, and a count of the messages dropped."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    bag_dir = Path(bag_dir)
    dropped: Counter = Counter()
    fixes: list[Fix] = []
    with AnyReader([bag_dir], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        if not conns:
            topics = sorted({c.topic for c in reader.connections})
            raise ValueError(f"{bag_dir}: no topic {topic} (topics: {', '.join(topics) or 'none'})")
        for conn, _, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            quality = _STATUS_TO_QUALITY.get(int(msg.status.status))
            if quality is None:
                dropped["no_fix"] += 1
                continue
            lat, lon = float(msg.latitude), float(msg.longitude)
            if not (abs(lat) <= 90.0 and abs(lon) <= 180.0):
                dropped["no_position"] += 1
                continue
            stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
            fixes.append(Fix(t_s=stamp, lat_deg=lat, lon_deg=lon, alt_m=float(msg.altitude), quality=quality))
    fixes.sort(key=lambda f: f.t_s)
    return fixes, dropped
