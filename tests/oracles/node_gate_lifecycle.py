"""rclpy oracle: collision_gate is a managed (lifecycle) node, as Nav2's are.

usage: node_gate_lifecycle.py GATE_BINARY PARAMS_FILE   (run inside a network namespace)
The gate starts with `-p autostart:=false`. With a clear scan and a 0.2 m/s command on
/cmd_vel_nav, a real rclpy lifecycle client (lifecycle_msgs services, what `ros2 lifecycle` and
Nav2's lifecycle manager call) checks:
- get_state: unconfigured, and /cmd_vel is 0 (never the command);
- get_available_states lists the 11 states; get_available_transitions from unconfigured are
  configure and shutdown; get_transition_graph has the success edges;
- configure (by id) → inactive, /cmd_vel still 0; activate (by label, as `ros2 lifecycle set`
  may send it) → active and /cmd_vel passes 0.2 m/s;
- activate again → success false; deactivate → inactive and /cmd_vel back to 0;
- activate → 0.2 again; shutdown → finalized, 0; configure from finalized → success false;
- ~/transition_event carried each step (start → transition state → goal).
Prints `ok ...` lines and PASS; an AssertionError names the first difference.
"""
import os
import subprocess
import sys
import time

import rclpy
from geometry_msgs.msg import Twist
from lifecycle_msgs.msg import State, Transition, TransitionEvent
from lifecycle_msgs.srv import ChangeState, GetAvailableStates, GetAvailableTransitions, GetState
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


def main():
    gate, params = sys.argv[1], sys.argv[2]
    rclpy.init(args=["oracle"])
    node = rclpy.create_node("gate_lifecycle_oracle")
    rel = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    scan_pub = node.create_publisher(LaserScan, "/scan", qos_profile_sensor_data)
    cmd_pub = node.create_publisher(Twist, "/cmd_vel_nav", rel)
    out, events = [], []
    node.create_subscription(Twist, "/cmd_vel", lambda m: out.append(m.linear.x), rel)
    node.create_subscription(TransitionEvent, "/collision_gate/transition_event",
                             events.append, QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
    clients = {
        "change": node.create_client(ChangeState, "/collision_gate/change_state"),
        "get": node.create_client(GetState, "/collision_gate/get_state"),
        "states": node.create_client(GetAvailableStates, "/collision_gate/get_available_states"),
        "transitions": node.create_client(GetAvailableTransitions,
                                          "/collision_gate/get_available_transitions"),
        "graph": node.create_client(GetAvailableTransitions, "/collision_gate/get_transition_graph"),
    }
    p = subprocess.Popen([gate, "--ros-args", "--params-file", params,
                          "-p", "autostart:=false", "-p", "max_accel:=[100.0, 0.0, 100.0]",
                          # per run: shared memory is not private to the network namespace
                          "-p", f"navigator_intent_service:=ste_vln/test_{os.getpid()}"],
                         stderr=sys.stderr)
    cmd = Twist()
    cmd.linear.x = 0.2
    last = [0.0]

    def drive(secs, until=lambda _: False):
        end = time.time() + secs
        while time.time() < end:
            if time.time() - last[0] > 0.05:
                m = scan()
                m.header.stamp = node.get_clock().now().to_msg()
                scan_pub.publish(m)
                cmd_pub.publish(cmd)
                last[0] = time.time()
            rclpy.spin_once(node, timeout_sec=0.01)
            if out and until(out[-1]):
                return True
        return False

    def call(name, req):
        c = clients[name]
        assert c.wait_for_service(timeout_sec=20), f"no {c.srv_name} service"
        fut = c.call_async(req)
        end = time.time() + 10
        while not fut.done() and time.time() < end:
            drive(0.05)
        assert fut.done(), f"{c.srv_name} did not answer"
        return fut.result()

    def state():
        s = call("get", GetState.Request()).current_state
        return s.id, s.label

    def change(tid=0, label=""):
        return call("change", ChangeState.Request(transition=Transition(id=tid, label=label))).success

    def zero_for(secs):
        out.clear()
        drive(secs)
        assert out, "no /cmd_vel at all"
        assert all(v == 0.0 for v in out), f"commands passed while not active: {sorted(set(out))}"

    try:
        assert state() == (State.PRIMARY_STATE_UNCONFIGURED, "unconfigured"), state()
        zero_for(1.5)
        print("ok unconfigured: /cmd_vel 0 under a 0.2 m/s command", flush=True)
        states = call("states", GetAvailableStates.Request()).available_states
        assert len(states) == 11 and {s.label for s in states} >= {
            "unconfigured", "inactive", "active", "finalized", "configuring", "activating"}, states
        tr = call("transitions", GetAvailableTransitions.Request()).available_transitions
        assert [(t.transition.id, t.transition.label) for t in tr] == [(1, "configure"), (5, "shutdown")], tr
        graph = call("graph", GetAvailableTransitions.Request()).available_transitions
        assert any(t.transition.id == Transition.TRANSITION_ON_ACTIVATE_SUCCESS
                   and t.goal_state.id == State.PRIMARY_STATE_ACTIVE for t in graph), graph
        print(f"ok {len(states)} states, {len(graph)} edges in the graph", flush=True)

        assert change(Transition.TRANSITION_CONFIGURE), "configure refused"
        assert state() == (State.PRIMARY_STATE_INACTIVE, "inactive"), state()
        zero_for(1.0)
        print("ok configure -> inactive, /cmd_vel still 0", flush=True)
        assert change(label="activate"), "activate (by label) refused"
        assert state() == (State.PRIMARY_STATE_ACTIVE, "active"), state()
        assert drive(10, lambda v: abs(v - 0.2) < 1e-9), f"no 0.2 m/s once active (last {out[-1:]})"
        print("ok activate -> active, /cmd_vel 0.2", flush=True)

        assert not change(Transition.TRANSITION_ACTIVATE), "activate from active answered success"
        assert change(Transition.TRANSITION_DEACTIVATE), "deactivate refused"
        assert state()[1] == "inactive", state()
        drive(0.3)
        zero_for(1.0)
        print("ok activate again refused; deactivate -> inactive, /cmd_vel 0", flush=True)

        assert change(Transition.TRANSITION_ACTIVATE), "re-activate refused"
        assert drive(10, lambda v: abs(v - 0.2) < 1e-9), "no 0.2 m/s after re-activation"
        assert change(label="shutdown"), "shutdown refused"
        assert state() == (State.PRIMARY_STATE_FINALIZED, "finalized"), state()
        drive(0.3)
        zero_for(1.0)
        assert not change(Transition.TRANSITION_CONFIGURE), "configure from finalized answered success"
        print("ok shutdown -> finalized, /cmd_vel 0; configure refused", flush=True)

        drive(0.5)
        steps = [(e.start_state.label, e.goal_state.label) for e in events]
        want = [("unconfigured", "configuring"), ("configuring", "inactive"),
                ("inactive", "activating"), ("activating", "active"),
                ("active", "deactivating"), ("deactivating", "inactive"),
                ("inactive", "activating"), ("activating", "active"),
                ("active", "shuttingdown"), ("shuttingdown", "finalized")]
        assert steps == want, f"transition events {steps}"
        assert all(e.timestamp > 0 for e in events), [e.timestamp for e in events]
        print(f"ok {len(events)} transition events", flush=True)
        assert p.poll() is None, f"the gate exited ({p.returncode})"
    finally:
        if p.poll() is None:
            p.terminate()
            p.wait(timeout=10)
        node.destroy_node()
        rclpy.shutdown()
    print("PASS", flush=True)


if __name__ == "__main__":
    main()
