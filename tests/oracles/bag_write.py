#!/usr/bin/env python3
"""Write bags with `rosbags` for ste-rosbag's reader tests.

Usage: bag_write.py OUT_DIR

Writes OUT_DIR/rosbags_sqlite3/ and OUT_DIR/rosbags_mcap/ (rosbag2 directories, metadata.yaml
version 9), each with the same messages: std_msgs/String (non-ASCII, empty), geometry_msgs/Twist,
sensor_msgs/LaserScan (NaN, inf, empty and long sequences), nav_msgs/Odometry, tf2_msgs/TFMessage
and a custom type registered from .msg text (bounded/fixed arrays, nested sequences).
Also OUT_DIR/bad_short.db3: a copy of the sqlite3 bag whose message row 3 is cut to 10 bytes.
"""
import math
import shutil
import sqlite3
import sys
from pathlib import Path

import numpy as np
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

CUSTOM = """int8[3] fixed
uint16[<=4] bounded
string<=8 short
Item[] items
float64 last
"""
ITEM = """string name
float32[] values
bool flag
"""


def messages(ts):
    T = ts.types
    Time = T["builtin_interfaces/msg/Time"]
    Header = T["std_msgs/msg/Header"]
    out = []
    for i, text in enumerate(["hello", "", "héllo wörld ✓", "x" * 300]):
        out.append(("/chatter", "std_msgs/msg/String", T["std_msgs/msg/String"](data=text)))
    V3 = T["geometry_msgs/msg/Vector3"]
    for i in range(5):
        out.append(("/cmd_vel", "geometry_msgs/msg/Twist",
                    T["geometry_msgs/msg/Twist"](linear=V3(x=0.1 * i, y=-0.0, z=1e-300),
                                                 angular=V3(x=math.pi, y=-1e300, z=float(i)))))
    for i, n in enumerate([0, 1, 360, 1000]):
        ranges = np.linspace(0.1, 12.0, n, dtype=np.float32)
        if n > 3:
            ranges[0] = np.nan
            ranges[1] = np.inf
            ranges[2] = -np.inf
        out.append(("/scan", "sensor_msgs/msg/LaserScan", T["sensor_msgs/msg/LaserScan"](
            header=Header(stamp=Time(sec=100 + i, nanosec=999_999_999), frame_id="laser_frame"),
            angle_min=-3.1415927, angle_max=3.1415927, angle_increment=0.0174533, time_increment=0.0,
            scan_time=0.1, range_min=0.1, range_max=12.0, ranges=ranges,
            intensities=np.arange(n, dtype=np.float32))))
    P = T["geometry_msgs/msg/Point"]
    Q = T["geometry_msgs/msg/Quaternion"]
    cov = np.arange(36, dtype=np.float64) * 0.5
    for i in range(3):
        out.append(("/odom", "nav_msgs/msg/Odometry", T["nav_msgs/msg/Odometry"](
            header=Header(stamp=Time(sec=i, nanosec=5), frame_id="odom"), child_frame_id="base_link",
            pose=T["geometry_msgs/msg/PoseWithCovariance"](
                pose=T["geometry_msgs/msg/Pose"](position=P(x=1.0 * i, y=2.0, z=0.0), orientation=Q(x=0.0, y=0.0, z=0.5, w=0.8660254)),
                covariance=cov),
            twist=T["geometry_msgs/msg/TwistWithCovariance"](
                twist=T["geometry_msgs/msg/Twist"](linear=V3(x=0.2, y=0.0, z=0.0), angular=V3(x=0.0, y=0.0, z=-0.3)),
                covariance=cov[::-1].copy()))))
    TS = T["geometry_msgs/msg/TransformStamped"]
    tf = T["tf2_msgs/msg/TFMessage"](transforms=[
        TS(header=Header(stamp=Time(sec=1, nanosec=2), frame_id="odom"), child_frame_id=f"link_{k}",
           transform=T["geometry_msgs/msg/Transform"](translation=V3(x=k, y=0.0, z=0.0), rotation=Q(x=0.0, y=0.0, z=0.0, w=1.0)))
        for k in range(3)])
    out.append(("/tf", "tf2_msgs/msg/TFMessage", tf))
    out.append(("/tf", "tf2_msgs/msg/TFMessage", T["tf2_msgs/msg/TFMessage"](transforms=[])))
    Item = T["ste_test/msg/Item"]
    for i in range(3):
        out.append(("/custom", "ste_test/msg/Custom", T["ste_test/msg/Custom"](
            fixed=np.array([-128, 0, 127], dtype=np.int8), bounded=np.arange(i + 1, dtype=np.uint16),
            short="ab" * i, items=[Item(name=f"n{k}", values=np.array([k, -k], dtype=np.float32), flag=bool(k % 2)) for k in range(i)],
            last=-0.5 * i)))
    return out


def main():
    out = Path(sys.argv[1])
    ts = get_typestore(Stores.ROS2_HUMBLE)
    custom = {}
    custom.update(get_types_from_msg(ITEM, "ste_test/msg/Item"))
    custom.update(get_types_from_msg(CUSTOM, "ste_test/msg/Custom"))
    ts.register(custom)
    msgs = messages(ts)
    for name, plugin in (("rosbags_sqlite3", StoragePlugin.SQLITE3), ("rosbags_mcap", StoragePlugin.MCAP)):
        path = out / name
        with Writer(path, version=9, storage_plugin=plugin) as w:
            conns = {}
            for k, (topic, typ, m) in enumerate(msgs):
                if topic not in conns:
                    conns[topic] = w.add_connection(topic, typ, typestore=ts)
                w.write(conns[topic], 1_700_000_000_000_000_000 + k * 1_000_000, ts.serialize_cdr(m, typ))
    db3 = next((out / "rosbags_sqlite3").glob("*.db3"))
    bad = out / "bad_short.db3"
    shutil.copy(db3, bad)
    con = sqlite3.connect(bad)
    con.execute("UPDATE messages SET data = substr(data, 1, 10) WHERE id = 3")
    con.commit()
    con.close()


if __name__ == "__main__":
    main()
