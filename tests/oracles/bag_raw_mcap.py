"""Raw MCAP messages as the `mcap` reader (mcap 1.x, indexed, log-time order) gives them.

Usage: bag_raw_mcap.py FILE [--topics T1,T2] [--start NS] [--end NS]
Prints one JSON line per message: topic, log_time, publish_time, sequence, len and the
CRC-32 (zlib) of the payload bytes. `--end` is exclusive, as in ste-rosbag's Filter.
"""

import argparse
import json
import sys
import zlib

from mcap.reader import make_reader


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("file")
    ap.add_argument("--topics")
    ap.add_argument("--start", type=int)
    ap.add_argument("--end", type=int)
    a = ap.parse_args()
    topics = a.topics.split(",") if a.topics else None
    out = sys.stdout
    with open(a.file, "rb") as f:
        reader = make_reader(f)
        for _schema, channel, msg in reader.iter_messages(
            topics=topics, start_time=a.start, end_time=a.end, log_time_order=True
        ):
            out.write(
                json.dumps(
                    {
                        "topic": channel.topic,
                        "log_time": msg.log_time,
                        "publish_time": msg.publish_time,
                        "sequence": msg.sequence,
                        "len": len(msg.data),
                        "crc": zlib.crc32(msg.data),
                    }
                )
                + "\n"
            )


if __name__ == "__main__":
    main()
