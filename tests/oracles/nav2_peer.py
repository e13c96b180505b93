"""The navigator's `goal_output: nav2` against a stand-in Nav2: an rclpy NavigateToPose server.

usage: nav2_peer.py SIM_BIN GATE_BIN NAV_BIN ROOT OUT_DIR

Runs `sim run` + `collision_gate` + `navigator -p goal_output:=nav2` (as tests/oracles/e2e_sim.py
does, on simulated time; `panorama_mode: forward` so that each decision takes seconds) and, in this
process, a stand-in for Nav2's bt_navigator: an rclpy.action.ActionServer of
nav2_msgs/action/NavigateToPose on /navigate_to_pose (the rclpy package
tests/oracles/build_interfaces.py generates from msgs/action/nav2_msgs/, the Jazzy layout). Like
Nav2 it accepts every goal, drives the robot toward the goal pose by publishing geometry_msgs/Twist
on /cmd_vel_nav (through the collision gate, as Nav2's controller does on the Leo), sends feedback
(current_pose, navigation_time, distance_remaining) and succeeds within 0.3 m, aborts after 30 s,
honours cancel requests and preempts a running goal with a new one. Its localisation is the
simulator's perfect one: a goal in `map` is followed on /sim/ground_truth, one in `odom` on /odom.

The run: "take me to the printer" on /instruction; the stand-in's server comes up only once the
navigator is moving (as a late Nav2 would), and the first NavigateToPose goal must still come and
equal the navigator's /goal_pose (frame and position); once it ends the navigator must go on
(observe, decide, send a next goal); a new instruction ("take me to the meeting room") while a goal
is outstanding must cancel it, and the new task must go on (a goal of its own, or arrived); "Stop!"
while a goal is outstanding (the new task's, else one of the printer task asked for again) must
cancel it and leave the navigator stopped, with no goal after it. No collision in the simulator.
Prints `nav2: OK ...` and exits 0, else an AssertionError says what went wrong.
"""
import json
import math
import os
import signal
import subprocess
import sys
import threading
import time

import rclpy

import stack
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.executors import MultiThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, Twist
from nav_msgs.msg import Odometry
from std_msgs.msg import String

from nav2_msgs.action import NavigateToPose

RELIABLE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
START = os.environ.get("E2E_START", "15.0,3.8,-1.5708")  # in the pantry (tests/oracles/e2e_sim.py)
PRINTER = "I need to print something, take me to the printer"
MEETING = "I have a meeting, take me to the meeting room"
TOLERANCE = 0.3  # m, Nav2's default xy_goal_tolerance is 0.25
GOAL_TIMEOUT = 30.0  # s of wall time before the stand-in aborts a goal


class Timeout(AssertionError):
    pass


def yaw_of(q):
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def wrap(a):
    return math.atan2(math.sin(a), math.cos(a))


class StandInNav2:
    """A NavigateToPose server that drives like a (very) small Nav2."""

    def __init__(self, node):
        self.node = node
        self.goals = []  # one dict per goal, in arrival order
        self.active = None  # the dict of the goal being driven
        self.pose = {"map": None, "odom": None}  # (x, y, yaw) by frame
        self.cmd = node.create_publisher(Twist, "/cmd_vel_nav", RELIABLE)
        node.create_subscription(PoseStamped, "/sim/ground_truth", self._truth, RELIABLE)
        node.create_subscription(Odometry, "/odom", self._odom, RELIABLE)
        self.server = None

    def start(self):
        """Bring the server up (Nav2's bt_navigator comes up late: lifecycle activation)."""
        self.server = ActionServer(
            self.node, NavigateToPose, "/navigate_to_pose", execute_callback=self._execute,
            goal_callback=self._goal, cancel_callback=self._cancel,
            handle_accepted_callback=self._accepted,
            callback_group=ReentrantCallbackGroup())  # execute blocks until the goal ends

    def _truth(self, m):
        self.pose["map"] = (m.pose.position.x, m.pose.position.y, yaw_of(m.pose.orientation))

    def _odom(self, m):
        p = m.pose.pose
        self.pose["odom"] = (p.position.x, p.position.y, yaw_of(p.orientation))

    def _goal(self, request):
        return GoalResponse.ACCEPT

    def _accepted(self, handle):
        p = handle.request.pose
        g = {"handle": handle, "frame": p.header.frame_id, "x": p.pose.position.x,
             "y": p.pose.position.y, "yaw": yaw_of(p.pose.orientation), "t0": time.monotonic(),
             "end": None, "feedback": 0, "cancel_requested": False,
             "done": threading.Event(), "executing": False}
        self.goals.append(g)
        if self.active is not None and self.active["end"] is None:
            self._finish(self.active, "preempted")  # Nav2 replaces the running goal
        self.active = g
        handle.execute()

    def _cancel(self, handle):
        for g in self.goals:
            if g["handle"] is handle:
                g["cancel_requested"] = True
        return CancelResponse.ACCEPT

    def _execute(self, handle):
        g = next(g for g in self.goals if g["handle"] is handle)
        g["executing"] = True
        g["done"].wait()
        r = NavigateToPose.Result()
        if g["end"] == "succeeded":
            handle.succeed()
        elif g["end"] == "canceled":
            handle.canceled()
        else:
            r.error_code = 103 if g["end"] == "preempted" else 104
            r.error_msg = g["end"]
            handle.abort()
        return r

    def _finish(self, g, how):
        g["end"] = how
        g["t1"] = time.monotonic()
        g["done"].set()
        if g is self.active:
            self.active = None
            self.cmd.publish(Twist())

    def step(self):
        """One control step (call at ~10 Hz): drive the active goal, feedback, end it."""
        g = self.active
        if g is None or not g["executing"]:
            return
        if g["cancel_requested"]:
            self._finish(g, "canceled")
            return
        pose = self.pose.get(g["frame"])
        if pose is None:
            return
        x, y, yaw = pose
        d = math.hypot(g["x"] - x, g["y"] - y)
        fb = NavigateToPose.Feedback()
        fb.current_pose.header.frame_id = g["frame"]
        fb.current_pose.pose.position.x, fb.current_pose.pose.position.y = x, y
        fb.current_pose.pose.orientation.z = math.sin(yaw / 2.0)
        fb.current_pose.pose.orientation.w = math.cos(yaw / 2.0)
        el = time.monotonic() - g["t0"]
        fb.navigation_time.sec, fb.navigation_time.nanosec = int(el), int((el % 1.0) * 1e9)
        fb.distance_remaining = float(d)
        g["handle"].publish_feedback(fb)
        g["feedback"] += 1
        if d <= TOLERANCE:
            self._finish(g, "succeeded")
            return
        if el > GOAL_TIMEOUT:
            self._finish(g, "aborted")
            return
        err = wrap(math.atan2(g["y"] - y, g["x"] - x) - yaw)
        t = Twist()
        t.angular.z = max(-0.4, min(0.4, 1.5 * err))
        t.linear.x = 0.0 if abs(err) > 0.6 else min(0.22, 0.5 * d) * math.cos(err)
        self.cmd.publish(t)


