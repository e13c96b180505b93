#!/usr/bin/env python3
"""FAISS baseline of the realistic KG benchmark (issue 10, item 5), one thread.

Exact ground truth: IndexFlatIP over the f32 unit embeddings (written to truth.npy as float32
ids for `kg bench --truth-npy`). Baselines: IndexFlatIP, and IndexIVFFlat (inner product) with
the same list count as our file, `nprobe` chosen on the tuning split (smallest reaching the
target recall), then timed one query at a time on the test split.
"""
import argparse
import json
import time

import numpy as np

NPROBE = [1, 2, 3, 4, 6, 8, 12, 16, 24, 32, 48, 64, 96, 128, 192, 256]


def recall(ids, truth, k):
    return sum(len(set(a[:k]) & set(b[:k])) for a, b in zip(ids, truth)) / (k * len(truth))


def timed(index, xq, truth, k):
    for q in xq[:50]:
        index.search(q[None, :], k)  # warm-up
    ts, out = [], []
    for q in xq:
        t0 = time.perf_counter()
        _, i = index.search(q[None, :], k)
        ts.append(time.perf_counter() - t0)
        out.append(i[0])
    ts = np.array(ts) * 1e3
    return {
        "recall": recall(out, truth, k),
        "p50_ms": float(np.percentile(ts, 50)),
        "p99_ms": float(np.percentile(ts, 99)),
        "mean_ms": float(ts.mean()),
    }


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--dir", required=True)
    ap.add_argument("--lists", type=int, default=256)
    ap.add_argument("--k", type=int, default=5)
    ap.add_argument("--tune", type=int, default=500)
    ap.add_argument("--target-recall", type=float, default=0.99)
    ap.add_argument("--json-out", required=True)
    a = ap.parse_args()
    import faiss

    faiss.omp_set_num_threads(1)
    xb = np.ascontiguousarray(np.load(f"{a.dir}/text.npy").astype(np.float32))
    xq = np.ascontiguousarray(np.load(f"{a.dir}/queries.npy").astype(np.float32))
    d = xb.shape[1]
    flat = faiss.IndexFlatIP(d)
    flat.add(xb)
    _, truth = flat.search(xq, 64)  # exact, in one batch
    np.save(f"{a.dir}/truth.npy", truth[:, : a.k].astype(np.float32))
    tq, xt = xq[: a.tune], xq[a.tune :]
    tt, xtt = truth[: a.tune, : a.k], truth[a.tune :, : a.k]
    res = {"k": a.k, "lists": a.lists, "tune": len(tq), "test": len(xt), "faiss": faiss.__version__}
    res["flat"] = timed(flat, xt, xtt, a.k)
    quant = faiss.IndexFlatIP(d)
    ivf = faiss.IndexIVFFlat(quant, d, a.lists, faiss.METRIC_INNER_PRODUCT)
    t0 = time.perf_counter()
    ivf.train(xb)
    ivf.add(xb)
    res["ivf_build_s"] = time.perf_counter() - t0
    tuning, chosen = [], None
    for np_ in (n for n in NPROBE if n <= a.lists):
        ivf.nprobe = np_
        _, i = ivf.search(tq, a.k)
        r = recall(i, tt, a.k)
        tuning.append((np_, r))
        if r >= a.target_recall:
            chosen = np_
            break
    res["tuning"] = tuning
    if chosen is not None:
        ivf.nprobe = chosen
        res["ivf"] = dict(nprobe=chosen, **timed(ivf, xt, xtt, a.k))
    with open(a.json_out, "w") as f:
        json.dump(res, f, indent=1)
    print(json.dumps(res))


if __name__ == "__main__":
    main()
