#!/usr/bin/env python3
"""Oracle for `bag convert` / `bag filter` (nodes/bag, `copy::copy`): every message's topic, times and
payload digest, read by two independent readers.

Usage: bag_tool_payloads.py rosbags BAG      (a .db3/.mcap file or rosbag2 directory; rosbags' Reader)
       bag_tool_payloads.py mcap FILE.mcap   (the `mcap` reader + `mcap-ros2-support` decoder)

Prints one JSON object per message in log-time order:
  {"topic", "log_time_ns", "sha256", "len"}  (+ "publish_time_ns" and "decoded": true in mcap mode,
after `mcap_ros2.decoder.DecoderFactory` decoded the payload from the channel's ros2msg schema).
"""
import hashlib
import json
import sys
from pathlib import Path


def rosbags_mode(path: Path) -> None:
    from rosbags.rosbag2 import Reader

    with Reader(path) as reader:
        for conn, stamp, raw in reader.messages():
            print(json.dumps({"topic": conn.topic, "log_time_ns": stamp,
                              "sha256": hashlib.sha256(raw).hexdigest(), "len": len(raw)}))


def mcap_mode(path: Path) -> None:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    factory = DecoderFactory()
    decoders = {}
    with open(path, "rb") as f:
        reader = make_reader(f)
        header = reader.get_header()
        if header.profile != "ros2":
            raise SystemExit(f"{path}: profile {header.profile!r}, want 'ros2'")
        for schema, channel, message in reader.iter_messages(log_time_order=True):
            dec = decoders.get(channel.id)
            if dec is None:
                dec = factory.decoder_for(channel.message_encoding, schema)
                if dec is None:
                    raise SystemExit(f"{path}: no decoder for channel {channel.topic}")
                decoders[channel.id] = dec
            dec(message.data)
            print(json.dumps({"topic": channel.topic, "log_time_ns": message.log_time,
                              "publish_time_ns": message.publish_time,
                              "sha256": hashlib.sha256(message.data).hexdigest(),
                              "len": len(message.data), "decoded": True}))


def main() -> int:
    mode, path = sys.argv[1], Path(sys.argv[2])
    {"rosbags": rosbags_mode, "mcap": mcap_mode}[mode](path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
