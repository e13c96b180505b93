#!/usr/bin/env python3
"""Independent oracle for ste-vision: encodes real camera frames the way ROS drivers and
image_transport do, and writes the pixels an independent decoder (numpy / OpenCV / Pillow)
gets from them. Also distortion-model and back-projection references from OpenCV / numpy.

usage: vision_oracle.py images OUTDIR SHARED_DIR
       vision_oracle.py camera OUTDIR SHARED_DIR
Writes OUTDIR/manifest.json (a list of cases) plus raw files it names.
"""
import io
import json
import os
import struct
import sys

import cv2
import numpy as np
from PIL import Image as PilImage

RNG = np.random.default_rng(11)


def rgbd_paths(shared):
    base = os.path.join(shared, "data/real-rgbd")
    tum = os.path.join(base, "tum-fr1-rpy")
    rgb = sorted(os.listdir(os.path.join(tum, "rgb")))[0]
    dep = sorted(os.listdir(os.path.join(tum, "depth")))[0]
    return {
        "tum_rgb": os.path.join(tum, "rgb", rgb),
        "tum_depth": os.path.join(tum, "depth", dep),
        "rtab_rgb": os.path.join(base, "rtabmap/rgbd/rgb/17.jpg"),
        "rtab_depth": os.path.join(base, "rtabmap/rgbd/depth/17.png"),
        "rtab_rgb154": os.path.join(base, "rtabmap/rgbd/rgb/154.jpg"),
        "rtab_depth154": os.path.join(base, "rtabmap/rgbd/depth/154.png"),
    }


class Out:
    def __init__(self, d):
        self.d = d
        self.cases = []

    def put(self, name, arr_or_bytes):
        p = os.path.join(self.d, name)
        with open(p, "wb") as f:
            f.write(arr_or_bytes if isinstance(arr_or_bytes, bytes) else arr_or_bytes.tobytes())
        return name

    def case(self, **kw):
        self.cases.append(kw)


def padded_rows(arr2d_bytes_rows, pad):
    """rows: (h, row_bytes) uint8 -> bytes with `pad` junk bytes after each row."""
    h, rb = arr2d_bytes_rows.shape
    out = np.empty((h, rb + pad), np.uint8)
    out[:, :rb] = arr2d_bytes_rows
    out[:, rb:] = RNG.integers(0, 256, (h, pad), dtype=np.uint8)
    return out.tobytes(), rb + pad


def raw_image(out, name, enc, rows, width, height, expected, exp_kind, big=0, pad=0, tol=0.0):
    data, step = padded_rows(rows, pad)
    out.case(
        name=name, kind="image", encoding=enc, width=width, height=height, step=step,
        is_bigendian=big, data=out.put(name + ".bin", data),
        expected=out.put(name + ".exp", expected), expected_kind=exp_kind, tol=tol,
    )


