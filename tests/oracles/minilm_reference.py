#!/usr/bin/env python3
"""Independent numpy reference for the all-MiniLM-L6-v2 sentence encoder.

BERT forward pass (word + position + token-type embeddings, LayerNorm, 6 post-LN self-attention layers with the
attention mask, exact erf GELU feed-forward) straight from ``model.safetensors``, then mean pooling over the attention
mask and L2 normalisation, i.e. what sentence-transformers computes for this model (modules.json: Transformer,
Pooling(mean), Normalize).  Computed in float64 so it is a stricter reference than any float32 engine.

Token ids come from the HuggingFace ``tokenizers`` package with padding off and truncation at 256 tokens
(sentence-transformers' ``max_seq_length`` for this model; the bundled tokenizer.json itself says 128).

Usage:
  minilm_reference.py MODEL_DIR [--out tests/oracles/data/minilm_reference.jsonl]

Writes one JSON object per instruction: {"text", "ids", "vector"}.  It shares no code with the ONNX builder
(scripts/minilm_to_onnx.py) nor with the Rust encoder.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np
from safetensors.numpy import load_file
from tokenizers import Tokenizer

MAX_TOKENS = 256

# The instruction test set: navigation-style, spoken-style, punctuation, non-ASCII, numbers, a long one.
INSTRUCTIONS = [
    "find the sink",
    "I am thirsty, find the water for me",
    "I want to take a nap",
    "where can I wash my clothes?",
    "Go to the kitchen and stop next to the fridge.",
    "Walk out of the bedroom, turn left, and wait by the stairs.",
    "take me somewhere I can brush my teeth",
    "um, could you, like, go find the TV remote?",
    "Exit the bathroom → walk down the hallway → enter the bedroom",
    "living room",
    "Stop!",
    "???",
    "Turn right at the second door, then go straight for 3 meters.",
    "Where is the washing machine",
    "I'm cold; bring me to the wardrobe so I can grab a sweater.",
    "Go past the dining table and wait near the window.",
    "Ve a la cocina y busca el refrigerador.",
    "Geh ins Badezimmer und warte am Waschbecken.",
    "去厨房找水",
    "café, naïve façade — résumé",
    "Go   to    the\tbalcony\n please",
    "FIND THE BATHROOM NOW",
    "the car keys are probably in the garage, go look",
    "can you check whether I left the stove on",
    "I need to print something, go to the study",
    "head upstairs and find the guest room 🙂",
    "a",
    "walk to the front door and wait for the delivery person at the entrance",
    "Leave the living room, pass the sofa, turn into the corridor and enter the second room on the right "
    "where the laundry basket is; stop in front of the dryer.",
    " ".join(["Go through the hallway past the kitchen and the living room, then continue to the bedroom."] * 110),
]


def load_weights(model_dir: Path) -> dict[str, np.ndarray]:
    return {k: v.astype(np.float64) for k, v in load_file(str(model_dir / "model.safetensors")).items()}


def load_tokenizer(model_dir: Path) -> Tokenizer:
    tok = Tokenizer.from_file(str(model_dir / "tokenizer.json"))
    tok.no_padding()
    tok.enable_truncation(max_length=MAX_TOKENS)
    return tok


def _layer_norm(x: np.ndarray, g: np.ndarray, b: np.ndarray, eps: float) -> np.ndarray:
    mu = x.mean(-1, keepdims=True)
    var = ((x - mu) ** 2).mean(-1, keepdims=True)
    return (x - mu) / np.sqrt(var + eps) * g + b


def _gelu(x: np.ndarray) -> np.ndarray:
    erf = np.vectorize(math.erf)
    return 0.5 * x * (1.0 + erf(x / math.sqrt(2.0)))


def bert_forward(w: dict[str, np.ndarray], ids: np.ndarray, mask: np.ndarray, types: np.ndarray,
                 heads: int = 12, eps: float = 1e-12) -> np.ndarray:
    """Last hidden state [S, H] for one sequence (ids, mask, types: int arrays of length S)."""
    s = ids.shape[0]
    x = (w["embeddings.word_embeddings.weight"][ids]
         + w["embeddings.position_embeddings.weight"][:s]
         + w["embeddings.token_type_embeddings.weight"][types])
    x = _layer_norm(x, w["embeddings.LayerNorm.weight"], w["embeddings.LayerNorm.bias"], eps)
    h = x.shape[1]
    dh = h // heads
    bias = (1.0 - mask.astype(np.float64)) * np.finfo(np.float64).min / 2  # masked keys get ~zero weight
    n_layers = 1 + max(int(k.split(".")[2]) for k in w if k.startswith("encoder.layer."))
    for i in range(n_layers):
        p = f"encoder.layer.{i}."

        def lin(name: str, v: np.ndarray) -> np.ndarray:
            return v @ w[p + name + ".weight"].T + w[p + name + ".bias"]

        q = lin("attention.self.query", x).reshape(s, heads, dh).transpose(1, 0, 2)
        k = lin("attention.self.key", x).reshape(s, heads, dh).transpose(1, 0, 2)
        v = lin("attention.self.value", x).reshape(s, heads, dh).transpose(1, 0, 2)
        scores = q @ k.transpose(0, 2, 1) / math.sqrt(dh) + bias[None, None, :]
        scores -= scores.max(-1, keepdims=True)
        probs = np.exp(scores)
        probs /= probs.sum(-1, keepdims=True)
        ctx = (probs @ v).transpose(1, 0, 2).reshape(s, h)
        x = _layer_norm(lin("attention.output.dense", ctx) + x,
                        w[p + "attention.output.LayerNorm.weight"], w[p + "attention.output.LayerNorm.bias"], eps)
        ff = lin("output.dense", _gelu(lin("intermediate.dense", x)))
        x = _layer_norm(ff + x, w[p + "output.LayerNorm.weight"], w[p + "output.LayerNorm.bias"], eps)
    return x


def sentence_embedding(w: dict[str, np.ndarray], tok: Tokenizer, text: str) -> tuple[list[int], np.ndarray]:
    enc = tok.encode(text)
    ids = np.array(enc.ids, dtype=np.int64)
    mask = np.array(enc.attention_mask, dtype=np.int64)
    types = np.array(enc.type_ids, dtype=np.int64)
    hidden = bert_forward(w, ids, mask, types)
    m = mask.astype(np.float64)[:, None]
    pooled = (hidden * m).sum(0) / max(m.sum(), 1e-9)
    return enc.ids, pooled / max(np.linalg.norm(pooled), 1e-12)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("model_dir", type=Path)
    ap.add_argument("--out", type=Path,
                    default=Path(__file__).resolve().parent / "data" / "minilm_reference.jsonl")
    args = ap.parse_args()
    w = load_weights(args.model_dir)
    tok = load_tokenizer(args.model_dir)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    with args.out.open("w", encoding="utf-8") as f:
        for text in INSTRUCTIONS:
            ids, vec = sentence_embedding(w, tok, text)
            f.write(json.dumps({"text": text, "ids": ids, "vector": [round(float(x), 9) for x in vec]},
                               ensure_ascii=False) + "\n")
    print(f"wrote {len(INSTRUCTIONS)} reference vectors to {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
