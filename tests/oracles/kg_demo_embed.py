#!/usr/bin/env python3
"""Embeds the demo KG descriptions with the independent numpy all-MiniLM-L6-v2 reference
(tests/oracles/minilm_reference.py) and writes them as a .npy [N, 384] float32 array, for
`kg build --text-npy` when the Rust encoder is not built.

usage: kg_demo_embed.py MODEL_DIR data/demo_kg/events.jsonl OUT.npy
"""
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
import minilm_reference as ref  # noqa: E402


def main():
    model_dir, records, out = Path(sys.argv[1]), Path(sys.argv[2]), sys.argv[3]
    w = ref.load_weights(model_dir)
    tok = ref.load_tokenizer(model_dir)
    texts = [json.loads(line)["description"] for line in records.read_text().splitlines() if line.strip()]
    vecs = np.stack([ref.sentence_embedding(w, tok, t)[1] for t in texts]).astype(np.float32)
    np.save(out, vecs)
    print(f"{len(texts)} descriptions -> {out} {vecs.shape}", file=sys.stderr)


if __name__ == "__main__":
    main()
