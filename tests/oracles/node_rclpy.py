"""rclpy + Fast DDS oracle for ste-node (run inside the test's private network namespace).

usage: node_rclpy.py CASE PEER [PEER ARGS...]
  types     every type both directions, exact values (LaserScan best effort)
  graph     node name/namespace/topic types, parameter services, /rosout, remapping, SIGTERM zero
  simtime   -p use_sim_time:=true follows /clock; setting it false returns to system time
  connect   expect the String to get through (domain test);  noconnect: expect it not to
  stream    PEER is `ste_node_peer bench-flood image SECS HZ`: every 640x480 rgb8 image arrives
            (reliable), in order, with exact bytes (run with params/fastdds_large_data.xml)
Exit 0 on success; an AssertionError names the first difference.
"""
import array
import os
import signal
import subprocess
import sys
import time

import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy, DurabilityPolicy, HistoryPolicy, qos_profile_sensor_data

from geometry_msgs.msg import PoseStamped, Twist, TwistStamped
from nav_msgs.msg import OccupancyGrid, Odometry
from sensor_msgs.msg import Image, LaserScan
from std_msgs.msg import String
from rcl_interfaces.msg import Log, Parameter, ParameterValue, ParameterType
from rcl_interfaces.srv import DescribeParameters, GetParameters, ListParameters, SetParameters

sys.path.insert(0, os.path.dirname(__file__))
from node_common import H, W, Peer, diff, samples  # noqa: E402

TYPES = {"scan": LaserScan, "image_rgb": Image, "image_depth": Image, "odom": Odometry,
         "string": String, "twist": Twist, "twist_stamped": TwistStamped, "pose": PoseStamped,
         "grid": OccupancyGrid}
RELIABLE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)


def todict(m):
    if hasattr(m, "get_fields_and_field_types"):
        return {f: todict(getattr(m, f)) for f in m.get_fields_and_field_types()}
    if isinstance(m, (bytes, bytearray)):
        return list(m)
    if isinstance(m, array.array):
        return m.tolist()
    if hasattr(m, "tolist"):
        return m.tolist()
    if isinstance(m, (list, tuple)):
        return [todict(x) for x in m]
    return m


def fill(m, d):
    for k, v in d.items():
        cur = getattr(m, k)
        if hasattr(cur, "get_fields_and_field_types"):
            fill(cur, v)
        elif k == "data" and isinstance(m, Image):
            setattr(m, k, bytes(v))
        else:
            setattr(m, k, v)
    return m


def qos(kind):
    return qos_profile_sensor_data if kind == "scan" else RELIABLE


def case_types(node, peer):
    S = samples()
    got = {}
    pubs = {k: node.create_publisher(t, f"/py2rs/{k}", qos(k)) for k, t in TYPES.items()}
    subs = [node.create_subscription(t, f"/rs2py/{k}", (lambda k: lambda m: got.setdefault(k, m))(k), qos(k))
            for k, t in TYPES.items()]
    spin = lambda: rclpy.spin_once(node, timeout_sec=0.01)  # noqa: E731
    end = time.time() + 20
    while time.time() < end and not all(p.get_subscription_count() > 0 for p in pubs.values()):
        spin()
    msgs = {k: fill(t(), S[k]) for k, t in TYPES.items()}
    for k in TYPES:  # rclpy -> Rust
        rx = peer.recv_json(k, spin=spin, resend=lambda k=k: pubs[k].publish(msgs[k]))
        d = diff(S[k], rx, k)
        assert d is None, f"rclpy->rust {d}"
        print(f"ok rclpy->rust {k}", flush=True)
    import json
    for k in TYPES:  # Rust -> rclpy
        end = time.time() + 15
        last = 0
        while k not in got and time.time() < end:
            if time.time() - last > 0.5:
                peer.send(f"PUB {k} {json.dumps(S[k])}")
                last = time.time()
            spin()
        assert k in got, f"rust->rclpy {k}: nothing received"
        d = diff(S[k], todict(got[k]), k)
        assert d is None, f"rust->rclpy {d}"
        print(f"ok rust->rclpy {k}", flush=True)


def call(node, srv_type, name, req, timeout=10):
    c = node.create_client(srv_type, name)
    assert c.wait_for_service(timeout_sec=timeout), f"service {name} not available"
    fut = c.call_async(req)
    rclpy.spin_until_future_complete(node, fut, timeout_sec=timeout)
    assert fut.done(), f"service {name}: no response"
    return fut.result()


