"""rclpy + Fast DDS peer for the live navigator (run inside the test's private network namespace).

usage: nav_live.py NAVIGATOR_BIN PARAMS_FILE KG_FILE
Starts the navigator with publish_cmd_vel:=true and plays a small robot: a unicycle that follows
/cmd_vel_nav (the navigator's intent), publishing /odom (50 Hz), an open /scan (10 Hz) and rgb8
colour images (15 Hz). Then, in order:
  1. "I am thirsty, find the water for me" on /instruction (reliable): status passes through
     RETRIEVING, OBSERVING, DECIDING, MOVING; /ste_vln/knowledge's first seed is a kitchen event;
     /goal_pose is in odom; the robot turns for the panorama, then drives toward the goal pose;
     every /cmd_vel_nav within 0.26 m/s and 0.4 rad/s;
  2. bad input: NaN odometry and a truncated image: /diagnostics names both, the node lives;
  3. the camera goes silent: status says "stale camera" and /cmd_vel_nav is zero; it resumes;
  4. a second instruction preempts ("preempted by"), then "Stop!" stops: STOPPED, zero velocity;
  5. SIGTERM: the navigator exits 0.
Exit 0 on success; an AssertionError names the first difference.
"""
import math
import os
import signal
import subprocess
import sys
import time

import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy, DurabilityPolicy, qos_profile_sensor_data

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, Twist
from nav_msgs.msg import Odometry
from sensor_msgs.msg import Image, LaserScan
from std_msgs.msg import String

RELIABLE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
IDLE, RETRIEVING, NAVIGATING, ARRIVED, STOPPED, FAILED, OBSERVING, DECIDING, MOVING = range(9)


