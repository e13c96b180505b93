"""Oracle: run the committed policy ONNX with onnxruntime on the parity inputs the PyTorch reference wrote,
and compare with the reference's outputs (an independent engine checks the export itself).

    python tests/oracles/policy_parity_ort.py crates/policy/models/<stem>.manifest.json
Prints one line per case; exits 1 on a mismatch beyond the vectors' tolerance.
"""
import json
import sys
from pathlib import Path

import numpy as np
import onnxruntime as ort


def main(manifest_path: str) -> int:
    man_path = Path(manifest_path)
    man = json.loads(man_path.read_text())
    onnx_path = man_path.parent / man["model"]["file"]
    parity_path = man_path.with_name(man_path.name.replace(".manifest.json", ".parity.json"))
    par = json.loads(parity_path.read_text())
    sess = ort.InferenceSession(str(onnx_path), providers=["CPUExecutionProvider"])
    names = [i["name"] for i in man["inputs"]]
    assert [i.name for i in sess.get_inputs()] == names, "input names differ from the manifest"
    tol = float(par["tolerance"])
    worst = 0.0
    for case in par["cases"]:
        feeds = {
            k: np.asarray(v["data"], dtype=np.float32).reshape(v["shape"])
            for k, v in case["inputs"].items()
        }
        (got,) = sess.run(["scores"], feeds)
        want = np.asarray(case["outputs"]["scores"]["data"], dtype=np.float32).reshape(
            case["outputs"]["scores"]["shape"]
        )
        assert got.shape == want.shape, f"{case['name']}: shape {got.shape} vs {want.shape}"
        err = float(np.max(np.abs(got.astype(np.float64) - want.astype(np.float64))))
        worst = max(worst, err)
        print(f"{case['name']}: max |ort - torch| = {err:.3g}")
        if err > tol:
            print(f"FAIL {case['name']}: {err} > {tol}")
            return 1
    print(f"ok: {len(par['cases'])} cases, worst {worst:.3g} <= {tol}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
