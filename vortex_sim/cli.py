"""``vortex-closed-loop``: run scenarios in the in-process closed loop, print metrics, write figures."""
from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
from pathlib import Path
from typing import Any, Sequence

from vortex_common.cliutil import ArgumentParser, parse_floats, run_cli
from vortex_common.config import ConfigError, as_float
from vortex_control.vehicle import load_vehicle

from .closed_loop import ClosedLoopResult, run_closed_loop
from .scenario import Scenario, load_scenario

PROG = "vortex-closed-loop"

METRIC_ROWS = [
    ("cross_track_max_m", "cross-track error, max", "m", "{:.3f}"),
    ("cross_track_rms_m", "cross-track error, RMS", "m", "{:.3f}"),
    ("distance_to_path_max_m", "distance to path, max", "m", "{:.3f}"),
    ("distance_to_path_rms_m", "distance to path, RMS", "m", "{:.3f}"),
    ("along_track_max_m", "along-track error, max", "m", "{:.3f}"),
    ("along_track_mean_m", "along-track error, mean", "m", "{:+.3f}"),
    ("heading_error_max_deg", "heading error, max", "deg", "{:.2f}"),
    ("heading_error_rms_deg", "heading error, RMS", "deg", "{:.2f}"),
    ("speed_error_rms_mps", "speed error, RMS", "m/s", "{:.3f}"),
    ("yaw_acceleration_rms_deg_s2", "yaw acceleration, RMS", "d/s2", "{:.2f}"),
    ("thrust_energy_J", "thruster energy (ideal)", "J", "{:.0f}"),
    ("duration_s", "duration (path done)", "s", "{:.1f}"),
    ("final_position_error_m", "final position error", "m", "{:.3f}"),
    ("depth_error_max_m", "depth error, max", "m", "{:.3f}"),
    ("saturated_fraction", "steps saturated", "", "{:.1%}"),
    ("max_thruster_force_N", "largest thruster command", "N", "{:.1f}"),
]


def format_metrics(results: Sequence[ClosedLoopResult], labels: Sequence[str]) -> str:
    """A text table, one column per run."""
    width = max(12, *(len(lab) for lab in labels))
    lines = [f"{'metric':<28}{'unit':<5}" + "".join(f"{lab:>{width + 2}}" for lab in labels)]
    for key, name, unit, fmt in METRIC_ROWS:
        cells = []
        for r in results:
            v = r.metrics[key]
            cells.append(f"{fmt.format(v) if math.isfinite(v) else 'not done':>{width + 2}}")
        lines.append(f"{name:<28}{unit:<5}" + "".join(cells))
    return "\n".join(lines)


def _overrides(args: argparse.Namespace) -> dict[str, dict[str, Any]]:
    over: dict[str, dict[str, Any]] = {}
    if args.mu is not None:
        over.setdefault("guidance", {})["mu"] = as_float(args.mu, "--mu", low=0.0)
    if args.u_max is not None:
        over.setdefault("guidance", {})["u_max"] = as_float(args.u_max, "--u-max", low=0.0, low_open=True)
    if args.a_max is not None:
        over.setdefault("guidance", {})["a_max"] = as_float(args.a_max, "--a-max", low=0.0, low_open=True)
    if args.lam is not None:
        over.setdefault("path_generator", {})["lambda"] = as_float(args.lam, "--lambda", low=0.0,
                                                                   low_open=True)
    if args.ki is not None:
        over.setdefault("controller", {})["Ki"] = parse_floats(args.ki, 3, "--ki").tolist()
    return over


def _prepare(name: str, args: argparse.Namespace) -> Scenario:
    sc = load_scenario(name)
    over = _overrides(args)
    if over:
        sc = sc.replace_tuning(**over)
    if args.alpha is not None:
        sc = dataclasses.replace(sc, alpha=as_float(args.alpha, "--alpha", low=-0.9, high=0.9))
    return sc


def robustness_study(args: argparse.Namespace) -> tuple[list[ClosedLoopResult], list[str]]:
    """Sec. 7.2: alpha = +0.5 and -0.5, each without and with integral action."""
    base = _prepare(args.scenario[0] if args.scenario else "robustness", args)
    ki = parse_floats(args.ki, 3, "--ki").tolist() if args.ki else [2.0, 2.0, 0.5]
    runs = []
    for alpha in (0.0, 0.5, -0.5):
        for gain in ([0.0, 0.0, 0.0], ki):
            if alpha == 0.0 and any(gain):
                continue
            sc = dataclasses.replace(base, alpha=alpha).replace_tuning(controller={"Ki": gain})
            runs.append((f"a={alpha:+.1f}" + (" Ki" if any(gain) else " PD"), sc))
    results = []
    for label, sc in runs:
        results.append(_run(sc, args, label))
    return results, [label for label, _ in runs]