def main(sim_bin, gate_bin, nav_bin, root, out):
    # one forward view per decision: the Nav2 plumbing is under test, not the panorama
    procs, summary = stack.start(sim_bin, gate_bin, nav_bin, root, out, START,
                                 nav_params=("goal_output:=nav2", "panorama_mode:=forward"))
    rclpy.init(args=[])
    node = rclpy.create_node("nav2_stand_in")
    nav2 = StandInNav2(node)
    executor = MultiThreadedExecutor(num_threads=4)
    executor.add_node(node)
    got = {"state": None, "states": [], "message": "", "messages": [], "goal_pose": []}

    def diag(m):
        for s in m.status:
            if s.name != "navigator":
                continue
            for kv in s.values:
                if kv.key == "state":
                    got["state"] = kv.value
                    got["message"] = s.message
                    if not got["messages"] or got["messages"][-1] != s.message:
                        got["messages"].append(s.message)
                    if not got["states"] or got["states"][-1] != kv.value:
                        got["states"].append(kv.value)

    def goal_pose(m):
        got["goal_pose"].append((m.header.frame_id, m.pose.position.x, m.pose.position.y))

    node.create_subscription(DiagnosticArray, "/diagnostics", diag, RELIABLE)
    node.create_subscription(PoseStamped, "/goal_pose", goal_pose, RELIABLE)
    instr = node.create_publisher(String, "/instruction", RELIABLE)
    t0 = time.monotonic()
    last_step = [0.0]

    def alive():
        for n, p in procs.items():
            assert p.poll() is None, f"{n} exited early ({p.returncode}); see {out}/{n}.log"

    def describe():
        goals = [(g["frame"], round(g["x"], 2), round(g["y"], 2), g["end"]) for g in nav2.goals]
        return f"states {got['states']}, last message {got['message']!r}, goals {goals}"

    def spin_until(pred, timeout, what):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.02)
            if time.monotonic() - last_step[0] >= 0.1:
                last_step[0] = time.monotonic()
                nav2.step()
            alive()
            if pred():
                return
        raise Timeout(f"timed out ({timeout:.0f} s) waiting for {what}; {describe()}")

    def drive(pred, timeout):
        try:
            spin_until(pred, timeout, "")
        except Timeout:
            pass

    def say(text, until):
        end = time.monotonic() + 60
        while time.monotonic() < end:
            instr.publish(String(data=text))
            drive(until, 1.0)
            if until():
                return
        raise AssertionError(f"the navigator did not react to {text!r}: {describe()}")

    try:
        spin_until(lambda: got["state"] == "idle" and nav2.pose["map"] is not None, 120,
                   "the navigator idle and the simulator's ground truth")
        # 1. a goal, equal to the navigator's /goal_pose, even when the Nav2 server is matched
        # only after the navigator wants to send it
        say(PRINTER, lambda: got["state"] not in (None, "idle"))
        spin_until(lambda: got["state"] == "moving", 120, "the navigator moving")
        nav2.start()
        spin_until(lambda: len(nav2.goals) >= 1, 60, "the first NavigateToPose goal")
        g1 = nav2.goals[0]
        assert g1["frame"] in ("map", "odom"), f"goal frame {g1['frame']!r}"
        # /goal_pose comes from the navigator's main participant, the goal from its action one:
        # either may be first. (It republishes /goal_pose when map -> odom moves: the closest.)
        def near(q):
            return q[0] == g1["frame"] and math.hypot(q[1] - g1["x"], q[2] - g1["y"]) < 0.01

        drive(lambda: any(near(q) for q in got["goal_pose"]), 5.0)
        assert got["goal_pose"], "a Nav2 goal but no /goal_pose"
        fp, xp, yp = min(got["goal_pose"], key=lambda q: math.hypot(q[1] - g1["x"], q[2] - g1["y"]))
        assert fp == g1["frame"] and math.hypot(xp - g1["x"], yp - g1["y"]) < 0.01, \
            f"Nav2 goal {g1['frame'], g1['x'], g1['y']} differs from /goal_pose {got['goal_pose']}"
        # 2. it follows the result: the goal ends (reached or aborted) and it goes on
        spin_until(lambda: g1["end"] is not None, GOAL_TIMEOUT + 10, "the first goal to end")
        spin_until(lambda: len(nav2.goals) >= 2 or got["state"] in ("arrived", "failed"), 120,
                   "the navigator to go on after the first goal")
        assert g1["end"] in ("succeeded", "aborted"), f"first goal {g1['end']}: {describe()}"
        assert got["state"] != "failed", f"failed after the first goal: {describe()}"
        # ... and read the result right (status and the Jazzy result fields)
        why = ("Nav2 reached the waypoint" if g1["end"] == "succeeded"
               else "Nav2 did not reach the waypoint (Aborted: 104 aborted)")
        assert any(why in m for m in got["messages"]), \
            f"no {why!r} in the navigator's messages {got['messages']}"
        # 3. a new instruction preempts: the outstanding goal is cancelled, a new one comes
        if got["state"] == "arrived":
            say(PRINTER, lambda: len(nav2.goals) >= 2)
            spin_until(lambda: len(nav2.goals) >= 2, 120, "a goal of the repeated instruction")
        spin_until(lambda: nav2.active not in (None, g1) and got["state"] == "moving", 120,
                   "a second goal being driven")
        g2 = nav2.active
        drive(lambda: g2["feedback"] >= 10 or g2["end"] is not None, 5)  # ~1 s of driving
        say(MEETING, lambda: g2["cancel_requested"] or g2["end"] is not None)
        spin_until(lambda: g2["end"] is not None, 10, "the preempted goal to end")
        assert g2["cancel_requested"], f"goal 2 ended without a cancel request: {describe()}"
        # the new task goes on: a goal of its own being driven, or it arrives without one
        spin_until(lambda: (nav2.active not in (None, g1, g2) and got["state"] == "moving")
                   or got["state"] in ("arrived", "failed"), 120, "the new task to go on")
        assert got["state"] != "failed", f"the new task failed: {describe()}"
        # 4. "Stop!" cancels the outstanding goal: the new task's, else (it arrived without one)
        # a goal of the printer task asked for again
        if got["state"] == "moving" and nav2.active is not None:
            g3 = nav2.active
        else:
            seen = list(nav2.goals)
            say(PRINTER, lambda: got["state"] not in ("arrived", "failed", "stopped"))
            spin_until(lambda: nav2.active is not None and all(nav2.active is not g for g in seen)
                       and got["state"] == "moving", 120, "a goal of the printer task being driven")
            g3 = nav2.active
        say("Stop!", lambda: got["state"] == "stopped")
        spin_until(lambda: g3["end"] is not None, 10, "the stopped task's goal to end")
        assert g3["cancel_requested"], f"goal 3 ended without a cancel request: {describe()}"
        n_stop = len(nav2.goals)
        drive(lambda: len(nav2.goals) > n_stop, 3.0)  # a few seconds more: no new goal
        assert len(nav2.goals) == n_stop, f"a goal after Stop!: {describe()}"
        assert got["state"] == "stopped", f"not stopped: {describe()}"
    finally:
        for n in ("navigator", "gate", "sim"):
            p = procs[n]
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        for n, p in procs.items():
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
        for g in nav2.goals:  # release blocked execute callbacks
            g["done"].set()
        if nav2.server is not None:
            nav2.server.destroy()
        executor.shutdown(timeout_sec=2)
        node.destroy_node()
        rclpy.shutdown()
    with open(summary) as f:
        s = json.load(f)
    assert s.get("collisions") == 0, f"collisions {s.get('collisions')}: {describe()}"
    fbs = [g["feedback"] for g in nav2.goals]
    print(f"nav2: OK {len(nav2.goals)} goals in {g1['frame']!r} "
          f"({[g['end'] for g in nav2.goals]}), feedback {fbs}, first goal "
          f"({g1['x']:.2f}, {g1['y']:.2f}), collisions 0, sim {s.get('sim_time_s')} s, "
          f"wall {time.monotonic() - t0:.0f} s, {describe()}")


if __name__ == "__main__":
    main(*sys.argv[1:6])
