"""rclpy oracle for `collision_gate --ros-args ...` live on DDS (run inside a network namespace).

usage: node_gate_live.py GATE_BINARY PARAMS_FILE [stamped]
A clear scan and a forward command: the gate passes a non-zero /cmd_vel. An obstacle 0.05 m in
front of the laser: /cmd_vel goes to zero. SIGTERM: the last /cmd_vel is zero and the exit status 0.
With `stamped`, the gate runs with `-p enable_stamped_cmd_vel:=true` and both /cmd_vel_nav and
/cmd_vel are geometry_msgs/TwistStamped (Nav2 Jazzy's collision_monitor convention); the output's
header says base_footprint.
"""
import math
import os
import signal
import subprocess
import sys
import time

import rclpy
from geometry_msgs.msg import Twist, TwistStamped
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import LaserScan


def scan(near):
    m = LaserScan()
    m.header.frame_id = "laser_frame"
    m.angle_min, m.angle_max = -1.85, 1.85
    m.angle_increment = (m.angle_max - m.angle_min) / 719
    m.scan_time, m.range_min, m.range_max = 0.1, 0.01, 64.0
    r = []
    for i in range(720):
        a = m.angle_min + i * m.angle_increment
        r.append(0.05 if near and abs(a) < 0.3 else 10.0)
    m.ranges = r
    return m


def main():
    gate, params = sys.argv[1], sys.argv[2]
    stamped = sys.argv[3:] == ["stamped"]
    kind = TwistStamped if stamped else Twist
    rclpy.init(args=["oracle"])
    node = rclpy.create_node("gate_oracle")
    rel = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    scan_pub = node.create_publisher(LaserScan, "/scan", qos_profile_sensor_data)
    cmd_pub = node.create_publisher(kind, "/cmd_vel_nav", rel)
    out, frames = [], set()

    def on_cmd(m):
        if stamped:
            frames.add(m.header.frame_id)
            m = m.twist
        out.append(m)

    node.create_subscription(kind, "/cmd_vel", on_cmd, rel)
    extra = ["-p", "enable_stamped_cmd_vel:=true"] if stamped else []
    # a per-run iceoryx2 service: shared memory is not private to the network namespace, and a
    # navigator of a test running beside this one would otherwise steer this gate
    extra += ["-p", f"navigator_intent_service:=ste_vln/test_{os.getpid()}"]
    p = subprocess.Popen([gate, "--ros-args", "--params-file", params] + extra, stderr=sys.stderr)
    try:
        cmd = kind()
        tw = cmd.twist if stamped else cmd
        tw.linear.x, tw.angular.z = 0.2, 0.1

        def drive(near, secs, stop_when):
            end = time.time() + secs
            last = 0.0
            while time.time() < end:
                if time.time() - last > 0.05:
                    m = scan(near)
                    m.header.stamp = node.get_clock().now().to_msg()
                    scan_pub.publish(m)
                    cmd_pub.publish(cmd)
                    last = time.time()
                rclpy.spin_once(node, timeout_sec=0.01)
                if out and stop_when(out[-1]):
                    return True
            return False

        assert drive(False, 20, lambda t: t.linear.x > 0.01), \
            f"no non-zero gated command with a clear scan (last {out[-1] if out else None})"
        print(f"ok pass {out[-1].linear.x:.3f} m/s", flush=True)
        assert drive(True, 10, lambda t: t.linear.x == 0.0 and t.angular.z == 0.0), \
            f"no stop with an obstacle 0.05 m ahead (inside the footprint) (last {out[-1]})"
        print("ok stop", flush=True)
        drive(False, 20, lambda t: t.linear.x > 0.01)
        p.send_signal(signal.SIGTERM)
        end = time.time() + 10
        while p.poll() is None and time.time() < end:
            rclpy.spin_once(node, timeout_sec=0.01)
        for _ in range(50):
            rclpy.spin_once(node, timeout_sec=0.01)
        assert p.poll() == 0, f"gate exit status {p.poll()}"
        assert out[-1].linear.x == 0.0 and out[-1].angular.z == 0.0, f"last command not zero: {out[-1]}"
        print("ok shutdown zero", flush=True)
        if stamped:
            assert frames == {"base_footprint"}, f"TwistStamped frames {frames}"
            print("ok stamped in and out", flush=True)
    finally:
        if p.poll() is None:
            p.kill()
        node.destroy_node()
        rclpy.shutdown()
    print("PASS", flush=True)


if __name__ == "__main__":
    main()
