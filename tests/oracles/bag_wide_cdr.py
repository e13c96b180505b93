"""CDR payloads of test_msgs types serialized by ROS 2 itself (rclpy.serialization with the
default RMW, rmw_fastrtps_cpp, Jazzy wheels) with the values that went in: the oracle for
ste-rosbag's dynamic decoder on `wstring`, `char`, bounded strings and bounded sequences.

Needs the `ros-jazzy-test-msgs` wheel (tests/oracles/requirements.txt).
Prints one JSON line per payload: {"type", "schema" (ros2msg text with dependencies),
"cdr_hex", "expect" (field values; floats non-finite as "NaN"/"Infinity"/"-Infinity")}.
"""

import json
import math
import os
import random
import re
import sys

import numpy as np
from rclpy.serialization import serialize_message
from test_msgs.msg import BasicTypes, BoundedPlainSequences, Strings, UnboundedSequences, WStrings

PRIMS = {
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
    "int32", "uint32", "int64", "uint64", "string", "wstring",
}


def share_dir() -> str:
    return os.path.join(sys.prefix, "share", "test_msgs", "msg")


def schema(name: str) -> str:
    """The rosbag2 ros2msg text of test_msgs/msg/NAME with its test_msgs dependencies."""
    seen, order = set(), []

    def visit(n: str) -> None:
        if n in seen:
            return
        seen.add(n)
        text = open(os.path.join(share_dir(), n + ".msg"), encoding="utf-8").read()
        order.append((n, text))
        for line in text.splitlines():
            line = line.split("#", 1)[0].strip()
            if not line:
                continue
            base = re.split(r"[\[<]", line.split()[0])[0]
            if base not in PRIMS and "/" not in base:
                visit(base)

    visit(name)
    out = order[0][1]
    for n, text in order[1:]:
        out += "=" * 80 + "\nMSG: test_msgs/" + n + "\n" + text
    return out


def plain(v, ftype: str = ""):
    if hasattr(v, "get_fields_and_field_types"):
        return {k: plain(getattr(v, k), t) for k, t in v.get_fields_and_field_types().items()}
    if ftype == "float":
        v = float(np.float32(v))  # rclpy keeps the Python float; the wire holds the float32
    if ftype == "octet":
        return v[0]  # a single byte: bytes of length 1 in rclpy, an integer on the wire
    if isinstance(v, (bytes, bytearray)):
        return list(v)
    if isinstance(v, (list, tuple)) and v and isinstance(v[0], (bytes, bytearray)):
        return [b[0] for b in v]
    if isinstance(v, (list, tuple)) or hasattr(v, "tolist"):
        return [plain(x) for x in (v.tolist() if hasattr(v, "tolist") else v)]
    if isinstance(v, (np.generic,)):
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return "NaN" if math.isnan(v) else ("Infinity" if v > 0 else "-Infinity")
    return v


WIDE = ["", "a", "aé😀", "ハローワールド", "𝄞 clef", "x" * 40, "\u00ff\u0100\uffff"]


def emit(msg, name: str) -> None:
    line = {
        "type": "test_msgs/msg/" + name,
        "schema": schema(name),
        "cdr_hex": serialize_message(msg).hex(),
        "expect": plain(msg),
    }
    print(json.dumps(line, ensure_ascii=False))


def main() -> None:
    rnd = random.Random(7)
    for i in range(12):
        m = WStrings()
        m.wstring_value = WIDE[i % len(WIDE)]
        m.array_of_wstrings = [rnd.choice(WIDE) for _ in range(3)]
        m.bounded_sequence_of_wstrings = [rnd.choice(WIDE) for _ in range(i % 4)]
        m.unbounded_sequence_of_wstrings = [rnd.choice(WIDE) for _ in range(i % 5)]
        emit(m, "WStrings")
    for i in range(6):
        m = BasicTypes()
        m.bool_value = bool(i % 2)
        m.byte_value = bytes([rnd.randrange(256)])
        m.char_value = rnd.randrange(256)
        m.float32_value = [1.5, -0.0, float("nan"), float("inf"), 3.4e38, 1e-45][i]
        m.float64_value = rnd.uniform(-1e300, 1e300)
        m.int8_value = rnd.randrange(-128, 128)
        m.uint8_value = rnd.randrange(256)
        m.int16_value = rnd.randrange(-32768, 32768)
        m.uint16_value = rnd.randrange(65536)
        m.int32_value = rnd.randrange(-(2**31), 2**31)
        m.uint32_value = rnd.randrange(2**32)
        m.int64_value = rnd.randrange(-(2**63), 2**63)
        m.uint64_value = rnd.randrange(2**64)
        emit(m, "BasicTypes")
    for i in range(4):
        m = Strings()
        m.string_value = "ünï " * i
        m.bounded_string_value = "b" * (22 - i)
        emit(m, "Strings")
    for i in range(4):
        m = BoundedPlainSequences()
        n = i % 4
        m.char_values = [rnd.randrange(256) for _ in range(n)]
        m.byte_values = [bytes([rnd.randrange(256)]) for _ in range(n)]
        m.int16_values = [rnd.randrange(-32768, 32768) for _ in range(n)]
        m.float64_values = [rnd.uniform(-1, 1) for _ in range(n)]
        m.uint64_values = [rnd.randrange(2**64) for _ in range(n)]
        m.basic_types_values = [BasicTypes(int32_value=k) for k in range(n)]
        m.alignment_check = i
        emit(m, "BoundedPlainSequences")
    # Longer than the bounds of BoundedPlainSequences / Strings: the Rust test decodes these
    # with bounded schemas and expects a bound error.
    m = UnboundedSequences()
    m.int32_values = [1, 2, 3, 4]
    emit(m, "UnboundedSequences")


if __name__ == "__main__":
    main()
