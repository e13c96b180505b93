"""Independent check of a `sim` bag (rosbags) and top-down PNG (Pillow).

usage: sim_bag_check.py BAG.mcap [PNG]
Prints one JSON object: per-topic counts and types, the first colour / depth image's geometry and
statistics, the camera_info K, the /tf_static child frames, and the PNG size.
"""
import json
import sys
from pathlib import Path

import numpy as np
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore


def main():
    bag = Path(sys.argv[1])
    out = {"topics": {}, "types": {}}
    store = get_typestore(Stores.ROS2_HUMBLE)
    with AnyReader([bag], default_typestore=store) as r:
        for c in r.connections:
            out["types"][c.topic] = c.msgtype
        first = {}
        for con, ts, raw in r.messages():
            out["topics"][con.topic] = out["topics"].get(con.topic, 0) + 1
            if con.topic not in first:
                first[con.topic] = r.deserialize(raw, con.msgtype)
    color = first.get("/camera/camera/color/image_raw")
    if color is not None:
        a = np.frombuffer(bytes(np.asarray(color.data, dtype=np.uint8)), dtype=np.uint8)
        a = a.reshape(color.height, color.width, 3)
        out["color"] = {"encoding": color.encoding, "w": int(color.width), "h": int(color.height),
                        "std": float(a.std()), "frame": color.header.frame_id}
    depth = first.get("/camera/camera/aligned_depth_to_color/image_raw")
    if depth is not None:
        d = np.frombuffer(bytes(np.asarray(depth.data, dtype=np.uint8)), dtype="<u2")
        d = d.reshape(depth.height, depth.width)
        out["depth"] = {"encoding": depth.encoding, "w": int(depth.width), "h": int(depth.height),
                        "center_mm": int(d[depth.height // 2, depth.width // 2]),
                        "valid": float((d > 0).mean())}
    info = first.get("/camera/camera/color/camera_info")
    if info is not None:
        out["k"] = [float(v) for v in info.k]
    tfs = first.get("/tf_static")
    if tfs is not None:
        out["tf_static"] = [t.child_frame_id for t in tfs.transforms]
    scan = first.get("/scan")
    if scan is not None:
        out["scan"] = {"n": len(scan.ranges), "angle_min": float(scan.angle_min),
                       "angle_max": float(scan.angle_max), "frame": scan.header.frame_id}
    if len(sys.argv) > 2:
        from PIL import Image
        im = Image.open(sys.argv[2])
        im.load()
        out["png"] = {"w": im.size[0], "h": im.size[1], "mode": im.mode}
    print(json.dumps(out))


if __name__ == "__main__":
    main()
