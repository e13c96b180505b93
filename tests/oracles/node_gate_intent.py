"""rclpy + Cyclone oracle: the navigator's iceoryx2 intent through `collision_gate` live on DDS.

usage: node_gate_intent.py GATE_BINARY PEER_BINARY PARAMS_FILE
The gate runs with `-p navigator_intent_service:=<a per-run service>`; PEER_BINARY
(`collision_gate_peer intents ...`) is the navigator stand-in sending ste_vln::NavigatorIntent over
iceoryx2. rclpy publishes clear scans and /cmd_vel_nav (0.08 m/s) at 10 Hz and reads /cmd_vel,
Cyclone reads /collision_gate/state.
1. intents (0.15 m/s, 0.05 rad/s) at 20 Hz: /cmd_vel follows the intent, not /cmd_vel_nav
   (navigator priority), gated (ramped by the acceleration limit, then exact);
2. `kill -9` of the sender: /cmd_vel zero within navigator_timeout + one control period, state
   FAULT `navigator_dead`;
3. a new sender with heartbeats only: the navigator is alive again, /cmd_vel_nav passes;
4. it stops sending but stays alive: zero within navigator_timeout + one control period of its
   last heartbeat (and not long before), state FAULT `navigator_silent`.
"""
import os
import signal
import subprocess
import sys
import threading
import time

sys.path.insert(0, os.path.dirname(__file__))
from node_gate_common import FAULT, Watch, first_after, fmt, is_zero, stop_gate  # noqa: E402

NAV_TIMEOUT, CONTROL_PERIOD = 0.5, 0.05  # params/leo.yaml
SLACK = 0.05  # the oracle's own scheduling (Python, rclpy spin loop) on a loaded host
NAV_CMD = (0.08, 0.0)


def sender(peer, service, kind, n, period_ms):
    p = subprocess.Popen([peer, "intents", service, kind, str(n), str(period_ms), "0.15", "0.05"],
                         stdout=subprocess.PIPE, text=True)
    line = p.stdout.readline().strip()
    assert line == "READY", f"sender said {line!r}"
    done = {}

    def wait_done():
        for l in p.stdout:
            if l.strip() == "DONE":
                done["t"] = time.monotonic()

    threading.Thread(target=wait_done, daemon=True).start()
    return p, done


