"""The in-process loops' outputs, saved or compared bit for bit: a speed-up must not change them.

Run:  .venv/bin/python bench/loop_fingerprint.py save FILE.npz [--missions NAME ...]
      .venv/bin/python bench/loop_fingerprint.py compare FILE.npz [--missions NAME ...]

Saves (or compares with FILE) every time series of the closed loop on path A, path B, the
robustness scenario and path A with two unreported thruster failures (for the failure
detector to find), and the pose, velocity, references, obstacles, states, modes and log of
the mission loop on each ``--missions`` scenario (default mission_heads, mission_obstacle). ``compare`` lists the arrays that differ in
any bit and exits 1 if one does. Save on the commit before a change, compare after it, on the
same machine (another BLAS may round differently). Asserts nothing else.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np
import yaml

from vortex_sim.closed_loop import run_closed_loop
from vortex_sim.mission_loop import run_mission_loop
from vortex_common.config import config_path
from vortex_sim.scenario import load_scenario

SERIES = ("t", "eta", "nu", "eta_d", "s", "u_d", "z_d", "tau", "tau_achieved", "f_cmd", "f",
          "saturated", "along", "cross", "heading_error", "V2", "health")


def closed_loop_outputs(name: str, scenario, out: dict[str, np.ndarray]) -> None:
    r = run_closed_loop(scenario)
    for k in SERIES:
        out[f"{name}.{k}"] = getattr(r, k)
    out[f"{name}.detected"] = np.array(r.detected, dtype=float).reshape(-1, 2)
    out[f"{name}.metrics"] = np.array([r.metrics[k] for k in sorted(r.metrics)])


def outputs(missions: list[str]) -> dict[str, np.ndarray]:
    out: dict[str, np.ndarray] = {}
    for name in ("path_a", "path_b", "robustness"):
        closed_loop_outputs(name, load_scenario(name), out)
    data = yaml.safe_load(config_path("scenarios/path_a.yaml").read_text())
    data["thruster_faults"] = [{"index": 0, "at_s": 12.0, "kind": "dead", "reported": False},
                               {"index": 4, "at_s": 30.0, "kind": "stuck", "reported": False}]
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "path_a_faults.yaml"
        path.write_text(yaml.safe_dump(data))
        closed_loop_outputs("faults", load_scenario(path), out)
    for name in missions:
        r = run_mission_loop(load_scenario(name))
        for k in ("t", "eta", "nu", "u_d", "z_d", "obstacles"):
            out[f"{name}.{k}"] = getattr(r, k)
        out[f"{name}.states"] = np.array([f"{t!r} {s}" for t, s in r.states] or [""])
        out[f"{name}.modes"] = np.array([f"{t!r} {s}" for t, s in r.modes] or [""])
        out[f"{name}.log"] = np.array(r.log or [""])
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("mode", choices=("save", "compare"))
    ap.add_argument("file", type=Path)
    ap.add_argument("--missions", nargs="*", default=["mission_heads", "mission_obstacle"])
    args = ap.parse_args()
    out = outputs(args.missions)
    if args.mode == "save":
        np.savez(args.file, **out)
        print(f"saved {len(out)} arrays to {args.file}")
        return
    ref = np.load(args.file)
    differ = [k for k in ref.files
              if k not in out or ref[k].shape != out[k].shape or not np.array_equal(ref[k], out[k])]
    missing = [k for k in out if k not in ref.files]
    print(f"compared {len(ref.files)} arrays: " + (f"DIFFER: {differ}" if differ else "all identical")
          + (f"; not in the file: {missing}" if missing else ""))
    for k in differ:                    # by how much (numeric arrays of the same shape)
        if k in out and ref[k].shape == out[k].shape and ref[k].dtype.kind in "fb":
            a, b = ref[k].astype(float), out[k].astype(float)
            scale = max(float(np.nanmax(np.abs(a))) if a.size else 0.0, 1e-300)
            print(f"  {k}: largest difference {float(np.nanmax(np.abs(a - b))):.3g} "
                  f"({float(np.nanmax(np.abs(a - b))) / scale:.2g} of its largest value)")
    sys.exit(1 if differ else 0)


if __name__ == "__main__":
    main()
