"""``vortex-path``: sample a stepwise C3 path through waypoints to JSON (and optionally a PNG)."""
from __future__ import annotations

import argparse
import json
from typing import Sequence

import numpy as np

from vortex_common.cliutil import ArgumentParser, parse_floats, run_cli

from .path import StepwisePath

PROG = "vortex-path"


def _parser() -> argparse.ArgumentParser:
    p = ArgumentParser(
        prog=PROG,
        description="Sample the stepwise C3 path of thesis sec. 6.1.2 through waypoints "
                    "(x north, y east [m]); derivatives are per unit theta.",
    )
    p.add_argument("--waypoints", required=True, metavar='"x0,y0 x1,y1 ..."',
                   help="at least two waypoints [m], space separated, each 'x,y'")
    p.add_argument("--lambda", dest="lam", required=True, metavar="L",
                   help="tangent length lambda > 0 [m per unit theta]")
    p.add_argument("--samples", required=True, metavar="N",
                   help="samples per segment, theta = linspace(0, 1, N), N >= 2")
    p.add_argument("--json", required=True, metavar="FILE", help="output JSON file")
    p.add_argument("--png", metavar="FILE", help="also draw the path to this PNG file")
    p.add_argument("--arrows", default="0", metavar="K",
                   help="heading arrows per segment in the PNG (default 0)")
    return p


def _parse_count(text: str, what: str, minimum: int) -> int:
    try:
        n = int(text)
    except ValueError:
        raise ValueError(f"{what}: '{text}' is not an integer") from None
    if n < minimum:
        raise ValueError(f"{what}: must be >= {minimum}, got {n}")
    return n


def _parse_waypoints(text: str) -> np.ndarray:
    tokens = text.split()
    if len(tokens) < 2:
        raise ValueError(f"--waypoints: need at least 2 waypoints 'x,y', got {len(tokens)}")
    return np.array([parse_floats(t, 2, f"--waypoints: waypoint {j}")
                     for j, t in enumerate(tokens)])


def _plot(path: StepwisePath, segments: list[dict], arrows: int, filename: str) -> None:
    """Draw the path in NED map convention: East [m] to the right, North [m] up."""
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg  # Agg here, not at import
        from matplotlib.figure import Figure
    except ImportError:
        # a robot install has no plotting library: matplotlib comes with the "sil" extra
        raise ValueError("--png needs matplotlib, which the robot's install leaves out: "
                         "pip install 'vortex_autonomy[sil]'") from None

    fig = Figure(figsize=(7.0, 6.0), dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    for seg in segments:
        p = np.asarray(seg["samples"]["p"])
        ax.plot(p[:, 1], p[:, 0], color="tab:blue", lw=1.8,
                label="path $p_d$" if seg["index"] == 0 else None)
    wp = path.waypoints
    ax.plot(wp[:, 1], wp[:, 0], "o", color="tab:red", ms=6, label="waypoints", zorder=3)
    span = float(np.ptp(wp, axis=0).max()) or 1.0
    for j, (x, y) in enumerate(wp):
        ax.annotate(f"WP{j}", (y, x), xytext=(5, 5), textcoords="offset points",
                    color="tab:red", fontsize=9)
    if arrows > 0:
        pts, psis = [], []
        fine = np.linspace(0.0, 1.0, 1001)
        for i in range(path.n_segments):
            # Evenly spaced in arc length (theta crowds where |p'| is small, near waypoints).
            p = path.sample(i, fine)["p"]
            ell = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(p, axis=0).T))])
            th = np.interp((np.arange(arrows) + 0.5) / arrows * ell[-1], ell, fine)
            smp = path.sample(i, th)
            pts.append(smp["p"])
            psis.append(smp["psi"])
        pts_a, psi_a = np.concatenate(pts), np.concatenate(psis)
        # NED heading psi: north component cos(psi), east component sin(psi).
        ax.quiver(pts_a[:, 1], pts_a[:, 0], np.sin(psi_a), np.cos(psi_a), color="0.25",
                  angles="xy", scale_units="xy", scale=20.0 / span, width=0.004,
                  zorder=4, label=r"heading $\psi_d$")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("East [m]")
    ax.set_ylabel("North [m]")
    ax.set_title(rf"Stepwise $C^3$ path, $\lambda$ = {path.lam:g}")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=9)
    fig.tight_layout()
    fig.savefig(filename)


def _main(argv: Sequence[str] | None) -> int:
    args = _parser().parse_args(argv)
    waypoints = _parse_waypoints(args.waypoints)
    lam = float(parse_floats(args.lam, 1, "--lambda")[0])
    n_samples = _parse_count(args.samples, "--samples", 2)
    arrows = _parse_count(args.arrows, "--arrows", 0)

    path = StepwisePath(waypoints[0], lam)
    for wp in waypoints[1:]:
        path.add_waypoint(wp)

    thetas = np.linspace(0.0, 1.0, n_samples)
    segments = []
    wps = path.waypoints
    for i in range(path.n_segments):
        smp = path.sample(i, thetas)
        segments.append({
            "index": i,
            "start": wps[i].tolist(),
            "target": wps[i + 1].tolist(),
            "samples": {
                "theta": thetas.tolist(),
                **{key: smp[key].tolist()
                   for key in ("p", "dp", "ddp", "dddp", "psi", "dpsi", "ddpsi")},
            },
        })
    doc = {"lambda": lam, "segments": segments}
    try:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(doc, fh)
            fh.write("\n")
    except OSError as exc:
        raise OSError(f"--json: cannot write '{args.json}' ({exc.strerror})") from None
    if args.png:
        try:
            _plot(path, segments, arrows, args.png)
        except OSError as exc:
            raise OSError(f"--png: cannot write '{args.png}' ({exc.strerror})") from None
    return 0


def path_main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``vortex-path``; user mistakes end in one error line and exit code 2."""
    return run_cli(PROG, _main, argv)


if __name__ == "__main__":
    raise SystemExit(path_main())
