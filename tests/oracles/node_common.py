"""Shared helpers of the ste-node DDS oracles: the Rust peer process and the sample messages.

Sample values are given as plain dicts keyed by ROS field names (the same JSON the Rust peer
prints with serde), chosen so that every float is exact in float32.
"""
import json
import queue
import subprocess
import sys
import threading
import time

W, H = 640, 480


def header(frame, sec=1700000000, nsec=123456789):
    return {"stamp": {"sec": sec, "nanosec": nsec}, "frame_id": frame}


def samples():
    rgb = bytes(((i * 7 + i // (W * 3)) % 256) for i in range(W * H * 3))
    depth = bytes(((i * 13 + 5) % 256) for i in range(W * H * 2))
    quat = {"x": 0.0, "y": 0.0, "z": 0.5, "w": 0.75}
    pose = {"position": {"x": 1.5, "y": -2.25, "z": 0.125}, "orientation": quat}
    cov = [float(i) * 0.25 for i in range(36)]
    return {
        "scan": {
            "header": header("laser_frame"),
            "angle_min": -1.5, "angle_max": 1.5, "angle_increment": 0.00390625,
            "time_increment": 0.0001220703125, "scan_time": 0.1, "range_min": 0.01, "range_max": 64.0,
            "ranges": [0.5 + (i % 64) * 0.125 for i in range(720)],
            "intensities": [float(i % 7) for i in range(720)],
        },
        "image_rgb": {"header": header("camera_color_optical_frame"), "height": H, "width": W,
                      "encoding": "rgb8", "is_bigendian": 0, "step": W * 3, "data": list(rgb)},
        "image_depth": {"header": header("camera_depth_optical_frame"), "height": H, "width": W,
                        "encoding": "16UC1", "is_bigendian": 0, "step": W * 2, "data": list(depth)},
        "odom": {"header": header("odom"), "child_frame_id": "base_footprint",
                 "pose": {"pose": pose, "covariance": cov},
                 "twist": {"twist": {"linear": {"x": 0.25, "y": 0.0, "z": 0.0},
                                     "angular": {"x": 0.0, "y": 0.0, "z": -0.5}},
                           "covariance": list(reversed(cov))}},
        "string": {"data": "go to the kitchen, then stop ✓"},
        "twist": {"linear": {"x": 0.26, "y": 0.0, "z": 0.0}, "angular": {"x": 0.0, "y": 0.0, "z": 0.4}},
        "twist_stamped": {"header": header("base_link"),
                          "twist": {"linear": {"x": -0.125, "y": 0.0, "z": 0.0},
                                    "angular": {"x": 0.0, "y": 0.0, "z": 0.6}}},
        "pose": {"header": header("map"), "pose": pose},
        "grid": {"header": header("base_footprint"),
                 "info": {"map_load_time": {"sec": 5, "nanosec": 6}, "resolution": 0.05,
                          "width": 40, "height": 30, "origin": pose},
                 "data": [(-1 if i % 11 == 0 else (i * 3) % 101) for i in range(40 * 30)]},
    }


def f32(x):
    import struct
    return struct.unpack("<f", struct.pack("<f", x))[0]


# Fields declared float32 in the .msg files (compared after rounding to float32).
F32 = {"angle_min", "angle_max", "angle_increment", "time_increment", "scan_time", "range_min",
       "range_max", "ranges", "intensities", "resolution"}


def diff(a, b, path="", f32field=False):
    """First difference between two nested values, or None."""
    if isinstance(a, dict) and isinstance(b, dict):
        if set(a) != set(b):
            return f"{path}: keys {sorted(a)} != {sorted(b)}"
        for k in a:
            d = diff(a[k], b[k], f"{path}.{k}", k in F32)
            if d:
                return d
        return None
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        if len(a) != len(b):
            return f"{path}: length {len(a)} != {len(b)}"
        for i, (x, y) in enumerate(zip(a, b)):
            d = diff(x, y, f"{path}[{i}]", f32field)
            if d:
                return d
        return None
    if isinstance(a, float) or isinstance(b, float):
        x, y = (f32(a), f32(b)) if f32field else (float(a), float(b))
        return None if x == y else f"{path}: {a!r} != {b!r}"
    return None if a == b else f"{path}: {a!r} != {b!r}"


class Peer:
    """The Rust test peer as a subprocess speaking the line protocol."""

    def __init__(self, argv, env=None):
        self.p = subprocess.Popen(argv, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                  stderr=sys.stderr, text=True, bufsize=1, env=env)
        self.q = queue.Queue()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self):
        for line in self.p.stdout:
            self.q.put(line.rstrip("\n"))
        self.q.put(None)

    def send(self, line):
        self.p.stdin.write(line + "\n")
        self.p.stdin.flush()

    def wait_for(self, prefix, timeout=15.0, spin=None):
        end = time.time() + timeout
        while time.time() < end:
            if spin:
                spin()
            try:
                line = self.q.get(timeout=0.05)
            except queue.Empty:
                continue
            if line is None:
                raise AssertionError(f"peer exited (rc={self.p.wait()}) while waiting for {prefix!r}")
            if line.startswith(prefix):
                return line
            if line.startswith("ERR"):
                raise AssertionError(f"peer: {line}")
        raise AssertionError(f"timeout waiting for {prefix!r} from the peer")

    def recv_json(self, kind, timeout=15.0, spin=None, resend=None):
        end = time.time() + timeout
        last = 0.0
        while time.time() < end:
            if resend and time.time() - last > 0.5:
                resend()
                last = time.time()
            try:
                line = self.wait_for(f"RECV {kind} ", timeout=0.5, spin=spin)
                return json.loads(line.split(" ", 2)[2])
            except AssertionError as e:
                if "timeout" not in str(e):
                    raise
        raise AssertionError(f"timeout waiting for RECV {kind}")

    def close(self):
        if self.p.poll() is None:
            self.p.terminate()
            try:
                self.p.wait(5)
            except subprocess.TimeoutExpired:
                self.p.kill()
