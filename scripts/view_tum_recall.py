"""TUM fr1/rpy nearest-frame recall@1 of a view encoder (BENCHMARKS.md, "ste-infer: view encoder").

usage: .venv/bin/python scripts/view_tum_recall.py REPO_ROOT MODEL_NAME MODEL.onnx
  e.g. .venv/bin/python scripts/view_tum_recall.py . dinov2-small .cache/models/dinov2-small/model.onnx
Embeds the 30 frames of ../shared/data/real-rgbd/tum-fr1-rpy with tests/oracles/view_reference.py
(the model's own preprocessing + onnxruntime). Each frame's pose is the ground-truth pose nearest its
stamp; the true nearest frame minimises angle(R_i, R_j) [deg] + 100 |t_i - t_j| [m]; recall@1 = the
most similar other frame (cosine) is that frame, over all other frames, then with the +-1 neighbours
excluded; also the mean pose distance of the retrieved frame and of the optimum.
"""
import json, subprocess, sys, os
import numpy as np
root, model, onnx = sys.argv[1], sys.argv[2], sys.argv[3]
tum = os.path.join(root, "../shared/data/real-rgbd/tum-fr1-rpy")
assoc = [l.split() for l in open(os.path.join(tum, "associations.txt")) if l.strip() and not l.startswith("#")]
gt = np.array([[float(x) for x in l.split()] for l in open(os.path.join(tum, "groundtruth.txt")) if l.strip() and not l.startswith("#")])
paths = [os.path.join(tum, a[1]) for a in assoc]
stamps = np.array([float(a[0]) for a in assoc])
out = subprocess.run([sys.executable, os.path.join(root, "tests/oracles/view_reference.py"), model, onnx] + paths,
                     capture_output=True, text=True, check=True).stdout
emb = np.array([json.loads(l)["embedding"] for l in out.splitlines() if l.strip()])
emb /= np.linalg.norm(emb, axis=1, keepdims=True)
def quat_to_R(q):
    x, y, z, w = q
    return np.array([[1-2*(y*y+z*z), 2*(x*y-z*w), 2*(x*z+y*w)],
                     [2*(x*y+z*w), 1-2*(x*x+z*z), 2*(y*z-x*w)],
                     [2*(x*z-y*w), 2*(y*z+x*w), 1-2*(x*x+y*y)]])
poses = []
for t in stamps:
    r = gt[np.argmin(np.abs(gt[:, 0] - t))]
    poses.append((r[1:4], quat_to_R(r[4:8])))
n = len(paths)
D = np.zeros((n, n))
for i in range(n):
    for j in range(n):
        ti, Ri = poses[i]; tj, Rj = poses[j]
        c = np.clip((np.trace(Ri.T @ Rj) - 1) / 2, -1, 1)
        D[i, j] = np.degrees(np.arccos(c)) + 100 * np.linalg.norm(ti - tj)
S = emb @ emb.T
res = []
for excl in (0, 1):
    hits, dist, opt = 0, [], []
    for i in range(n):
        cand = [j for j in range(n) if j != i and abs(j - i) > excl]
        g = min(cand, key=lambda j: D[i, j])
        r = max(cand, key=lambda j: S[i, j])
        hits += int(r == g); dist.append(D[i, r]); opt.append(D[i, g])
    res.append((hits, np.mean(dist), np.mean(opt)))
print(f"{model}: recall@1 {res[0][0]}/{n} / {res[1][0]}/{n}; mean pose distance {res[0][1]:.1f}° / {res[1][1]:.1f}° (optimum {res[0][2]:.1f}° / {res[1][2]:.1f}°)")
