#!/usr/bin/env python3
"""Build the ONNX graph of all-MiniLM-L6-v2 (a 6-layer BERT) from ``model.safetensors`` without torch.

The graph is written node by node with ``onnx.helper`` (opset 13) and reads its weights from the safetensors file:

  inputs   input_ids, attention_mask, token_type_ids : int64 [batch, sequence]
  output   last_hidden_state                         : float32 [batch, sequence, 384]

  embeddings = LayerNorm(word[input_ids] + position[0:sequence] + token_type[token_type_ids])
  6 x { x = LayerNorm(x + SelfAttention(x, mask));  x = LayerNorm(x + W2 GELU_erf(W1 x)) }

Mean pooling and L2 normalisation are not in the graph: the Rust encoder does them over the attention mask.
LayerNorm is spelled out (ReduceMean/Sub/Mul/Sqrt/Div) so any ONNX engine runs it.

With ``--check`` the graph is run by onnx's own numpy ReferenceEvaluator on a few sentences and compared with the
independent numpy forward pass of tests/oracles/minilm_reference.py (max |diff| of the hidden states and cosine of
the pooled embeddings); a mismatch exits non-zero.

Usage: minilm_to_onnx.py MODEL_DIR OUT.onnx [--check]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper
from safetensors.numpy import load_file

OPSET = 13


class GraphBuilder:
    def __init__(self) -> None:
        self.nodes: list[onnx.NodeProto] = []
        self.inits: list[onnx.TensorProto] = []
        self.n = 0

    def const(self, name: str, value: np.ndarray) -> str:
        self.inits.append(numpy_helper.from_array(value, name))
        return name

    def op(self, op_type: str, inputs: list[str], **attrs) -> str:
        self.n += 1
        out = f"{op_type.lower()}_{self.n}"
        self.nodes.append(helper.make_node(op_type, inputs, [out], name=f"n{self.n}_{op_type}", **attrs))
        return out

    def linear(self, x: str, w: np.ndarray, b: np.ndarray, name: str) -> str:
        wt = self.const(name + ".weight_t", np.ascontiguousarray(w.T.astype(np.float32)))
        bb = self.const(name + ".bias", b.astype(np.float32))
        return self.op("Add", [self.op("MatMul", [x, wt]), bb])

    def layer_norm(self, x: str, g: np.ndarray, b: np.ndarray, eps: float, name: str) -> str:
        mu = self.op("ReduceMean", [x], axes=[-1], keepdims=1)
        d = self.op("Sub", [x, mu])
        var = self.op("ReduceMean", [self.op("Mul", [d, d])], axes=[-1], keepdims=1)
        e = self.const(name + ".eps", np.array(eps, dtype=np.float32))
        y = self.op("Div", [d, self.op("Sqrt", [self.op("Add", [var, e])])])
        gg = self.const(name + ".weight", g.astype(np.float32))
        bb = self.const(name + ".bias", b.astype(np.float32))
        return self.op("Add", [self.op("Mul", [y, gg]), bb])


def build(model_dir: Path) -> onnx.ModelProto:
    cfg = json.loads((model_dir / "config.json").read_text())
    w = load_file(str(model_dir / "model.safetensors"))
    hidden, heads, eps = cfg["hidden_size"], cfg["num_attention_heads"], float(cfg["layer_norm_eps"])
    layers, dh = cfg["num_hidden_layers"], hidden // heads
    if cfg.get("hidden_act") != "gelu" or cfg.get("position_embedding_type", "absolute") != "absolute":
        raise SystemExit(f"unsupported BERT config in {model_dir / 'config.json'}")
    g = GraphBuilder()
    i64 = lambda name, v: g.const(name, np.array(v, dtype=np.int64))  # noqa: E731

    # Embeddings.
    word = g.op("Gather", [g.const("embeddings.word_embeddings.weight", w["embeddings.word_embeddings.weight"]),
                           "input_ids"], axis=0)
    seq = g.op("Slice", [g.op("Shape", ["input_ids"]), i64("c.one", [1]), i64("c.two", [2])])
    pos = g.op("Slice", [g.const("embeddings.position_embeddings.weight", w["embeddings.position_embeddings.weight"]),
                         i64("c.zero", [0]), seq, i64("c.axis0", [0])])
    typ = g.op("Gather", [g.const("embeddings.token_type_embeddings.weight",
                                  w["embeddings.token_type_embeddings.weight"]), "token_type_ids"], axis=0)
    x = g.op("Add", [g.op("Add", [word, pos]), typ])
    x = g.layer_norm(x, w["embeddings.LayerNorm.weight"], w["embeddings.LayerNorm.bias"], eps, "embeddings.LayerNorm")

    # Additive attention bias [batch, 1, 1, sequence]: 0 for real tokens, -10000 for masked ones.
    m = g.op("Cast", ["attention_mask"], to=TensorProto.FLOAT)
    inv = g.op("Sub", [g.const("c.onef", np.array(1.0, dtype=np.float32)), m])
    bias = g.op("Mul", [inv, g.const("c.neg", np.array(-10000.0, dtype=np.float32))])
    bias = g.op("Unsqueeze", [bias, i64("c.unsq", [1, 2])])
    split = i64("c.split_heads", [0, -1, heads, dh])
    merge = i64("c.merge_heads", [0, -1, hidden])
    scale = g.const("c.scale", np.array(1.0 / math.sqrt(dh), dtype=np.float32))
    sqrt2 = g.const("c.sqrt2", np.array(math.sqrt(2.0), dtype=np.float32))
    half = g.const("c.half", np.array(0.5, dtype=np.float32))

    for i in range(layers):
        p = f"encoder.layer.{i}."

        def lin(v: str, name: str) -> str:
            return g.linear(v, w[p + name + ".weight"], w[p + name + ".bias"], p + name)

        def heads_of(v: str, perm: list[int]) -> str:
            return g.op("Transpose", [g.op("Reshape", [v, split])], perm=perm)

        q = heads_of(lin(x, "attention.self.query"), [0, 2, 1, 3])  # [B, h, S, dh]
        k = heads_of(lin(x, "attention.self.key"), [0, 2, 3, 1])    # [B, h, dh, S]
        v = heads_of(lin(x, "attention.self.value"), [0, 2, 1, 3])  # [B, h, S, dh]
        scores = g.op("Add", [g.op("Mul", [g.op("MatMul", [q, k]), scale]), bias])
        probs = g.op("Softmax", [scores], axis=-1)
        ctx = g.op("Reshape", [g.op("Transpose", [g.op("MatMul", [probs, v])], perm=[0, 2, 1, 3]), merge])
        x = g.layer_norm(g.op("Add", [lin(ctx, "attention.output.dense"), x]),
                         w[p + "attention.output.LayerNorm.weight"], w[p + "attention.output.LayerNorm.bias"],
                         eps, p + "attention.output.LayerNorm")
        h = lin(x, "intermediate.dense")
        h = g.op("Mul", [g.op("Mul", [h, half]), g.op("Add", [g.op("Erf", [g.op("Div", [h, sqrt2])]),
                                                             g.const(p + "c.one", np.array(1.0, np.float32))])])
        x = g.layer_norm(g.op("Add", [lin(h, "output.dense"), x]), w[p + "output.LayerNorm.weight"],
                         w[p + "output.LayerNorm.bias"], eps, p + "output.LayerNorm")

    g.nodes.append(helper.make_node("Identity", [x], ["last_hidden_state"], name="output"))
    ints = [helper.make_tensor_value_info(n, TensorProto.INT64, ["batch", "sequence"])
            for n in ("input_ids", "attention_mask", "token_type_ids")]
    out = helper.make_tensor_value_info("last_hidden_state", TensorProto.FLOAT, ["batch", "sequence", hidden])
    graph = helper.make_graph(g.nodes, "all-MiniLM-L6-v2", ints, [out], initializer=g.inits)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", OPSET)],
                              producer_name="ste-vln scripts/minilm_to_onnx.py", producer_version="1")
    model.ir_version = 8
    onnx.checker.check_model(model, full_check=True)
    return model


def check(onnx_path: Path, model_dir: Path) -> int:
    """Compare the graph (onnx ReferenceEvaluator) with the independent numpy forward pass."""
    from onnx.reference import ReferenceEvaluator

    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests" / "oracles"))
    import minilm_reference as ref  # noqa: E402

    w = ref.load_weights(model_dir)
    tok = ref.load_tokenizer(model_dir)
    sess = ReferenceEvaluator(str(onnx_path))
    worst_diff, worst_cos = 0.0, 1.0
    for text in ["find the sink", "I am thirsty, find the water for me", "café → naïve, 去厨房找水 ???"]:
        enc = tok.encode(text)
        feeds = {k: np.array([v], dtype=np.int64) for k, v in
                 (("input_ids", enc.ids), ("attention_mask", enc.attention_mask), ("token_type_ids", enc.type_ids))}
        got = sess.run(None, feeds)[0][0].astype(np.float64)
        want = ref.bert_forward(w, feeds["input_ids"][0], feeds["attention_mask"][0], feeds["token_type_ids"][0])
        worst_diff = max(worst_diff, float(np.abs(got - want).max()))
        pg, pw = got.mean(0), want.mean(0)
        worst_cos = min(worst_cos, float(pg @ pw / np.linalg.norm(pg) / np.linalg.norm(pw)))
    print(f"onnx vs numpy forward: max |hidden diff| = {worst_diff:.3g}, min pooled cosine = {worst_cos:.9f}",
          file=sys.stderr)
    return 0 if worst_diff < 1e-3 and worst_cos > 0.99999 else 1


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("model_dir", type=Path)
    ap.add_argument("out", type=Path)
    ap.add_argument("--check", action="store_true", help="compare with the numpy reference forward pass")
    args = ap.parse_args()
    model = build(args.model_dir)
    tmp = args.out.with_suffix(".onnx.tmp")
    onnx.save_model(model, str(tmp))
    tmp.replace(args.out)
    print(f"wrote {args.out} ({args.out.stat().st_size} bytes, {len(model.graph.node)} nodes)", file=sys.stderr)
    return check(args.out, args.model_dir) if args.check else 0


if __name__ == "__main__":
    sys.exit(main())
