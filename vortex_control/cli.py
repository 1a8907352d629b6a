"""``vortex-allocate``: thruster forces for body wrenches from the command line (sec. 3.3)."""
from __future__ import annotations

import argparse
import json
import re
import sys
from typing import Sequence

import numpy as np

from .allocation import (AllocationResult, AllocationSettings, ThrustAllocator,
                         format_priority)
from vortex_common.cliutil import ArgumentParser, parse_floats, parse_indices, run_cli
from vortex_common.config import config_path, load_yaml, ros_parameters
from .vehicle import load_vehicle

PROG = "vortex-allocate"

DOF_LABELS = ("X [N]", "Y [N]", "Z [N]", "K [N m]", "M [N m]", "N [N m]")

# argparse takes "-10,0,..." after --wrench for an option, not a value: glue them together.
_NEGATIVE_VALUE = re.compile(r"-[\d.]")
_VALUE_OPTIONS = ("--wrench", "--disable", "--weights", "--thruster-weights", "--health")


def _glue_negative_values(argv: Sequence[str]) -> list[str]:
    out: list[str] = []
    it = iter(argv)
    for arg in it:
        if arg in _VALUE_OPTIONS:
            nxt = next(it, None)
            if nxt is not None and _NEGATIVE_VALUE.match(nxt):
                out.append(f"{arg}={nxt}")
                continue
            out.append(arg)
            if nxt is not None:
                out.append(nxt)
        else:
            out.append(arg)
    return out


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``vortex-allocate``."""
    ap = ArgumentParser(
        prog=PROG,
        description="Allocate body wrenches to the thrusters of config/vehicle.yaml: the "
                    "least-norm forces within the force bounds, or, for a wrench out of reach, "
                    "the attainable wrench closest to it (weighted per DOF, by priority level). "
                    "Thrusters are numbered 0.. as the columns of the thrust configuration "
                    "matrix.")
    ap.add_argument("--wrench", action="append", default=[], metavar="X,Y,Z,K,M,N",
                    help="wanted body wrench [N, N m] (surge, sway, heave force, roll, pitch, "
                         "yaw moment); repeat for several")
    ap.add_argument("--disable", default="", metavar="I,J",
                    help="comma-separated thruster indices that produce no force")
    ap.add_argument("--health", metavar="H0,...,H7",
                    help="health factor per thruster: 1 healthy, 0 failed, between: derated "
                         "(its force bounds scaled by the factor)")
    ap.add_argument("--weights", metavar="W",
                    help="per-DOF weight of the wrench error: 6 numbers (0 = one over the DOF's "
                         "attainable half range), 'range' (all so) or 'none' (all 1: the plain "
                         "2-norm); default: config/tuning.yaml")
    ap.add_argument("--priority", metavar="LEVELS",
                    help="strict priority under saturation, e.g. 'heave,roll,pitch > yaw > "
                         "surge,sway', or 'none'; default: config/tuning.yaml")
    ap.add_argument("--thruster-weights", metavar="C0,...,C7",
                    help="weights c_j of the least norm sum c_j f_j^2; default: "
                         "config/tuning.yaml")
    ap.add_argument("--tuning", default="tuning.yaml", metavar="FILE",
                    help="tuning file whose thrust_allocator section gives the defaults "
                         "(default: config/tuning.yaml)")
    ap.add_argument("--json", action="store_true",
                    help="print a JSON list, one {forces, achieved, saturated} per wrench")
    ap.add_argument("--limits", action="store_true",
                    help="also print the largest attainable pure wrench per DOF (table output)")
    ap.add_argument("--vehicle", default="vehicle.yaml", metavar="FILE",
                    help="vehicle description (default: config/vehicle.yaml)")
    return ap


def result_to_dict(result: AllocationResult) -> dict:
    """The JSON form of one allocation: forces [N], achieved wrench, saturated flag."""
    return {"forces": [float(x) for x in result.f],
            "achieved": [float(x) for x in result.tau],
            "saturated": bool(result.saturated)}


def _row(label: str, values: np.ndarray, width: int = 10) -> str:
    # (values that round to zero print as 0.000, not -0.000)
    return f"{label:<12}" + "".join(f"{(v if abs(v) >= 5e-4 else 0.0):>{width}.3f}"
                                    for v in values)


def format_result(k: int, tau: np.ndarray, result: AllocationResult,
                  disabled: Sequence[int]) -> str:
    """A readable table of one allocation."""
    m = result.f.size
    status = "SATURATED (closest attainable wrench)" if result.saturated else "attained"
    lines = [f"wrench {k}: {status}",
             f"{'':<12}" + "".join(f"{lab:>10}" for lab in DOF_LABELS),
             _row("requested", tau),
             _row("achieved", result.tau),
             f"{'thruster':<12}" + "".join(f"{j:>10d}" for j in range(m)),
             _row("force [N]", result.f)]
    if disabled:
        lines.append(f"{'':<12}disabled: {', '.join(str(j) for j in disabled)}")
    return "\n".join(lines)


def settings_from_args(args: argparse.Namespace, m: int) -> AllocationSettings:
    """The allocator settings: the tuning file's thrust_allocator section, then the options."""
    path = config_path(args.tuning)
    section = ros_parameters(load_yaml(path), "thrust_allocator", str(path))
    weights = section.get("dof_weights", [0.0] * 6)
    if args.weights is not None:
        text = args.weights.strip().lower()
        weights = ([0.0] * 6 if text == "range" else [1.0] * 6 if text == "none"
                   else parse_floats(args.weights, 6, "--weights").tolist())
    priority = section.get("priority", "none") if args.priority is None else args.priority
    c = section.get("thruster_weights")
    if args.thruster_weights is not None:
        c = parse_floats(args.thruster_weights, m, "--thruster-weights").tolist()
    try:
        return AllocationSettings.from_values(weights, c, priority)
    except ValueError as exc:
        msg = str(exc)
        for field, option in (("dof_weights", "--weights"), ("priority", "--priority"),
                              ("thruster_weights", "--thruster-weights")):
            if msg.startswith(field + ":"):
                if getattr(args, option[2:].replace("-", "_")) is not None:
                    raise ValueError(option + msg[len(field):]) from None
                raise ValueError(f"{path}: thrust_allocator.{msg}") from None
        raise


