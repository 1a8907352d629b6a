"""The report of one recorded run: thesis-style figures, metrics.json and summary.md from any bag.

``vortex-bag report FILE.mcap --out DIR`` (see :func:`write_report`). Each figure needs some
topics; a bag without them gets the figures it can have and the report says what was skipped
and why (a bag of the vehicle without the guidance, a recording of a few topics, ...).
"""
from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
from matplotlib.figure import Figure

from vortex_control.vehicle import VehicleParams, load_vehicle
from vortex_msgs_py import contract as C
from vortex_msgs_py.convert import reference_index

from .bag_metrics import (MISSION_STATE_TOPIC, BagTopics, RunSeries, bag_metrics, path_errors,
                          read_run, read_topics)
from .closed_loop import distance_to_path
from .plots import save

#: Axis labels of the six wrench components [X, Y, Z, K, M, N].
WRENCH_LABELS = ("X [N]", "Y [N]", "Z [N]", "K [N m]", "M [N m]", "N [N m]")


@dataclass
class Report:
    """What :func:`write_report` wrote: figure files, metrics, skipped figures {name: reason}."""

    figures: dict[str, Path] = field(default_factory=dict)
    metrics: dict[str, float] = field(default_factory=dict)
    skipped: dict[str, str] = field(default_factory=dict)
    metrics_file: Path | None = None
    summary_file: Path | None = None


def _need(b: BagTopics, *topics: str) -> str | None:
    """None if the bag has every topic, else the reason naming the missing ones."""
    missing = [t for t in topics if not b.counts.get(t)]
    return f"no {', '.join(missing)} in the bag" if missing else None


def _odometry(b: BagTopics) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    stamps = sorted(b.odom)
    return (np.array(stamps) / 1e9, np.array([b.odom[k][0] for k in stamps]),
            np.array([b.odom[k][1] for k in stamps]))


def _axes(title: str, rows: int = 1, cols: int = 1, size=(9, 5)):
    fig = Figure(figsize=size, constrained_layout=True)
    ax = fig.subplots(rows, cols, squeeze=False)
    fig.suptitle(title)
    return fig, ax


def _dense(path) -> np.ndarray:
    return np.vstack([path.sample(i, np.linspace(0.0, 1.0, 100))["p"] for i in range(path.n_segments)])


def fig_path(b: BagTopics, run: RunSeries | None) -> Figure:
    """North-East map: the C3 path, the reference p_d(s) reached, the waypoints, the vehicle."""
    _, eta, _ = _odometry(b)
    fig, ax = _axes("Path following (NED map)", size=(8, 7))
    a = ax[0, 0]
    if run is not None:
        d = _dense(run.path)
        a.plot(d[:, 1], d[:, 0], "k--", lw=1, label="path $p_d$")
        a.plot(run.ref[:, reference_index("y_d")], run.ref[:, reference_index("x_d")], "C1",
               lw=1, alpha=0.8, label="reference $p_d(s(t))$")
    wp = (b.segments.waypoints if b.segments is not None else b.waypoints)
    if wp is not None:
        a.plot(wp[:, 1], wp[:, 0], "o", color="C3", ms=5, label="waypoints")
        for k, (n, e) in enumerate(wp):
            a.annotate(f"WP{k}", (e, n), textcoords="offset points", xytext=(4, 4), fontsize=8)
    a.plot(eta[:, 1], eta[:, 0], "C0", lw=1.5, label="vehicle")
    a.set_xlabel("East [m]")
    a.set_ylabel("North [m]")
    a.set_aspect("equal", adjustable="datalim")
    a.legend(fontsize=8)
    a.grid(alpha=0.3)
    return fig


def fig_errors(b: BagTopics, run: RunSeries) -> Figure:
    """Cross-track and along-track errors (4.1e) and the distance to the path."""
    along, cross, _ = path_errors(run)
    dist = distance_to_path(run.path, run.eta[:, :2])
    fig, ax = _axes("Path errors", 2, 1, size=(9, 6))
    a = ax[0, 0]
    a.plot(run.t, cross, label="cross-track (path frame, 4.1e)")
    a.plot(run.t, dist, "k", lw=0.8, label="distance to the path")
    a.set_ylabel("error [m]")
    a.legend(fontsize=8)
    a = ax[1, 0]
    a.plot(run.t, along, "C1", label="along-track (4.1e)")
    a.set_ylabel("along-track error [m]")
    a.set_xlabel("t [s]")
    for a in ax[:, 0]:
        a.set_xlabel("t [s]")
        a.grid(alpha=0.3)
    return fig