def pv(**kw):
    v = ParameterValue()
    for k, x in kw.items():
        setattr(v, k, x)
    return v


def case_graph(node, peer, ns, name):
    fq = f"{ns}/{name}"
    spin = lambda: rclpy.spin_once(node, timeout_sec=0.01)  # noqa: E731
    # graph: name, namespace, topic types (remapped rs2py/string -> /chatter)
    want = {"/chatter": "std_msgs/msg/String", f"{ns}/rs2py/scan": "sensor_msgs/msg/LaserScan",
            f"{ns}/cmd_vel": "geometry_msgs/msg/Twist", f"{ns}/py2rs/twist": "geometry_msgs/msg/Twist",
            f"{ns}/py2rs/grid": "nav_msgs/msg/OccupancyGrid", f"{ns}/rs2py/image_rgb": "sensor_msgs/msg/Image"}
    end = time.time() + 20
    topics = {}
    while time.time() < end:
        spin()
        topics = dict(node.get_topic_names_and_types())
        if (name, ns) in node.get_node_names_and_namespaces() and all(t in topics for t in want):
            break
    assert (name, ns) in node.get_node_names_and_namespaces(), \
        f"node {fq} not seen: {node.get_node_names_and_namespaces()}"
    for t, ty in want.items():
        assert topics.get(t) == [ty], (t, topics.get(t), topics)
    assert f"{ns}/rs2py/string" not in topics, "remapped topic still under its old name"
    # /clock (the node subscribes it for use_sim_time) has exactly the type ROS 2 publishes there
    assert topics.get("/clock") == ["rosgraph_msgs/msg/Clock"], ("/clock", topics.get("/clock"))
    end = time.time() + 10
    while time.time() < end:
        pubs = dict(node.get_publisher_names_and_types_by_node(name, ns))
        subs = dict(node.get_subscriber_names_and_types_by_node(name, ns))
        if "/chatter" in pubs and f"{ns}/py2rs/twist" in subs:
            break
        spin()
    assert pubs.get("/chatter") == ["std_msgs/msg/String"], pubs
    assert pubs.get(f"{ns}/cmd_vel") == ["geometry_msgs/msg/Twist"], pubs
    assert subs.get(f"{ns}/py2rs/twist") == ["geometry_msgs/msg/Twist"], subs
    print("ok graph", flush=True)
    # parameter services
    r = call(node, ListParameters, f"{fq}/list_parameters", ListParameters.Request())
    for n in ["max_speed", "min_points", "label", "enabled", "frame_id", "use_sim_time"]:
        assert n in r.result.names, r.result.names
    r = call(node, GetParameters, f"{fq}/get_parameters", GetParameters.Request(names=["label", "max_speed", "min_points", "nope"]))
    assert r.values[0].type == ParameterType.PARAMETER_STRING and r.values[0].string_value == "from-cli", r.values[0]
    assert r.values[1].type == ParameterType.PARAMETER_DOUBLE and r.values[1].double_value == 0.75, r.values[1]
    assert r.values[2].integer_value == 7, r.values[2]
    assert r.values[3].type == ParameterType.PARAMETER_NOT_SET, r.values[3]
    r = call(node, DescribeParameters, f"{fq}/describe_parameters", DescribeParameters.Request(names=["max_speed", "min_points"]))
    d = r.descriptors[0]
    assert d.type == ParameterType.PARAMETER_DOUBLE and d.description.startswith("m/s."), d
    assert d.floating_point_range[0].from_value == 0.0 and d.floating_point_range[0].to_value == 1.5, d
    assert r.descriptors[1].integer_range[0].to_value == 100, r.descriptors[1]
    req = SetParameters.Request(parameters=[
        Parameter(name="max_speed", value=pv(type=ParameterType.PARAMETER_DOUBLE, double_value=0.5)),
        Parameter(name="max_speed", value=pv(type=ParameterType.PARAMETER_DOUBLE, double_value=5.0)),
        Parameter(name="max_speed", value=pv(type=ParameterType.PARAMETER_STRING, string_value="fast")),
        Parameter(name="frame_id", value=pv(type=ParameterType.PARAMETER_STRING, string_value="x")),
        Parameter(name="bogus", value=pv(type=ParameterType.PARAMETER_BOOL, bool_value=True)),
    ])
    r = call(node, SetParameters, f"{fq}/set_parameters", req)
    ok = [x.successful for x in r.results]
    assert ok == [True, False, False, False, False], r.results
    assert "[0, 1.5]" in r.results[1].reason, r.results[1].reason
    assert "expected double" in r.results[2].reason, r.results[2].reason
    assert "read-only" in r.results[3].reason, r.results[3].reason
    assert "not declared" in r.results[4].reason, r.results[4].reason
    r = call(node, GetParameters, f"{fq}/get_parameters", GetParameters.Request(names=["max_speed"]))
    assert r.values[0].double_value == 0.5, r.values[0]
    peer.send("STAT")
    stat = peer.wait_for("STAT ", spin=spin)
    assert '"max_speed":0.5' in stat, stat
    print("ok params", flush=True)
    # /rosout
    logs = []
    rq = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                    history=HistoryPolicy.KEEP_LAST)
    node.create_subscription(Log, "/rosout", logs.append, rq)
    end = time.time() + 15
    last = 0
    while time.time() < end and not any(l.msg == "marker-from-oracle" for l in logs):
        if time.time() - last > 1.0:
            peer.send("LOG marker-from-oracle")
            last = time.time()
        spin()
    hit = [l for l in logs if l.msg == "marker-from-oracle"]
    assert hit, f"no rosout line; got {[l.msg for l in logs][:10]}"
    assert hit[0].level == 20 and hit[0].name == fq.strip("/").replace("/", "."), (hit[0].level, hit[0].name)
    print("ok rosout", flush=True)
    # SIGTERM: the shutdown hook publishes a zero Twist on cmd_vel before exit
    zeros = []
    node.create_subscription(Twist, f"{ns}/cmd_vel", zeros.append, RELIABLE)
    end = time.time() + 10
    while time.time() < end and node.count_subscribers(f"{ns}/cmd_vel") < 1:
        spin()
    time.sleep(0.5)
    peer.p.send_signal(signal.SIGTERM)
    end = time.time() + 10
    while time.time() < end and not zeros:
        spin()
    assert zeros and zeros[-1].linear.x == 0.0 and zeros[-1].angular.z == 0.0, "no zero Twist after SIGTERM"
    rc = peer.p.wait(10)
    assert rc == 0, f"peer exit status {rc}"
    print("ok shutdown", flush=True)


