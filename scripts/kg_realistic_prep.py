#!/usr/bin/env python3
"""Realistic KG for the recall benchmark (issue 10, item 5): real English sentences from Debian's
fortune databases and manual pages, grouped into 86,400 nodes, encoded once with MiniLM
(onnxruntime, mean pooling + L2 norm, as sentence-transformers does), cached under --out.

Held-out queries are sentences of the same pool that are NOT in the graph.

Writes: records.jsonl (kg build input), text.npy [N, 384] f32, queries.jsonl, queries.npy [Q, 384].
"""
import argparse
import gzip
import json
import os
import random
import re
import sys
import time
from pathlib import Path

import numpy as np

FORTUNES = Path("/usr/share/games/fortunes")
MAN = Path("/usr/share/man")
SENT_SPLIT = re.compile(r"(?<=[.!?])\s+(?=[A-Z])")
ROFF_ESC = re.compile(r"\\f(\[[^\]]*\]|\(..|.)|\\\*(\[[^\]]*\]|\(..|.)|\\\((..)|\\\[[^\]]*\]|\\m\[[^\]]*\]|\\s[+-]?\d|\\[ud&|^%:]")
WORDS = re.compile(r"[A-Za-z]+")


def good(s):
    if not (30 <= len(s) <= 240) or not s[0].isupper() or s[-1] not in ".!?":
        return False
    letters = sum(c.isalpha() or c == " " for c in s)
    return letters >= 0.85 * len(s) and len(WORDS.findall(s)) >= 6


def sentences(text):
    text = re.sub(r"\s+", " ", text).strip()
    return [s.strip() for s in SENT_SPLIT.split(text) if good(s.strip())]


def fortune_docs():
    for f in sorted(FORTUNES.glob("*")):
        if f.suffix in (".dat", ".u8") or f.is_dir() or f.is_symlink():
            continue
        try:
            txt = f.read_text(encoding="utf-8", errors="replace")
        except OSError:
            continue
        out = []
        for entry in txt.split("\n%\n"):
            # drop attribution lines ("-- Someone")
            entry = "\n".join(l for l in entry.splitlines() if not l.strip().startswith("--"))
            out.extend(sentences(entry))
        yield f"fortunes/{f.name}", out


def roff_text(src):
    keep = []
    for line in src.splitlines():
        if line.startswith((".\\\"", "'\\\"", ".TH", ".SH", ".SS", ".so", ".de", ".if", ".ie", ".el", ".ds", ".nr")):
            keep.append("\n")  # section break: no sentence spans it
            continue
        if line.startswith((".B ", ".I ", ".BR ", ".IR ", ".RB ", ".RI ", ".BI ", ".IB ")):
            line = line.split(" ", 1)[1].replace('"', "")
            line = re.sub(r"\s+(?=[,.;:)])", "", line)
        elif line.startswith((".", "'")):
            keep.append("\n")
            continue
        line = ROFF_ESC.sub("", line).replace("\\-", "-").replace("\\e", "\\").replace("\\ ", " ")
        keep.append(line)
    return " ".join(keep).split("\n")


def man_docs():
    for sec in sorted(MAN.glob("man[1-8]")):
        for f in sorted(sec.glob("*.gz")):
            try:
                src = gzip.decompress(f.read_bytes()).decode("utf-8", errors="replace")
            except (OSError, EOFError):
                continue
            out = []
            for para in roff_text(src):
                out.extend(sentences(para))
            yield f"{sec.name}/{f.name[:-3]}", out


