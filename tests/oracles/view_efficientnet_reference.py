"""Independent numpy forward pass of EfficientNet-Lite0 from its raw state dict (BatchNorm not folded,
explicit zero padding, im2col convolutions), the oracle of scripts/efficientnet_lite_to_onnx.py.

forward(state_dict, x [B,3,224,224] float32) -> [B,1280] pooled head features (float64).
"""
import math

import numpy as np

EPS = 1e-3
CFG = [(1, 3, 1, 1, 32, 16), (2, 3, 2, 6, 16, 24), (2, 5, 2, 6, 24, 40), (3, 3, 2, 6, 40, 80),
       (3, 5, 1, 6, 80, 112), (4, 5, 2, 6, 112, 192), (1, 3, 1, 6, 192, 320)]


def _pad_same(x, k, s):
    h = x.shape[2]
    out = -(-h // s)
    total = max((out - 1) * s + k - h, 0)
    lo, hi = total // 2, total - total // 2
    return np.pad(x, ((0, 0), (0, 0), (lo, hi), (lo, hi)))


def _conv(x, w, s, groups=1):
    k = w.shape[2]
    x = _pad_same(x, k, s)
    b, c, h, _ = x.shape
    oh = (h - k) // s + 1
    # windows [b, c, oh, ow, k, k]
    sb, sc, sh, sw = x.strides
    win = np.lib.stride_tricks.as_strided(x, (b, c, oh, oh, k, k), (sb, sc, sh * s, sw * s, sh, sw))
    if groups == 1:
        return np.einsum("bchwij,ocij->bohw", win, w, optimize=True)
    # depthwise: w [c, 1, k, k]
    return np.einsum("bchwij,cij->bchw", win, w[:, 0], optimize=True)


def _bn(x, sd, p):
    g, b = sd[p + ".weight"], sd[p + ".bias"]
    m, v = sd[p + ".running_mean"], sd[p + ".running_var"]
    return (x - m[None, :, None, None]) / np.sqrt(v[None, :, None, None] + EPS) * g[None, :, None, None] + b[None, :, None, None]


def _relu6(x):
    return np.clip(x, 0.0, 6.0)


def forward(sd, x):
    sd = {k: v.astype(np.float64) for k, v in sd.items()}
    x = x.astype(np.float64)
    x = _relu6(_bn(_conv(x, sd["_conv_stem.weight"], 2), sd, "_bn0"))
    i = 0
    for r, k, s, e, cin, cout in CFG:
        for j in range(r):
            stride, c = (s, cin) if j == 0 else (1, cout)
            p = f"_blocks.{i}."
            inp = x
            if e != 1:
                x = _relu6(_bn(_conv(x, sd[p + "_expand_conv.weight"], 1), sd, p + "_bn0"))
            x = _relu6(_bn(_conv(x, sd[p + "_depthwise_conv.weight"], stride, groups=c * e), sd, p + "_bn1"))
            x = _bn(_conv(x, sd[p + "_project_conv.weight"], 1), sd, p + "_bn2")
            if stride == 1 and c == cout:
                x = x + inp
            i += 1
    x = _relu6(_bn(_conv(x, sd["_conv_head.weight"], 1), sd, "_bn1"))
    assert math.prod(x.shape[2:]) == 49
    return x.mean(axis=(2, 3))
