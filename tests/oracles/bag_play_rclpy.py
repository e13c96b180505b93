"""rclpy oracle for `bag play` (run inside the test's private network namespace).

usage: bag_play_rclpy.py CASE BAG_BINARY WORK_DIR
  timing     `rosbags` writes a bag (LaserScan best effort with irregular spacing, a String
             topic reliable + transient local); `bag play --clock 50` publishes it to rclpy
             subscribers: every message arrives with the bag's bytes, the arrival times follow the
             log-time spacing (median error <= 5 ms measured in Python, which includes DDS and
             rclpy's executor; p99 printed), the publishers offer the recorded QoS, /clock follows the bag's
             time; then
             `--rate 2 --topics /scan --remap /scan:=/scan2` takes half the time on /scan2.
  roundtrip  rclpy publishes; `bag record` makes bag A; `bag play A` while `bag record` makes
             bag B: same topics, types, counts and byte-identical payloads in order.
Exit 0 on success; an AssertionError names the first difference.
"""
import json
import os
import signal
import subprocess
import sys
import time

import rclpy
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy,
                       qos_profile_sensor_data)
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import LaserScan
from std_msgs.msg import String

SCAN, CHATTER = "/scan", "/chatter"
T0 = 1_700_000_000_000_000_000
LATCHED = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL, history=HistoryPolicy.KEEP_LAST)


def scan(i):
    m = LaserScan()
    m.header.frame_id = "laser_frame"
    m.header.stamp.sec = i
    m.ranges = [float(i % 50) * 0.1 + k * 0.001 for k in range(360)]
    m.range_max = 12.0
    return m


def write_bag(path):
    """Irregular spacing: 5, 10, 15, 20 ms cycling; 240 scans (~3 s), 30 strings."""
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore
    ts = get_typestore(Stores.ROS2_JAZZY)
    msgs = []
    t = T0
    for i in range(240):
        t += (5 + 5 * (i % 4)) * 1_000_000
        msgs.append((SCAN, t, serialize_message(scan(i))))
        if i % 8 == 0:
            s = String()
            s.data = f"message {i // 8}"
            msgs.append((CHATTER, t + 1000, serialize_message(s)))
    from rosbags.rosbag2.enums import StoragePlugin
    qos_be = make_qos(ts, "best_effort", "volatile")
    qos_tl = make_qos(ts, "reliable", "transient_local")
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        cs = w.add_connection(SCAN, "sensor_msgs/msg/LaserScan", typestore=ts, offered_qos_profiles=[qos_be])
        cc = w.add_connection(CHATTER, "std_msgs/msg/String", typestore=ts, offered_qos_profiles=[qos_tl])
        for topic, t, raw in msgs:
            w.write(cs if topic == SCAN else cc, t, raw)
    return msgs


def make_qos(ts, reliability, durability):
    from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness, QosReliability,
                                    QosTime)
    inf = QosTime(sec=9223372036, nsec=854775807)
    return Qos(history=QosHistory.KEEP_LAST, depth=10,
               reliability=QosReliability[reliability.upper()],
               durability=QosDurability[durability.upper()],
               deadline=inf, lifespan=inf, liveliness=QosLiveliness.AUTOMATIC,
               liveliness_lease_duration=inf, avoid_ros_namespace_conventions=False)


def p(vals, q):
    v = sorted(abs(x) for x in vals)
    return v[min(len(v) - 1, max(0, int(q * len(v) + 0.999999) - 1))]


def spin_until(node, proc, extra=1.0):
    while proc.poll() is None:
        rclpy.spin_once(node, timeout_sec=0.005)
    end = time.time() + extra
    while time.time() < end:
        rclpy.spin_once(node, timeout_sec=0.005)