def images(outdir, shared):
    p = rgbd_paths(shared)
    out = Out(outdir)
    for src, path in [("tum", p["tum_rgb"]), ("rtab", p["rtab_rgb"])]:
        # Pillow reads the file; the expected pixels are what it decodes.
        rgb = np.asarray(PilImage.open(path).convert("RGB"), dtype=np.uint8)
        h, w, _ = rgb.shape
        bgr = cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)
        alpha = RNG.integers(0, 256, (h, w, 1), dtype=np.uint8)
        rgba = np.concatenate([rgb, alpha], axis=2)
        bgra = np.concatenate([bgr, alpha], axis=2)
        grey = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
        grey3 = np.repeat(grey[:, :, None], 3, axis=2)
        for pad in (0, 13):
            sfx = f"{src}_pad{pad}"
            raw_image(out, f"rgb8_{sfx}", "rgb8", rgb.reshape(h, -1), w, h, rgb, "rgb8", pad=pad)
            raw_image(out, f"bgr8_{sfx}", "bgr8", bgr.reshape(h, -1), w, h, rgb, "rgb8", pad=pad)
            raw_image(out, f"rgba8_{sfx}", "rgba8", rgba.reshape(h, -1), w, h, rgb, "rgb8", pad=pad)
            raw_image(out, f"bgra8_{sfx}", "bgra8", bgra.reshape(h, -1), w, h, rgb, "rgb8", pad=pad)
            raw_image(out, f"mono8_{sfx}", "mono8", grey, w, h, grey3, "rgb8", pad=pad)
        # mono16: a 16-bit grey image (grey * 257 + noise), both byte orders.
        g16 = (grey.astype(np.uint32) * 257 + RNG.integers(0, 200, grey.shape)).clip(0, 65535).astype(np.uint16)
        for big in (0, 1):
            dt = ">u2" if big else "<u2"
            rows = g16.astype(dt).view(np.uint8).reshape(h, -1)
            raw_image(out, f"mono16_{src}_be{big}", "mono16", rows, w, h, g16.astype("<u2"), "mono16", big=big, pad=6)
        # 4:2:2: Y from the real image's luma, U/V from its chroma (any bytes are valid input);
        # the expected pixels are OpenCV's conversion (what cv_bridge does).
        yuv = cv2.cvtColor(rgb, cv2.COLOR_RGB2YUV)
        y = yuv[:, :, 0]
        u = ((yuv[:, 0::2, 1].astype(np.uint16) + yuv[:, 1::2, 1]) // 2).astype(np.uint8)
        v = ((yuv[:, 0::2, 2].astype(np.uint16) + yuv[:, 1::2, 2]) // 2).astype(np.uint8)
        uyvy = np.empty((h, w * 2), np.uint8)
        uyvy[:, 0::4] = u
        uyvy[:, 1::4] = y[:, 0::2]
        uyvy[:, 2::4] = v
        uyvy[:, 3::4] = y[:, 1::2]
        yuyv = np.empty((h, w * 2), np.uint8)
        yuyv[:, 0::4] = y[:, 0::2]
        yuyv[:, 1::4] = u
        yuyv[:, 2::4] = y[:, 1::2]
        yuyv[:, 3::4] = v
        exp_uyvy = cv2.cvtColor(uyvy.reshape(h, w, 2), cv2.COLOR_YUV2RGB_UYVY)
        exp_yuyv = cv2.cvtColor(yuyv.reshape(h, w, 2), cv2.COLOR_YUV2RGB_YUY2)
        raw_image(out, f"yuv422_{src}", "yuv422", uyvy, w, h, exp_uyvy, "rgb8", pad=4, tol=1.0)
        raw_image(out, f"yuv422_yuy2_{src}", "yuv422_yuy2", yuyv, w, h, exp_yuyv, "rgb8", pad=0, tol=1.0)

        # CompressedImage as compressed_image_transport writes it: cv::imencode of the BGR image.
        ok, jpg = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, 95])
        assert ok
        jpg = jpg.tobytes()
        exp = np.asarray(PilImage.open(io.BytesIO(jpg)).convert("RGB"), dtype=np.uint8)
        for fmt in ("rgb8; jpeg compressed bgr8", "jpeg"):
            out.case(name=f"jpeg_{src}_{fmt[:4]}", kind="compressed", format=fmt,
                     data=out.put(f"jpeg_{src}_{fmt[:4]}.bin", jpg), width=w, height=h,
                     expected=out.put(f"jpeg_{src}_{fmt[:4]}.exp", exp), expected_kind="rgb8", tol=8.0, mean_tol=0.5)
        ok, png = cv2.imencode(".png", bgr)
        out.case(name=f"png_{src}", kind="compressed", format="bgr8; png compressed bgr8",
                 data=out.put(f"png_{src}.bin", png.tobytes()), width=w, height=h,
                 expected=out.put(f"png_{src}.exp", rgb), expected_kind="rgb8", tol=0.0)
        ok, pngg = cv2.imencode(".png", grey)
        out.case(name=f"png_mono8_{src}", kind="compressed", format="png",
                 data=out.put(f"png_mono8_{src}.bin", pngg.tobytes()), width=w, height=h,
                 expected=out.put(f"png_mono8_{src}.exp", grey3), expected_kind="rgb8", tol=0.0)
        ok, jpgg = cv2.imencode(".jpg", grey)
        expg = np.asarray(PilImage.open(io.BytesIO(jpgg.tobytes())).convert("RGB"), dtype=np.uint8)
        out.case(name=f"jpeg_mono8_{src}", kind="compressed", format="mono8; jpeg compressed mono8",
                 data=out.put(f"jpeg_mono8_{src}.bin", jpgg.tobytes()), width=w, height=h,
                 expected=out.put(f"jpeg_mono8_{src}.exp", expg), expected_kind="rgb8", tol=8.0, mean_tol=0.5)
        ok, png16 = cv2.imencode(".png", g16)
        out.case(name=f"png_mono16_{src}", kind="compressed", format="mono16; png compressed mono16",
                 data=out.put(f"png_mono16_{src}.bin", png16.tobytes()), width=w, height=h,
                 expected=out.put(f"png_mono16_{src}.exp", g16.astype("<u2")), expected_kind="mono16", tol=0.0)

    # Depth: TUM (5000 = 1 m -> mm = /5) and rtabmap (mm).
    for src, path, scale in [("tum", p["tum_depth"], 5), ("rtab", p["rtab_depth"], 1), ("rtab154", p["rtab_depth154"], 1)]:
        raw = cv2.imread(path, cv2.IMREAD_UNCHANGED)
        assert raw.dtype == np.uint16
        mm = (raw // scale).astype(np.uint16)
        h, w = mm.shape
        metres = np.where(mm == 0, np.nan, mm.astype(np.float32) * np.float32(0.001)).astype("<f4")
        for big in (0, 1):
            dt = ">u2" if big else "<u2"
            raw_image(out, f"16UC1_{src}_be{big}", "16UC1", mm.astype(dt).view(np.uint8).reshape(h, -1), w, h,
                      metres, "depth", big=big, pad=10 * big, tol=1e-6)
        m32 = metres.copy()
        # Some invalid pixels of every kind a driver writes.
        m32[0, :5] = [0.0, np.inf, -1.0, np.nan, -np.inf]
        exp32 = np.where(np.isfinite(m32) & (m32 > 0), m32, np.nan).astype("<f4")
        for big in (0, 1):
            dt = ">f4" if big else "<f4"
            raw_image(out, f"32FC1_{src}_be{big}", "32FC1", m32.astype(dt).view(np.uint8).reshape(h, -1), w, h,
                      exp32, "depth", big=big, pad=8, tol=0.0)
        # compressedDepth 16UC1: ConfigHeader {int32 format; float depthParam[2]} + 16-bit PNG.
        ok, png = cv2.imencode(".png", mm)
        hdr = struct.pack("<iff", 0, 0.0, 0.0)
        for fmt in ("16UC1; compressedDepth", "16UC1; compressedDepth png"):
            nm = f"cdepth16_{src}_{len(fmt)}"
            out.case(name=nm, kind="compressed", format=fmt, data=out.put(nm + ".bin", hdr + png.tobytes()),
                     width=w, height=h, expected=out.put(nm + ".exp", metres), expected_kind="depth", tol=1e-6)
        # compressedDepth 32FC1: inverse-depth quantisation as compressed_depth_image_transport's
        # codec (depth_max 10 m, depth_quantization 100), written here in numpy.
        dq, dmax = np.float32(100.0), np.float32(10.0)
        qa = np.float32(dq * (dq + np.float32(1.0)))
        qb = np.float32(np.float32(1.0) - qa / dmax)
        d = m32.astype(np.float32)
        with np.errstate(divide="ignore", invalid="ignore"):
            keep = d < dmax  # NaN compares false -> 0, as in the C++ loop
            inv = np.where(keep, qa / d + qb, 0.0).astype(np.float32)
            # float -> unsigned short conversion truncates (values here are in range)
            inv16 = np.where(np.isfinite(inv) & (inv >= 0) & (inv < 65536), inv, 0).astype(np.uint16)
            dec = np.where(inv16 != 0, qa / (inv16.astype(np.float32) - qb), np.nan).astype(np.float32)
        dec = np.where(np.isfinite(dec) & (dec > 0), dec, np.nan).astype("<f4")
        ok, png = cv2.imencode(".png", inv16)
        hdr = struct.pack("<iff", 0, float(qa), float(qb))
        nm = f"cdepth32_{src}"
        out.case(name=nm, kind="compressed", format="32FC1; compressedDepth png",
                 data=out.put(nm + ".bin", hdr + png.tobytes()), width=w, height=h,
                 expected=out.put(nm + ".exp", dec), expected_kind="depth", tol=1e-5,
                 quant_error_m=float(np.nanmax(np.abs(dec - np.where(keep & (inv16 != 0), d, np.nan)))))
    with open(os.path.join(outdir, "manifest.json"), "w") as f:
        json.dump(out.cases, f, indent=1)


def read_calib(path):
    """rtabmap's OpenCV YAML (matrices without `dt`, which cv2.FileStorage refuses)."""
    import re
    text = open(path).read()
    def mat(name, rows, cols):
        m = re.search(name + r":.*?data:\s*\[([^\]]*)\]", text, re.S)
        return np.array([float(x) for x in m.group(1).replace("\n", " ").split(",")]).reshape(rows, cols)
    return mat("camera_matrix", 3, 3), mat("local_transform", 3, 4)


def camera(outdir, shared):
    """Distortion models (OpenCV) and a depth back-projection into the base frame (numpy)."""
    res = {"models": []}
    K_tum = np.array([[517.3, 0, 318.6], [0, 516.5, 255.3], [0, 0, 1]])
    models = [
        ("plumb_bob", K_tum, np.array([0.2624, -0.9531, -0.0054, 0.0026, 1.1633])),
        # A D435-like lens with a rational model (coefficients of a calibrated wide lens).
        ("rational_polynomial", np.array([[610.0, 0, 322.0], [0, 611.0, 241.0], [0, 0, 1]]),
         np.array([0.31, -0.12, 0.0011, -0.0007, 0.02, 0.65, -0.05, 0.07])),
        ("equidistant", np.array([[285.0, 0, 424.0], [0, 286.0, 400.0], [0, 0, 1]]),
         np.array([-0.0077, 0.0443, -0.0417, 0.0078])),
    ]
    xs = np.linspace(-0.55, 0.55, 12)
    ys = np.linspace(-0.42, 0.42, 9)
    norm = np.array([[x, y] for y in ys for x in xs])
    for name, K, D in models:
        pts3 = np.concatenate([norm, np.ones((len(norm), 1))], axis=1).reshape(-1, 1, 3)
        if name == "equidistant":
            px, _ = cv2.fisheye.projectPoints(pts3, np.zeros(3), np.zeros(3), K, D)
            und = cv2.fisheye.undistortPoints(px, K, D, criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-14))
        else:
            px, _ = cv2.projectPoints(pts3, np.zeros(3), np.zeros(3), K, D)
            und = cv2.undistortPoints(px, K, D, None, None, None,
                                      (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-14))
        res["models"].append({
            "model": name, "k": K.reshape(-1).tolist(), "d": D.tolist(),
            "normalised": norm.tolist(), "pixels": px.reshape(-1, 2).tolist(),
            "undistorted": und.reshape(-1, 2).tolist(),
        })
    # rtabmap frame 17: K and base->camera (optical) local_transform from its calib yaml.
    base = os.path.join(shared, "data/real-rgbd/rtabmap/rgbd")
    for frame in ("17", "154"):
        K, T = read_calib(os.path.join(base, "calib", frame + ".yaml"))
        depth = cv2.imread(os.path.join(base, "depth", frame + ".png"), cv2.IMREAD_UNCHANGED)
        h, w = depth.shape
        vs, us = np.nonzero(depth)
        pick = RNG.choice(len(us), 400, replace=False)
        u, v = us[pick], vs[pick]
        z = depth[v, u].astype(np.float64) / 1000.0
        cam = np.stack([(u - K[0, 2]) / K[0, 0] * z, (v - K[1, 2]) / K[1, 1] * z, z], axis=1)
        R, t = T[:, :3], T[:, 3]
        pb = cam @ R.T + t
        # Floor: the share of all valid pixels within 3 cm of z = 0 in the base frame.
        vv, uu = np.nonzero(depth)
        zz = depth[vv, uu] / 1000.0
        allb = np.stack([(uu - K[0, 2]) / K[0, 0] * zz, (vv - K[1, 2]) / K[1, 1] * zz, zz], axis=1) @ R.T + t
        res["frame" + frame] = {
            "k": K.reshape(-1).tolist(), "local_transform": T.reshape(-1).tolist(), "width": w, "height": h,
            "pixels": np.stack([u, v], axis=1).tolist(), "base_points": pb.tolist(),
            "valid": int(len(zz)), "floor_share": float(np.mean(np.abs(allb[:, 2]) < 0.03)),
        }
    with open(os.path.join(outdir, "camera.json"), "w") as f:
        json.dump(res, f)


if __name__ == "__main__":
    cmd, outdir, shared = sys.argv[1], sys.argv[2], sys.argv[3]
    os.makedirs(outdir, exist_ok=True)
    {"images": images, "camera": camera}[cmd](outdir, shared)
