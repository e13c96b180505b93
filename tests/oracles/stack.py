"""Starts the live stack of the end-to-end oracles: `sim run` (the office world on simulated time)
+ the real `collision_gate` + the `navigator`, each with params/leo.yaml and `use_sim_time`, logs
in OUT/<name>.log, and the simulator's summary in OUT/sim_summary.json. Run inside the test's
private network namespace. Used by e2e_sim.py and nav2_peer.py.
"""
import os
import subprocess


def start(sim_bin, gate_bin, nav_bin, root, out, start_pose, rate="1.0", nav_params=()):
    """Returns (procs, summary_path): the three Popen objects by name."""
    os.makedirs(out, exist_ok=True)
    params = os.path.join(root, "params/leo.yaml")
    kg = os.path.join(root, "data/office_kg/office.kg")
    logs = {n: open(os.path.join(out, f"{n}.log"), "w") for n in ("sim", "gate", "navigator")}
    summary = os.path.join(out, "sim_summary.json")
    # the gate and the navigator share an iceoryx2 service of this run: shared memory is not
    # private to the network namespace, and a navigator of another test would steer this gate
    service = f"ste_vln/e2e_{os.getpid()}"
    nav_extra = [a for p in nav_params for a in ("-p", p)]
    procs = {
        "sim": subprocess.Popen(
            [sim_bin, "run", "--world", os.path.join(root, "nodes/sim/worlds/office.yaml"),
             "--start", start_pose, "--rate", rate, "--camera-hz", "5", "--summary-json", summary,
             "--ros-args"], stdout=logs["sim"], stderr=subprocess.STDOUT),
        "gate": subprocess.Popen(
            [gate_bin, "--ros-args", "--params-file", params, "-p", "use_sim_time:=true",
             "-p", f"navigator_intent_service:={service}"],
            stdout=logs["gate"], stderr=subprocess.STDOUT),
        "navigator": subprocess.Popen(
            [nav_bin, "--ros-args", "--params-file", params, "-p", "use_sim_time:=true",
             "-p", f"navigator_intent_service:={service}", "-p", f"kg_file:={kg}",
             "-p", "status_period:=0.5"] + nav_extra,
            stdout=logs["navigator"], stderr=subprocess.STDOUT),
    }
    return procs, summary
