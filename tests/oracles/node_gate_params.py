"""rclpy oracle: `ros2 param set` on a live collision_gate is applied or refused honestly.

usage: node_gate_params.py GATE_BINARY PARAMS_FILE   (run inside a network namespace)
With a clear scan and a 0.2 m/s command the gate passes 0.2 m/s. A real rclpy parameter client
(rcl_interfaces/srv/SetParameters, what `ros2 param set` calls) then:
- sets max_velocity to [0.1, 0.0, 0.4]: successful, and the gated /cmd_vel drops to 0.1 m/s;
- sets scan_topic (fixed at start-up): successful false, the reason says read-only and why;
- sets footprint_padding to -1: successful false, the reason names footprint_padding;
  the applied limit is still 0.1 m/s afterwards (nothing half-applied).
"""
import os
import subprocess
import sys
import time

import rclpy
from geometry_msgs.msg import Twist
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import LaserScan


def scan():
    m = LaserScan()
    m.header.frame_id = "laser_frame"
    m.angle_min, m.angle_max = -1.85, 1.85
    m.angle_increment = (m.angle_max - m.angle_min) / 719
    m.scan_time, m.range_min, m.range_max = 0.1, 0.01, 64.0
    m.ranges = [10.0] * 720
    return m


def param(name, kind, **value):
    v = ParameterValue(type=kind, **value)
    return Parameter(name=name, value=v)


def main():
    gate, params = sys.argv[1], sys.argv[2]
    rclpy.init(args=["oracle"])
    node = rclpy.create_node("gate_params_oracle")
    rel = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    scan_pub = node.create_publisher(LaserScan, "/scan", qos_profile_sensor_data)
    cmd_pub = node.create_publisher(Twist, "/cmd_vel_nav", rel)
    out = []
    node.create_subscription(Twist, "/cmd_vel", lambda m: out.append(m.linear.x), rel)
    client = node.create_client(SetParameters, "/collision_gate/set_parameters")
    # no acceleration limit in the way: each output is the limit itself
    p = subprocess.Popen([gate, "--ros-args", "--params-file", params,
                          "-p", "max_accel:=[100.0, 0.0, 100.0]",
                          # per run: shared memory is not private to the network namespace
                          "-p", f"navigator_intent_service:=ste_vln/test_{os.getpid()}"],
                         stderr=sys.stderr)
    try:
        cmd = Twist()
        cmd.linear.x = 0.2

        def drive(secs, until):
            end = time.time() + secs
            last = 0.0
            while time.time() < end:
                if time.time() - last > 0.05:
                    m = scan()
                    m.header.stamp = node.get_clock().now().to_msg()
                    scan_pub.publish(m)
                    cmd_pub.publish(cmd)
                    last = time.time()
                rclpy.spin_once(node, timeout_sec=0.01)
                if out and until(out[-1]):
                    return True
            return False

        def set_params(ps):
            assert client.wait_for_service(timeout_sec=20), "no set_parameters service"
            fut = client.call_async(SetParameters.Request(parameters=ps))
            end = time.time() + 10
            while not fut.done() and time.time() < end:
                drive(0.05, lambda _: False)
            assert fut.done(), "set_parameters did not answer"
            return fut.result().results

        assert drive(20, lambda v: abs(v - 0.2) < 1e-9), f"no 0.2 m/s pass (last {out[-1:]})"
        print("ok pass 0.2", flush=True)
        r = set_params([param("max_velocity", ParameterType.PARAMETER_DOUBLE_ARRAY,
                              double_array_value=[0.1, 0.0, 0.4])])
        assert r[0].successful, f"max_velocity refused: {r[0].reason}"
        assert drive(5, lambda v: abs(v - 0.1) < 1e-9), f"limit not applied (last {out[-1:]})"
        print("ok applied max_velocity 0.1", flush=True)
        r = set_params([param("scan_topic", ParameterType.PARAMETER_STRING, string_value="x")])
        assert not r[0].successful, "scan_topic change answered successful"
        assert "read-only" in r[0].reason and "start-up" in r[0].reason, r[0].reason
        print(f"ok refused scan_topic: {r[0].reason}", flush=True)
        r = set_params([param("footprint_padding", ParameterType.PARAMETER_DOUBLE,
                              double_value=-1.0)])
        assert not r[0].successful, "footprint_padding -1 answered successful"
        assert "footprint_padding" in r[0].reason, r[0].reason
        print(f"ok refused footprint_padding: {r[0].reason}", flush=True)
        out.clear()
        drive(1.0, lambda _: False)
        assert out and all(abs(v - 0.1) < 1e-9 for v in out[-5:]), f"limit changed: {out[-5:]}"
        print("ok limit kept", flush=True)
    finally:
        if p.poll() is None:
            p.terminate()
            p.wait(timeout=10)
        node.destroy_node()
        rclpy.shutdown()
    print("PASS", flush=True)


if __name__ == "__main__":
    main()
