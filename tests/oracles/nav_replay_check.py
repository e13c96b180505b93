"""Independent reader of a `navigator replay` output bag (rosbags, its own CDR decoder and the
message definitions stored in the bag). Prints one JSON object:
{"topics": {name: count}, "goal_frames": [...], "goals": [[x, y], ...],
 "states": [state codes in order, deduplicated], "status_messages": [...],
 "seed_rooms": [target_room of the seeds of the first knowledge message],
 "intent_period_s": median spacing of /navigator/intent, "max_linear": .., "max_angular": ..}
"""
import json
import statistics
import sys
from pathlib import Path

from rosbags.highlevel import AnyReader


def main(path):
    out = {"topics": {}, "goal_frames": [], "goals": [], "states": [], "status_messages": [],
           "seed_rooms": [], "predicted": 0, "intent_period_s": None, "max_linear": 0.0,
           "max_angular": 0.0, "diag_messages": []}
    intent_t = []
    with AnyReader([Path(path)]) as r:
        for conn, t, raw in r.messages():
            out["topics"][conn.topic] = out["topics"].get(conn.topic, 0) + 1
            m = r.deserialize(raw, conn.msgtype)
            if conn.topic == "/goal_pose":
                out["goal_frames"].append(m.header.frame_id)
                out["goals"].append([m.pose.position.x, m.pose.position.y])
            elif conn.topic == "/ste_vln/status":
                if not out["states"] or out["states"][-1] != m.state:
                    out["states"].append(int(m.state))
                    out["status_messages"].append(m.message)
            elif conn.topic == "/ste_vln/knowledge":
                if not out["seed_rooms"]:
                    out["seed_rooms"] = [s.target_room for s in m.seeds]
                    out["augmented"] = m.augmented_instruction
            elif conn.topic == "/navigator/intent":
                intent_t.append(t)
                out["max_linear"] = max(out["max_linear"], abs(m.twist.linear.x))
                out["max_angular"] = max(out["max_angular"], abs(m.twist.angular.z))
            elif conn.topic == "/diagnostics":
                for s in m.status:
                    out["diag_messages"].append(s.message)
    if len(intent_t) > 2:
        out["intent_period_s"] = statistics.median(
            (b - a) * 1e-9 for a, b in zip(intent_t, intent_t[1:]))
    out["diag_messages"] = sorted(set(out["diag_messages"]))[:50]
    print(json.dumps(out))


if __name__ == "__main__":
    main(sys.argv[1])
