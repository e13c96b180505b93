"""Export a StePolicy to ONNX + manifest (crates/policy/CONTRACT.md), and write parity vectors.

    training/.venv/bin/python -m ste_policy.export --out DIR [--checkpoint ckpt.pt] [--d-model 128] ...

Without --checkpoint the weights are a seeded random initialisation: such a model is for the parity test
only and its manifest says so (weights.provenance = "random-init").
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import sys
from pathlib import Path

import numpy as np
import torch

from .model import (
    INPUT_NAMES,
    OUTPUT_NAMES,
    PolicyConfig,
    StePolicy,
    astff_param_count,
    count_params,
)

CONTRACT_VERSION = 1
FORMAT = "ste-vln-policy"
OPSET = 23
TEXT_ENCODER = "all-MiniLM-L6-v2"
MAX_TOKENS = 256

MEANINGS = {
    "instr_emb": "augmented instruction I'_t = [I; <EVENT>; T1..; <SCENE>; T..] as all-MiniLM-L6-v2 "
    "last_hidden_state token embeddings ([CLS] .. [SEP], not pooled, not normalised)",
    "instr_mask": "1.0 for a real token of instr_emb, 0.0 for padding",
    "view_feats": "panorama: one view-encoder feature per view (f_t^v), as the KG's video features are made",
    "view_headings": "(sin, cos) of each view's heading relative to the robot's heading (counter-clockwise +)",
    "know_feats": "retrieved video features F_n of the fine-retrieved events (zeros where know_mask is 0)",
    "know_mask": "1.0 for a retrieved feature, 0.0 for padding; all 0 = knowledge off (n = 0)",
    "cand_headings": "(sin, cos) of each candidate waypoint's heading relative to the robot's heading",
    "cand_dist": "distance from the robot to each candidate waypoint, metres",
    "cand_mask": "1.0 for a real candidate, 0.0 for padding",
    "scores": "one logit per candidate (same order as cand_*), then STOP as the last entry; "
    "masked candidates score -1e9; the action is the argmax",
}


def shapes(cfg: PolicyConfig) -> dict[str, list]:
    return {
        "instr_emb": ["batch", "tokens", cfg.d_text],
        "instr_mask": ["batch", "tokens"],
        "view_feats": ["batch", "views", cfg.d_view],
        "view_headings": ["batch", "views", 2],
        "know_feats": ["batch", "retrieved", cfg.d_view],
        "know_mask": ["batch", "retrieved"],
        "cand_headings": ["batch", "candidates", 2],
        "cand_dist": ["batch", "candidates"],
        "cand_mask": ["batch", "candidates"],
        "scores": ["batch", "candidates + 1"],
    }


def example_inputs(cfg: PolicyConfig, b: int, l: int, v: int, n: int, c: int, gen: torch.Generator,
                   n_valid: int | None = None, c_valid: int | None = None, l_valid: int | None = None):
    """Random inputs with the right structure (unit-circle headings, masks with a valid prefix)."""

    def heads(k):
        a = torch.rand(b, k, generator=gen) * 2 * math.pi - math.pi
        return torch.stack([torch.sin(a), torch.cos(a)], dim=-1)

    def prefix_mask(k, valid):
        m = torch.zeros(b, k)
        m[:, : (k if valid is None else valid)] = 1.0
        return m

    know_mask = prefix_mask(n, n_valid)
    know = torch.randn(b, n, cfg.d_view, generator=gen) * know_mask[..., None]
    instr_mask = prefix_mask(l, l_valid)
    return (
        torch.randn(b, l, cfg.d_text, generator=gen) * 0.5 * instr_mask[..., None],
        instr_mask,
        torch.randn(b, v, cfg.d_view, generator=gen),
        heads(v),
        know,
        know_mask,
        heads(c),
        torch.rand(b, c, generator=gen) * 3.0 + 0.2,
        prefix_mask(c, c_valid),
    )


def export_onnx(model: StePolicy, path: Path) -> None:
    cfg = model.cfg
    gen = torch.Generator().manual_seed(1234)
    # batch >= 2 and distinct sizes per axis, so the exporter keeps every axis symbolic
    ex = example_inputs(cfg, 2, 7, 5, 3, 4, gen)
    batch = torch.export.Dim("batch", min=1, max=64)
    tokens = torch.export.Dim("tokens", min=1, max=MAX_TOKENS)
    views = torch.export.Dim("views", min=1, max=64)
    retrieved = torch.export.Dim("retrieved", min=1, max=64)
    candidates = torch.export.Dim("candidates", min=1, max=64)
    dyn = {
        "instr_emb": {0: batch, 1: tokens},
        "instr_mask": {0: batch, 1: tokens},
        "view_feats": {0: batch, 1: views},
        "view_headings": {0: batch, 1: views},
        "know_feats": {0: batch, 1: retrieved},
        "know_mask": {0: batch, 1: retrieved},
        "cand_headings": {0: batch, 1: candidates},
        "cand_dist": {0: batch, 1: candidates},
        "cand_mask": {0: batch, 1: candidates},
    }
    model.eval()
    prog = torch.onnx.export(
        model,
        ex,
        dynamo=True,
        opset_version=OPSET,
        input_names=INPUT_NAMES,
        output_names=OUTPUT_NAMES,
        dynamic_shapes=dyn,
        external_data=False,
        optimize=True,
        verbose=False,
    )
    prog.save(str(path), external_data=False)


def stamp_metadata(path: Path, meta: dict[str, str]) -> None:
    """Write the contract's identity into the ONNX metadata_props (checked against the manifest at load)."""
    import onnx

    m = onnx.load(str(path))
    del m.metadata_props[:]
    for k in sorted(meta):
        p = m.metadata_props.add()
        p.key = k
        p.value = meta[k]
    m.producer_name = "ste-vln training/ste_policy"
    m.doc_string = "STE-VLN policy (ASTFF + cross-modal block + scoring head); contract: crates/policy/CONTRACT.md"
    onnx.save(m, str(path))


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def write_parity(model: StePolicy, path: Path) -> None:
    """Batch-1 cases (the runtime pins batch = 1): inputs and the reference's outputs, as JSON."""
    cfg = model.cfg
    gen = torch.Generator().manual_seed(42)
    cases = [
        ("knowledge_on", dict(l=12, v=8, n=3, c=5)),
        ("knowledge_off_n0", dict(l=9, v=8, n=1, c=4, n_valid=0)),
        ("padded_candidates_and_tokens", dict(l=15, v=6, n=4, c=6, n_valid=2, c_valid=3, l_valid=11)),
        ("single_candidate_single_view", dict(l=3, v=1, n=2, c=1)),
    ]
    out = {"contract_version": CONTRACT_VERSION, "tolerance": 1e-4, "cases": []}
    model.eval()
    for name, kw in cases:
        ins = example_inputs(cfg, 1, kw["l"], kw["v"], kw["n"], kw["c"], gen,
                             kw.get("n_valid"), kw.get("c_valid"), kw.get("l_valid"))
        with torch.no_grad():
            scores = model(*ins)
        out["cases"].append({
            "name": name,
            "inputs": {
                k: {"shape": list(t.shape), "data": [float(x) for x in t.reshape(-1).tolist()]}
                for k, t in zip(INPUT_NAMES, ins)
            },
            "outputs": {"scores": {"shape": list(scores.shape),
                                   "data": [float(x) for x in scores.reshape(-1).tolist()]}},
        })
    path.write_text(json.dumps(out, separators=(",", ":")) + "\n")


