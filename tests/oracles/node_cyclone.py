"""Cyclone DDS oracle for ste-node (run inside the test's private network namespace).

usage: node_cyclone.py PEER [PEER ARGS...]
Every type both directions with exact values (types declared here from the .msg files, with the
ROS 2 DDS type names), then raw malformed bytes under geometry_msgs' Twist type name: the peer must
drop and count them and keep working.
"""
import dataclasses
import json
import os
import sys
import time
import typing

from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import array, float32, float64, int8, int32, sequence, uint8, uint32
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

sys.path.insert(0, os.path.dirname(__file__))
from node_common import Peer, diff, samples  # noqa: E402


def T(n):
    return n


@dataclasses.dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: int32
    nanosec: uint32


@dataclasses.dataclass
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time
    frame_id: str


@dataclasses.dataclass
class LaserScan(IdlStruct, typename="sensor_msgs::msg::dds_::LaserScan_"):
    header: Header
    angle_min: float32
    angle_max: float32
    angle_increment: float32
    time_increment: float32
    scan_time: float32
    range_min: float32
    range_max: float32
    ranges: sequence[float32]
    intensities: sequence[float32]


@dataclasses.dataclass
class Image(IdlStruct, typename="sensor_msgs::msg::dds_::Image_"):
    header: Header
    height: uint32
    width: uint32
    encoding: str
    is_bigendian: uint8
    step: uint32
    data: sequence[uint8]


@dataclasses.dataclass
class Point(IdlStruct, typename="geometry_msgs::msg::dds_::Point_"):
    x: float64
    y: float64
    z: float64


@dataclasses.dataclass
class Vector3(IdlStruct, typename="geometry_msgs::msg::dds_::Vector3_"):
    x: float64
    y: float64
    z: float64


@dataclasses.dataclass
class Quaternion(IdlStruct, typename="geometry_msgs::msg::dds_::Quaternion_"):
    x: float64
    y: float64
    z: float64
    w: float64


@dataclasses.dataclass
class Pose(IdlStruct, typename="geometry_msgs::msg::dds_::Pose_"):
    position: Point
    orientation: Quaternion


@dataclasses.dataclass
class PoseWithCovariance(IdlStruct, typename="geometry_msgs::msg::dds_::PoseWithCovariance_"):
    pose: Pose
    covariance: array[float64, 36]


@dataclasses.dataclass
class Twist(IdlStruct, typename="geometry_msgs::msg::dds_::Twist_"):
    linear: Vector3
    angular: Vector3


@dataclasses.dataclass
class TwistWithCovariance(IdlStruct, typename="geometry_msgs::msg::dds_::TwistWithCovariance_"):
    twist: Twist
    covariance: array[float64, 36]


@dataclasses.dataclass
class Odometry(IdlStruct, typename="nav_msgs::msg::dds_::Odometry_"):
    header: Header
    child_frame_id: str
    pose: PoseWithCovariance
    twist: TwistWithCovariance


@dataclasses.dataclass
class String(IdlStruct, typename="std_msgs::msg::dds_::String_"):
    data: str


@dataclasses.dataclass
class TwistStamped(IdlStruct, typename="geometry_msgs::msg::dds_::TwistStamped_"):
    header: Header
    twist: Twist


@dataclasses.dataclass
class PoseStamped(IdlStruct, typename="geometry_msgs::msg::dds_::PoseStamped_"):
    header: Header
    pose: Pose


@dataclasses.dataclass
class MapMetaData(IdlStruct, typename="nav_msgs::msg::dds_::MapMetaData_"):
    map_load_time: Time
    resolution: float32
    width: uint32
    height: uint32
    origin: Pose


@dataclasses.dataclass
class OccupancyGrid(IdlStruct, typename="nav_msgs::msg::dds_::OccupancyGrid_"):
    header: Header
    info: MapMetaData
    data: sequence[int8]


@dataclasses.dataclass
class Transform(IdlStruct, typename="geometry_msgs::msg::dds_::Transform_"):
    translation: Vector3
    rotation: Quaternion


