"""End to end, live: `sim run` + `collision_gate` + `navigator`, and a real rclpy client.

usage: e2e_sim.py SIM_BIN GATE_BIN NAV_BIN ROOT OUT_DIR MODE
MODE: `topic`   -- "I am thirsty, find the water for me" on /instruction;
      `preempt` -- "find the printer" first, then the thirsty instruction mid-way (it preempts),
                   then, once it has arrived, "stop" (state stopped, zero intent);
      `action`  -- the thirsty instruction as a goal of the navigator's `navigate_instruction`
                   action server (ste_vln_msgs/action/NavigateInstruction, from the rclpy package
                   tests/oracles/build_interfaces.py makes), through a real rclpy ActionClient:
                   the goal is accepted, feedback (state, step, distance_to_goal, top_event)
                   arrives, and the result is SUCCEEDED with success=true. Before it, a
                   "take me to the printer" goal is cancelled by the client once its feedback
                   comes (the cancel response lists it, its result is CANCELED).

Run inside the test's private network namespace. All three of our processes run on simulated time
(`/clock` from `sim run`), as they would against a robot bag or Gazebo. The client reads the
navigator's state from /diagnostics (ste_vln_msgs has no rclpy package) and the true pose from
/sim/ground_truth. Success: the navigator says `arrived`, the robot's centre is within 1.0 m of the
water dispenser (the simulator's success rule) inside the pantry, and the simulator counted no
collision. Prints `e2e: OK ...` and exits 0, else an AssertionError names what went wrong.
"""
import json
import math
import os
import signal
import subprocess
import sys
import time

import rclpy

import stack
from rclpy.qos import QoSProfile, ReliabilityPolicy

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from std_msgs.msg import String

RELIABLE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
WATER = (14.0, 0.35)           # nodes/sim/worlds/office.yaml
PANTRY = ((13.0, 0.0), (20.0, 5.0))
START = os.environ.get("E2E_START", "15.0,3.8,-1.5708")  # in the pantry, 3.5 m from the water dispenser
THIRSTY = "I am thirsty, find the water for me"
FINAL = ("arrived", "failed", "stopped")


