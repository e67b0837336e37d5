"""NavSatFix from a real ROS 2 bag (written with rosbags): valid fixes kept, no-fix dropped."""
import numpy as np
import pytest
from rosbags.rosbag2 import Writer
from rosbags.typesys import Stores, get_typestore

from gateway.gnss.bag import read_bag_fixes

TS = get_typestore(Stores.ROS2_HUMBLE)
NavSatFix = TS.types["sensor_msgs/msg/NavSatFix"]
NavSatStatus = TS.types["sensor_msgs/msg/NavSatStatus"]
Header = TS.types["std_msgs/msg/Header"]
Time = TS.types["builtin_interfaces/msg/Time"]


def fix_msg(t, lat, lon, status=0):
    sec = int(t)
    return NavSatFix(header=Header(stamp=Time(sec=sec, nanosec=int(round((t - sec) * 1e9))), frame_id="gnss"),
                     status=NavSatStatus(status=status, service=1), latitude=lat, longitude=lon, altitude=35.0,
                     position_covariance=np.zeros(9), position_covariance_type=0)


def test_bag_fixes(tmp_path):
    path = tmp_path / "bag"
    with Writer(path, version=8) as w:
        conn = w.add_connection("/fix", NavSatFix.__msgtype__, typestore=TS)
        other = w.add_connection("/other", NavSatFix.__msgtype__, typestore=TS)
        for i in range(10):
            t = 1.7e9 + 0.1 * i
            status = -1 if i in (3, 4) else (2 if i == 9 else 0)
            lat = float("nan") if i == 7 else 39.55 + 1e-6 * i
            w.write(conn, int(t * 1e9), TS.serialize_cdr(fix_msg(t, lat, -8.96, status), NavSatFix.__msgtype__))
        w.write(other, int(1.7e9 * 1e9), TS.serialize_cdr(fix_msg(1.7e9, 0.0, 0.0), NavSatFix.__msgtype__))
    fixes, dropped = read_bag_fixes(path)
    assert [round((f.t_s - 1.7e9) * 10) for f in fixes] == [0, 1, 2, 5, 6, 8, 9]
    assert dropped == {"no_fix": 2, "no_position": 1}
    assert fixes[-1].quality == 4 and fixes[0].lat_deg == pytest.approx(39.55)
    with pytest.raises(ValueError, match="no topic /gps"):
        read_bag_fixes(path, "/gps")
