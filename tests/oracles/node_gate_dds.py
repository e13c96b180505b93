"""rclpy + Cyclone oracle: `collision_gate --ros-args --params-file P` live on DDS (inside a netns).

usage: node_gate_dds.py GATE_BINARY PARAMS_FILE
rclpy publishes /scan best effort at 10 Hz and /cmd_vel_nav (0.2 m/s) and reads /cmd_vel and
/diagnostics; Cyclone reads /collision_gate/state (ste_vln_msgs/GateState declared from its .msg).
1. clear room: the gated /cmd_vel reaches 0.2 m/s;
2. an obstacle appears 0.08 m in front of the padded footprint (outside it, inside the braking
   distance 0.12 m at 0.2 m/s): the first zero /cmd_vel arrives within 0.1 s (one scan period) of
   publishing the first scan that contains it; afterwards every command can brake before contact
   (the gate's approach band may let it creep) and no state is a plain pass; state STOP /
   `collision` with the obstacle outside the footprint; /diagnostics WARN `collision`, action=stop;
3. the obstacle goes: motion resumes;
4. scans stop: zero within source_timeout (0.8 s) + one control period (0.05 s), republished at the
   control rate; state FAULT / `scan_stale`, /diagnostics ERROR `scan_stale`.
"""
import os
import subprocess
import sys

sys.path.insert(0, os.path.dirname(__file__))
from node_gate_common import (  # noqa: E402
    DIAG_ERROR, DIAG_WARN, FAULT, LASER_X, NONE, PADDED_FRONT, STOP, Watch, braking_need, first_after,
    fmt, is_zero, stop_gate,
)

SCAN_PERIOD = 0.1
SOURCE_TIMEOUT, CONTROL_PERIOD = 0.8, 0.05
# slack for the oracle's own scheduling (rclpy spin loop, Python timestamps) on a loaded host
SLACK = 0.03