def manifest(cfg: PolicyConfig, onnx_name: str, onnx_sha: str, view_encoder: str, weights: dict) -> dict:
    sh = shapes(cfg)
    io = lambda names: [  # noqa: E731
        {"name": n, "dtype": "float32", "shape": sh[n], "meaning": MEANINGS[n]} for n in names
    ]
    return {
        "format": FORMAT,
        "contract_version": CONTRACT_VERSION,
        "model": {"file": onnx_name, "sha256": onnx_sha, "opset": OPSET,
                  "exporter": f"torch {torch.__version__} torch.onnx.export(dynamo=True)"},
        "dims": {"d_text": cfg.d_text, "d_view": cfg.d_view, "d_model": cfg.d_model,
                 "heads": cfg.heads, "ffn_mult": cfg.ffn_mult},
        "text_encoder": {"name": TEXT_ENCODER, "output": "last_hidden_state", "dim": cfg.d_text,
                         "max_tokens": MAX_TOKENS,
                         "special_tokens": {"event": "<EVENT>", "scene": "<SCENE>"},
                         "special_token_handling": "plain text through the MiniLM WordPiece tokenizer"},
        "view_encoder": {"name": view_encoder, "dim": cfg.d_view},
        "counts": {
            "batch": {"fixed": 1},
            "tokens": {"dynamic": True, "min": 1, "max": MAX_TOKENS},
            "views": {"dynamic": True, "min": 1, "max": 64},
            "retrieved": {"dynamic": True, "min": 1, "max": 64,
                          "note": "n = 0 is one zero row with know_mask 0"},
            "candidates": {"dynamic": True, "min": 1, "max": 64},
        },
        "inputs": io(INPUT_NAMES),
        "outputs": io(OUTPUT_NAMES),
        "stop_index": "last",
        "weights": weights,
    }


