#!/usr/bin/env python3
"""Oracle for ste-rosbag: decode bags with `rosbags` (fallback: `mcap` + `mcap-ros2-support`).

Usage: bag_dump.py OUT_DIR BAG...   (one process for many bags)
Env BAG_DUMP_ONLY=rosbags|mcap_ros2|rosbags_srv uses only that oracle.

For BAG number i, writes OUT_DIR/i.jsonl: a first line
  {"oracle": "rosbags" | "mcap_ros2" | null, "error": str | null, "counts": {topic: n}}
then one line per message, in the oracle's order: [topic, log_time_ns, msg]. Messages are
plain JSON: fields by ROS name, arrays as lists, non-finite floats as "NaN"/"Infinity"/
"-Infinity" (the convention of ste-rosbag's JSON). rosbags' dummy member of empty messages
(`structure_needs_at_least_one_member`) is dropped.
"""
import dataclasses
import json
import os
import math
import sys
from pathlib import Path

import numpy as np


def fnum(x):
    x = float(x)
    if math.isnan(x):
        return "NaN"
    if math.isinf(x):
        return "Infinity" if x > 0 else "-Infinity"
    return x


FIELDS = {}  # msgtype -> field names (rosbags puts constants among dataclass fields)


def plain(v):
    if isinstance(v, bool) or v is None:
        return v
    if isinstance(v, (np.bool_,)):
        return bool(v)
    if isinstance(v, (int, np.integer)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        return fnum(v)
    if isinstance(v, str):
        return v
    if isinstance(v, (bytes, bytearray, memoryview)):
        return list(bytes(v))
    if isinstance(v, np.ndarray):
        return [plain(x) for x in v.tolist()]
    if isinstance(v, (list, tuple)):
        return [plain(x) for x in v]
    if dataclasses.is_dataclass(v):
        mt = getattr(v, "__msgtype__", None)
        if mt in FIELDS:
            fields = FIELDS[mt]
        else:
            fields = [f.name for f in dataclasses.fields(v) if not f.name.startswith("__")]
        if fields == ["structure_needs_at_least_one_member"]:
            return {}
        return {f: plain(getattr(v, f)) for f in fields}
    # mcap_ros2 dynamic messages: objects with __slots__
    slots = getattr(v, "__slots__", None)
    if slots is not None:
        if list(slots) == ["structure_needs_at_least_one_member"]:
            return {}
        return {s: plain(getattr(v, s)) for s in slots}
    raise TypeError(f"cannot convert {type(v)}")


def with_rosbags(path, out):
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    lines = []
    counts = {}
    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as r:
        for c in r.connections:
            counts[c.topic] = counts.get(c.topic, 0) + c.msgcount
        FIELDS.clear()
        FIELDS.update({k: [f[0] for f in v[1]] for k, v in r.typestore.fielddefs.items()})
        for c, t, raw in r.messages():
            m = r.deserialize(raw, c.msgtype)
            lines.append(json.dumps([c.topic, t, plain(m)]))
    return counts, lines


def with_mcap_ros2(path, out):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    files = sorted(path.glob("*.mcap")) if path.is_dir() else [path]
    lines = []
    counts = {}
    for f in files:
        with open(f, "rb") as fh:
            r = make_reader(fh, decoder_factories=[DecoderFactory()])
            summary = r.get_summary()
            if summary is not None:
                for ch in summary.channels.values():
                    counts.setdefault(ch.topic, 0)
            for schema, channel, message, decoded in r.iter_decoded_messages(log_time_order=True):
                counts[channel.topic] = counts.get(channel.topic, 0) + 1
                lines.append(json.dumps([channel.topic, message.log_time, plain(decoded)]))
    return counts, lines


SERVICE_EVENT_INFO = """uint8 REQUEST_SENT = 0
uint8 REQUEST_RECEIVED = 1
uint8 RESPONSE_SENT = 2
uint8 RESPONSE_RECEIVED = 3
uint8 event_type
builtin_interfaces/Time stamp
char[16] client_gid
int64 sequence_number
"""


def with_rosbags_srv(path, out):
    """MCAP with service-event channels whose schema is the .srv text: build the rosidl event
    layout (info, request[<=1], response[<=1]) by hand and decode with rosbags' CDR."""
    from mcap.reader import make_reader
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    ts = get_typestore(Stores.ROS2_JAZZY)
    files = sorted(path.glob("*.mcap")) if path.is_dir() else [path]
    lines = []
    counts = {}
    for f in files:
        with open(f, "rb") as fh:
            r = make_reader(fh)
            summary = r.get_summary()
            types = {}
            for sc in summary.schemas.values():
                text = sc.data.decode()
                name = sc.name
                if name.endswith("_Event") and "/srv/" in name and "\n---\n" in "\n" + text:
                    # rosbags inserts /msg/ into 3-part names: register under pkg/msg/...
                    base = name[: -len("_Event")].replace("/srv/", "/msg/")
                    name = base + "_Event"
                    req, resp = ("\n" + text).split("\n---\n", 1)
                    types.update(get_types_from_msg(req, base + "_Request"))
                    types.update(get_types_from_msg(resp, base + "_Response"))
                    types.update(get_types_from_msg(SERVICE_EVENT_INFO, "service_msgs/msg/ServiceEventInfo"))
                    ev = (f"service_msgs/msg/ServiceEventInfo info\n{base}_Request[<=1] request\n"
                          f"{base}_Response[<=1] response\n")
                    types.update(get_types_from_msg(ev, name))
                else:
                    parts = text.split("=" * 80 + "\n")
                    types.update(get_types_from_msg(parts[0], name))
                    for part in parts[1:]:
                        head, _, body = part.partition("\n")
                        dep = head.removeprefix("MSG: ").strip()
                        if dep.count("/") == 1:
                            dep = dep.replace("/", "/msg/")
                        types.update(get_types_from_msg(body, dep))
            ts.register({k: v for k, v in types.items() if k not in ts.fielddefs})
            FIELDS.clear()
            FIELDS.update({k: [f[0] for f in v[1]] for k, v in ts.fielddefs.items()})
            rename = {sc.name: sc.name.replace("/srv/", "/msg/") for sc in summary.schemas.values()}
            for ch in summary.channels.values():
                counts.setdefault(ch.topic, 0)
            for schema, channel, message in r.iter_messages(log_time_order=True):
                counts[channel.topic] += 1
                m = ts.deserialize_cdr(message.data, rename[schema.name])
                lines.append(json.dumps([channel.topic, message.log_time, plain(m)]))
    return counts, lines


def main():
    out = Path(sys.argv[1])
    for i, arg in enumerate(sys.argv[2:]):
        path = Path(arg)
        head = {"oracle": None, "error": None, "counts": {}}
        lines = []
        errors = []
        only = os.environ.get("BAG_DUMP_ONLY")
        for name, fn in (
            ("rosbags", with_rosbags),
            ("mcap_ros2", with_mcap_ros2),
            ("rosbags_srv", with_rosbags_srv),
        ):
            if only and name != only:
                continue
            if name != "rosbags" and not (path.suffix == ".mcap" or path.is_dir()):
                continue
            try:
                counts, lines = fn(path, out)
                head["oracle"] = name
                head["counts"] = counts
                break
            except Exception as e:  # noqa: BLE001 - report and try the next oracle
                errors.append(f"{name}: {type(e).__name__}: {e}")
                lines = []
        if head["oracle"] is None:
            head["error"] = "; ".join(errors)
        with open(out / f"{i}.jsonl", "w") as f:
            f.write(json.dumps(head) + "\n")
            for line in lines:
                f.write(line + "\n")


if __name__ == "__main__":
    main()