@dataclasses.dataclass
class TransformStamped(IdlStruct, typename="geometry_msgs::msg::dds_::TransformStamped_"):
    header: Header
    child_frame_id: str
    transform: Transform


@dataclasses.dataclass
class TFMessage(IdlStruct, typename="tf2_msgs::msg::dds_::TFMessage_"):
    transforms: sequence[TransformStamped]


@dataclasses.dataclass
class BadTwist(IdlStruct, typename="geometry_msgs::msg::dds_::Twist_"):
    junk: sequence[uint8]


TYPES = {"scan": LaserScan, "image_rgb": Image, "image_depth": Image, "odom": Odometry, "string": String,
         "twist": Twist, "twist_stamped": TwistStamped, "pose": PoseStamped, "grid": OccupancyGrid}


def build(cls, d):
    hints = typing.get_type_hints(cls)
    kw = {}
    for f in dataclasses.fields(cls):
        t = hints[f.name]
        v = d[f.name]
        kw[f.name] = build(t, v) if dataclasses.is_dataclass(t) else v
    return cls(**kw)


def todict(m):
    if dataclasses.is_dataclass(m):
        return {f.name: todict(getattr(m, f.name)) for f in dataclasses.fields(m)}
    if isinstance(m, (bytes, bytearray)):
        return list(m)
    if isinstance(m, (list, tuple)):
        return [todict(x) for x in m]
    return m


def qos(kind):
    if kind == "scan":
        return Qos(Policy.Reliability.BestEffort, Policy.History.KeepLast(5))
    return Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.History.KeepLast(10))


def take_one(reader):
    for s in reader.take(N=10):
        if isinstance(s, IdlStruct):
            return s
    return None


def main():
    peer = Peer(sys.argv[1:])
    S = samples()
    dp = DomainParticipant(int(os.environ.get("ROS_DOMAIN_ID", "0")))
    try:
        peer.wait_for("READY", timeout=30)
        writers = {k: DataWriter(dp, Topic(dp, f"rt/py2rs/{k}", t, qos=qos(k)), qos=qos(k)) for k, t in TYPES.items()}
        readers = {k: DataReader(dp, Topic(dp, f"rt/rs2py/{k}", t, qos=qos(k)), qos=qos(k)) for k, t in TYPES.items()}
        msgs = {k: build(t, S[k]) for k, t in TYPES.items()}
        for k in TYPES:
            rx = peer.recv_json(k, timeout=20, resend=lambda k=k: writers[k].write(msgs[k]))
            d = diff(S[k], rx, k)
            assert d is None, f"cyclone->rust {d}"
            print(f"ok cyclone->rust {k}", flush=True)
        for k in TYPES:
            got, end, last = None, time.time() + 15, 0
            while got is None and time.time() < end:
                if time.time() - last > 0.5:
                    peer.send(f"PUB {k} {json.dumps(S[k])}")
                    last = time.time()
                time.sleep(0.02)
                got = take_one(readers[k])
            assert got is not None, f"rust->cyclone {k}: nothing received"
            d = diff(S[k], todict(got), k)
            assert d is None, f"rust->cyclone {d}"
            print(f"ok rust->cyclone {k}", flush=True)
        # malformed CDR under our type name from a second participant
        dp2 = DomainParticipant(int(os.environ.get("ROS_DOMAIN_ID", "0")))
        bad = DataWriter(dp2, Topic(dp2, "rt/py2rs/twist", BadTwist, qos=qos("twist")), qos=qos("twist"))
        end = time.time() + 10
        count = 0
        while time.time() < end:
            bad.write(BadTwist(junk=[1, 2, 3]))
            time.sleep(0.2)
            peer.send("STAT")
            count = int(peer.wait_for("STAT ").split()[1])
            if count >= 3:
                break
        assert count >= 3, f"malformed samples not counted ({count})"
        # still alive and decoding good samples
        rx = peer.recv_json("twist", timeout=10, resend=lambda: writers["twist"].write(msgs["twist"]))
        assert diff(S["twist"], rx, "twist") is None
        print(f"ok malformed dropped and counted ({count})", flush=True)
    finally:
        peer.close()
    print("PASS", flush=True)


if __name__ == "__main__":
    main()