def case_connect(node, peer, expect):
    got = []
    node.create_subscription(String, "/rs2py/string", got.append, RELIABLE)
    spin = lambda: rclpy.spin_once(node, timeout_sec=0.05)  # noqa: E731
    end = time.time() + (12 if expect else 6)
    last = 0
    while time.time() < end and not got:
        if time.time() - last > 0.5:
            peer.send('PUB string {"data": "domain-check"}')
            last = time.time()
        spin()
    if expect:
        assert got and got[0].data == "domain-check", "no message in the same domain"
        print("ok connect", flush=True)
    else:
        assert not got, "message crossed domains"
        print("ok noconnect", flush=True)


def case_simtime(node, peer, ns, name):
    from rosgraph_msgs.msg import Clock
    spin = lambda: rclpy.spin_once(node, timeout_sec=0.01)  # noqa: E731
    pub = node.create_publisher(Clock, "/clock", 10)
    want = 1234 * 10**9 + 5
    end = time.time() + 15
    now = None
    while time.time() < end:
        c = Clock()
        c.clock.sec, c.clock.nanosec = 1234, 5
        pub.publish(c)
        spin()
        peer.send("NOW")
        now = int(peer.wait_for("NOW ", spin=spin).split()[1])
        if now == want:
            break
        time.sleep(0.1)
    assert now == want, f"use_sim_time: now {now} != /clock {want}"
    req = SetParameters.Request(parameters=[
        Parameter(name="use_sim_time", value=pv(type=ParameterType.PARAMETER_BOOL, bool_value=False))])
    r = call(node, SetParameters, f"{ns.rstrip('/')}/{name}/set_parameters", req)
    assert r.results[0].successful, r.results[0].reason
    peer.send("NOW")
    now = int(peer.wait_for("NOW ", spin=spin).split()[1])
    assert abs(now - time.time_ns()) < 5 * 10**9, f"system time expected after use_sim_time:=false, got {now}"
    print("ok simtime", flush=True)