def encode(texts, model_dir, threads, batch, parts):
    """Unit MiniLM embeddings of `texts`, in batches sorted by length (little padding); every
    32 batches are saved under `parts` so that an interrupted run resumes where it stopped."""
    import onnxruntime as ort
    from tokenizers import Tokenizer

    tok = Tokenizer.from_file(str(model_dir / "tokenizer.json"))
    tok.enable_truncation(max_length=128)
    so = ort.SessionOptions()
    so.intra_op_num_threads = threads
    so.inter_op_num_threads = 1
    # no busy-waiting between ops: the machine is shared
    so.add_session_config_entry("session.intra_op.allow_spinning", "0")
    sess = ort.InferenceSession(str(model_dir / "model.onnx"), so, providers=["CPUExecutionProvider"])
    encs = tok.encode_batch(texts)
    order = np.argsort([len(e.ids) for e in encs], kind="stable")
    out = np.zeros((len(texts), 384), np.float32)
    parts.mkdir(parents=True, exist_ok=True)
    group = batch * 32
    t0 = time.time()
    for g0 in range(0, len(order), group):
        gidx = order[g0 : g0 + group]
        part = parts / f"{g0:07d}.npy"
        if part.exists():
            out[gidx] = np.load(part)
            continue
        for bi in range(0, len(gidx), batch):
            idx = gidx[bi : bi + batch]
            n = max(len(encs[i].ids) for i in idx)
            ids = np.zeros((len(idx), n), np.int64)
            mask = np.zeros((len(idx), n), np.int64)
            for r, i in enumerate(idx):
                e = encs[i].ids
                ids[r, : len(e)] = e
                mask[r, : len(e)] = 1
            h = sess.run(None, {"input_ids": ids, "attention_mask": mask, "token_type_ids": np.zeros_like(ids)})[0]
            m = mask[:, :, None].astype(np.float32)
            v = (h * m).sum(1) / np.maximum(m.sum(1), 1e-9)
            out[idx] = v / np.linalg.norm(v, axis=1, keepdims=True)
        np.save(part, out[gidx])
        print(f"  encoded {g0 + len(gidx)}/{len(texts)} ({time.time() - t0:.0f} s)", file=sys.stderr, flush=True)
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--model-dir", type=Path, required=True)
    ap.add_argument("--nodes", type=int, default=86_400)
    ap.add_argument("--queries", type=int, default=2_000)
    ap.add_argument("--per-video", type=int, default=29)
    ap.add_argument("--seed", type=int, default=10)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--batch", type=int, default=128)
    a = ap.parse_args()
    a.out.mkdir(parents=True, exist_ok=True)
    if (a.out / "queries.npy").exists():
        print(f"cached: {a.out}", file=sys.stderr)
        return
    seen, docs = set(), []
    for name, sents in list(fortune_docs()) + list(man_docs()):
        uniq = []
        for s in sents:
            k = s.lower()
            if k not in seen:
                seen.add(k)
                uniq.append(s)
        if uniq:
            docs.append((name, uniq))
    total = sum(len(s) for _, s in docs)
    print(f"{len(docs)} documents, {total} unique sentences", file=sys.stderr)
    if total < a.nodes + a.queries:
        sys.exit(f"only {total} sentences, need {a.nodes + a.queries}")
    rng = random.Random(a.seed)
    flat = [(d, i) for d, (_, s) in enumerate(docs) for i in range(len(s))]
    held = set(rng.sample(flat, a.queries))
    queries = [docs[d][1][i] for d, i in sorted(held)]
    held_texts = set(queries)
    rng.shuffle(queries)
    rng.shuffle(docs)
    records, vid = [], 0
    for name, sents in docs:
        rest = [s for s in sents if s not in held_texts]
        for v0 in range(0, len(rest), a.per_video):
            chunk = rest[v0 : v0 + a.per_video]
            for o, s in enumerate(chunk):
                records.append({
                    "video_id": f"{name}#{vid}", "order": o,
                    "label": "Event" if o % 2 == 0 else "Scene", "description": s,
                    "source_room": name.split("/")[0], "action": "continue",
                    "target_room": name.split("/")[0],
                })
                if len(records) == a.nodes:
                    break
            vid += 1
            if len(records) == a.nodes:
                break
        if len(records) == a.nodes:
            break
    assert len(records) == a.nodes, len(records)
    print(f"{len(records)} nodes in {vid} videos, {len(queries)} held-out queries; encoding", file=sys.stderr)
    t0 = time.time()
    emb = encode([r["description"] for r in records] + queries, a.model_dir, a.threads, a.batch, a.out / "parts")
    print(f"encoded {len(emb)} sentences in {time.time() - t0:.0f} s", file=sys.stderr)
    with open(a.out / "records.jsonl", "w") as f:
        for r in records:
            f.write(json.dumps(r) + "\n")
    with open(a.out / "queries.jsonl", "w") as f:
        for q in queries:
            f.write(json.dumps({"instruction": q}) + "\n")
    np.save(a.out / "text.npy", emb[: a.nodes])
    np.save(a.out / "queries.npy", emb[a.nodes :])


if __name__ == "__main__":
    main()
