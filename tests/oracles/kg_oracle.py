#!/usr/bin/env python3
"""Independent numpy reference for ste-kg: writes a random YE-KG with numpy + safetensors and
computes brute-force coarse (top-K by cosine, bounded BFS) and fine (top-n, successors, tail)
results.

usage: kg_oracle.py OUT.kg SEED DTYPE(f16|f32|f16+ivf|f32+ivf) > expected.json

With `+ivf` the file also carries an IVF index written by numpy (8 lists: nearest of 8 random
unit rows; ids grouped by list) with int8 codes of the unit rows in list order (FORMAT.md:
scale = max|x| / 127, codes = round(x / scale)).

The file layout follows crates/kg/FORMAT.md; this script shares no code with the Rust crate.
"""
import json
import sys

import numpy as np
import xxhash
from safetensors.numpy import save_file


def pack(strings):
    blobs = [s.encode("utf-8") for s in strings]
    offs = np.zeros(len(blobs) + 1, dtype=np.uint64)
    offs[1:] = np.cumsum([len(b) for b in blobs]) if blobs else []
    return np.frombuffer(b"".join(blobs), dtype=np.uint8).copy(), offs


def rank(scores, k):
    ids = np.arange(len(scores))
    order = np.lexsort((ids, -scores))  # score desc, then id asc
    return [int(i) for i in order[:k]]


def cos_rows(mat, q):
    mat = mat.astype(np.float64)
    q = q.astype(np.float64)
    n = np.linalg.norm(mat, axis=1)
    s = mat @ q / np.linalg.norm(q)
    return np.where(n > 0, s / np.where(n > 0, n, 1), 0.0)


def bfs(succ, seeds, max_depth, max_nodes, n):
    out, depth, seen = [], [], set()
    for s in seeds:
        if len(out) >= max_nodes:
            break
        if s < n and s not in seen:
            seen.add(s)
            out.append(s)
            depth.append(0)
    head = 0
    while head < len(out) and len(out) < max_nodes:
        u, d = out[head], depth[head]
        head += 1
        if d >= max_depth:
            continue
        for v in sorted(succ.get(u, [])):
            if len(out) >= max_nodes:
                break
            if v not in seen:
                seen.add(v)
                out.append(v)
                depth.append(d + 1)
    return out