def play(binary, *args):
    return subprocess.Popen([binary, "play", *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=dict(os.environ, RUST_LOG="warn"))


def case_timing(binary, work):
    bag = os.path.join(work, "in")
    msgs = write_bag(bag)
    rclpy.init(args=[])
    node = rclpy.create_node("play_oracle")
    got = {SCAN: [], CHATTER: [], "/scan2": []}
    clocks = []
    mk = lambda topic: (lambda raw: got[topic].append((time.monotonic_ns(), bytes(raw))))  # noqa: E731
    # Deep best-effort histories: a Python subscriber stalled by a loaded machine must not drop.
    deep_be = QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT)
    node.create_subscription(LaserScan, SCAN, mk(SCAN), deep_be, raw=True)
    node.create_subscription(String, CHATTER, mk(CHATTER), LATCHED, raw=True)
    node.create_subscription(LaserScan, "/scan2", mk("/scan2"), deep_be, raw=True)
    node.create_subscription(Clock, "/clock", lambda m: clocks.append(m.clock.sec * 10**9 + m.clock.nanosec),
                             qos_profile_sensor_data)
    proc = play(binary, bag, "--delay", "4", "--clock", "50", "--json")
    # While the player waits, check the QoS it offers.
    end = time.time() + 3.5
    infos = {}
    while time.time() < end:
        rclpy.spin_once(node, timeout_sec=0.02)
        for t in (SCAN, CHATTER):
            i = node.get_publishers_info_by_topic(t)
            if i:
                infos[t] = i[0].qos_profile
    assert SCAN in infos and CHATTER in infos, f"player's publishers not discovered: {infos}"
    assert infos[SCAN].reliability == ReliabilityPolicy.BEST_EFFORT, infos[SCAN]
    assert infos[CHATTER].reliability == ReliabilityPolicy.RELIABLE, infos[CHATTER]
    assert infos[CHATTER].durability == DurabilityPolicy.TRANSIENT_LOCAL, infos[CHATTER]
    spin_until(node, proc)
    out, err = proc.communicate()
    assert proc.returncode == 0, f"bag play exited {proc.returncode}: {err}"
    summary = json.loads(out.strip().splitlines()[-1])
    for topic in (SCAN, CHATTER):
        want = [raw for t, _, raw in msgs if t == topic]
        have = [raw for _, raw in got[topic]]
        if len(have) != len(want):
            missing = [k for k, w in enumerate(want) if w not in have]
            raise AssertionError(f"{topic}: {len(have)} of {len(want)} arrived; missing {missing[:20]}")
        for k, (h, w) in enumerate(zip(have, want)):
            # RustDDS pads a serialized payload to a multiple of 4 bytes without setting the
            # encapsulation's padding bits, so a reader sees up to 3 trailing zero bytes more.
            ok = h[:len(w)] == w and len(h) - len(w) < 4 and not any(h[len(w):])
            assert ok, f"{topic} message {k}: payload bytes differ from the bag's: {h.hex()} vs {w.hex()}"
    log = [lt for (tp, lt, _) in msgs if tp == SCAN]
    arr = [a for a, _ in got[SCAN]]
    errs = [((a - arr[0]) - (lt - log[0])) for a, lt in zip(arr, log)]
    med = sorted(errs)[len(errs) // 2]
    errs = [e - med for e in errs]
    p50, p99 = p(errs, 0.5) / 1e6, p(errs, 0.99) / 1e6
    print(f"arrival vs log-time spacing over {len(errs)} scans: p50 {p50:.3f} ms, p99 {p99:.3f} ms "
          f"(player's own: {summary['timing_error_ns']})")
    # Python's receive times include rclpy's executor, which a loaded machine stalls for tens of
    # ms: the median and the total span are asserted here; the player's own p99 (its publish vs
    # due time) is the figure in BENCHMARKS.md.
    assert p50 <= 5.0, f"arrival spacing median error {p50:.3f} ms > 5 ms"
    assert summary["played"] == len(msgs), summary
    span = (arr[-1] - arr[0]) / 1e9
    want_span = (log[-1] - log[0]) / 1e9
    assert abs(span - want_span) < 0.1, f"played over {span:.3f} s, bag spans {want_span:.3f} s"
    # /clock: the bag's time, advancing, at about 50 Hz.
    assert len(clocks) >= 0.5 * 50 * want_span, f"only {len(clocks)} /clock messages"
    assert all(b >= a for a, b in zip(clocks, clocks[1:])), "/clock went backwards"
    first = msgs[0][1]
    assert first - 50_000_000 <= clocks[0] <= first + 50_000_000, (clocks[0], first)
    assert clocks[-1] <= msgs[-1][1] + 100_000_000, (clocks[-1], msgs[-1][1])
    # Rate 2, one topic, remapped.
    got[SCAN].clear()
    got[CHATTER].clear()
    proc = play(binary, bag, "--delay", "1.5", "--rate", "2", "--topics", SCAN, "--remap", "/scan:=/scan2")
    spin_until(node, proc)
    assert proc.returncode == 0, proc.communicate()[1]
    arr2 = [a for a, _ in got["/scan2"]]
    assert len(arr2) == 240, f"{len(arr2)} of 240 on /scan2"
    assert not got[SCAN] and not got[CHATTER], "--topics/--remap: other topics were played"
    span2 = (arr2[-1] - arr2[0]) / 1e9
    assert abs(span2 - want_span / 2) < 0.1, f"--rate 2 played over {span2:.3f} s, want {want_span / 2:.3f}"
    print(f"rate 2: {span2:.3f} s for a {want_span:.3f} s bag; /clock {len(clocks)} messages")
    node.destroy_node()
    rclpy.shutdown()


def record(binary, out, *topics):
    return subprocess.Popen([binary, "record", *topics, "-o", out], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=dict(os.environ, RUST_LOG="warn"))


def stop(proc):
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, f"exited {proc.returncode}: {err}"


def payloads(path):
    from rosbags.rosbag2 import Reader
    out, types = {}, {}
    with Reader(path) as r:
        for c in r.connections:
            types[c.topic] = (c.msgtype, str(c.ext.offered_qos_profiles[0].reliability))
        for conn, _t, raw in r.messages():
            out.setdefault(conn.topic, []).append(bytes(raw))
    return out, types


def case_roundtrip(binary, work):
    a, b = os.path.join(work, "a"), os.path.join(work, "b")
    rclpy.init(args=[])
    node = rclpy.create_node("roundtrip_oracle")
    ps = node.create_publisher(LaserScan, SCAN, qos_profile_sensor_data)
    pc = node.create_publisher(String, CHATTER, QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
    rec = record(binary, a, SCAN, CHATTER)
    end = time.time() + 20
    while time.time() < end and not (ps.get_subscription_count() and pc.get_subscription_count()):
        rclpy.spin_once(node, timeout_sec=0.02)
    time.sleep(2.5)  # RustDDS's side of the match (bag_record_rclpy.py)
    for i in range(200):
        ps.publish(scan(i))
        if i % 10 == 0:
            s = String()
            s.data = f"round trip {i}"
            pc.publish(s)
        time.sleep(0.005)
    time.sleep(1.0)
    stop(rec)
    node.destroy_node()
    rclpy.shutdown()
    pa, ta = payloads(a)
    assert len(pa[SCAN]) == 200 and len(pa[CHATTER]) == 20, {k: len(v) for k, v in pa.items()}
    rec = record(binary, b, SCAN, CHATTER)
    pl = play(binary, a, "--delay", "3")
    out, err = pl.communicate(timeout=60)
    assert pl.returncode == 0, err
    time.sleep(1.0)
    stop(rec)
    pb, tb = payloads(b)
    for topic in (SCAN, CHATTER):
        assert len(pb.get(topic, [])) == len(pa[topic]), f"{topic}: {len(pb.get(topic, []))} of {len(pa[topic])}"
        assert pb[topic] == pa[topic], f"{topic}: payloads differ after record -> play -> record"
    assert ta == tb, f"types/QoS differ: {ta} vs {tb}"
    print(f"round trip: {len(pb[SCAN])} scans and {len(pb[CHATTER])} strings byte-identical; {out.strip()}")


def main():
    case, binary, work = sys.argv[1], sys.argv[2], sys.argv[3]
    {"timing": case_timing, "roundtrip": case_roundtrip}[case](binary, work)


if __name__ == "__main__":
    main()