def onnx_metadata(cfg: PolicyConfig, view_encoder: str) -> dict[str, str]:
    return {
        "ste.format": FORMAT,
        "ste.contract_version": str(CONTRACT_VERSION),
        "ste.text_encoder": TEXT_ENCODER,
        "ste.view_encoder": view_encoder,
        "ste.d_text": str(cfg.d_text),
        "ste.d_view": str(cfg.d_view),
        "ste.d_model": str(cfg.d_model),
        "ste.heads": str(cfg.heads),
    }


def export_all(model: StePolicy, out: Path, stem: str, view_encoder: str, weights: dict,
               parity: bool) -> Path:
    out.mkdir(parents=True, exist_ok=True)
    onnx_path = out / f"{stem}.onnx"
    export_onnx(model, onnx_path)
    stamp_metadata(onnx_path, onnx_metadata(model.cfg, view_encoder))
    man = manifest(model.cfg, onnx_path.name, sha256(onnx_path), view_encoder, weights)
    man_path = out / f"{stem}.manifest.json"
    man_path.write_text(json.dumps(man, indent=2) + "\n")
    if parity:
        write_parity(model, out / f"{stem}.parity.json")
    return man_path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--stem", default="policy")
    ap.add_argument("--checkpoint", type=Path, help="a training checkpoint (.pt); default: random init")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--d-model", type=int, default=128)
    ap.add_argument("--heads", type=int, default=8)
    ap.add_argument("--ffn-mult", type=int, default=2)
    ap.add_argument("--d-view", type=int, default=384)
    ap.add_argument("--view-encoder", default="dinov2-small-cls")
    ap.add_argument("--no-parity", action="store_true")
    a = ap.parse_args(argv)
    torch.manual_seed(a.seed)
    if a.checkpoint:
        ck = torch.load(a.checkpoint, map_location="cpu", weights_only=False)
        cfg = PolicyConfig(**ck["config"])
        model = StePolicy(cfg)
        model.load_state_dict(ck["state_dict"])
        weights = ck["weights"]
        view_encoder = ck.get("view_encoder", a.view_encoder)
    else:
        cfg = PolicyConfig(d_view=a.d_view, d_model=a.d_model, heads=a.heads, ffn_mult=a.ffn_mult)
        model = StePolicy(cfg)
        weights = {"provenance": "random-init",
                   "note": f"seeded random initialisation (torch.manual_seed({a.seed})): for the parity "
                           "test only, NOT a trained policy",
                   "seed": a.seed}
        view_encoder = a.view_encoder
    model.eval()
    man = export_all(model, a.out, a.stem, view_encoder, weights, not a.no_parity)
    print(f"wrote {man}")
    print(f"policy parameters: {count_params(model):,}")
    print(f"ASTFF parameters at d={cfg.d_model}: {count_params(model.astff):,}")
    for ffn in (2, 0):
        print(f"ASTFF parameters at the paper's d=768, H=8, ffn_mult={ffn}: "
              f"{astff_param_count(768, 8, ffn):,} (paper: 4.73 M)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
