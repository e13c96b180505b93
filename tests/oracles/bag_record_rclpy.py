"""rclpy oracle for `bag record` (run inside the test's private network namespace).

usage: bag_record_rclpy.py CASE BAG_BINARY OUT_DIR
  rates    rclpy publishes /scan (LaserScan, sensor-data QoS: best effort) at 1 kHz for 2 s and
           /camera/camera/color/image_raw (640x480 rgb8, reliable) at 30 Hz for 2 s while
           `bag record` records both; after SIGINT the bag must hold every message, with the
           exact bytes rclpy serialized, read by `rosbags` and by `mcap` + `mcap-ros2-support`,
           with the publishers' QoS recorded.
  sqlite   the same at 200 Hz scans only, `-s sqlite3`, split by --max-bag-duration 0.5,
           read with `rosbags`.
  sigterm  SIGTERM instead of SIGINT (mcap): the file is still complete and valid.
Exit 0 on success; an AssertionError names the first difference.
"""
import glob
import os
import signal
import subprocess
import sys
import time

import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import Image, LaserScan

W, H = 640, 480
SCAN = "/scan"
IMAGE = "/camera/camera/color/image_raw"


def scan(i):
    m = LaserScan()
    m.header.frame_id = "laser_frame"
    m.header.stamp.sec = 1700000000 + i // 1000
    m.header.stamp.nanosec = (i % 1000) * 1000000
    m.angle_min, m.angle_max, m.angle_increment = -1.85, 1.85, 0.00513
    m.range_min, m.range_max, m.scan_time = 0.01, 64.0, 0.1
    m.ranges = [0.5 + ((i + k) % 97) * 0.01 for k in range(720)]
    m.intensities = [float((i * k) % 5) for k in range(720)]
    return m


BASE = bytes((k * 7) % 251 for k in range(W * H * 3))