def proc_usage(pid):
    """`cpu X s, peak RSS Y MiB` of a running process (Linux /proc), or why not."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
        ticks = os.sysconf("SC_CLK_TCK")
        cpu = (int(fields[11]) + int(fields[12])) / ticks  # utime + stime
        with open(f"/proc/{pid}/status") as f:
            hwm = next(int(l.split()[1]) for l in f if l.startswith("VmHWM:"))
        return f"cpu {cpu:.1f} s, peak RSS {hwm / 1024:.0f} MiB"
    except (OSError, StopIteration, ValueError, IndexError) as e:
        return f"usage unknown ({e})"


def main(sim_bin, gate_bin, nav_bin, root, out, mode):
    rate = os.environ.get("E2E_RATE", "1.0")
    wall_budget = float(os.environ.get("E2E_WALL_S", "420"))
    procs, summary = stack.start(sim_bin, gate_bin, nav_bin, root, out, START, rate=rate)
    rclpy.init(args=[])
    node = rclpy.create_node("e2e_client")
    got = {"state": None, "states": [], "message": "", "pose": None}

    def diag(m):
        for s in m.status:
            if s.name != "navigator":
                continue
            for kv in s.values:
                if kv.key == "state":
                    got["state"] = kv.value
                    got["message"] = s.message
                    if not got["states"] or got["states"][-1] != kv.value:
                        got["states"].append(kv.value)

    def pose(m):
        got["pose"] = (m.pose.position.x, m.pose.position.y)

    node.create_subscription(DiagnosticArray, "/diagnostics", diag, RELIABLE)
    node.create_subscription(PoseStamped, "/sim/ground_truth", pose, RELIABLE)
    instr = node.create_publisher(String, "/instruction", RELIABLE)
    t0 = time.monotonic()

    def alive():
        for n, p in procs.items():
            assert p.poll() is None, f"{n} exited early ({p.returncode}); see {out}/{n}.log"

    def spin_until(pred, timeout, what):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)
            alive()
            if pred():
                return
        raise AssertionError(f"timed out waiting for {what}; states {got['states']}, "
                             f"last message {got['message']!r}, pose {got['pose']}")

    def say(text, until):
        # reliable, but the navigator may not have matched the writer yet: repeat until it reacts
        end = time.monotonic() + 60
        while time.monotonic() < end:
            instr.publish(String(data=text))
            for _ in range(20):
                rclpy.spin_once(node, timeout_sec=0.05)
                if until():
                    return
            alive()
        raise AssertionError(f"the navigator did not react to {text!r}: states {got['states']}")

    action = {"feedback": [], "result": None, "status": None}
    if mode == "action":
        from action_msgs.msg import GoalStatus
        from rclpy.action import ActionClient
        from ste_vln_msgs.action import NavigateInstruction
        client = ActionClient(node, NavigateInstruction, "/navigate_instruction")

    try:
        spin_until(lambda: got["state"] == "idle" and got["pose"] is not None, 120,
                   "the navigator idle and the simulator's ground truth")
        if mode == "action":
            spin_until(client.server_is_ready, 60, "the navigate_instruction action server")

            # a goal cancelled by the client: CANCELING in the cancel response, then CANCELED
            fb0 = []
            sent = client.send_goal_async(
                NavigateInstruction.Goal(instruction="take me to the printer"),
                feedback_callback=lambda m: fb0.append(m.feedback.state))
            spin_until(sent.done, 30, "the first goal's response")
            first = sent.result()
            assert first.accepted, "the navigator rejected the first goal"
            spin_until(lambda: fb0, 30, "feedback of the first goal")
            cancel = first.cancel_goal_async()
            spin_until(cancel.done, 30, "the cancel response")
            canceling = [bytes(g.goal_id.uuid) for g in cancel.result().goals_canceling]
            assert canceling == [bytes(first.goal_id.uuid)], \
                f"cancel response {cancel.result()} for goal {first.goal_id}"
            res0 = first.get_result_async()
            spin_until(res0.done, 30, "the cancelled goal's result")
            action["cancelled"] = (res0.result().status, res0.result().result)
            assert res0.result().status == GoalStatus.STATUS_CANCELED and \
                not res0.result().result.success, f"cancelled goal: {action['cancelled']}"
            spin_until(lambda: got["state"] == "stopped", 10, "stopped after the cancel")

            def feedback(m):
                f = m.feedback
                action["feedback"].append((f.state, f.step, f.distance_to_goal, f.top_event))

            sent = client.send_goal_async(NavigateInstruction.Goal(instruction=THIRSTY),
                                          feedback_callback=feedback)
            spin_until(sent.done, 30, "the goal response")
            handle = sent.result()
            assert handle.accepted, "the navigator rejected the goal"
            result = handle.get_result_async()
            left = wall_budget - (time.monotonic() - t0)
            spin_until(result.done, left, "the action result")
            action["status"] = result.result().status
            action["result"] = result.result().result
        elif mode == "preempt":
            say("I need to print something, take me to the printer",
                lambda: got["state"] not in (None, "idle"))
            spin_until(lambda: got["state"] == "moving", 120, "the printer task moving")
            got["states"].clear()
            say(THIRSTY, lambda: "preempted" in got["message"] or "retrieving" in got["states"])
        else:
            say(THIRSTY, lambda: got["state"] not in (None, "idle"))
        left = wall_budget - (time.monotonic() - t0)
        spin_until(lambda: got["state"] in FINAL, left, "a final state")
        final_state, final_msg = got["state"], got["message"]
        # let the base settle, then read where it is
        spin_until(lambda: True, 0.1, "")
        time.sleep(1.0)
        for _ in range(20):
            rclpy.spin_once(node, timeout_sec=0.05)
        x, y = got["pose"]
        if mode == "preempt" and final_state == "arrived":
            say("Stop!", lambda: got["state"] == "stopped")
    finally:
        # the busy navigator's cost, for BENCHMARKS.md: CPU seconds (user + system) and peak
        # resident memory over the whole run, read from /proc before it stops
        usage = proc_usage(procs["navigator"].pid)
        for n in ("navigator", "gate", "sim"):
            p = procs[n]
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        for n, p in procs.items():
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
        node.destroy_node()
        rclpy.shutdown()
    with open(summary) as f:
        s = json.load(f)
    d = math.hypot(x - WATER[0], y - WATER[1])
    in_pantry = PANTRY[0][0] <= x <= PANTRY[1][0] and PANTRY[0][1] <= y <= PANTRY[1][1]
    report = (f"state {final_state} ({final_msg!r}), stop at ({x:.2f}, {y:.2f}), {d:.2f} m from the "
              f"water dispenser, collisions {s.get('collisions')}, sim {s.get('sim_time_s')} s, "
              f"wall {time.monotonic() - t0:.0f} s, states {got['states']}; navigator {usage}")
    assert final_state == "arrived", "not arrived: " + report
    assert s.get("collisions") == 0, "collisions: " + report
    assert in_pantry and d <= 1.0, "not at the water dispenser: " + report
    if mode == "action":
        from ste_vln_msgs.msg import NavigatorStatus
        fb, r = action["feedback"], action["result"]
        assert action["status"] == GoalStatus.STATUS_SUCCEEDED, \
            f"goal status {action['status']} (result {r}): " + report
        assert r.success and r.reason.startswith("arrived"), f"result {r}: " + report
        assert fb, "no feedback: " + report
        codes = {f[0] for f in fb}
        assert NavigatorStatus.MOVING in codes, f"feedback states {sorted(codes)}: " + report
        assert any(math.isfinite(f[2]) and f[2] > 0.0 for f in fb), \
            "no feedback with a distance_to_goal: " + report
        assert any(f[3] for f in fb), "no feedback with a top_event: " + report
        top = next(f[3] for f in fb if f[3])
        report += (f"; action: cancelled goal {action['cancelled'][1].reason!r}, result "
                   f"{r.reason!r}, {len(fb)} feedback messages, states {sorted(codes)}, "
                   f"last step {fb[-1][1]}, top event {top!r}")
    print("e2e: OK " + report)


if __name__ == "__main__":
    main(*sys.argv[1:7])