def fig_heading(b: BagTopics, run: RunSeries) -> Figure:
    """psi against psi_d, and the wrapped error."""
    _, _, heading = path_errors(run)
    psi_d = run.ref[:, reference_index("psi_d")]
    psi = psi_d + heading                     # the vehicle's heading on psi_d's branch
    fig, ax = _axes("Heading", 2, 1, size=(9, 6))
    a = ax[0, 0]
    a.plot(run.t, np.degrees(psi_d), "k--", lw=1, label=r"$\psi_d$")
    a.plot(run.t, np.degrees(psi), "C0", label=r"$\psi$")
    a.set_ylabel("heading [deg]")
    a.legend(fontsize=8)
    a = ax[1, 0]
    a.plot(run.t, np.degrees(heading), "C1")
    a.set_ylabel(r"$\psi - \psi_d$ [deg]")
    a.set_xlabel("t [s]")
    for a in ax[:, 0]:
        a.set_xlabel("t [s]")
        a.grid(alpha=0.3)
    return fig


def fig_speed(b: BagTopics, run: RunSeries) -> Figure:
    """Speed over ground in the body frame against u_d."""
    fig, ax = _axes("Speed")
    a = ax[0, 0]
    a.plot(run.t, run.ref[:, reference_index("u_d")], "k--", lw=1, label="$u_d$")
    a.plot(run.t, np.hypot(run.nu[:, 0], run.nu[:, 1]), "C0", label=r"$\sqrt{u^2 + v^2}$")
    a.plot(run.t, run.nu[:, 0], "C2", lw=0.8, label="surge u")
    a.set_xlabel("t [s]")
    a.set_ylabel("speed [m/s]")
    a.legend(fontsize=8)
    a.grid(alpha=0.3)
    return fig