def main():
    out_path, seed, dtype = sys.argv[1], int(sys.argv[2]), sys.argv[3]
    with_ivf = dtype.endswith("+ivf")
    dtype = dtype.removesuffix("+ivf")
    rng = np.random.default_rng(seed)
    n_videos = int(sys.argv[4]) if len(sys.argv) > 4 else 25
    lengths = rng.integers(5, 40, size=n_videos)
    n = int(lengths.sum())
    dt, dv = 24, 32
    rooms = ["kitchen", "bathroom", "bedroom", "hallway", "living room", "salle de bain é"]
    labels, video, order, src, tgt, texts, actions, videos = [], [], [], [], [], [], [], []
    edges = []
    node = 0
    for v, ln in enumerate(lengths):
        videos.append(f"py_video_{v}")
        # shuffled orders inside a video: edges follow order, not row position
        perm = rng.permutation(ln)
        ids = list(range(node, node + ln))
        for j, i in enumerate(ids):
            labels.append(int(rng.integers(0, 2)))
            video.append(v)
            order.append(int(perm[j]))
            src.append(int(rng.integers(0, len(rooms))))
            tgt.append(int(rng.integers(0, len(rooms))))
            texts.append(f"node {i}: from {rooms[src[-1]]} to {rooms[tgt[-1]]} ✓")
            actions.append("walk" if labels[-1] == 0 else "")
        by_order = sorted(ids, key=lambda i: order[i])
        edges += [(a, b) for a, b in zip(by_order, by_order[1:])]
        node += ln
    text = rng.standard_normal((n, dt)).astype(np.float32)
    vid = rng.standard_normal((n, dv)).astype(np.float32)
    text[3] = 0.0  # a zero row scores 0
    fdt = np.float16 if dtype == "f16" else np.float32
    text_s, vid_s = text.astype(fdt), vid.astype(fdt)
    tb, to = pack(texts)
    ab, ao = pack(actions)
    vb, vo = pack(videos)
    rb, ro = pack(rooms)
    clip = np.stack([np.arange(n) * 2.0, np.arange(n) * 2.0 + 11.5], axis=1).astype(np.float32)
    tensors = {
        "node.label": np.array(labels, dtype=np.uint8),
        "node.video": np.array(video, dtype=np.uint32),
        "node.order": np.array(order, dtype=np.uint32),
        "node.source_room": np.array(src, dtype=np.uint32),
        "node.target_room": np.array(tgt, dtype=np.uint32),
        "node.clip_s": clip,
        "node.text.bytes": tb,
        "node.text.offsets": to,
        "node.action.bytes": ab,
        "node.action.offsets": ao,
        "videos.bytes": vb,
        "videos.offsets": vo,
        "rooms.bytes": rb,
        "rooms.offsets": ro,
        "text.embedding": text_s,
        "video.feature": vid_s,
        "edges": np.array(edges, dtype=np.uint32).reshape(-1, 2),
    }
    ivf_lists = 0
    if with_ivf:
        ivf_lists = 8
        t64 = text_s.astype(np.float64)
        norms = np.linalg.norm(t64, axis=1, keepdims=True)
        unit = np.where(norms > 0, t64 / np.where(norms > 0, norms, 1), 0.0)
        cent = unit[rng.choice(n, ivf_lists, replace=False)]
        assign = np.argmax(unit @ cent.T, axis=1)
        ids = np.concatenate([np.flatnonzero(assign == c) for c in range(ivf_lists)])
        offs = np.concatenate([[0], np.cumsum([np.sum(assign == c) for c in range(ivf_lists)])])
        rows = unit[ids]
        m = np.abs(rows).max(axis=1)
        scale = np.where(m > 0, m / 127.0, 0.0)
        codes = np.where(
            scale[:, None] > 0, np.round(rows / np.where(scale > 0, scale, 1)[:, None]), 0
        )
        tensors["ivf.centroids"] = cent.astype(np.float32)
        tensors["ivf.offsets"] = offs.astype(np.uint32)
        tensors["ivf.ids"] = ids.astype(np.uint32)
        tensors["ivf.codes"] = np.clip(codes, -127, 127).astype(np.int8)
        tensors["ivf.scales"] = scale.astype(np.float32)
    h = xxhash.xxh3_64()
    for name in sorted(tensors, key=lambda s: s.encode()):
        h.update(np.ascontiguousarray(tensors[name]).tobytes())
    meta = {
        "format": "ste-vln.ye-kg",
        "version": "1",
        "num_nodes": str(n),
        "num_edges": str(len(edges)),
        "num_videos": str(len(videos)),
        "num_rooms": str(len(rooms)),
        "text_dim": str(dt),
        "video_dim": str(dv),
        "feature_dtype": "F16" if dtype == "f16" else "F32",
        "checksum": f"xxh3_64:{h.intdigest():016x}",
        "synthetic": "true",
        "writer": "tests/oracles/kg_oracle.py (numpy + safetensors)",
    }
    save_file(tensors, out_path, metadata=meta)

    succ = {}
    for a, b in edges:
        succ.setdefault(a, []).append(b)
    text64 = text_s.astype(np.float64)
    vid64 = vid_s.astype(np.float64)
    cases = []
    for c in range(12):
        q = rng.standard_normal(dt).astype(np.float32)
        k = int(rng.integers(1, 9))
        depth = int(rng.integers(0, 6))
        max_nodes = int(rng.integers(1, 60))
        s = cos_rows(text64, q)
        seeds = rank(s, k)
        sub = bfs(succ, seeds, depth, max_nodes, n)
        if c % 3 == 0 and sub:
            view = (vid64[sub[len(sub) // 2]] + 0.1 * rng.standard_normal(dv)).astype(np.float32)
        else:
            view = rng.standard_normal(dv).astype(np.float32)
        nf = int(rng.integers(1, 5))
        vs = cos_rows(vid64[sub], view) if sub else np.zeros(0)
        hits = [sub[i] for i in rank(vs, nf)]
        hit_scores = [float(vs[sub.index(h)]) for h in hits]
        nxt = []
        for hh in hits:
            for sx in sorted(succ.get(hh, [])):
                if sx not in nxt and sx not in hits:
                    nxt.append(sx)
        tail = None
        if hits:
            cur, visited = hits[0], [hits[0]]
            inset = set(hits) | set(nxt)
            while True:
                cand = [sx for sx in sorted(succ.get(cur, [])) if sx in inset and sx not in visited]
                if not cand:
                    break
                cur = cand[0]
                visited.append(cur)
            tail = cur
        cases.append({
            "query": q.tolist(), "k": k, "max_depth": depth, "max_nodes": max_nodes,
            "seeds": seeds, "seed_scores": [float(s[i]) for i in seeds], "subgraph": sub,
            "view": view.tolist(), "n": nf, "hits": hits, "hit_scores": hit_scores,
            "next": nxt, "tail": tail,
        })
    json.dump({
        "num_nodes": n, "num_edges": len(edges), "edges": edges, "ivf_lists": ivf_lists,
        "texts": texts, "labels": labels, "rooms": [[rooms[a], rooms[b]] for a, b in zip(src, tgt)],
        "cases": cases,
    }, sys.stdout)


if __name__ == "__main__":
    main()