def image(i):
    m = Image()
    m.header.frame_id = "camera_color_optical_frame"
    m.header.stamp.sec = 1700000000
    m.header.stamp.nanosec = i
    m.height, m.width, m.encoding, m.step = H, W, "rgb8", W * 3
    # Every image differs in its first bytes so that order and identity are checked.
    m.data = bytes([i % 256, (i // 256) % 256]) + BASE[2:]
    return m


def read_rosbags(path):
    from rosbags.rosbag2 import Reader
    out = {}
    with Reader(path) as r:
        qos = {c.topic: c.ext.offered_qos_profiles for c in r.connections}
        for conn, _t, raw in r.messages():
            out.setdefault(conn.topic, []).append(bytes(raw))
    return out, qos


def read_mcap(path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    out = {}
    decoded = 0
    for f in sorted(glob.glob(os.path.join(path, "*.mcap")), key=lambda p: int(p.rsplit("_", 1)[1].split(".")[0])):
        with open(f, "rb") as fh:
            r = make_reader(fh, decoder_factories=[DecoderFactory()])
            for schema, channel, message, ros_msg in r.iter_decoded_messages():
                out.setdefault(channel.topic, []).append(bytes(message.data))
                if channel.topic == SCAN:
                    assert len(ros_msg.ranges) == 720, "mcap-ros2-support decodes the LaserScan"
                decoded += 1
    return out, decoded


def start_recorder(binary, args):
    env = dict(os.environ, RUST_LOG="warn")
    return subprocess.Popen([binary, "record", *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            env=env, text=True)


def wait_matched(node, pubs, timeout=20):
    end = time.time() + timeout
    while time.time() < end:
        if all(p.get_subscription_count() > 0 for p in pubs):
            return
        rclpy.spin_once(node, timeout_sec=0.02)
    raise AssertionError("bag record never subscribed: " + str([p.get_subscription_count() for p in pubs]))


def stop_recorder(proc, sig=signal.SIGINT):
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, f"bag record exited {proc.returncode}: {err}"
    print(out.strip())
    return out


def publish(node, spec, secs):
    """spec: list of (publisher, hz, make). Publishes on schedule for `secs`; returns counts."""
    t0 = time.monotonic()
    counts = [0] * len(spec)
    end = t0 + secs
    while True:
        now = time.monotonic()
        if now >= end:
            break
        for k, (pub, hz, make) in enumerate(spec):
            while counts[k] < int((now - t0) * hz) + 1 and counts[k] < int(secs * hz):
                pub.publish(make(counts[k]))
                counts[k] += 1
        time.sleep(0.0002)
    for k, (pub, hz, make) in enumerate(spec):  # anything the schedule left
        while counts[k] < int(secs * hz):
            pub.publish(make(counts[k]))
            counts[k] += 1
    return counts


def check_exact(name, got, topic, wire, n):
    """The bag holds n messages on topic, each the bytes the wire oracle saw, in order."""
    msgs = got.get(topic, [])
    assert len(wire[topic]) == n, f"the wire oracle itself saw {len(wire[topic])} of {n} on {topic}"
    if len(msgs) != n:
        have = set(msgs)
        lost = [k for k, w in enumerate(wire[topic]) if w not in have]
        raise AssertionError(f"{name}: {topic}: {len(msgs)} messages, expected {n} (lost {n - len(msgs)}: "
                             f"indices {lost[:5]}...{lost[-5:]})")
    for i, raw in enumerate(msgs):
        want = wire[topic][i]
        if raw != want:
            at = next(k for k in range(min(len(raw), len(want))) if raw[k] != want[k]) if len(raw) == len(want) else -1
            raise AssertionError(f"{name}: {topic} message {i}: bytes differ (len {len(raw)} vs {len(want)}, "
                                 f"first at {at}: {raw[max(0, at - 4):at + 8].hex()} vs {want[max(0, at - 4):at + 8].hex()})")


def wire_oracle(topics):
    """A second node, spun in a thread, with raw subscriptions: the bytes as published."""
    import threading
    from rclpy.executors import SingleThreadedExecutor
    node = rclpy.create_node("wire_oracle")
    got = {t: [] for t, _, _ in topics}
    for topic, typ, reliable in topics:
        q = QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE if reliable
                       else ReliabilityPolicy.BEST_EFFORT)
        node.create_subscription(typ, topic, (lambda t: lambda raw: got[t].append(bytes(raw)))(topic), q, raw=True)
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    th = threading.Thread(target=ex.spin, daemon=True)
    th.start()
    STOPS.append((ex, th, node))
    return got


STOPS = []


def shutdown():
    """Stop the wire oracles' executors before rclpy goes (else the C++ side aborts at exit)."""
    for ex, th, node in STOPS:
        ex.shutdown()
        th.join(timeout=5)
        node.destroy_node()
    STOPS.clear()
    rclpy.shutdown()


def case_rates(binary, out, sig=signal.SIGINT, secs=2.0, scan_hz=1000, img_hz=30):
    rclpy.init(args=[])
    node = rclpy.create_node("record_oracle")
    ps = node.create_publisher(LaserScan, SCAN, qos_profile_sensor_data)
    pi = node.create_publisher(Image, IMAGE, QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
    wire = wire_oracle([(SCAN, LaserScan, False), (IMAGE, Image, True)])
    rec = start_recorder(binary, [SCAN, IMAGE, "-o", out])
    wait_matched(node, [ps, pi])
    # Fast DDS matches our reader first; RustDDS accepts samples once it has matched the
    # writer too, which a loaded machine can delay by a second or more.
    time.sleep(2.5)
    counts = publish(node, [(ps, scan_hz, scan), (pi, img_hz, image)], secs)
    end = time.time() + 1.5
    while time.time() < end:  # let reliable repairs finish
        rclpy.spin_once(node, timeout_sec=0.05)
    stop_recorder(rec, sig)
    got, qos = read_rosbags(out)
    check_exact("rosbags", got, SCAN, wire, counts[0])
    check_exact("rosbags", got, IMAGE, wire, counts[1])
    assert str(qos[SCAN][0].reliability).lower().endswith("best_effort"), qos[SCAN]
    assert str(qos[IMAGE][0].reliability).lower().endswith("reliable"), qos[IMAGE]
    got2, decoded = read_mcap(out)
    assert got2 == got, "mcap-ros2-support and rosbags disagree"
    assert decoded == sum(counts)
    print(f"recorded {counts[0]} scans at {scan_hz} Hz and {counts[1]} images at {img_hz} Hz, all exact")
    node.destroy_node()
    shutdown()


def case_sqlite(binary, out):
    rclpy.init(args=[])
    node = rclpy.create_node("record_oracle")
    ps = node.create_publisher(LaserScan, SCAN, qos_profile_sensor_data)
    wire = wire_oracle([(SCAN, LaserScan, False)])
    rec = start_recorder(binary, [SCAN, "-o", out, "-s", "sqlite3", "--max-bag-duration", "0.5"])
    wait_matched(node, [ps])
    time.sleep(2.5)  # see case_rates
    counts = publish(node, [(ps, 200, scan)], 2.0)
    time.sleep(1.0)
    stop_recorder(rec)
    files = sorted(glob.glob(os.path.join(out, "*.db3")))
    assert len(files) >= 3, f"2 s split every 0.5 s gave {files}"
    got, _ = read_rosbags(out)
    check_exact("rosbags sqlite3", got, SCAN, wire, counts[0])
    print(f"recorded {counts[0]} scans into {len(files)} sqlite3 files, all exact")
    node.destroy_node()
    shutdown()


def main():
    case, binary, out = sys.argv[1], sys.argv[2], sys.argv[3]
    if case == "rates":
        case_rates(binary, out)
    elif case == "sqlite":
        case_sqlite(binary, out)
    elif case == "sigterm":
        case_rates(binary, out, sig=signal.SIGTERM, secs=1.0, scan_hz=100, img_hz=10)
    else:
        raise SystemExit(f"unknown case {case}")


if __name__ == "__main__":
    main()