def fig_wrench(b: BagTopics, vehicle: VehicleParams) -> Figure:
    """Commanded body wrench (/control/wrench), and what the thruster commands achieve (T f)."""
    t = np.array([w[0] for w in b.wrench]) / 1e9
    tau = np.array([w[1] for w in b.wrench])
    fig, ax = _axes("Body wrench", 3, 2, size=(11, 7))
    achieved = None
    if b.forces:
        achieved = np.array(b.forces) @ vehicle.thrusters.T.T
        t_f = np.array(b.forces_t)
    for k in range(6):
        a = ax[k % 3, k // 3]
        a.plot(t, tau[:, k], "C0", lw=0.8, label="commanded $\\tau$")
        if achieved is not None:
            a.plot(t_f, achieved[:, k], "C1", lw=0.8, alpha=0.8, label="allocated $T f$")
        a.set_ylabel(WRENCH_LABELS[k])
        a.set_xlabel("t [s]")
        a.grid(alpha=0.3)
    ax[0, 0].legend(fontsize=8)
    return fig


def fig_thrusters(b: BagTopics, vehicle: VehicleParams) -> Figure:
    """The eight thruster commands with their limits."""
    f = np.array(b.forces)
    t = np.array(b.forces_t)
    th = vehicle.thrusters
    fig, ax = _axes("Thruster forces")
    a = ax[0, 0]
    for j in range(f.shape[1]):
        a.plot(t, f[:, j], lw=0.8, label=f"T{j}")
    a.axhline(float(th.f_max.max()), color="k", lw=0.8, ls=":", label="limits")
    a.axhline(float(th.f_min.min()), color="k", lw=0.8, ls=":")
    a.set_xlabel("t [s]")
    a.set_ylabel("force [N]")
    a.legend(fontsize=7, ncol=5)
    a.grid(alpha=0.3)
    return fig


def fig_depth(b: BagTopics, run: RunSeries | None) -> Figure:
    """Depth against its reference, roll and pitch."""
    t, eta, _ = _odometry(b)
    fig, ax = _axes("Depth and attitude", 2, 1, size=(9, 6))
    a = ax[0, 0]
    if run is not None:
        zd = np.where(np.isfinite(run.z_d), run.z_d, run.ref[:, reference_index("z_d")])
        a.plot(run.t, zd, "k--", lw=1, label="$z_d$")
    a.plot(t, eta[:, 2], "C0", label="z")
    a.invert_yaxis()
    a.set_ylabel("depth [m] (down)")
    a.legend(fontsize=8)
    a = ax[1, 0]
    a.plot(t, np.degrees(eta[:, 3]), "C2", label=r"roll $\phi$")
    a.plot(t, np.degrees(eta[:, 4]), "C4", label=r"pitch $\theta$")
    a.set_ylabel("angle [deg]")
    a.set_xlabel("t [s]")
    a.legend(fontsize=8)
    for a in ax[:, 0]:
        a.set_xlabel("t [s]")
        a.grid(alpha=0.3)
    return fig


def fig_timeline(b: BagTopics) -> Figure:
    """Control mode, path status and (when recorded) mission state over time."""
    rows = [(name, ev) for name, ev in (("control mode", b.modes), ("path status", b.status),
                                        ("mission state", b.mission)) if ev]
    t_end = max([max(b.odom) / 1e9 if b.odom else 0.0]
                + [ev[-1][0] for _, ev in rows])
    fig, ax = _axes("Mode timelines", len(rows), 1, size=(9, 1.6 + 1.3 * len(rows)))
    for (name, ev), a in zip(rows, ax[:, 0]):
        values = list(dict.fromkeys(v for _, v in ev))
        for k, (t0, v) in enumerate(ev):
            t1 = ev[k + 1][0] if k + 1 < len(ev) else max(t_end, t0 + 1e-3)
            a.barh(0, t1 - t0, left=t0, color=f"C{values.index(v)}", edgecolor="k", lw=0.5)
            a.text(t0 + 0.5 * (t1 - t0), 0, v, ha="center", va="center", fontsize=8)
        a.set_yticks([])
        a.set_ylabel(name)
        a.set_xlabel("t [s]")
        a.set_xlim(0.0, max(t_end, 1e-3))
    return fig


def write_report(bag: str | os.PathLike[str], out: str | os.PathLike[str],
                 vehicle: VehicleParams | None = None) -> Report:
    """Write the figures (PNG), ``metrics.json`` and ``summary.md`` of the run in ``bag`` to
    ``out``; what needs topics the bag lacks is skipped and said so."""
    vehicle = vehicle or load_vehicle()
    out = Path(out)
    b = read_topics(bag)
    rep = Report()
    run = None
    why_run = _need(b, C.ODOMETRY.name, C.REFERENCE.name, C.SEGMENTS.name)
    if why_run is None:
        run = read_run(bag, b)
        rep.metrics = bag_metrics(run, vehicle)
    else:
        rep.skipped["metrics"] = why_run
    has_odom = _need(b, C.ODOMETRY.name)
    figures: list[tuple[str, str | None, Callable[[], Figure]]] = [
        ("path", has_odom, lambda: fig_path(b, run)),
        ("path_errors", why_run, lambda: fig_errors(b, run)),
        ("heading", why_run, lambda: fig_heading(b, run)),
        ("speed", why_run, lambda: fig_speed(b, run)),
        ("wrench", _need(b, C.WRENCH.name), lambda: fig_wrench(b, vehicle)),
        ("thrusters", _need(b, C.FORCES.name), lambda: fig_thrusters(b, vehicle)),
        ("depth_attitude", has_odom, lambda: fig_depth(b, run)),
        ("timeline", None if (b.modes or b.status or b.mission) else
         f"no {C.CONTROL_MODE.name}, {C.PATH_STATUS.name} or {MISSION_STATE_TOPIC} in the bag",
         lambda: fig_timeline(b)),
    ]
    for name, why, make in figures:
        if why is not None:
            rep.skipped[name] = why
            continue
        rep.figures[name] = save(make(), out / f"{name}.png")
    rep.metrics_file = out / "metrics.json"
    out.mkdir(parents=True, exist_ok=True)
    rep.metrics_file.write_text(json.dumps(
        {"bag": str(bag), "metrics": {k: (v if math.isfinite(v) else None) for k, v in rep.metrics.items()},
         "skipped": rep.skipped, "topics": b.counts}, indent=2) + "\n")
    rep.summary_file = out / "summary.md"
    rep.summary_file.write_text(summary_markdown(Path(bag), b, rep))
    return rep


def summary_markdown(bag: Path, b: BagTopics, rep: Report) -> str:
    """summary.md: the metrics table, the figures, what was skipped, the topics."""
    from .cli import METRIC_ROWS
    lines = [f"# Run report: {bag.name}", ""]
    if rep.metrics:
        lines += ["| metric | value | unit |", "|---|---|---|"]
        for key, name, unit, fmt in METRIC_ROWS:
            v = rep.metrics.get(key)
            if v is not None:
                lines.append(f"| {name} | {fmt.format(v) if math.isfinite(v) else 'not done'} | {unit} |")
        lines.append("")
    if rep.skipped:
        lines += ["Skipped:", ""] + [f"- {k}: {why}" for k, why in rep.skipped.items()] + [""]
    for name, p in rep.figures.items():
        lines += [f"![{name}]({p.name})", ""]
    lines += ["| topic | messages |", "|---|---|"] + [f"| `{t}` | {n} |" for t, n in sorted(b.counts.items())]
    return "\n".join(lines) + "\n"
