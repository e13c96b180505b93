#!/usr/bin/env python3
"""Oracle for `bag info --json` (nodes/bag, `cmd_info`): what `rosbags` reads from each bag.

Usage: bag_tool_info.py BAG [BAG ...]   (BAG: a .mcap or .db3 file, or a rosbag2 directory)

Prints one JSON object per line and bag:
  {"path", "message_count", "start_ns", "end_ns", "duration_ns",
   "topics": [{"name", "type", "count", "serialization_format"}]}
Counts and times come from iterating every message with `rosbags.highlevel.AnyReader`, or, for bags
whose schemas it cannot parse (service events), with `rosbags.rosbag2.Reader` (no schema parsing): start_ns/end_ns are the smallest and largest log times,
duration_ns = end_ns - start_ns (what `ros2 bag info` shows; rosbags' own `duration` is one more).
Topics that have a connection but no message are listed with count 0. Errors go to stderr, exit 1.
"""
import json
import sys
from pathlib import Path

from rosbags.highlevel import AnyReader
from rosbags.highlevel.anyreader import AnyReaderError
from rosbags.rosbag2 import Reader


def open_reader(path: Path):
    try:
        reader = AnyReader([path])
        reader.open()
        return reader
    except AnyReaderError:
        reader = Reader(path)
        reader.open()
        return reader


def info(path: Path) -> dict:
    reader = open_reader(path)
    try:
        counts: dict[str, int] = {}
        types: dict[str, str] = {}
        fmts: dict[str, str] = {}
        for conn in reader.connections:
            counts.setdefault(conn.topic, 0)
            types.setdefault(conn.topic, conn.msgtype)
            fmts.setdefault(conn.topic, conn.ext.serialization_format)
        start = end = None
        total = 0
        for conn, stamp, _raw in reader.messages():
            total += 1
            counts[conn.topic] += 1
            start = stamp if start is None else min(start, stamp)
            end = stamp if end is None else max(end, stamp)
        topics = [
            {"name": name, "type": types[name], "count": counts[name], "serialization_format": fmts[name]}
            for name in sorted(counts)
        ]
        result = {
            "path": str(path),
            "message_count": total,
            "start_ns": start if start is not None else 0,
            "end_ns": end if end is not None else 0,
            "duration_ns": (end - start) if start is not None else 0,
            "topics": topics,
        }
    finally:
        reader.close()
    return result


def main() -> int:
    for arg in sys.argv[1:]:
        try:
            print(json.dumps(info(Path(arg))))
        except Exception as exc:  # noqa: BLE001 - report any reader failure with the path
            print(f"{arg}: {type(exc).__name__}: {exc}", file=sys.stderr)
            return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
