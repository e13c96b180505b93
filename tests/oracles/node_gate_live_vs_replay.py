"""Live half of the live-vs-replay equality test (nodes/collision_gate/tests/live_vs_replay.rs),
run inside the test's private network namespace.

usage: node_gate_live_vs_replay.py GATE PARAMS BAG_BINARY BAG RATE CLOCK_HZ

1. A Cyclone DDS reader of /collision_gate/state (reliable, keep all), typed from GateState.msg
   (node_gate_common.GateState): independent of the Rust DDS stack that publishes it.
2. `GATE --ros-args --params-file PARAMS -p use_sim_time:=true -p navigator_intent_service:=''`.
3. `BAG_BINARY play BAG --clock CLOCK_HZ --clock-topics-all --rate RATE --delay 1
   --disable-keyboard-controls`: the bag over DDS with /clock (also each message's log time just
   before the message), into the live gate (the player's writers are matched during the delay).
4. When the player has finished: every state read, then SIGTERM to the gate.

stdout, one line per state in arrival order:
  STATE <header.stamp ns> <action> <reason code> <cmd_vel_in.linear.x> <cmd_vel_in.angular.z> <age of cmd_vel_in>
(the reason code is the reason up to its first `:`, `clear` when empty; the age is `inf` when the
gate has no command yet), then the player's summary as `PLAY <line>`.
"""
import math
import os
import subprocess
import sys
import time

sys.path.insert(0, os.path.dirname(__file__))
from cyclonedds.core import Policy, Qos  # noqa: E402
from cyclonedds.domain import DomainParticipant  # noqa: E402
from cyclonedds.sub import DataReader  # noqa: E402
from cyclonedds.topic import Topic  # noqa: E402
from cyclonedds.util import duration  # noqa: E402

from node_gate_common import GateState, stop_gate  # noqa: E402


def main():
    gate, params, bag_bin, bag, rate, clock_hz = sys.argv[1:7]
    dp = DomainParticipant(int(os.environ.get("ROS_DOMAIN_ID", "0")))
    topic = Topic(dp, "rt/collision_gate/state", GateState)
    reader = DataReader(dp, topic, qos=Qos(Policy.Reliability.Reliable(duration(seconds=1)),
                                           Policy.History.KeepAll))
    states = []

    def drain():
        for s in reader.take(N=500):
            if isinstance(s, GateState):
                states.append(s)

    g = subprocess.Popen([gate, "--ros-args", "--params-file", params, "-p", "use_sim_time:=true",
                          "-p", "navigator_intent_service:=''"], stderr=sys.stderr)
    try:
        # the gate's participant, subscriptions and state writer come up and are discovered
        end = time.monotonic() + 2.0
        while time.monotonic() < end:
            drain()
            time.sleep(0.01)
        assert g.poll() is None, f"the gate exited early ({g.returncode})"
        play = subprocess.Popen([bag_bin, "play", bag, "--clock", clock_hz, "--clock-topics-all", "--rate", rate,
                                 "--delay", "1", "--disable-keyboard-controls"],
                                stdout=subprocess.PIPE, stderr=sys.stderr, text=True)
        while play.poll() is None:
            drain()
            time.sleep(0.005)
        summary = play.stdout.read().strip()
        assert play.returncode == 0, f"bag play failed ({play.returncode}): {summary}"
        # the last states in flight
        end = time.monotonic() + 1.0
        while time.monotonic() < end:
            drain()
            time.sleep(0.01)
    finally:
        stop_gate(g)
    for s in states:
        stamp = s.header.stamp.sec * 1_000_000_000 + s.header.stamp.nanosec
        reason = s.reason.split(":")[0] if s.reason else "clear"
        age = dict(zip(s.source_names, s.source_ages)).get("cmd_vel_in", math.inf)
        print(f"STATE {stamp} {s.action} {reason} {s.cmd_vel_in.linear.x!r} "
              f"{s.cmd_vel_in.angular.z!r} {age!r}")
    print(f"PLAY {summary}", flush=True)


if __name__ == "__main__":
    main()
