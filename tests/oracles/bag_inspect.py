#!/usr/bin/env python3
"""Describe MCAP files with the `mcap` package (for checks of ste-rosbag's writer).

Usage: bag_inspect.py FILE...   Prints one JSON object per file (one line each):
{"profile", "library", "schemas": [{"id","name","encoding"}], "channels": [{"id","topic",
"message_encoding","schema_id","metadata"}], "metadata": [{"name","metadata"}],
"chunk_compression": [...], "chunk_count", "message_index_channels": [...],
"statistics": {"message_count", "channel_message_counts"}}
"""
import json
import sys

from mcap.reader import make_reader


def main():
    for path in sys.argv[1:]:
        with open(path, "rb") as f:
            r = make_reader(f)
            h = r.get_header()
            s = r.get_summary()
            out = {
                "profile": h.profile,
                "library": h.library,
                "schemas": [{"id": x.id, "name": x.name, "encoding": x.encoding} for x in s.schemas.values()],
                "channels": [
                    {"id": c.id, "topic": c.topic, "message_encoding": c.message_encoding,
                     "schema_id": c.schema_id, "metadata": dict(c.metadata)}
                    for c in s.channels.values()
                ],
                "metadata": [{"name": m.name, "metadata": dict(m.metadata)} for m in r.iter_metadata()],
                "chunk_compression": sorted({ci.compression for ci in s.chunk_indexes}),
                "chunk_count": len(s.chunk_indexes),
                "message_index_channels": sorted({k for ci in s.chunk_indexes for k in ci.message_index_offsets}),
                "statistics": {
                    "message_count": s.statistics.message_count,
                    "channel_message_counts": {str(k): v for k, v in s.statistics.channel_message_counts.items()},
                },
            }
            print(json.dumps(out))


if __name__ == "__main__":
    main()
