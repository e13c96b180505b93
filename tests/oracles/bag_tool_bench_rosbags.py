#!/usr/bin/env python3
"""Baseline for the bag read benchmark (nodes/bag/benches/throughput.rs): rosbags read + deserialize.

Usage: bag_tool_bench_rosbags.py REPS BAG [BAG ...]

For each bag, REPS times: open it with `rosbags.highlevel.AnyReader` (Humble type store), iterate
every message and deserialize it with `reader.deserialize` (what a Python user of rosbags does).
Prints one JSON object per bag: {"path", "messages", "payload_bytes", "times_s": [...]} with the
wall time of each repetition (time.perf_counter).
"""
import json
import sys
import time
from pathlib import Path

from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore


def main() -> int:
    reps = int(sys.argv[1])
    store = get_typestore(Stores.ROS2_HUMBLE)
    for arg in sys.argv[2:]:
        times = []
        count = nbytes = 0
        for _ in range(reps):
            t0 = time.perf_counter()
            count = nbytes = 0
            with AnyReader([Path(arg)], default_typestore=store) as reader:
                for conn, _stamp, raw in reader.messages():
                    reader.deserialize(raw, conn.msgtype)
                    count += 1
                    nbytes += len(raw)
            times.append(time.perf_counter() - t0)
        print(json.dumps({"path": arg, "messages": count, "payload_bytes": nbytes, "times_s": times}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
