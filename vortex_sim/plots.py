"""Figures of closed-loop runs (matplotlib, headless Agg backend chosen by the caller's figure)."""
from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np
from matplotlib.figure import Figure

from .closed_loop import ClosedLoopResult


def closed_loop_figure(result: ClosedLoopResult, title: str | None = None) -> Figure:
    """A 2 x 3 summary of one run: map, path errors, heading, speed, depth, thruster forces.

    Built on :class:`matplotlib.figure.Figure` directly, so no GUI backend or global pyplot state
    is involved.
    """
    r = result
    fig = Figure(figsize=(15, 8.5), constrained_layout=True)
    ax = fig.subplots(2, 3)
    m = r.metrics
    fig.suptitle(title or f"{r.scenario.name}: {r.scenario.description}", fontsize=12)

    a = ax[0, 0]   # NED map: East to the right, North up
    dense = np.vstack([r.path.sample(i, np.linspace(0, 1, 100))["p"] for i in range(r.path.n_segments)])
    a.plot(dense[:, 1], dense[:, 0], "k--", lw=1, label="path $p_d$")
    a.plot(r.eta[:, 1], r.eta[:, 0], "C0", lw=1.5, label="vehicle")
    wp = r.scenario.waypoints
    a.plot(wp[:, 1], wp[:, 0], "o", color="C3", ms=5, label="waypoints")
    for k, (n, e) in enumerate(wp):
        a.annotate(f"WP{k}", (e, n), textcoords="offset points", xytext=(4, 4), fontsize=8)
    a.set_xlabel("East [m]")
    a.set_ylabel("North [m]")
    a.set_aspect("equal", adjustable="datalim")
    a.set_title("Path following (NED)")
    a.legend(fontsize=8, loc="best")
    a.grid(alpha=0.3)

    a = ax[0, 1]
    a.plot(r.t, r.cross, label=f"cross-track (max {m['cross_track_max_m']:.3f} m)")
    a.plot(r.t, r.along, label=f"along-track (max {m['along_track_max_m']:.3f} m)")
    a.set_xlabel("t [s]")
    a.set_ylabel("error [m]")
    a.set_title("Path-frame errors (4.1e)")
    a.legend(fontsize=8)
    a.grid(alpha=0.3)

    a = ax[0, 2]
    a.plot(r.t, np.degrees(r.eta_d[:, 2]), "k--", lw=1, label=r"$\psi_d$")
    a.plot(r.t, np.degrees(np.unwrap(r.eta[:, 5])), "C0", label=r"$\psi$")
    b = a.twinx()
    b.plot(r.t, np.degrees(r.heading_error), "C1", lw=0.8, alpha=0.8)
    b.set_ylabel(r"$\psi - \psi_d$ [deg]", color="C1")
    a.set_xlabel("t [s]")
    a.set_ylabel("heading [deg]")
    a.set_title(f"Heading (max error {m['heading_error_max_deg']:.1f} deg)")
    a.legend(fontsize=8, loc="upper left")
    a.grid(alpha=0.3)

    a = ax[1, 0]
    speed = np.hypot(r.nu[:, 0], r.nu[:, 1])
    a.plot(r.t, r.u_d, "k--", lw=1, label="$u_d$")
    a.plot(r.t, speed, "C0", label=r"$\sqrt{u^2+v^2}$")
    a.set_xlabel("t [s]")
    a.set_ylabel("speed [m/s]")
    dur = m["duration_s"]
    a.set_title(f"Speed (path done in {dur:.1f} s)" if np.isfinite(dur) else "Speed (path not finished)")
    a.legend(fontsize=8)
    a.grid(alpha=0.3)

    a = ax[1, 1]
    a.plot(r.t, r.z_d, "k--", lw=1, label="$z_d$")
    a.plot(r.t, r.eta[:, 2], "C0", label="z")
    a.invert_yaxis()
    a.set_xlabel("t [s]")
    a.set_ylabel("depth [m] (down)")
    a.set_title(f"Depth (max error {m['depth_error_max_m']:.3f} m), roll and pitch")
    a.legend(fontsize=8, loc="upper left")
    a.grid(alpha=0.3)
    b = a.twinx()
    b.plot(r.t, np.degrees(r.eta[:, 3]), "C2", lw=0.8, label=r"$\phi$")
    b.plot(r.t, np.degrees(r.eta[:, 4]), "C4", lw=0.8, label=r"$\theta$")
    b.set_ylabel("roll, pitch [deg]")
    b.legend(fontsize=8, loc="upper right")

    a = ax[1, 2]
    for j in range(r.f.shape[1]):
        a.plot(r.t, r.f[:, j], lw=0.8, label=f"T{j}")
    a.axhline(34.8, color="k", lw=0.8, ls=":")
    a.axhline(-29.4, color="k", lw=0.8, ls=":")
    a.set_xlabel("t [s]")
    a.set_ylabel("force [N]")
    a.set_title(f"Thruster forces (saturated {100 * m['saturated_fraction']:.1f} % of steps)")
    a.legend(fontsize=7, ncol=4)
    a.grid(alpha=0.3)
    return fig


def comparison_figure(results: Sequence[ClosedLoopResult], labels: Sequence[str], title: str) -> Figure:
    """Cross-track and heading error of several runs of the same path, one line each."""
    fig = Figure(figsize=(12, 4.5), constrained_layout=True)
    ax = fig.subplots(1, 2)
    fig.suptitle(title)
    for r, lab in zip(results, labels):
        ax[0].plot(r.t, r.cross, lw=1, label=f"{lab} (max {r.metrics['cross_track_max_m']:.3f} m)")
        ax[1].plot(r.t, np.degrees(r.heading_error), lw=1,
                   label=f"{lab} (max {r.metrics['heading_error_max_deg']:.1f} deg)")
    ax[0].set_ylabel("cross-track error [m]")
    ax[1].set_ylabel(r"$\psi - \psi_d$ [deg]")
    for a in ax:
        a.set_xlabel("t [s]")
        a.grid(alpha=0.3)
        a.legend(fontsize=8)
    return fig


def save(fig: Figure, path: str | Path) -> Path:
    """Write ``fig`` to ``path`` (PNG, SVG or PDF by suffix), creating the folder."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(p, dpi=110)
    return p
