"""The figure of a mission run (matplotlib, no ROS): the course from above with the track coloured
by task, and beside it the tasks, the control mode, the speed and the depth over time."""
from __future__ import annotations

from typing import Sequence

import numpy as np
from matplotlib import colormaps
from matplotlib.figure import Figure

from vortex_common.control_modes import ControlMode

from .world import World
from .world_plot import _draw_world

MODE_SHADES = {ControlMode.DP: "#d9d9d9", ControlMode.RISK_DP: "#f4a6a6"}


def _task(state: str) -> str:
    return state.split("/", 1)[0].split(":", 1)[0]


def _spans(events: Sequence[tuple[float, str]], t_end: float) -> list[tuple[float, float, str]]:
    """(start, end, value) of each stretch of a state timeline."""
    out = []
    for k, (t0, v) in enumerate(events):
        t1 = events[k + 1][0] if k + 1 < len(events) else t_end
        if t1 > t0:
            out.append((t0, t1, v))
    return out


def mission_figure(world: World, t: np.ndarray, eta: np.ndarray, nu: np.ndarray,
                   states: Sequence[tuple[float, str]], modes: Sequence[tuple[float, str]] = (),
                   risk_windows: Sequence[tuple[float, float]] = (), approaches: Sequence = (),
                   title: str = "") -> Figure:
    """The mission's figure. ``t`` (N,) [s], ``eta`` (N, 6), ``nu`` (N, 6) the vehicle's track;
    ``states`` and ``modes`` [(t, value)] the mission states and control modes as they changed;
    ``risk_windows`` [(start, end)] the risk handlings; ``approaches``
    (vortex_sim.world.Approach) are marked where a buoy was touched or anything came closest."""
    t_end = float(t[-1]) if len(t) else 0.0
    fig = Figure(figsize=(16, 9), constrained_layout=True)
    grid = fig.add_gridspec(4, 2, width_ratios=[1.15, 1.0])
    fig.suptitle(title or world.name, fontsize=12)
    tasks = []
    for _, s in states:
        name = _task(s)
        if name not in tasks and name not in ("Idle",):
            tasks.append(name)
    # tab20 without its two reds: red marks risk handling and touches
    palette = [colormaps["tab20"](i) for i in range(20) if i not in (6, 7)]
    colour = {name: palette[k % len(palette)] for k, name in enumerate(tasks)}
    # -- the course, the track coloured by task
    a = fig.add_subplot(grid[:, 0])
    _draw_world(a, world, labels=True)
    for t0, t1, s in _spans(states, t_end):
        k = (t >= t0) & (t <= t1)
        if k.any() and _task(s) in colour:
            a.plot(eta[k, 1], eta[k, 0], color=colour[_task(s)], lw=1.8, zorder=5)
    for name in tasks:
        a.plot([], [], color=colour[name], lw=3, label=name)
    for ap in approaches:
        if getattr(ap, "touched", False) or getattr(ap, "collision", False):
            k = min(int(np.searchsorted(t, ap.t)), len(t) - 1)
            a.plot(eta[k, 1], eta[k, 0], "o", mfc="none", mec="#d62728", ms=9, zorder=7)
            a.annotate(("touched " if ap.touched else "COLLISION ") + ap.name,
                       (eta[k, 1], eta[k, 0]), textcoords="offset points", xytext=(-8, 6),
                       ha="right", fontsize=8, color="#d62728")   # (objects are labelled right)
    a.set_aspect("equal")
    a.set_xlabel("East [m]")
    a.set_ylabel("North [m]")
    a.set_title("The course from above (odom, NED), the track by task")
    a.legend(fontsize=7, loc="lower right", ncol=2)
    a.grid(alpha=0.3)
    # -- the tasks over time
    b = fig.add_subplot(grid[0, 1])
    for t0, t1, s in _spans(states, t_end):
        name = _task(s)
        if name in colour:
            b.barh(tasks.index(name), t1 - t0, left=t0, color=colour[name], edgecolor="k",
                   lw=0.3)
    for r0, r1 in risk_windows:
        b.axvspan(r0, min(r1, t_end), color="#d62728", alpha=0.25)
    b.set_yticks(range(len(tasks)), tasks, fontsize=7)
    b.invert_yaxis()
    b.set_xlim(0.0, t_end)
    b.set_xlabel("t [s]")
    b.set_title("Mission state (red: risk handling)" + (f"; ends {states[-1][1]}" if states
                                                         else ""))
    # -- control mode and speed
    c = fig.add_subplot(grid[1, 1], sharex=b)
    for t0, t1, m in _spans(modes, t_end):
        if m in MODE_SHADES:
            c.axvspan(t0, t1, color=MODE_SHADES[m], alpha=0.8, lw=0)
    c.plot(t, np.hypot(nu[:, 0], nu[:, 1]), color="#1f77b4", lw=1.0)
    c.set_ylabel("speed [m/s]")
    c.set_title("Horizontal speed; grey DP, red RISK_DP, white MANEUVER")
    c.grid(alpha=0.3)
    # -- heading and depth
    d = fig.add_subplot(grid[2, 1], sharex=b)
    d.plot(t, np.degrees(np.unwrap(eta[:, 5])), color="#2ca02c", lw=1.0)
    d.set_ylabel("heading [deg]")
    d.grid(alpha=0.3)
    e = fig.add_subplot(grid[3, 1], sharex=b)
    e.plot(t, eta[:, 2], color="#9467bd", lw=1.0)
    e.invert_yaxis()
    e.set_ylabel("depth [m]")
    e.set_xlabel("t [s]")
    e.grid(alpha=0.3)
    return fig
