"""rclpy peer: `sim run` + the real `collision_gate` over DDS (run inside the test's private netns).

usage: sim_run_gate.py SIM_BIN GATE_BIN PARAMS_FILE WORLD SUMMARY_JSON RATE

The robot starts in the office corridor at (17.5, 6.0) facing +x: the corridor's east wall face is
at x = 19.95 (office.yaml: wall from (20, 0) to (20, 12), 0.1 m thick), 2.1 m ahead of the Leo's
front edge (0.352 m ahead of base_footprint). This peer commands 0.25 m/s forward on /cmd_vel_nav
at 10 Hz, all the time; the gate (params/leo.yaml, use_sim_time:=true) writes /cmd_vel to the
simulated base. Checks, in order:
  1. /clock runs; the gate passes the command (a /cmd_vel >= 0.2 m/s) and the robot moves
     (/sim/ground_truth x grows by > 0.3 m);
  2. the gate stops for the wall: /cmd_vel goes to 0 while /cmd_vel_nav is still 0.25, and the
     robot comes to rest (ground truth still for 1 s of sim time) short of the wall face;
  3. SIGINT: sim exits 0 and its summary says 0 collisions, the pose and distance of the ground
     truth; the gate exits on SIGTERM.
Prints `ok ...` lines and PASS; an AssertionError names the first difference.
"""
import json
import math
import signal
import subprocess
import sys
import time

import rclpy
from geometry_msgs.msg import PoseStamped, Twist
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rosgraph_msgs.msg import Clock

WALL_FACE_X = 19.95
FRONT = 0.352
START = (17.5, 6.0, 0.0)
RELIABLE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
CHILDREN = []  # killed if the checks fail before they are stopped


def main(sim_bin, gate_bin, params, world, summary_path, rate):
    sim = subprocess.Popen(
        [sim_bin, "run", "--world", world, "--start", ",".join(str(v) for v in START),
         "--rate", rate, "--camera-hz", "0", "--summary-json", summary_path, "--ros-args",
         "--log-level", "info"],
        stdout=subprocess.PIPE, stderr=sys.stderr, text=True)
    gate = subprocess.Popen(
        [gate_bin, "--ros-args", "--params-file", params, "-p", "use_sim_time:=true",
         "-p", "navigator_intent_service:=''"],
        stdout=sys.stderr, stderr=sys.stderr)
    CHILDREN.extend([sim, gate])
    rclpy.init(args=[])
    node = rclpy.create_node("sim_run_gate_peer")
    got = {"cmd": [], "truth": [], "clock": []}
    node.create_subscription(Twist, "/cmd_vel", lambda m: got["cmd"].append(m), RELIABLE)
    node.create_subscription(PoseStamped, "/sim/ground_truth", lambda m: got["truth"].append(m), RELIABLE)
    node.create_subscription(Clock, "/clock", lambda m: got["clock"].append(m), qos_profile_sensor_data)
    nav = node.create_publisher(Twist, "/cmd_vel_nav", RELIABLE)
    fwd = Twist()
    fwd.linear.x = 0.25
    node.create_timer(0.1, lambda: nav.publish(fwd))

    def spin_until(pred, timeout, what):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            assert sim.poll() is None, f"sim exited ({sim.returncode}) while waiting for {what}"
            assert gate.poll() is None, f"collision_gate exited ({gate.returncode}) while waiting for {what}"
            rclpy.spin_once(node, timeout_sec=0.02)
            if pred():
                return
        raise AssertionError(f"timed out waiting for {what}")

    def t_sim(stamp):
        return stamp.sec + stamp.nanosec * 1e-9

    try:
        spin_until(lambda: len(got["clock"]) > 10 and got["truth"], 30, "/clock and /sim/ground_truth")
        print(f"ok clock and ground truth ({len(got['clock'])} /clock)")
        x0 = got["truth"][0].pose.position.x
        assert abs(x0 - START[0]) < 1e-6, x0
        spin_until(lambda: any(c.linear.x >= 0.2 for c in got["cmd"]), 30, "the gate passing 0.25 m/s")
        print("ok gate passes the command")
        spin_until(lambda: got["truth"][-1].pose.position.x > x0 + 0.3, 30, "the robot moving")
        print(f"ok moved to x = {got['truth'][-1].pose.position.x:.3f}")

        def stopped():
            cmd = got["cmd"]
            fast = [i for i, c in enumerate(cmd) if c.linear.x >= 0.2]
            moving = [i for i, c in enumerate(cmd) if c.linear.x != 0.0 or c.angular.z != 0.0]
            if not fast or len(cmd) - 1 - moving[-1] < 5:
                return False  # not yet five zero /cmd_vel in a row after the pass
            # at rest: the ground truth has not moved for 1 s of sim time
            tr = got["truth"]
            t_end = t_sim(tr[-1].header.stamp)
            recent = [p for p in tr if t_end - t_sim(p.header.stamp) <= 1.0]
            xs = [p.pose.position.x for p in recent]
            return t_end - t_sim(recent[0].header.stamp) > 0.9 and max(xs) - min(xs) < 1e-4

        spin_until(stopped, 60, "the gate stopping for the wall and the robot at rest")
        x = got["truth"][-1].pose.position.x
        gap = WALL_FACE_X - (x + FRONT)
        assert 0.0 < gap < 1.5, f"stopped at x = {x:.3f}: gap to the wall {gap:.3f} m"
        assert got["cmd"][-1].linear.x == 0.0 and got["cmd"][-1].angular.z == 0.0, got["cmd"][-1]
        print(f"ok gate stopped: /cmd_vel 0 while /cmd_vel_nav 0.25; at rest at x = {x:.3f}, "
              f"{gap:.3f} m short of the wall")
        truth = got["truth"][-1]
    finally:
        gate.send_signal(signal.SIGTERM)
        sim.send_signal(signal.SIGINT)
        try:
            out, _ = sim.communicate(timeout=20)
        except subprocess.TimeoutExpired:
            sim.kill()
            out, _ = sim.communicate()
        try:
            gate.wait(timeout=20)
        except subprocess.TimeoutExpired:
            gate.kill()
        node.destroy_node()
        rclpy.shutdown()
    assert sim.returncode == 0, f"sim exited {sim.returncode}"
    print("ok sim exits 0 on SIGINT")
    with open(summary_path) as f:
        s = json.load(f)
    assert json.loads(out.strip().splitlines()[-1]) == s, (out, s)
    assert s["collisions"] == 0, s
    px, py, pyaw = s["pose"]
    assert abs(px - truth.pose.position.x) < 1e-3 and abs(py - START[1]) < 1e-3 and abs(pyaw) < 1e-3, (s, truth)
    assert abs(s["distance_m"] - (px - START[0])) < 1e-3, s
    assert s["sim_time_s"] >= t_sim(truth.header.stamp) - 1767225600 - 1e-6, s
    assert s["cmd_vel_applied"] > 0 and s["cmd_vel_rejected"] == 0, s
    print(f"ok summary: collisions 0, distance {s['distance_m']:.3f} m, sim {s['sim_time_s']:.2f} s, "
          f"real-time factor {s['real_time_factor']:.2f}")
    print("PASS")


if __name__ == "__main__":
    try:
        main(*sys.argv[1:7])
    finally:
        for c in CHILDREN:
            if c.poll() is None:
                c.kill()
