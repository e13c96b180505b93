"""Imitation of the simulator's shortest-path expert on data written by `policy-data` (nodes/sim).

    training/.venv/bin/python -m ste_policy.train --data DIR [--data DIR ...] --variant full --seed 0 --out OUT

A data directory holds one sample per decision (see nodes/sim/src/bin/policy_data.rs): the panorama's
view features and headings, the fine-retrieved video features F_n and mask, the candidates, the index of the
expert's choice (C = STOP), and two instruction ids into texts.npy: the augmented I'_t and the plain I.

Variants (the ablation of the paper's Table on textual vs visual knowledge):
  full           I'_t augmented and F_n (knowledge on)
  knowledge_off  plain I and n = 0
  text_only      I'_t augmented, n = 0 (no ASTFF input)
  visual_only    plain I, F_n (ASTFF only)

CPU only, deterministic for a seed (torch.use_deterministic_algorithms); writes OUT/<stem>.pt and the
exported OUT/<stem>.onnx + manifest (weights.provenance = "trained", with the command, seed and data hash).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import shlex
import sys
import time
from pathlib import Path

import numpy as np
import torch

from .export import export_all
from .model import PolicyConfig, StePolicy

VARIANTS = ("full", "knowledge_off", "text_only", "visual_only")
ARRAYS = ("view_feats", "view_headings", "know_feats", "know_mask", "cand_headings", "cand_dist",
          "cand_mask", "label", "text_aug", "text_plain")


def data_sha256(dirs: list[Path]) -> str:
    """SHA-256 over every data file (sorted by directory order, then name): the manifest's data hash."""
    h = hashlib.sha256()
    for d in dirs:
        for f in sorted(d.iterdir()):
            if f.is_file() and (f.suffix in (".npy", ".json")):
                h.update(f.name.encode())
                h.update(hashlib.sha256(f.read_bytes()).digest())
    return h.hexdigest()


def load(dirs: list[Path]):
    """Concatenate the samples of several directories; text ids are offset into one text table."""
    parts = {k: [] for k in ARRAYS}
    texts, lens = [], []
    meta0 = None
    offset = 0
    for d in dirs:
        meta = json.loads((d / "meta.json").read_text())
        if meta0 is None:
            meta0 = meta
        for k in ("views", "candidates", "retrieved", "d_view", "d_text", "view_encoder"):
            if meta[k] != meta0[k]:
                raise SystemExit(f"{d}: {k} = {meta[k]}, but {dirs[0]} has {meta0[k]}")
        t = np.load(d / "texts.npy")
        texts.append(t)
        lens.append(np.load(d / "text_len.npy"))
        for k in ARRAYS:
            a = np.load(d / f"{k}.npy")
            if k.startswith("text_"):
                a = a + offset
            parts[k].append(a)
        offset += t.shape[0]
    L = max(t.shape[1] for t in texts)
    texts = np.concatenate([np.pad(t, ((0, 0), (0, L - t.shape[1]), (0, 0))) for t in texts])
    out = {k: torch.from_numpy(np.concatenate(v)) for k, v in parts.items()}
    return meta0, torch.from_numpy(texts), torch.from_numpy(np.concatenate(lens)), out


def batch_inputs(idx, texts, lens, s, variant):
    aug = variant in ("full", "text_only")
    know = variant in ("full", "visual_only")
    tid = s["text_aug" if aug else "text_plain"][idx]
    L = int(lens[tid].max())
    instr = texts[tid, :L]
    mask = (torch.arange(L)[None, :] < lens[tid][:, None]).float()
    kmask = s["know_mask"][idx] if know else torch.zeros_like(s["know_mask"][idx])
    kfeat = s["know_feats"][idx] * kmask[..., None]
    return (instr, mask, s["view_feats"][idx], s["view_headings"][idx], kfeat, kmask,
            s["cand_headings"][idx], s["cand_dist"][idx], s["cand_mask"][idx])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, action="append", required=True)
    ap.add_argument("--variant", choices=VARIANTS, default="full")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--epochs", type=int, default=30)
    ap.add_argument("--batch", type=int, default=32)
    ap.add_argument("--lr", type=float, default=5e-4)
    ap.add_argument("--d-model", type=int, default=128)
    ap.add_argument("--heads", type=int, default=8)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--init", type=Path, help="start from this checkpoint (relabelled-rollout round)")
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--stem", default=None)
    a = ap.parse_args(argv)

    torch.manual_seed(a.seed)
    np.random.seed(a.seed)
    torch.set_num_threads(a.threads)
    torch.use_deterministic_algorithms(True)
    meta, texts, lens, s = load(a.data)
    n = s["label"].shape[0]
    cfg = PolicyConfig(d_view=meta["d_view"], d_model=a.d_model, heads=a.heads)
    model = StePolicy(cfg)
    if a.init:
        model.load_state_dict(torch.load(a.init, map_location="cpu", weights_only=False)["state_dict"])
    opt = torch.optim.AdamW(model.parameters(), lr=a.lr, weight_decay=0.01)
    gen = torch.Generator().manual_seed(a.seed)
    t0 = time.time()
    for epoch in range(a.epochs):
        model.train()
        perm = torch.randperm(n, generator=gen)
        tot, correct = 0.0, 0
        for i in range(0, n, a.batch):
            idx = perm[i:i + a.batch]
            scores = model(*batch_inputs(idx, texts, lens, s, a.variant))
            loss = torch.nn.functional.cross_entropy(scores, s["label"][idx])
            opt.zero_grad()
            loss.backward()
            opt.step()
            tot += float(loss) * len(idx)
            correct += int((scores.argmax(-1) == s["label"][idx]).sum())
        print(f"epoch {epoch + 1}/{a.epochs}: loss {tot / n:.4f}, train accuracy {correct / n:.3f} "
              f"({time.time() - t0:.0f} s)", flush=True)
    model.eval()
    stem = a.stem or f"policy_{a.variant}"
    a.out.mkdir(parents=True, exist_ok=True)
    weights = {
        "provenance": "trained",
        "method": "imitation of the simulator's shortest-path expert (cross-entropy on its choice)",
        "variant": a.variant,
        "command": "python -m ste_policy.train " + " ".join(shlex.quote(x) for x in (argv or sys.argv[1:])),
        "seed": a.seed,
        "epochs": a.epochs,
        "samples": n,
        "train_accuracy": correct / n,
        "data_sha256": data_sha256(a.data),
        "data": [str(d) for d in a.data],
        "world": meta.get("world"),
        "kg": meta.get("kg"),
    }
    ck = a.out / f"{stem}.pt"
    torch.save({"config": cfg.to_dict(), "state_dict": model.state_dict(), "weights": weights,
                "view_encoder": meta["view_encoder"]}, ck)
    man = export_all(model, a.out, stem, meta["view_encoder"], weights, parity=True)
    print(f"wrote {ck} and {man}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
