#!/usr/bin/env python3
"""Oracle for `bag echo --json` (nodes/bag, `cmd_echo`): messages of one topic decoded by `rosbags`.

Usage: bag_tool_echo.py BAG TOPIC [LIMIT]

Prints one JSON object per message, in log-time order: {"topic", "log_time_ns", "msg"}, where "msg" maps
ROS field names to values (nested messages as objects, arrays as lists, `uint8[]`/`byte[]` as lists of
integers; rosbags returns `byte` as int8, `uint8[]` as uint8). Non-finite floats become the strings
"NaN", "Infinity", "-Infinity", which is also what `bag echo --json` writes (JSON has no such numbers).
Types are taken from the bag's own definitions, or else from rosbags' ROS 2 Humble type store.
"""
import dataclasses
import json
import sys
from pathlib import Path

import numpy as np
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore


FIELDS: dict = {}


def to_jsonable(value):
    if isinstance(value, np.ndarray):
        return [to_jsonable(v) for v in value.tolist()]
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v) for v in value]
    if isinstance(value, (float, np.floating)):
        v = float(value)
        if v != v:
            return "NaN"
        if v in (float("inf"), float("-inf")):
            return "Infinity" if v > 0 else "-Infinity"
        return v
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (bool, int, str)) or value is None:
        return value
    if isinstance(value, (bytes, bytearray)):
        return list(value)
    if dataclasses.is_dataclass(value):
        # The type's fields from the type store (rosbags' dataclasses also carry the constants);
        # an empty message has no fields, as in rclpy (rosbags adds the C++ placeholder
        # `structure_needs_at_least_one_member`).
        names = [name for name, _ in FIELDS[value.__msgtype__][1]]
        return {n: to_jsonable(getattr(value, n)) for n in names if n != "structure_needs_at_least_one_member"}
    raise TypeError(f"cannot convert {type(value).__name__}")


def main() -> int:
    if len(sys.argv) < 3:
        print(__doc__, file=sys.stderr)
        return 2
    bag, topic = Path(sys.argv[1]), sys.argv[2]
    limit = int(sys.argv[3]) if len(sys.argv) > 3 else None
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        if not conns:
            print(f"{bag}: no topic {topic}", file=sys.stderr)
            return 1
        FIELDS.update(reader.typestore.fielddefs)
        n = 0
        for conn, stamp, raw in reader.messages(connections=conns):
            if limit is not None and n >= limit:
                break
            msg = reader.deserialize(raw, conn.msgtype)
            print(json.dumps({"topic": topic, "log_time_ns": stamp, "msg": to_jsonable(msg)}))
            n += 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
