"""rclpy peer: what `sim run` publishes and how its base takes /cmd_vel (run inside a private netns).

usage: sim_run_topics.py SIM_BIN WORLD SUMMARY_JSON RATE DURATION

The robot starts in the office corridor at (10, 6) facing +x; the corridor's east wall face is at
x = 19.95 (office.yaml), nothing in between. Checks, against the world's geometry and the Leo's
specification (README topic table), not against the simulator's code:
  1. /scan (best effort): laser_frame, 425 beams over +-1.85 rad, range_max 64; the middle beam
     sees the wall at 19.95 - 10 - 0.285 m (laser 0.285 m ahead of base_footprint);
  2. /odom (odom -> base_footprint at the start pose), /tf (map -> odom, odom -> base_footprint),
     /clock (rosgraph_msgs/Clock, best effort like rclpy's time source; 2026-01-01 + sim time,
     never going back), /sim/ground_truth (map), /sim/status (JSON);
  3. colour rgb8 640x480 (reliable; step 1920, not flat) and aligned depth 16UC1 (step 1280, the centre
     pixel at the wall's optical distance 19.95 - 10 - 0.332 m), both camera_info (fx = fy = 615,
     cx 319.5, cy 239.5, plumb_bob), one stamp for all four, camera_color_optical_frame;
  4. /tf_static (transient local) reaches a subscriber created late (/tf and /tf_static are read
     with Cyclone DDS from tf2_msgs' .msg definitions, tests/oracles/node_cyclone.py: rclpy has no
     tf2_msgs package on PyPI): base_link -> laser_frame at
     (0.285, -0.002, 0.195), the RealSense chain down to camera_color_optical_frame;
  5. one /cmd_vel of 0.2 m/s, then silence: the base keeps 0.2 m/s for 3 s of sim time (no
     cmd_vel timeout, as the Leo's base driver); then a NaN /cmd_vel: counted as rejected and the
     base comes to rest;
  6. after --duration the simulator exits 0 by itself; its summary: sim time, 0 collisions, the
     ground-truth pose and the distance driven.
Prints `ok ...` lines and PASS; an AssertionError names the first difference.
"""
import json
import os
import subprocess
import sys
import time

import rclpy
from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration
from geometry_msgs.msg import PoseStamped, Twist
from nav_msgs.msg import Odometry
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import CameraInfo, Image, LaserScan
from std_msgs.msg import String

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "../../../../tests/oracles"))
from node_cyclone import TFMessage  # noqa: E402

EPOCH = 1767225600  # 2026-01-01T00:00:00Z
START = (10.0, 6.0, 0.0)
WALL_FACE_X = 19.95
RELIABLE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
CHILDREN = []  # killed if the checks fail before they are stopped
COLOR = "/camera/camera/color/image_raw"
DEPTH = "/camera/camera/aligned_depth_to_color/image_raw"
COLOR_INFO = "/camera/camera/color/camera_info"
DEPTH_INFO = "/camera/camera/aligned_depth_to_color/camera_info"