def case_latched(node, peer):
    """The peer published 200 strings on a latched topic (transient local, keep last 1) with
    nobody listening, then waited past RustDDS's 6 s cache cleaning: a late transient-local reader
    (depth 1000, so it could take them all) gets the newest 65 at most (the vendored ros2-client's
    bound), newest last, not the writer's whole history."""
    got = []
    q = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    node.create_subscription(String, "/latched", lambda m: got.append(int(m.data)), q)
    end = time.time() + 10
    while time.time() < end and not got:
        rclpy.spin_once(node, timeout_sec=0.05)
    end = time.time() + 1.0  # anything else of the history follows at once
    while time.time() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
    assert got and got[-1] == 199, f"the newest sample is missing: {got[-5:]}"
    assert got == list(range(200 - len(got), 200)), f"not the newest in order: {got[:5]}..."
    assert len(got) <= 65, f"late reader got {len(got)} samples of the history"
    print(f"ok latched history bounded ({len(got)} newest of 200)", flush=True)


def case_stream(node, peer_argv):
    secs, hz = float(peer_argv[-2]), float(peer_argv[-1])
    expect = round(secs * hz)
    want = bytes(i % 251 for i in range(W * H * 3))
    got, bad = [], []

    def cb(m):
        got.append(int(m.header.frame_id))
        if (m.height, m.width, m.encoding, m.step) != (H, W, "rgb8", W * 3) or bytes(m.data) != want:
            bad.append(m.header.frame_id)

    node.create_subscription(Image, "/bench_image", cb, RELIABLE)
    p = subprocess.Popen(peer_argv, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        end = time.time() + 60 + secs
        while p.poll() is None and time.time() < end:  # spin while it floods: our history is keep last 10
            rclpy.spin_once(node, timeout_sec=0.005)
        out = p.stdout.read() if p.poll() is not None else ""
        while True:  # the reliable tail may still be in flight
            n = len(got)
            end = time.time() + 1.0
            while time.time() < end:
                rclpy.spin_once(node, timeout_sec=0.01)
            if len(got) == n:
                break
    finally:
        if p.poll() is None:
            p.kill()
    sent = int(out.split()[-1]) if out.startswith("SENT") else -1
    assert p.returncode == 0, f"flood exited {p.returncode}: {out}"
    assert sent == expect or abs(sent - expect) <= 1, f"flood sent {sent}, expected about {expect}"
    assert not bad, f"images with wrong content: {bad[:5]}"
    assert got == list(range(sent)), \
        f"received {len(got)} of {sent}; missing {sorted(set(range(sent)) - set(got))[:10]}"
    print(f"ok rust->rclpy image stream {len(got)}/{sent} at {hz:g} Hz", flush=True)


def main():
    case, peer_argv = sys.argv[1], sys.argv[2:]
    rclpy.init(args=["oracle"])  # not sys.argv: the peer's --ros-args must not rename us
    node = rclpy.create_node("oracle")
    if case == "stream":
        try:
            case_stream(node, peer_argv)
        finally:
            node.destroy_node()
            rclpy.shutdown()
        print("PASS", flush=True)
        return
    env = None
    if os.environ.get("PEER_ROS_DOMAIN_ID"):
        env = dict(os.environ, ROS_DOMAIN_ID=os.environ["PEER_ROS_DOMAIN_ID"])
    peer = Peer(peer_argv, env=env)
    try:
        line = peer.wait_for("READY", timeout=30, spin=lambda: rclpy.spin_once(node, timeout_sec=0.01))
        fq = line.split()[1]
        ns, name = fq.rsplit("/", 1)
        ns = ns or "/"
        if case == "types":
            case_types(node, peer)
        elif case == "graph":
            case_graph(node, peer, ns, name)
        elif case == "simtime":
            case_simtime(node, peer, ns, name)
        elif case == "latched":
            case_latched(node, peer)
        elif case in ("connect", "noconnect"):
            case_connect(node, peer, case == "connect")
        else:
            raise SystemExit(f"unknown case {case}")
    finally:
        peer.close()
        node.destroy_node()
        rclpy.shutdown()
    print("PASS", flush=True)


if __name__ == "__main__":
    main()
