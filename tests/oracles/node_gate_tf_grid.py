"""rclpy oracle: the live gate's `/collision_gate/grid` and its laser pose from `/tf_static`.

usage: node_gate_tf_grid.py GATE_BINARY PARAMS_FILE
1. rclpy publishes /scan (a room at 2.5 m) and /cmd_vel_nav for 1.5 s, then subscribes to
   /collision_gate/grid *late*, reliable + transient local, depth 1, as Nav2's rviz config does for
   costmaps: the latest grid arrives at once (a volatile publisher would never match), in `odom`,
   6 m x 6 m at 5 cm, with the room's wall ahead occupied and the floor before it free;
2. an obstacle at laser range 0.195 m: with the laser at x = 0.285 (params) it is 0.078 m in front
   of the padded footprint, inside the braking distance: /cmd_vel goes to zero;
3. /tf_static (transient local; written with Cyclone DDS from tf2_msgs' .msg definitions, as rclpy
   has no tf2_msgs package on PyPI) puts the laser 0.2 m further forward: the same scan now puts
   the obstacle 0.278 m ahead, beyond the braking distance: the robot moves faster than it could
   before, and the next grid has the obstacle's cell 0.2 m further out.
"""
import math
import os
import subprocess
import sys
import time

sys.path.insert(0, os.path.dirname(__file__))
from node_gate_common import LASER_X, PADDED_FRONT, Watch, braking_need, first_after, fmt, stop_gate  # noqa: E402
from cyclonedds.core import Policy, Qos  # noqa: E402
from cyclonedds.pub import DataWriter  # noqa: E402
from cyclonedds.topic import Topic  # noqa: E402
from cyclonedds.util import duration  # noqa: E402
from nav_msgs.msg import OccupancyGrid  # noqa: E402
from node_cyclone import Header, Quaternion, TFMessage, Time, Transform, TransformStamped, Vector3  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


def cell(g, x, y):
    i = math.floor((x - g.info.origin.position.x) / g.info.resolution)
    j = math.floor((y - g.info.origin.position.y) / g.info.resolution)
    assert 0 <= i < g.info.width and 0 <= j < g.info.height, (x, y)
    return g.data[j * g.info.width + i]