def _run(sc: Scenario, args: argparse.Namespace, label: str) -> ClosedLoopResult:
    t0 = time.perf_counter()
    last = [t0]

    def progress(t: float, total: float) -> None:
        now = time.perf_counter()
        if not args.quiet and now - last[0] >= 2.0:   # only runs that take a while show progress
            last[0] = now
            print(f"  {label}: t = {t:5.0f} s of at most {total:.0f} s", file=sys.stderr, flush=True)

    r = run_closed_loop(sc, args.vehicle_params, thruster_lag=not args.no_lag,
                        saturate=not args.no_saturation,
                        progress=progress)
    wall = time.perf_counter() - t0
    if not args.quiet:
        print(f"  {label}: {r.t[-1]:.1f} s simulated in {wall:.2f} s "
              f"({r.t[-1] / wall:.0f}x real time)", file=sys.stderr, flush=True)
    return r


def main(argv: Sequence[str] | None = None) -> int:
    ap = ArgumentParser(
        prog=PROG,
        description="Run scenarios in the in-process closed loop (path generation, guidance, "
                    "backstepping + depth control, allocation, 6-DOF plant); print the metrics "
                    "and write one figure per run.")
    ap.add_argument("--scenario", action="append",
                    help="scenario name in config/scenarios (path_a, path_b, robustness) or a "
                         "YAML file; repeat for several (default: path_a)")
    ap.add_argument("--study", choices=["robustness"],
                    help="robustness: the thesis's sec. 7.2 comparison (alpha +-0.5, with and "
                         "without integral action) on the given scenario (default robustness)")
    ap.add_argument("--alpha", type=float, help="model error factor of eq. (7.1)")
    ap.add_argument("--mu", type=float, help="update-law gain mu (6.5)")
    ap.add_argument("--u-max", type=float, dest="u_max", help="u_d,max [m/s]")
    ap.add_argument("--a-max", type=float, dest="a_max", help="u_dot_d,max [m/s^2]")
    ap.add_argument("--lambda", type=float, dest="lam", help="path lambda")
    ap.add_argument("--ki", help="integral gains 'k_surge,k_sway,k_yaw'")
    ap.add_argument("--no-lag", action="store_true", help="no thruster lag")
    ap.add_argument("--no-saturation", action="store_true", help="no thruster saturation")
    ap.add_argument("--out", default="out", help="folder for the figures (default: out)")
    ap.add_argument("--no-figure", action="store_true", help="do not write figures")
    ap.add_argument("--json", help="also write the metrics as JSON to this file")
    ap.add_argument("--quiet", action="store_true", help="no progress on stderr")
    ap.add_argument("--vehicle", default="vehicle.yaml",
                    help="vehicle description (default: config/vehicle.yaml)")
    args = ap.parse_args(argv)
    args.vehicle_params = load_vehicle(args.vehicle)

    out = Path(args.out)
    if args.study == "robustness":
        results, labels = robustness_study(args)
        title = f"Robustness against model error (sec. 7.2), {results[0].scenario.name}"
    else:
        names = args.scenario or ["path_a"]
        scenarios = [_prepare(n, args) for n in names]   # check every file before running any
        results = [_run(sc, args, sc.name) for sc in scenarios]
        labels = [sc.name for sc in scenarios]
        title = "Closed-loop path following"
    print(title)
    print(format_metrics(results, labels))
    if not args.no_figure:
        from .plots import closed_loop_figure, comparison_figure, save
        written = []
        for r, lab in zip(results, labels):
            if lab == r.scenario.name:
                run_title, stem = None, lab
            else:
                safe = lab.replace(" ", "_").replace("=", "").replace("+", "p").replace("-", "m")
                run_title, stem = f"{r.scenario.name} ({lab})", f"{r.scenario.name}_{safe}"
            written.append(save(closed_loop_figure(r, run_title), out / f"{stem}.png"))
        if args.study:
            written.append(save(comparison_figure(results, labels, title), out / "robustness.png"))
        for p in written:
            print(f"figure: {p}")
    if args.json:
        doc = [{"label": lab, "scenario": r.scenario.name, "alpha": r.scenario.alpha,
                "metrics": {k: (v if math.isfinite(v) else None) for k, v in r.metrics.items()}}
               for r, lab in zip(results, labels)]
        try:
            Path(args.json).write_text(json.dumps(doc, indent=2) + "\n")
        except OSError as exc:
            raise ConfigError(f"--json {args.json}: cannot write ({exc.strerror})") from None
        print(f"metrics: {args.json}")
    return 0


def closed_loop_main(argv: Sequence[str] | None = None) -> int:
    """Console entry point: user mistakes end with one line and exit code 2."""
    return run_cli(PROG, main, argv)


if __name__ == "__main__":
    raise SystemExit(closed_loop_main())
