"""rclpy oracle: the navigator is a managed (lifecycle) node, as Nav2's are.

usage: nav_lifecycle.py NAVIGATOR_BIN PARAMS_FILE KG_FILE   (run inside a network namespace)
The navigator starts with `-p autostart:=false` and a small robot around it (odometry, an open
scan, colour images). A real rclpy lifecycle client checks, in order:
  1. get_state: unconfigured; an instruction on /instruction is refused (/diagnostics says
     "instruction refused: lifecycle state `unconfigured`");
  2. configure → inactive, activate → active; the instruction is taken (state leaves idle);
  3. deactivate mid-task → inactive: the task stops (state stopped, reason names the lifecycle
     state) and every later /cmd_vel_nav is zero;
  4. ~/transition_event carried the six steps; SIGTERM ends the node with status 0.
Prints `nav_lifecycle: OK` on success; an AssertionError names the first difference.
"""
import math
import signal
import subprocess
import sys
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist
from lifecycle_msgs.msg import State, Transition, TransitionEvent
from lifecycle_msgs.srv import ChangeState, GetState
from nav_msgs.msg import Odometry
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import Image, LaserScan
from std_msgs.msg import String

RELIABLE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)


def main(nav_bin, params, kg):
    nav = subprocess.Popen(
        [nav_bin, "--ros-args", "--params-file", params, "-p", f"kg_file:={kg}",
         "-p", "autostart:=false", "-p", "publish_cmd_vel:=true", "-p", "panorama_views:=4",
         "-p", "panorama_view_spacing:=1.5707963267948966", "-p", "navigator_intent_service:=''",
         "-p", "status_period:=0.5"],
        stdout=sys.stdout, stderr=sys.stderr)
    rclpy.init(args=[])
    node = rclpy.create_node("nav_lifecycle_peer")
    got = {"diag": [], "cmd": [], "events": []}
    node.create_subscription(DiagnosticArray, "/diagnostics", got["diag"].append, RELIABLE)
    node.create_subscription(Twist, "/cmd_vel_nav", got["cmd"].append, RELIABLE)
    node.create_subscription(TransitionEvent, "/navigator/transition_event", got["events"].append,
                             QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
    instr = node.create_publisher(String, "/instruction", RELIABLE)
    odom_pub = node.create_publisher(Odometry, "/odom", qos_profile_sensor_data)
    scan_pub = node.create_publisher(LaserScan, "/scan", qos_profile_sensor_data)
    img_pub = node.create_publisher(Image, "/camera/camera/color/image_raw", qos_profile_sensor_data)
    change = node.create_client(ChangeState, "/navigator/change_state")
    get = node.create_client(GetState, "/navigator/get_state")
    k = [0]

    def step():
        k[0] += 1
        stamp = node.get_clock().now().to_msg()
        o = Odometry()
        o.header.stamp = stamp
        o.header.frame_id, o.child_frame_id = "odom", "base_footprint"
        o.pose.pose.orientation.w = 1.0
        odom_pub.publish(o)
        if k[0] % 5 == 0:
            s = LaserScan()
            s.header.stamp, s.header.frame_id = stamp, "laser_frame"
            s.angle_min, s.angle_max = -1.85, 1.85
            s.angle_increment = 3.7 / 424
            s.range_min, s.range_max = 0.05, 12.0
            s.ranges = [10.0] * 425
            scan_pub.publish(s)
        if k[0] % 3 == 0:
            im = Image()
            im.header.stamp, im.header.frame_id = stamp, "camera_color_optical_frame"
            im.height, im.width, im.encoding, im.step = 6, 8, "rgb8", 24
            im.data = bytes((i * 7) % 251 for i in range(144))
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

    def call(client, req):
        assert client.wait_for_service(timeout_sec=30), f"no {client.srv_name} service"
        fut = client.call_async(req)
        spin_until(fut.done, 10, f"{client.srv_name} to answer")
        return fut.result()

    def state():
        return call(get, GetState.Request()).current_state.label

    def diag_state():
        for d in reversed(got["diag"]):
            for s in d.status:
                for kv in s.values:
                    if kv.key == "state":
                        return kv.value, s.message
        return None, ""

    try:
        spin_until(lambda: got["diag"], 60, "the navigator's first /diagnostics")
        assert state() == "unconfigured", state()
        instr.publish(String(data="I am thirsty, find the water for me"))
        spin_until(lambda: "instruction refused: lifecycle state `unconfigured`" in diag_state()[1],
                   20, "the instruction refused while unconfigured")
        print("ok unconfigured: instruction refused", flush=True)

        assert call(change, ChangeState.Request(transition=Transition(id=Transition.TRANSITION_CONFIGURE))).success
        assert state() == "inactive", state()
        assert call(change, ChangeState.Request(transition=Transition(label="activate"))).success
        assert state() == "active", state()
        instr.publish(String(data="I am thirsty, find the water for me"))
        spin_until(lambda: diag_state()[0] in ("retrieving", "observing", "deciding", "moving"),
                   30, "the instruction taken once active")
        print(f"ok configure, activate -> active; instruction taken ({diag_state()[0]})", flush=True)

        assert call(change, ChangeState.Request(transition=Transition(id=Transition.TRANSITION_DEACTIVATE))).success
        assert state() == "inactive", state()
        spin_until(lambda: diag_state()[0] == "stopped" and "lifecycle state `inactive`" in diag_state()[1],
                   20, "the task stopped by deactivate")
        got["cmd"].clear()
        spin_until(lambda: len(got["cmd"]) >= 10, 20, "intents after deactivate")
        moving = [(c.linear.x, c.angular.z) for c in got["cmd"] if c.linear.x != 0.0 or c.angular.z != 0.0]
        assert not moving, f"non-zero /cmd_vel_nav while inactive: {moving[:5]}"
        print("ok deactivate -> inactive: task stopped, /cmd_vel_nav zero", flush=True)

        spin_until(lambda: len(got["events"]) >= 6, 10, "six transition events")
        steps = [(e.start_state.label, e.goal_state.label) for e in got["events"]]
        assert steps == [("unconfigured", "configuring"), ("configuring", "inactive"),
                         ("inactive", "activating"), ("activating", "active"),
                         ("active", "deactivating"), ("deactivating", "inactive")], steps
        print("ok 6 transition events", flush=True)
        nav.send_signal(signal.SIGTERM)
        assert nav.wait(timeout=20) == 0, f"navigator exit status {nav.returncode}"
    finally:
        if nav.poll() is None:
            nav.kill()
            nav.wait()
        node.destroy_node()
        rclpy.shutdown()
    print("nav_lifecycle: OK", flush=True)


if __name__ == "__main__":
    main(*sys.argv[1:4])
