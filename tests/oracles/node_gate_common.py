"""Shared pieces of the collision_gate DDS oracles (rclpy + Cyclone DDS, run inside a netns).

- `scan(...)`: a Leo-like LaserScan (720 beams, +-1.85 rad): a room at 2.5 m, optionally an
  obstacle straight ahead at a given laser range.
- `GateState`: `ste_vln_msgs/msg/GateState` declared here from its .msg definition (field by field,
  ROS 2 DDS type name `ste_vln_msgs::msg::dds_::GateState_`) and read with Cyclone DDS: rclpy has no
  type support for our package, Cyclone decodes CDR from this declaration independently of the
  Rust side.
- `Watch`: one rclpy node publishing /scan (best effort) and /cmd_vel_nav (reliable) and recording
  every /cmd_vel, /diagnostics and (via Cyclone) /collision_gate/state with its arrival time.
"""
import dataclasses
import math
import os
import signal
import subprocess
import time

import rclpy
from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import float64, int32, sequence, uint8, uint32
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import LaserScan

# GateState.action constants (ste_vln_msgs/msg/GateState.msg)
NONE, STOP, SLOWDOWN, LIMIT, APPROACH, FAULT = range(6)
# diagnostic_msgs/DiagnosticStatus levels
DIAG_OK, DIAG_WARN, DIAG_ERROR = b"\x00", b"\x01", b"\x02"


# The standard types as Cyclone structs are node_cyclone.py's (one declaration per type).
from node_cyclone import Header, Point, Time, Twist as CTwist, Vector3  # noqa: E402,F401


@dataclasses.dataclass
class GateState(IdlStruct, typename="ste_vln_msgs::msg::dds_::GateState_"):
    header: Header
    action: uint8
    reason: str
    time_to_collision: float64
    nearest_obstacle_distance: float64
    nearest_obstacle: Point
    cmd_vel_in: CTwist
    cmd_vel_out: CTwist
    polygon: str
    source_names: sequence[str]
    source_ages: sequence[float64]


# Leo geometry (params/leo.yaml): laser at x = 0.285 in base_footprint, padded footprint front
# at 0.352 + 0.05 m.
LASER_X = 0.285
PADDED_FRONT = 0.352 + 0.05


def scan(obstacle_range=None, beams=720, half_width=0.2):
    m = LaserScan()
    m.header.frame_id = "laser_frame"
    m.angle_min, m.angle_max = -1.85, 1.85
    m.angle_increment = (m.angle_max - m.angle_min) / (beams - 1)
    m.scan_time, m.range_min, m.range_max = 0.1, 0.01, 64.0
    r = []
    for i in range(beams):
        a = m.angle_min + i * m.angle_increment
        r.append(obstacle_range if obstacle_range is not None and abs(a) < half_width else 2.5)
    m.ranges = r
    return m


def twist(lin, ang=0.0):
    t = Twist()
    t.linear.x, t.angular.z = float(lin), float(ang)
    return t


class Watch:
    """rclpy publishers and recorders; Cyclone reader for /collision_gate/state."""

    def __init__(self, name):
        rclpy.init(args=["oracle"])
        self.node = rclpy.create_node(name)
        rel = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        self.scan_pub = self.node.create_publisher(LaserScan, "/scan", qos_profile_sensor_data)
        self.cmd_pub = self.node.create_publisher(Twist, "/cmd_vel_nav", rel)
        self.cmd = []  # (t, Twist)
        self.diag = []  # (t, DiagnosticStatus)
        self.state = []  # (t, GateState)
        self.node.create_subscription(Twist, "/cmd_vel", lambda m: self.cmd.append((time.monotonic(), m)), rel)
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, rel)
        self.dp = DomainParticipant(int(os.environ.get("ROS_DOMAIN_ID", "0")))
        topic = Topic(self.dp, "rt/collision_gate/state", GateState)
        qos = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.History.KeepLast(50))
        self.reader = DataReader(self.dp, topic, qos=qos)

    def _on_diag(self, m):
        t = time.monotonic()
        for s in m.status:
            if s.name == "collision_gate":
                self.diag.append((t, s))

    def spin(self, secs):
        """Spin rclpy and drain the Cyclone reader for `secs`."""
        end = time.monotonic() + secs
        while True:
            rclpy.spin_once(self.node, timeout_sec=0.001)
            for s in self.reader.take(N=100):
                if isinstance(s, GateState):
                    self.state.append((time.monotonic(), s))
            if time.monotonic() >= end:
                return

    def drive(self, secs, obstacle_range=None, cmd=None, until=None, period=0.1, scans=True):
        """Publish a scan (and the command) every `period` s for up to `secs` s; return the
        monotonic time of the first publish, and whether `until(self)` became true."""
        end = time.monotonic() + secs
        first = None
        last = -1.0
        while time.monotonic() < end:
            now = time.monotonic()
            if now - last >= period:
                if scans:
                    m = scan(obstacle_range)
                    m.header.stamp = self.node.get_clock().now().to_msg()
                    self.scan_pub.publish(m)
                if cmd is not None:
                    self.cmd_pub.publish(twist(*cmd))
                last = now
                if first is None:
                    first = now
            self.spin(0.002)
            if until is not None and until(self):
                return first, True
        return first, until is None

    def close(self):
        self.node.destroy_node()
        rclpy.shutdown()


def stop_gate(p, timeout=10):
    """SIGTERM the gate process (it publishes zero before exiting), SIGKILL if it hangs."""
    if p.poll() is None:
        p.send_signal(signal.SIGTERM)
        try:
            p.wait(timeout)
        except subprocess.TimeoutExpired:
            p.kill()


def first_after(items, t0, pred=lambda m: True):
    for t, m in items:
        if t >= t0 and pred(m):
            return t, m
    return None


def is_zero(t):
    return t.linear.x == 0.0 and t.angular.z == 0.0


def fmt(t):
    return f"({t.linear.x:.3f}, {t.angular.z:.3f})"


def braking_need(v, decel=0.2, reaction=0.1):
    """m the robot travels before it stops from v (reaction time then constant decel)."""
    return v * reaction + v * v / (2 * decel)


def isinf(x):
    return math.isinf(x)