def t_ns(stamp):
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def main(sim_bin, world, summary_path, rate, run_s):
    sim = subprocess.Popen(
        [sim_bin, "run", "--world", world, "--start", ",".join(str(v) for v in START),
         "--rate", rate, "--camera-hz", "5", "--duration", run_s,
         "--summary-json", summary_path, "--ros-args", "--log-level", "info"],
        stdout=subprocess.PIPE, stderr=sys.stderr, text=True)
    CHILDREN.append(sim)
    rclpy.init(args=[])
    node = rclpy.create_node("sim_run_topics_peer")
    got = {k: [] for k in ["scan", "odom", "tf", "tf_static", "clock", "color", "depth",
                           "color_info", "depth_info", "truth", "status"]}

    stamps = {"color": [], "depth": []}

    def keep(k, last_only=False):
        def f(m):
            if last_only:
                got[k][:] = [m]
                stamps[k].append(t_ns(m.header.stamp))
            else:
                got[k].append(m)
        return f
    sensor = qos_profile_sensor_data
    node.create_subscription(LaserScan, "/scan", keep("scan"), sensor)
    node.create_subscription(Odometry, "/odom", keep("odom"), RELIABLE)
    dp = DomainParticipant(int(os.environ.get("ROS_DOMAIN_ID", "0")))
    readers = {"tf": DataReader(dp, Topic(dp, "rt/tf", TFMessage),
                                qos=Qos(Policy.Reliability.Reliable(duration(seconds=1)),
                                        Policy.History.KeepLast(100)))}
    node.create_subscription(Clock, "/clock", keep("clock"), sensor)
    # images are 900 KB (reliable, as the RealSense driver's default): keep the newest only
    node.create_subscription(Image, COLOR, keep("color", True), RELIABLE)
    node.create_subscription(Image, DEPTH, keep("depth", True), RELIABLE)
    node.create_subscription(CameraInfo, COLOR_INFO, keep("color_info"), sensor)
    node.create_subscription(CameraInfo, DEPTH_INFO, keep("depth_info"), sensor)
    node.create_subscription(PoseStamped, "/sim/ground_truth", keep("truth"), RELIABLE)
    node.create_subscription(String, "/sim/status", lambda m: got["status"].append(json.loads(m.data)), RELIABLE)
    cmd = node.create_publisher(Twist, "/cmd_vel", RELIABLE)

    def spin_until(pred, timeout, what):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            assert sim.poll() is None, f"sim exited ({sim.returncode}) while waiting for {what}"
            rclpy.spin_once(node, timeout_sec=0.02)
            for k, r in readers.items():
                got[k].extend(m for m in r.take(N=100) if isinstance(m, TFMessage))
            if pred():
                return
        raise AssertionError(f"timed out waiting for {what}")

    try:
        spin_until(lambda: all(got[k] for k in ["scan", "odom", "tf", "clock", "color", "depth",
                                                "color_info", "depth_info", "truth", "status"]),
                   60, "every topic")
        # 1. scan
        s = got["scan"][0]
        assert s.header.frame_id == "laser_frame", s.header.frame_id
        assert len(s.ranges) == 425, len(s.ranges)
        assert abs(s.angle_min + 1.85) < 1e-6 and abs(s.angle_max - 1.85) < 1e-6, (s.angle_min, s.angle_max)
        assert abs(s.angle_increment - 3.7 / 424) < 1e-6 and s.range_max == 64.0, s
        want = WALL_FACE_X - START[0] - 0.285
        mid = s.ranges[212]
        assert abs(mid - want) < 0.05, f"middle beam {mid} vs the wall at {want}"
        print(f"ok /scan best effort: 425 beams, middle {mid:.3f} m (wall {want:.3f} m)")
        # 2. odom, tf, clock, ground truth, status
        o = got["odom"][0]
        assert o.header.frame_id == "odom" and o.child_frame_id == "base_footprint", o.header
        assert abs(o.pose.pose.position.x - START[0]) < 1e-6 and abs(o.pose.pose.position.y - START[1]) < 1e-6
        pairs = {(t.header.frame_id, t.child_frame_id) for m in got["tf"] for t in m.transforms}
        assert ("map", "odom") in pairs and ("odom", "base_footprint") in pairs, pairs
        clk = [t_ns(c.clock) for c in got["clock"]]
        assert clk[0] >= EPOCH * 1_000_000_000, clk[0]
        assert all(b >= a for a, b in zip(clk, clk[1:])), "/clock went back"
        g = got["truth"][0]
        assert g.header.frame_id == "map" and abs(g.pose.position.x - START[0]) < 1e-9, g
        st = got["status"][-1]
        for k in ["sim_time_s", "pose", "velocity", "collisions", "distance_m", "cmd_vel_rejected"]:
            assert k in st, (k, st)
        print("ok /odom, /tf (map -> odom -> base_footprint), /clock, /sim/ground_truth, /sim/status")
        # 3. camera (a colour and a depth image of the same frame, still at the start pose)
        spin_until(lambda: t_ns(got["color"][-1].header.stamp) == t_ns(got["depth"][-1].header.stamp),
                   10, f"colour and depth of one frame (stamps {stamps})")
        c, d = got["color"][-1], got["depth"][-1]
        assert (c.width, c.height, c.encoding, c.step, len(c.data)) == (640, 480, "rgb8", 1920, 921600), \
            (c.width, c.height, c.encoding, c.step, len(c.data))
        assert (d.width, d.height, d.encoding, d.step, len(d.data)) == (640, 480, "16UC1", 1280, 614400), \
            (d.width, d.height, d.encoding, d.step, len(d.data))
        assert c.header.frame_id == d.header.frame_id == "camera_color_optical_frame", c.header.frame_id
        px = bytes(c.data)
        mean = sum(px) / len(px)
        var = sum((b - mean) ** 2 for b in px[::97]) / len(px[::97])
        assert var > 100, f"flat colour image (variance {var:.1f})"
        dd = bytes(d.data)
        i = (240 * 640 + 320) * 2
        centre = int.from_bytes(dd[i:i + 2], "little" if not d.is_bigendian else "big")
        want = (WALL_FACE_X - START[0] - 0.332) * 1000
        assert abs(centre - want) < 20, f"centre depth {centre} mm vs the wall at {want:.0f} mm"
        for info in (got["color_info"][-1], got["depth_info"][-1]):
            assert (info.width, info.height) == (640, 480)
            assert list(info.k) == [615.0, 0.0, 319.5, 0.0, 615.0, 239.5, 0.0, 0.0, 1.0], list(info.k)
            assert info.distortion_model == "plumb_bob" and info.header.frame_id == "camera_color_optical_frame"
        spin_until(lambda: any(t_ns(m.header.stamp) == t_ns(c.header.stamp) for m in got["depth_info"]),
                   10, "the camera_info of the frame")
        assert any(t_ns(m.header.stamp) == t_ns(c.header.stamp) for m in got["color_info"]), \
            "no colour camera_info with the image's stamp"
        print(f"ok colour rgb8 and depth 16UC1 640x480, centre depth {centre} mm (wall {want:.0f}), camera_info x2")
        # 4. late /tf_static
        latched = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.Durability.TransientLocal,
                      Policy.History.KeepLast(1))
        readers["tf_static"] = DataReader(dp, Topic(dp, "rt/tf_static", TFMessage, qos=latched), qos=latched)
        spin_until(lambda: got["tf_static"], 10, "/tf_static for a late subscriber")
        ts = {(t.header.frame_id, t.child_frame_id): t.transform for m in got["tf_static"] for t in m.transforms}
        for pair in [("base_footprint", "base_link"), ("base_link", "laser_frame"),
                     ("base_link", "camera_link"), ("camera_link", "camera_color_frame"),
                     ("camera_color_frame", "camera_color_optical_frame")]:
            assert pair in ts, (pair, list(ts))
        lt = ts[("base_link", "laser_frame")].translation
        assert (round(lt.x, 6), round(lt.y, 6), round(lt.z, 6)) == (0.285, -0.002, 0.195), lt
        q = ts[("camera_color_frame", "camera_color_optical_frame")].rotation
        assert (q.x, q.y, q.z, q.w) == (-0.5, 0.5, -0.5, 0.5), q
        print("ok /tf_static transient local, late subscriber: laser and RealSense frames")
        # 5. one command, then silence: no timeout; then NaN: rejected, zero
        spin_until(lambda: cmd.get_subscription_count() > 0, 10, "sim subscribing /cmd_vel")
        go = Twist()
        go.linear.x = 0.2
        cmd.publish(go)
        spin_until(lambda: got["status"][-1]["velocity"][0] >= 0.2 - 1e-9, 20, "the base at 0.2 m/s")
        t0 = got["status"][-1]["sim_time_s"]
        spin_until(lambda: got["status"][-1]["sim_time_s"] >= t0 + 3.0, 20, "3 s of sim time")
        st = got["status"][-1]
        assert abs(st["velocity"][0] - 0.2) < 1e-9 and st["cmd_vel_applied"] == 1, st
        print(f"ok no /cmd_vel timeout: still 0.2 m/s {st['sim_time_s'] - t0:.1f} s after one command")
        bad = Twist()
        bad.linear.x = float("nan")
        cmd.publish(bad)
        spin_until(lambda: got["status"][-1]["cmd_vel_rejected"] == 1, 10, "the NaN /cmd_vel counted")
        spin_until(lambda: got["status"][-1]["velocity"] == [0.0, 0.0], 10, "the base at rest after NaN")
        st = got["status"][-1]
        assert st["command"] == [0.0, 0.0] and st["collisions"] == 0, st
        rest_x = got["truth"][-1].pose.position.x
        print(f"ok NaN /cmd_vel dropped and counted, base commanded zero, at rest at x = {rest_x:.3f}")
        # 6. --duration ends the run
        end = time.monotonic() + 60
        while sim.poll() is None and time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)
        assert sim.poll() is not None, "sim did not stop after --duration"
    finally:
        if sim.poll() is None:
            sim.kill()
        out, _ = sim.communicate()
        node.destroy_node()
        rclpy.shutdown()
    assert sim.returncode == 0, f"sim exited {sim.returncode}"
    with open(summary_path) as f:
        s = json.load(f)
    assert json.loads(out.strip().splitlines()[-1]) == s, (out, s)
    assert abs(s["sim_time_s"] - float(run_s)) < 0.011, s
    assert s["collisions"] == 0 and s["cmd_vel_rejected"] == 1, s
    assert abs(s["pose"][0] - rest_x) < 1e-6 and abs(s["pose"][1] - START[1]) < 1e-6, (s, rest_x)
    assert abs(s["distance_m"] - (rest_x - START[0])) < 1e-6, s
    print(f"ok --duration {run_s}: exit 0, summary {json.dumps(s)}")
    print("PASS")


if __name__ == "__main__":
    try:
        main(*sys.argv[1:6])
    finally:
        for c in CHILDREN:
            if c.poll() is None:
                c.kill()