def format_settings(allocator: ThrustAllocator) -> str:
    """What the allocator minimises, in one line."""
    w = allocator.dof_weights
    return ("minimising " + ("the plain 2-norm of the wrench error" if np.all(w == 1.0) else
                             "the weighted wrench error, W = diag(" +
                             ", ".join(f"{x:.4g}" for x in w) + ")")
            + f"; priority: {format_priority(allocator.priority)}")


def format_limits(allocator: ThrustAllocator) -> str:
    """The per-DOF attainable extremes of a pure wrench, as a table."""
    tau_pos, tau_neg = allocator.max_wrench()
    return "\n".join([
        "largest attainable pure wrench per DOF",
        f"{'':<12}" + "".join(f"{lab:>10}" for lab in DOF_LABELS),
        _row("positive", tau_pos),
        _row("negative", tau_neg),
    ])


def main(argv: Sequence[str] | None = None) -> int:
    """Parse ``argv``, allocate, print; raises ValueError/OSError on a user mistake."""
    args_in = sys.argv[1:] if argv is None else list(argv)
    ap = build_parser()
    try:
        args = ap.parse_args(_glue_negative_values(args_in))
    except SystemExit as exc:        # --help
        return int(exc.code) if isinstance(exc.code, int) else 0
    if not args.wrench and not args.limits:
        raise ValueError("give at least one --wrench X,Y,Z,K,M,N (or --limits)")
    if args.json and args.limits:
        raise ValueError("--limits is for the table output, not with --json")
    wrenches = [parse_floats(w, 6, "--wrench") for w in args.wrench]
    thrusters = load_vehicle(args.vehicle).thrusters
    disabled = parse_indices(args.disable, thrusters.count, "--disable")
    settings = settings_from_args(args, thrusters.count)
    health = np.ones(thrusters.count)
    if args.health is not None:
        health = parse_floats(args.health, thrusters.count, "--health")
        if np.any(health < 0.0) or np.any(health > 1.0):
            raise ValueError(f"--health: '{args.health}': factors must be in [0, 1]")
    health[list(disabled)] = 0.0
    disabled = tuple(int(j) for j in np.flatnonzero(health == 0.0))
    allocator = ThrustAllocator.from_settings(thrusters, settings).with_health(health)
    results = [allocator.allocate(tau) for tau in wrenches]
    if args.json:
        print(json.dumps([result_to_dict(r) for r in results], indent=2))
        return 0
    blocks = [format_settings(allocator)]
    blocks += [format_limits(allocator)] if args.limits else []
    blocks += [format_result(k, tau, r, disabled)
               for k, (tau, r) in enumerate(zip(wrenches, results))]
    print("\n\n".join(blocks))
    return 0


def allocate_main(argv: Sequence[str] | None = None) -> int:
    """Console entry point: a user mistake prints one line `vortex-allocate: error: ...`, exit 2."""
    return run_cli(PROG, main, argv)


if __name__ == "__main__":
    raise SystemExit(allocate_main())