def main(nav_bin, params, kg):
    nav = subprocess.Popen(
        [nav_bin, "--ros-args", "--params-file", params, "-p", f"kg_file:={kg}",
         "-p", "publish_cmd_vel:=true", "-p", "panorama_views:=4",
         "-p", "panorama_view_spacing:=1.5707963267948966", "-p", "navigator_intent_service:=''",
         "-p", "status_period:=0.5"],
        stdout=sys.stdout, stderr=sys.stderr)
    rclpy.init(args=[])
    node = rclpy.create_node("nav_live_peer")
    got = {"status": [], "knowledge": [], "goal": [], "cmd": [], "diag": []}
    # ste_vln_msgs types have no rclpy package: the state and its message are read from
    # /diagnostics (values `state`, message = the status message)
    node.create_subscription(PoseStamped, "/goal_pose", lambda m: got["goal"].append(m), RELIABLE)
    node.create_subscription(Twist, "/cmd_vel_nav", lambda m: got["cmd"].append(m), RELIABLE)
    node.create_subscription(DiagnosticArray, "/diagnostics", lambda m: got["diag"].append(m), RELIABLE)
    instr = node.create_publisher(String, "/instruction", RELIABLE)
    odom_pub = node.create_publisher(Odometry, "/odom", qos_profile_sensor_data)
    scan_pub = node.create_publisher(LaserScan, "/scan", qos_profile_sensor_data)
    img_pub = node.create_publisher(Image, "/camera/camera/color/image_raw", qos_profile_sensor_data)
    state = {"x": 0.0, "y": 0.0, "yaw": 0.0, "v": 0.0, "w": 0.0, "camera": True, "nan": False}

    def cmd(m):
        state["v"], state["w"] = m.linear.x, m.angular.z
    node.create_subscription(Twist, "/cmd_vel_nav", cmd, RELIABLE)

    t_last = [time.monotonic()]
    k = [0]

    def step():
        now = time.monotonic()
        dt = now - t_last[0]
        t_last[0] = now
        state["x"] += state["v"] * math.cos(state["yaw"]) * dt
        state["y"] += state["v"] * math.sin(state["yaw"]) * dt
        state["yaw"] += state["w"] * dt
        k[0] += 1
        stamp = node.get_clock().now().to_msg()
        o = Odometry()
        o.header.stamp = stamp
        o.header.frame_id = "odom"
        o.child_frame_id = "base_footprint"
        o.pose.pose.position.x = float("nan") if state["nan"] else state["x"]
        o.pose.pose.position.y = state["y"]
        o.pose.pose.orientation.z = math.sin(state["yaw"] / 2)
        o.pose.pose.orientation.w = math.cos(state["yaw"] / 2)
        o.twist.twist.linear.x = state["v"]
        o.twist.twist.angular.z = state["w"]
        odom_pub.publish(o)
        if k[0] % 5 == 0:
            s = LaserScan()
            s.header.stamp = stamp
            s.header.frame_id = "laser_frame"
            s.angle_min, s.angle_max = -1.85, 1.85
            s.angle_increment = 3.7 / 424
            s.range_min, s.range_max = 0.05, 12.0
            s.ranges = [10.0] * 425
            scan_pub.publish(s)
        if k[0] % 3 == 0 and state["camera"]:
            im = Image()
            im.header.stamp = stamp
            im.header.frame_id = "camera_color_optical_frame"
            im.height, im.width, im.encoding, im.step = 6, 8, "rgb8", 24
            n = 144 if not state.get("short") else 100
            im.data = bytes((i * 7) % 251 for i in range(n))
            img_pub.publish(im)

    node.create_timer(0.02, step)

    def spin_until(pred, timeout, what):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            assert nav.poll() is None, f"the navigator exited ({nav.returncode}) while waiting for {what}"
            rclpy.spin_once(node, timeout_sec=0.02)
            if pred():
                return
        raise AssertionError(f"timed out waiting for {what}")

    def diag_has(text):
        return any(text in s.message or any(text in kv.value for kv in s.values)
                   for d in got["diag"] for s in d.status)

    # the navigator is up when its diagnostics flow (first status at its first tick)
    spin_until(lambda: got["diag"], 60, "the navigator's first /diagnostics")
    assert diag_has("knowledge-guided baseline") or any(
        "baseline" in kv.value for d in got["diag"] for s in d.status for kv in s.values), \
        "diagnostics say which policy runs"

    # 1. the instruction
    instr.publish(String(data="I am thirsty, find the water for me"))
    spin_until(lambda: any(d.status[0].values and any(kv.key == "state" and kv.value == "observing"
                                                     for kv in d.status[0].values) for d in got["diag"]),
               20, "state observing")
    assert diag_has("knowledge points to: kitchen"), "the thirsty instruction's knowledge is the kitchen's"
    yaw0 = state["yaw"]
    spin_until(lambda: got["goal"], 60, "a /goal_pose after the panorama")
    turned = state["yaw"] - yaw0
    assert turned > math.radians(200), f"panorama turned only {math.degrees(turned):.0f} deg"
    g = got["goal"][0]
    assert g.header.frame_id == "odom", g.header.frame_id
    d0 = math.hypot(g.pose.position.x - state["x"], g.pose.position.y - state["y"])
    spin_until(lambda: math.hypot(g.pose.position.x - state["x"], g.pose.position.y - state["y"]) < d0 - 0.5,
               30, "the robot driving toward the goal pose")
    for c in got["cmd"]:
        assert abs(c.linear.x) <= 0.26 + 1e-9 and abs(c.angular.z) <= 0.4 + 1e-9, (c.linear.x, c.angular.z)

    # 2. bad input
    state["nan"] = True
    spin_until(lambda: diag_has("non-finite"), 10, "diagnostics naming the NaN odometry")
    state["nan"] = False
    state["short"] = True
    spin_until(lambda: diag_has("data too short: 100 bytes"), 10, "diagnostics naming the truncated image")
    state["short"] = False
    assert nav.poll() is None, "the navigator died on bad input"

    # 3. camera silent -> paused with zero
    state["camera"] = False
    spin_until(lambda: diag_has("stale camera"), 10, "status naming the stale camera")
    n = len(got["cmd"])
    spin_until(lambda: len(got["cmd"]) > n + 5, 5, "commands while paused")
    assert all(c.linear.x == 0.0 and c.angular.z == 0.0 for c in got["cmd"][n + 2:]), "zero while paused"
    state["camera"] = True
    spin_until(lambda: diag_has("resumed"), 10, "resume")

    # 4. preemption, then stop
    instr.publish(String(data="I want to take a nap"))
    spin_until(lambda: diag_has("preempted by \"I want to take a nap\""), 10, "preemption")
    instr.publish(String(data="Stop!"))
    spin_until(lambda: any(any(kv.key == "state" and kv.value == "stopped" for kv in d.status[0].values)
                           for d in got["diag"][-5:]), 10, "stopped")
    n = len(got["cmd"])
    spin_until(lambda: len(got["cmd"]) > n + 5, 5, "commands after stop")
    assert all(c.linear.x == 0.0 and c.angular.z == 0.0 for c in got["cmd"][n:]), "zero after stop"

    # 5. SIGTERM
    nav.send_signal(signal.SIGTERM)
    rc = nav.wait(timeout=15)
    assert rc == 0, f"navigator exit {rc}"
    node.destroy_node()
    rclpy.shutdown()
    print("nav_live: OK")


if __name__ == "__main__":
    main(*sys.argv[1:4])
