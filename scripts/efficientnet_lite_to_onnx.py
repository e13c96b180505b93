"""EfficientNet-Lite0 (ImageNet, Apache-2.0) legacy .pth -> ONNX feature extractor, with numpy + onnx only.

Architecture as in the `efficientnet-lite-pytorch` 0.1.0 package (a port of TensorFlow's
efficientnet/lite builder): stem 3x3/2 to 32, 16 MBConv blocks without squeeze-excitation, ReLU6,
BatchNorm eps 1e-3, TensorFlow "SAME" static padding for a 224x224 input, head 1x1 to 1280,
global average pool. The output `features` [B, 1280] is the pooled head activation (the classifier
`_fc` is dropped). BatchNorm is folded into each convolution.

  python scripts/efficientnet_lite_to_onnx.py WEIGHTS.pth OUT.onnx [--check IMAGE...]

--check runs the ONNX with onnxruntime and compares it with the independent numpy forward pass of
tests/oracles/view_efficientnet_reference.py on random inputs and the given images (max |diff| and cosine).
"""
import argparse
import math
import os
import sys

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import torch_legacy  # noqa: E402

IMAGE = 224
BN_EPS = 1e-3
# (repeats, kernel, stride, expand, in, out) of efficientnet-lite0 (width 1.0, depth 1.0)
STAGES = [(1, 3, 1, 1, 32, 16), (2, 3, 2, 6, 16, 24), (2, 5, 2, 6, 24, 40), (3, 3, 2, 6, 40, 80),
          (3, 5, 1, 6, 80, 112), (4, 5, 2, 6, 112, 192), (1, 3, 1, 6, 192, 320)]


def blocks():
    """(index, kernel, stride, expand, in, out, input size) per MBConv block."""
    size, i = math.ceil(IMAGE / 2), 0
    for r, k, s, e, cin, cout in STAGES:
        for j in range(r):
            stride, c = (s, cin) if j == 0 else (1, cout)
            yield i, k, stride, e, c, cout, size
            size = math.ceil(size / stride)
            i += 1


def same_pads(size, k, s):
    """TensorFlow SAME padding as ONNX pads [top, left, bottom, right] (square input)."""
    out = math.ceil(size / s)
    total = max((out - 1) * s + k - size, 0)
    a, b = total // 2, total - total // 2
    return [a, a, b, b]


class Graph:
    def __init__(self, sd):
        self.sd, self.nodes, self.inits, self.n = sd, [], [], 0

    def name(self, base):
        self.n += 1
        return f"{base}_{self.n}"

    def const(self, base, arr):
        nm = self.name(base)
        self.inits.append(numpy_helper.from_array(np.ascontiguousarray(arr, dtype=np.float32), nm))
        return nm

    def conv_bn(self, x, conv, bn, k, s, size, groups=1, relu6=True):
        w = self.sd[conv + ".weight"].astype(np.float64)
        g, b = self.sd[bn + ".weight"], self.sd[bn + ".bias"]
        mean, var = self.sd[bn + ".running_mean"], self.sd[bn + ".running_var"]
        scale = g / np.sqrt(var.astype(np.float64) + BN_EPS)
        wn = self.const(conv + ".w", w * scale[:, None, None, None])
        bn_ = self.const(conv + ".b", b - mean * scale)
        y = self.name(conv)
        self.nodes.append(helper.make_node("Conv", [x, wn, bn_], [y], kernel_shape=[k, k], strides=[s, s],
                                           pads=same_pads(size, k, s), group=groups))
        if not relu6:
            return y
        z = self.name(conv + ".relu6")
        lo, hi = self.const("zero", np.array(0.0)), self.const("six", np.array(6.0))
        self.nodes.append(helper.make_node("Clip", [y, lo, hi], [z]))
        return z


def build(sd):
    g = Graph(sd)
    x = g.conv_bn("image", "_conv_stem", "_bn0", 3, 2, IMAGE)
    for i, k, s, e, cin, cout, size in blocks():
        p = f"_blocks.{i}."
        inp = x
        if e != 1:
            x = g.conv_bn(x, p + "_expand_conv", p + "_bn0", 1, 1, size)
        x = g.conv_bn(x, p + "_depthwise_conv", p + "_bn1", k, s, size, groups=cin * e)
        x = g.conv_bn(x, p + "_project_conv", p + "_bn2", 1, 1, math.ceil(size / s), relu6=False)
        if s == 1 and cin == cout:
            y = g.name(p + "add")
            g.nodes.append(helper.make_node("Add", [x, inp], [y]))
            x = y
    x = g.conv_bn(x, "_conv_head", "_bn1", 1, 1, 7)
    pooled = g.name("pool")
    g.nodes.append(helper.make_node("GlobalAveragePool", [x], [pooled]))
    g.nodes.append(helper.make_node("Flatten", [pooled], ["features"], axis=1))
    graph = helper.make_graph(
        g.nodes, "efficientnet_lite0_features",
        [helper.make_tensor_value_info("image", TensorProto.FLOAT, ["batch", 3, IMAGE, IMAGE])],
        [helper.make_tensor_value_info("features", TensorProto.FLOAT, ["batch", 1280])], g.inits)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 13)], producer_name="ste-vln")
    model.ir_version = 8
    onnx.checker.check_model(model)
    return model


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("weights")
    ap.add_argument("out")
    ap.add_argument("--check", nargs="*", default=None, metavar="IMAGE")
    a = ap.parse_args()
    sd = torch_legacy.load(a.weights)
    n_params = sum(v.size for k, v in sd.items() if not k.endswith("num_batches_tracked"))
    print(f"efficientnet-lite0: {len(sd)} tensors, {n_params} parameters")
    model = build(sd)
    onnx.save(model, a.out)
    if a.check is None:
        return
    import onnxruntime as ort
    sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests", "oracles"))
    import view_efficientnet_reference as ref
    import view_reference
    sess = ort.InferenceSession(a.out, providers=["CPUExecutionProvider"])
    rng = np.random.default_rng(7)
    inputs = [rng.standard_normal((2, 3, IMAGE, IMAGE)).astype(np.float32)]
    inputs += [view_reference.preprocess("efficientnet-lite0", p)[None] for p in a.check]
    worst = 1.0
    for x in inputs:
        got = sess.run(["features"], {"image": x})[0]
        want = ref.forward(sd, x)
        cos = (got * want).sum(1) / np.linalg.norm(got, axis=1) / np.linalg.norm(want, axis=1)
        diff = np.abs(got - want).max()
        worst = min(worst, cos.min())
        print(f"check: batch {x.shape[0]}: max |onnx - numpy| {diff:.2e}, min cosine {cos.min():.7f}")
        if cos.min() < 0.99999 or diff > 1e-3 * max(1.0, np.abs(want).max()):
            sys.exit("efficientnet_lite_to_onnx.py: ONNX disagrees with the numpy reference")
    print(f"check: ok (worst cosine {worst:.7f})")


if __name__ == "__main__":
    main()