def main():
    gate, params = sys.argv[1], sys.argv[2]
    w = Watch("gate_dds_oracle")
    p = subprocess.Popen([gate, "--ros-args", "--params-file", params,
                          "-p", "navigator_intent_service:=''"], stderr=sys.stderr)
    ok = False
    try:
        v = 0.2
        _, up = w.drive(30, cmd=(v, 0.0), until=lambda w: w.cmd and w.cmd[-1][1].linear.x >= v - 1e-9)
        assert up, f"no {v} m/s /cmd_vel with a clear scan (last {fmt(w.cmd[-1][1]) if w.cmd else None})"
        print(f"ok pass {fmt(w.cmd[-1][1])}", flush=True)

        # 2. obstacle ahead, outside the footprint but inside the braking distance
        rng = 0.195
        gap = LASER_X + rng - PADDED_FRONT
        need = braking_need(v)
        assert 0.0 < gap < need, (gap, need)
        t_obst, _ = w.drive(0.001, obstacle_range=rng, cmd=(v, 0.0))
        w.drive(1.0, obstacle_range=rng, cmd=(v, 0.0))
        hit = first_after(w.cmd, t_obst, lambda m: m.linear.x == 0.0)
        assert hit, f"no zero /cmd_vel after the obstacle appeared ({[fmt(m) for _, m in w.cmd[-5:]]})"
        dt = hit[0] - t_obst
        assert dt <= SCAN_PERIOD, f"first zero {dt * 1e3:.1f} ms after the first obstacle scan (> {SCAN_PERIOD} s)"
        # After the stop the gate may let the robot creep (its smooth approach band at a speed that
        # can still brake): every later command must be able to stop before contact (oracle:
        # reaction distance + v^2 / 2a against the obstacle's gap), and none is a plain pass.
        after = [(t, m) for t, m in w.cmd if t > hit[0]]
        assert after, "no /cmd_vel after the stop"
        unsafe = [fmt(m) for _, m in after if braking_need(max(m.linear.x, 0.0)) > gap]
        assert not unsafe, f"commands after the stop that cannot brake before contact: {unsafe[:5]}"
        vmax = max(m.linear.x for _, m in after)
        passed = [s.reason for t, s in w.state if t > hit[0] and s.action == NONE]
        assert not passed, f"states after the stop that are a plain pass: {passed[:5]}"
        print(f"ok stop within {dt * 1e3:.1f} ms of the first obstacle scan (gap {gap:.3f} m < braking {need:.3f} m); "
              f"{len(after)} commands after, max {vmax:.3f} m/s (brakes in {braking_need(vmax):.3f} m)", flush=True)
        st = first_after(w.state, t_obst, lambda s: s.action == STOP)
        assert st, f"no STOP state after the obstacle ({[(s.action, s.reason) for _, s in w.state[-5:]]})"
        s = st[1]
        assert s.reason.startswith("collision"), s.reason
        assert s.nearest_obstacle_distance > 0.02, \
            f"obstacle should be outside the padded footprint: {s.nearest_obstacle_distance}"
        assert abs(s.cmd_vel_in.linear.x - v) < 1e-9 and s.cmd_vel_out.linear.x == 0.0, s
        assert s.time_to_collision < need / v, s.time_to_collision
        print(f"ok state STOP `{s.reason}` nearest {s.nearest_obstacle_distance:.3f} m "
              f"ttc {s.time_to_collision:.3f} s", flush=True)
        d = first_after(w.diag, t_obst, lambda d: d.level == DIAG_WARN and d.message.startswith("collision"))
        assert d, f"no WARN collision diagnostic ({[(x.level, x.message) for _, x in w.diag[-5:]]})"
        kv = {k.key: k.value for k in d[1].values}
        assert kv.get("action") == "stop" and kv.get("reason") == "collision", kv
        print(f"ok diagnostics WARN `{d[1].message}` {kv}", flush=True)

        # 3. obstacle gone: motion resumes
        w.drive(0.001, cmd=(v, 0.0))
        _, resumed = w.drive(10, cmd=(v, 0.0), until=lambda w: w.cmd and w.cmd[-1][1].linear.x > 0.05)
        assert resumed, "motion did not resume after the obstacle went"
        print(f"ok resume {fmt(w.cmd[-1][1])}", flush=True)

        # 4. scans stop, the command keeps coming: stale scan
        t_last, _ = w.drive(0.001, cmd=(v, 0.0))
        w.drive(SOURCE_TIMEOUT + 1.0, cmd=(v, 0.0), scans=False)
        z = first_after(w.cmd, t_last, is_zero)
        assert z, "no zero /cmd_vel after the scans stopped"
        dz = z[0] - t_last
        limit = SOURCE_TIMEOUT + CONTROL_PERIOD
        assert SOURCE_TIMEOUT - SLACK <= dz <= limit + SLACK, \
            f"stale-scan zero {dz:.3f} s after the last scan (expected ≤ {limit} s, not before {SOURCE_TIMEOUT})"
        zeros = [m for t, m in w.cmd if z[0] <= t <= z[0] + 0.5]
        assert len(zeros) >= 8 and all(is_zero(m) for m in zeros), \
            f"zero not republished at the control rate: {len(zeros)} in 0.5 s"
        st = first_after(w.state, t_last, lambda s: s.action == FAULT)
        assert st and st[1].reason.startswith("scan_stale"), st
        d = first_after(w.diag, t_last, lambda d: d.level == DIAG_ERROR)
        assert d and d[1].message.startswith("scan_stale"), d
        print(f"ok stale scan: zero {dz:.3f} s after the last scan (≤ {limit:.2f} s), {len(zeros)} zeros in 0.5 s; "
              f"state `{st[1].reason}`; diagnostics ERROR", flush=True)
        ok = True
    finally:
        stop_gate(p)
        w.close()
    if ok:
        print("PASS", flush=True)


if __name__ == "__main__":
    main()
