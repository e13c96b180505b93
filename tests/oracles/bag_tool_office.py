#!/usr/bin/env python3
"""Oracle for the office fixture bag (bags/office/office.mcap, written by nodes/bag `office_bag::write`):
what `rosbags` (and `mcap-ros2-support`) read from it.

Usage: bag_tool_office.py BAG.mcap

Prints one JSON object:
  {"counts": {topic: n}, "types": {topic: type}, "scan_reliability": {topic: rosbags QosReliability name},
   "scans": [{"stamp_ns", "log_time_ns", "beams", "angle_min", "angle_max", "angle_increment",
              "range_min", "range_max", "ahead_min"}],   # ahead_min: smallest range within ±10° of +x
   "odom": [{"stamp_ns", "x", "y", "yaw", "v", "w", "frame_id", "child_frame_id"}],
   "cmd": [{"log_time_ns", "v", "w"}],
   "tf_static": [{"parent", "child", "xyz"}],
   "mcap_ros2_decoded": n}   # messages decoded by mcap-ros2-support from the bag's own schemas
Every message is deserialized by rosbags with the definitions stored in the bag.
"""
import json
import math
import sys
from pathlib import Path

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader


def stamp(h):
    return h.stamp.sec * 1_000_000_000 + h.stamp.nanosec


def main() -> int:
    path = Path(sys.argv[1])
    out = {"counts": {}, "types": {}, "qos": {}, "scans": [], "odom": [], "cmd": [], "tf_static": []}
    with AnyReader([path]) as reader:
        for c in reader.connections:
            out["types"][c.topic] = c.msgtype
            out["counts"].setdefault(c.topic, 0)
            q = c.ext.offered_qos_profiles
            out["qos"][c.topic] = {"reliability": q[0].reliability.name, "durability": q[0].durability.name,
                                   "depth": q[0].depth} if q else None
        for conn, t, raw in reader.messages():
            out["counts"][conn.topic] += 1
            m = reader.deserialize(raw, conn.msgtype)
            if conn.topic == "/scan":
                ahead = [r for i, r in enumerate(m.ranges)
                         if abs(m.angle_min + i * m.angle_increment) <= math.radians(10)]
                out["scans"].append({"stamp_ns": stamp(m.header), "log_time_ns": t, "beams": len(m.ranges),
                                     "angle_min": float(m.angle_min), "angle_max": float(m.angle_max),
                                     "angle_increment": float(m.angle_increment),
                                     "range_min": float(m.range_min), "range_max": float(m.range_max),
                                     "ahead_min": float(min(ahead)), "frame_id": m.header.frame_id})
            elif conn.topic == "/odom":
                q = m.pose.pose.orientation
                out["odom"].append({"stamp_ns": stamp(m.header), "x": m.pose.pose.position.x,
                                    "y": m.pose.pose.position.y, "yaw": 2 * math.atan2(q.z, q.w),
                                    "v": m.twist.twist.linear.x, "w": m.twist.twist.angular.z,
                                    "frame_id": m.header.frame_id, "child_frame_id": m.child_frame_id})
            elif conn.topic == "/cmd_vel_nav":
                out["cmd"].append({"log_time_ns": t, "v": m.linear.x, "w": m.angular.z})
            elif conn.topic == "/tf_static":
                for tr in m.transforms:
                    v = tr.transform.translation
                    out["tf_static"].append({"parent": tr.header.frame_id, "child": tr.child_frame_id,
                                             "xyz": [v.x, v.y, v.z]})
    factory = DecoderFactory()
    decoders = {}
    n = 0
    with open(path, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages():
            if channel.id not in decoders:
                decoders[channel.id] = factory.decoder_for(channel.message_encoding, schema)
            decoders[channel.id](message.data)
            n += 1
    out["mcap_ros2_decoded"] = n
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