def main():
    gate, peer, params = sys.argv[1], sys.argv[2], sys.argv[3]
    service = f"ste_vln_test/gate_intent/{os.getpid()}"
    w = Watch("gate_intent_oracle")
    g = subprocess.Popen([gate, "--ros-args", "--params-file", params,
                          "-p", f"navigator_intent_service:={service}"], stderr=sys.stderr)
    procs = [g]
    ok = False
    try:
        # the gate passes /cmd_vel_nav before any navigator exists
        _, up = w.drive(30, cmd=NAV_CMD, until=lambda w: w.cmd and abs(w.cmd[-1][1].linear.x - 0.08) < 1e-9)
        assert up, f"no /cmd_vel_nav pass-through (last {fmt(w.cmd[-1][1]) if w.cmd else None})"

        # 1. intents
        nav, _ = sender(peer, service, "velocity", 0, 50)
        procs.append(nav)
        t1 = time.monotonic()

        def following(w):
            return w.cmd and w.cmd[-1][0] > t1 and abs(w.cmd[-1][1].linear.x - 0.15) < 1e-9 \
                and abs(w.cmd[-1][1].angular.z - 0.05) < 1e-9

        _, up = w.drive(15, cmd=NAV_CMD, until=following)
        assert up, f"/cmd_vel does not follow the intent (last {fmt(w.cmd[-1][1])})"
        ramp = [m.linear.x for t, m in w.cmd if t > t1]
        assert all(x <= 0.15 + 1e-9 for x in ramp), "beyond the intent"
        st = [s for t, s in w.state if t > w.cmd[-1][0] - 0.2]
        assert st and abs(st[-1].cmd_vel_in.linear.x - 0.15) < 1e-9, \
            f"state's cmd_vel_in is not the intent: {[fmt(s.cmd_vel_in) for s in st[-3:]]}"
        w.drive(0.5, cmd=NAV_CMD)
        print(f"ok intent passes gated: {fmt(w.cmd[-1][1])} (cmd_vel_nav {NAV_CMD} ignored, "
              f"{len(ramp)} outputs while ramping)", flush=True)

        # 2. kill -9
        nav.send_signal(signal.SIGKILL)
        t_kill = time.monotonic()
        nav.wait()
        w.drive(NAV_TIMEOUT + 0.5, cmd=NAV_CMD)
        z = first_after(w.cmd, t_kill, is_zero)
        assert z, "no zero /cmd_vel after kill -9 of the navigator"
        dz = z[0] - t_kill
        limit = NAV_TIMEOUT + CONTROL_PERIOD
        assert dz <= limit + SLACK, f"zero {dz:.3f} s after kill -9 (> {limit} s)"
        st = first_after(w.state, t_kill, lambda s: s.action == FAULT)
        assert st and st[1].reason.startswith("navigator_dead"), \
            f"state after kill -9: {[(s.action, s.reason) for _, s in w.state[-5:]]}"
        later = [m for t, m in w.cmd if t > z[0]]
        assert later and all(is_zero(m) for m in later), "motion after the navigator died"
        print(f"ok kill -9: zero {dz * 1e3:.0f} ms after (≤ {limit} s), state `{st[1].reason}`", flush=True)

        # 3. a new navigator, heartbeats only (alive, no motion of its own)
        hb, done = sender(peer, service, "heartbeat", 50, 50)
        procs.append(hb)
        t3 = time.monotonic()
        _, up = w.drive(10, cmd=NAV_CMD, until=lambda w: w.cmd and w.cmd[-1][0] > t3
                        and abs(w.cmd[-1][1].linear.x - 0.08) < 1e-9)
        assert up, f"/cmd_vel_nav does not pass with a live navigator (last {fmt(w.cmd[-1][1])}, " \
            f"state {[s.reason for _, s in w.state[-3:]]})"
        print(f"ok heartbeat: navigator alive again, /cmd_vel_nav passes {fmt(w.cmd[-1][1])}", flush=True)

        # 4. silence
        _, up = w.drive(10, cmd=NAV_CMD, until=lambda w: "t" in done)
        assert up, "heartbeat sender never finished"
        t_done = done["t"]
        w.drive(NAV_TIMEOUT + 0.6, cmd=NAV_CMD)
        z = first_after(w.cmd, t_done, is_zero)
        assert z, "no zero /cmd_vel after the navigator went silent"
        dz = z[0] - t_done
        assert NAV_TIMEOUT - 0.2 <= dz <= limit + SLACK, \
            f"silent navigator: zero {dz:.3f} s after DONE (expected ≤ {limit} s, not long before {NAV_TIMEOUT})"
        st = first_after(w.state, t_done, lambda s: s.action == FAULT)
        assert st and st[1].reason.startswith("navigator_silent"), \
            f"state after silence: {[(s.action, s.reason) for _, s in w.state[-5:]]}"
        later = [m for t, m in w.cmd if t > z[0]]
        assert later and all(is_zero(m) for m in later), "motion while the navigator is silent"
        print(f"ok silent: zero {dz:.3f} s after DONE (its last heartbeat ≈ 50 ms before; ≤ {limit} s), state `{st[1].reason}`",
              flush=True)
        ok = True
    finally:
        for p in procs[1:]:
            if p.poll() is None:
                p.kill()
                p.wait()
        stop_gate(g)
        w.close()
    assert g.returncode == 0, f"gate exit status {g.returncode}"
    if ok:
        print("PASS", flush=True)


if __name__ == "__main__":
    main()
