"""DDS benchmark for ste-node: Twist round trip and LaserScan/Image throughput, Rust and rclpy.

Run inside a private network namespace, with a release peer:
  unshare -n sh -c 'ip link set lo up; ip link set lo multicast on; ip route add 224.0.0.0/4 dev lo;
    exec .venv/bin/python tests/oracles/node_bench.py run target/release/ste_node_peer'
Roles (used by `run`): echo | ping N | flood KIND SECS RATE | sink KIND.
Prints a markdown table; rclpy<->rclpy in the same run is the baseline, twice: with Fast DDS's
default transports (shared memory between the two Python processes) and with UDP only (the
transport every RustDDS pair uses; tests/oracles/data/fastdds_udp_only.xml). Rows marked "large-data
profile" run the Fast DDS side with params/fastdds_large_data.xml (4 MiB socket buffers).
"""
import os
import subprocess
import sys
import time

N = int(os.environ.get("BENCH_N", "2000"))
HERE = os.path.dirname(os.path.abspath(__file__))
UDP_ONLY = os.path.join(HERE, "data", "fastdds_udp_only.xml")
LARGE = os.path.join(HERE, "..", "..", "params", "fastdds_large_data.xml")


def fastdds_env(profile):
    env = dict(os.environ)
    for k in ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE"):
        env.pop(k, None)
        if profile:
            env[k] = profile
    return env
SECS = 3.0


def rclpy_node(name):
    import rclpy
    rclpy.init(args=[name])
    return rclpy, rclpy.create_node(name)


def reliable():
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    return QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)


def sensor():
    from rclpy.qos import qos_profile_sensor_data
    return qos_profile_sensor_data


def role_echo():
    rclpy, node = rclpy_node("py_echo")
    from geometry_msgs.msg import Twist
    pub = node.create_publisher(Twist, "/pong", reliable())
    node.create_subscription(Twist, "/ping", pub.publish, reliable())
    print("READY", flush=True)
    rclpy.spin(node)


def role_ping(n):
    rclpy, node = rclpy_node("py_ping")
    from geometry_msgs.msg import Twist
    got = []
    pub = node.create_publisher(Twist, "/ping", reliable())
    node.create_subscription(Twist, "/pong", lambda m: got.append(m.linear.x), reliable())
    end = time.time() + 20
    while pub.get_subscription_count() == 0 and time.time() < end:
        rclpy.spin_once(node, timeout_sec=0.01)
    t = time.time() + 0.5
    while time.time() < t:
        rclpy.spin_once(node, timeout_sec=0.01)
    rtts = []
    warm = 100
    for seq in range(n + warm):
        m = Twist()
        m.linear.x = float(seq)
        got.clear()
        t0 = time.perf_counter()
        pub.publish(m)
        deadline = t0 + 1.0
        while float(seq) not in got and time.perf_counter() < deadline:
            rclpy.spin_once(node, timeout_sec=0.1)
        dt = time.perf_counter() - t0
        if float(seq) in got and seq >= warm:
            rtts.append(dt * 1e6)
    rtts.sort()
    q = lambda p: rtts[round((len(rtts) - 1) * p)]  # noqa: E731
    print(f"RTT {q(0.5):.1f} {q(0.99):.1f} {sum(rtts) / len(rtts):.1f} {len(rtts)}", flush=True)


def make(kind):
    if kind == "scan":
        from sensor_msgs.msg import LaserScan
        m = LaserScan()
        m.angle_min, m.angle_max, m.angle_increment = -1.85, 1.85, 3.7 / 720
        m.range_min, m.range_max = 0.01, 64.0
        m.ranges = [1.0 + i * 0.01 for i in range(720)]
        m.intensities = [1.0] * 720
        return m, "/bench_scan", sensor()
    from sensor_msgs.msg import Image
    m = Image()
    m.height, m.width, m.encoding, m.step = 480, 640, "rgb8", 640 * 3
    m.data = bytes(i % 251 for i in range(640 * 480 * 3))
    return m, "/bench_image", reliable()


def role_flood(kind, secs, rate):
    rclpy, node = rclpy_node("py_flood")
    m, topic, qos = make(kind)
    pub = node.create_publisher(type(m), topic, qos)
    end = time.time() + 20
    while pub.get_subscription_count() == 0 and time.time() < end:
        rclpy.spin_once(node, timeout_sec=0.01)
    time.sleep(0.5)
    sent, start = 0, time.time()
    while time.time() - start < secs:
        pub.publish(m)
        sent += 1
        if rate > 0:
            d = start + sent / rate - time.time()
            if d > 0:
                time.sleep(d)
    print(f"SENT {sent}", flush=True)
    time.sleep(0.5)