def main():
    gate, params = sys.argv[1], sys.argv[2]
    w = Watch("gate_tf_grid_oracle")
    p = subprocess.Popen([gate, "--ros-args", "--params-file", params,
                          "-p", "navigator_intent_service:=''", "-p", "grid_publish_period:=0.5"],
                         stderr=sys.stderr)
    ok = False
    try:
        v = 0.2
        _, up = w.drive(30, cmd=(v, 0.0), until=lambda w: w.cmd and w.cmd[-1][1].linear.x >= v - 1e-9)
        assert up, "no 0.2 m/s /cmd_vel with a clear scan"
        w.drive(1.5, cmd=(v, 0.0))  # several grids are published before anyone listens

        # 1. a late, transient-local subscriber gets the latest grid
        grids = []
        t_sub = time.monotonic()
        w.node.create_subscription(OccupancyGrid, "/collision_gate/grid",
                                   lambda m: grids.append((time.monotonic(), m)), LATCHED)
        w.drive(3.0, cmd=(v, 0.0), until=lambda w: grids)
        assert grids, "no /collision_gate/grid for a late transient-local subscriber"
        w.drive(0.2, cmd=(v, 0.0))  # the writer's history arrives as one burst
        burst = [m for t, m in grids if t - grids[0][0] < 0.1]
        # a late reader gets the writer's kept history (at most 65 after RustDDS's 6 s cleaning,
        # plus what came since; here the gate has run a few seconds); the newest is what RViz shows
        assert len(burst) <= 65 + 6.0 / 0.5, f"{len(burst)} grids from the writer's history"
        g = burst[-1]
        stamps = [(m.header.stamp.sec, m.header.stamp.nanosec) for m in burst]
        assert stamps == sorted(stamps), stamps
        assert g.header.frame_id == "odom", g.header.frame_id
        assert (g.info.width, g.info.height) == (120, 120), (g.info.width, g.info.height)
        assert abs(g.info.resolution - 0.05) < 1e-6, g.info.resolution
        # no odometry: the robot stays at the odom origin; the room's wall straight ahead is at
        # LASER_X + 2.5 m, the floor at half that distance is free
        wall, floor = cell(g, LASER_X + 2.5 + 0.01, 0.0), cell(g, LASER_X + 1.25, 0.0)
        assert (wall, floor) == (100, 0), (wall, floor)
        print(f"ok late grid in {grids[0][0] - t_sub:.3f} s ({len(burst)} from history): "
              f"{g.info.width}x{g.info.height} at "
              f"{g.info.resolution:.2f} m in `{g.header.frame_id}`, wall occupied, floor free", flush=True)

        # 2. obstacle inside the braking distance with the parameters' laser pose
        rng = 0.195
        gap = LASER_X + rng - PADDED_FRONT
        assert 0.0 < gap < braking_need(v), gap
        t_obst, _ = w.drive(0.001, obstacle_range=rng, cmd=(v, 0.0))
        w.drive(1.0, obstacle_range=rng, cmd=(v, 0.0))
        hit = first_after(w.cmd, t_obst, lambda m: m.linear.x == 0.0)
        assert hit, f"no stop for the obstacle ({[fmt(m) for _, m in w.cmd[-5:]]})"
        # the gate may let the robot creep at a speed that can brake within the gap
        vmax_before = max(m.linear.x for t, m in w.cmd if t > hit[0])
        assert braking_need(vmax_before) <= gap, vmax_before
        print(f"ok stop with the laser at x = {LASER_X} (gap {gap:.3f} m), then at most "
              f"{vmax_before:.3f} m/s", flush=True)

        # 3. /tf_static moves the laser 0.2 m forward
        shift = 0.2
        latched = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.Durability.TransientLocal,
                      Policy.History.KeepLast(1))
        tf = TFMessage(transforms=[TransformStamped(
            header=Header(stamp=Time(sec=0, nanosec=0), frame_id="base_footprint"),
            child_frame_id="laser_frame",
            transform=Transform(translation=Vector3(x=LASER_X + shift, y=0.0, z=0.23),
                                rotation=Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)))])
        tf_writer = DataWriter(w.dp, Topic(w.dp, "rt/tf_static", TFMessage, qos=latched), qos=latched)
        tf_writer.write(tf)
        gap2 = gap + shift
        assert braking_need(v) < gap2, gap2
        t_tf = time.monotonic()
        _, moved = w.drive(5.0, obstacle_range=rng, cmd=(v, 0.0),
                           until=lambda w: w.cmd and w.cmd[-1][1].linear.x > vmax_before + 0.02)
        assert moved, f"the /tf_static laser pose did not move the obstacle out of the braking distance " \
                      f"({[fmt(m) for _, m in w.cmd[-5:]]})"
        n = len(grids)
        w.drive(3.0, obstacle_range=rng, cmd=(v, 0.0), until=lambda w: len(grids) > n + 1)
        g = grids[-1][1]
        near, far = LASER_X + rng + 0.01, LASER_X + shift + rng + 0.01
        assert (cell(g, near, 0.0), cell(g, far, 0.0)) == (0, 100), (cell(g, near, 0.0), cell(g, far, 0.0))
        print(f"ok /tf_static laser at x = {LASER_X + shift}: moving again {fmt(w.cmd[-1][1])} "
              f"{time.monotonic() - t_tf:.2f} s later (gap {gap2:.3f} m > braking {braking_need(v):.3f} m); "
              f"the grid's obstacle moved {shift} m out", flush=True)
        ok = True
    finally:
        stop_gate(p)
        w.close()
    if ok:
        print("PASS", flush=True)


if __name__ == "__main__":
    main()