def role_sink(kind):
    rclpy, node = rclpy_node("py_sink")
    m, topic, qos = make(kind)
    st = {"first": None, "last": 0.0, "n": 0, "bytes": 0}

    def cb(msg):
        now = time.perf_counter()
        st["first"] = st["first"] or now
        st["last"] = now
        st["n"] += 1
        st["bytes"] += len(msg.data) if kind != "scan" else len(msg.ranges) * 8 + 64

    node.create_subscription(type(m), topic, cb, qos)
    print("READY", flush=True)
    give_up = time.perf_counter() + 40
    while True:
        rclpy.spin_once(node, timeout_sec=0.1)
        if st["first"] and time.perf_counter() - st["last"] > 1.0:
            break
        if not st["first"] and time.perf_counter() > give_up:
            st["first"] = st["last"] = time.perf_counter()
            break
    dt = max(st["last"] - st["first"], 1e-9)
    print(f"RATE {(st['n'] - 1) / dt:.1f} {st['bytes'] / dt / 1e6:.2f} {st['n']}", flush=True)


def start(argv, profile=None):
    return subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
                            env=fastdds_env(profile))


def wait_line(p, prefix, timeout=60):
    end = time.time() + timeout
    while time.time() < end:
        line = p.stdout.readline()
        if not line:
            raise RuntimeError(f"{p.args} exited before {prefix}")
        if line.startswith(prefix):
            return line.split()
    raise RuntimeError(f"timeout waiting for {prefix}")


def run(peer):
    py = [sys.executable, __file__]
    rust = {"echo": [peer, "bench-echo"], "ping": [peer, "bench-ping", str(N)],
            "flood": lambda k, r: [peer, "bench-flood", k, str(SECS), str(r)], "sink": lambda k: [peer, "bench-sink", k]}
    pyr = {"echo": py + ["echo"], "ping": py + ["ping", str(N)],
           "flood": lambda k, r: py + ["flood", k, str(SECS), str(r)], "sink": lambda k: py + ["sink", k]}
    rows = []
    for name, echo, ping, prof in [
            ("Rust ping → Rust echo", rust, rust, None), ("Rust ping → rclpy echo", pyr, rust, None),
            ("rclpy ping → Rust echo", rust, pyr, None),
            ("rclpy ping → rclpy echo (baseline, shared memory)", pyr, pyr, None),
            ("rclpy ping → rclpy echo (baseline, UDP only)", pyr, pyr, UDP_ONLY)]:
        e = start(echo["echo"], prof)
        wait_line(e, "READY")
        p = start(ping["ping"], prof)
        r = wait_line(p, "RTT", timeout=300)
        p.wait()
        e.kill()
        e.wait()
        rows.append(("latency", name, f"p50 {r[1]} µs, p99 {r[2]} µs, mean {r[3]} µs (n={r[4]})"))
        print(rows[-1], flush=True)
    pairs = [("Rust → Rust", rust, rust, None), ("Rust → rclpy", rust, pyr, None),
             ("Rust → rclpy, large-data profile", rust, pyr, LARGE), ("rclpy → Rust", pyr, rust, None),
             ("rclpy → rclpy (baseline, shared memory)", pyr, pyr, None),
             ("rclpy → rclpy (baseline, UDP only)", pyr, pyr, UDP_ONLY)]
    for kind, rate in [("scan", 1000), ("scan", 0), ("image", 60), ("image", 0)]:
        for name, src, dst, prof in pairs:
            if kind == "scan" and prof == LARGE:
                continue
            s = start(dst["sink"](kind), prof)
            wait_line(s, "READY")
            f = start(src["flood"](kind, rate), prof)
            sent = wait_line(f, "SENT", timeout=120)[1]
            r = wait_line(s, "RATE", timeout=120)
            f.wait()
            s.wait()
            offered = f"{rate} Hz offered" if rate else "unpaced"
            rows.append((f"throughput {kind} ({offered})", name,
                         f"{r[1]} msg/s, {r[2]} MB/s received ({r[3]} of {sent} sent)"))
            print(rows[-1], flush=True)
    print("\n| measure | pair | result |\n|---|---|---|")
    for r in rows:
        print(f"| {r[0]} | {r[1]} | {r[2]} |")


def main():
    role = sys.argv[1]
    if role == "run":
        run(sys.argv[2])
    elif role == "echo":
        role_echo()
    elif role == "ping":
        role_ping(int(sys.argv[2]))
    elif role == "flood":
        role_flood(sys.argv[2], float(sys.argv[3]), float(sys.argv[4]))
    elif role == "sink":
        role_sink(sys.argv[2])


if __name__ == "__main__":
    main()
