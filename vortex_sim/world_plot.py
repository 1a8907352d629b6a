"""Top view of a world (matplotlib, no ROS): the basin, the dock, every object as its primitives,
the pingers and the obstacles' paths, with a vehicle's track and what it saw."""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Polygon, Wedge

from vortex_common.cameras import CameraZones
from vortex_common.model import rotation_z

from .shapes import Box, Capsule
from .world import World

CLASS_COLOURS = {"gate": "#ff7300", "path_marker": "#ff9a3c", "buoy": "#d62728", "bin": "#444444",
                 "torpedo_board": "#c9b400", "octagon": "#7f7f7f"}


def _draw_world(a, world: World, labels: bool) -> None:
    """Basin, dock, objects, pingers and obstacle paths on axes ``a`` (x = east, y = north)."""
    a.add_patch(Polygon(world.basin.outline[:, ::-1], closed=True, fill=True, fc="#eaf3fb",
                        ec="#5b7fa3", lw=1.5, zorder=0))
    a.add_patch(Polygon(world.dock.outline[:, ::-1], closed=True, fc="#ffe066", ec="#b38f00",
                        zorder=1, label="dock"))
    lp = world.dock.launch_point
    a.plot(lp[1], lp[0], "k+", ms=9, zorder=5)
    for o in world.objects:
        colour = CLASS_COLOURS[o.cls]
        for prim in o.shape:
            if isinstance(prim, Box):
                corners = np.array([[1, 1], [1, -1], [-1, -1], [-1, 1]]) * prim.half[:2]
                xy = prim.center[:2] + corners @ rotation_z(prim.yaw)[:2, :2].T
                a.add_patch(Polygon(xy[:, ::-1], closed=True, fc=colour, ec="k", lw=0.4, zorder=3))
            elif isinstance(prim, Capsule):
                if np.allclose(prim.a[:2], prim.b[:2]):
                    a.add_patch(Polygon(_circle(prim.a[:2], max(prim.radius, 0.06))[:, ::-1],
                                        closed=True, fc=colour, ec="k", lw=0.4, zorder=4))
                else:
                    a.plot([prim.a[1], prim.b[1]], [prim.a[0], prim.b[0]], color=colour,
                           lw=2.5, solid_capstyle="round", zorder=3)
        if labels and o.name != "bin_2":
            label = "bins" if o.name == "bin_1" else o.name.replace("_", " ")
            a.annotate(label, (o.position[1], o.position[0]), textcoords="offset points",
                       xytext=(6, -10), fontsize=7, zorder=6)
    for p in world.pingers:
        a.plot(p.position[1], p.position[0], "*", color="#1f4fff", ms=10, zorder=6)
    for ob in world.obstacles:
        pts = np.vstack([ob.waypoints, ob.waypoints[:1]]) if ob.loop else ob.waypoints
        a.plot(pts[:, 1], pts[:, 0], ":", color="#9467bd", lw=1.2, zorder=2)
        a.plot(pts[0, 1], pts[0, 0], "o", mfc="none", mec="#9467bd", zorder=2)


def _circle(c, r, n=24):
    a = np.linspace(0.0, 2 * math.pi, n, endpoint=False)
    return c + r * np.column_stack([np.cos(a), np.sin(a)])


def course_figure(world: World, t: np.ndarray | None = None, eta: np.ndarray | None = None,
                  detections: Sequence[tuple[float, np.ndarray]] = (), zones: CameraZones | None = None,
                  title: str | None = None, wedge_every_s: float = 3.0,
                  approaches: Sequence = ()) -> Figure:
    """The course from above, East to the right, North up; with a track (t (N,) [s], eta
    (N, 6)) a second panel zooms on the first part of the run: the front camera's zone every
    ``wedge_every_s`` while an obstacle was reported (``detections``: (t [s], (k, 4)) per
    camera frame), the obstacles where they were then, the reported positions, and where each
    obstacle and the vehicle were at their closest (``approaches``: vortex_sim.world.Approach);
    ``zones``: default config/vehicle.yaml's."""
    zones = zones if zones is not None else CameraZones()
    has_track = t is not None and eta is not None and len(t) > 0
    fig = Figure(figsize=(15, 8) if has_track else (8, 9), constrained_layout=True)
    axes = fig.subplots(1, 2) if has_track else [fig.subplots(1, 1)]
    fig.suptitle(title or f"{world.name}: {world.description}", fontsize=12)
    a = axes[0]
    _draw_world(a, world, labels=True)
    if has_track:
        a.plot(eta[:, 1], eta[:, 0], color="#2ca02c", lw=1.5, label="vehicle track", zorder=5)
    a.plot([], [], "*", color="#1f4fff", label="pinger")
    a.plot([], [], ":", color="#9467bd", label="obstacle path")
    a.set_xlabel("East [m]")
    a.set_ylabel("North [m]")
    a.set_aspect("equal")
    lo, hi = world.basin.outline.min(axis=0), world.basin.outline.max(axis=0)
    a.set_xlim(lo[1] - 1, hi[1] + 1)
    a.set_ylim(lo[0] - 1, hi[0] + 1)
    a.legend(fontsize=8, loc="lower right")
    a.grid(alpha=0.3)
    a.set_title("Top view (odom, NED)")
    if not has_track:
        return fig
    b = axes[1]
    _draw_world(b, world, labels=True)
    seen_t = np.array([td for td, rows in detections if len(rows)])
    end = float(seen_t.max()) + 10.0 if seen_t.size else min(float(t[-1]), 40.0)
    k_end = int(np.searchsorted(t, end))
    b.plot(eta[:k_end, 1], eta[:k_end, 0], color="#2ca02c", lw=1.5, zorder=5)
    shown = -math.inf
    for td, rows in detections:
        if not len(rows) or td - shown < wedge_every_s:
            continue
        shown = td
        k = min(int(np.searchsorted(t, td)), len(t) - 1)
        e = eta[k]
        psi = math.degrees(e[5])
        # the zone's horizontal reach at the vehicle's depth (NED angles: from north to east;
        # matplotlib's from +x (east) anticlockwise)
        b.add_patch(Wedge((e[1], e[0]), zones.front_range_m, 90 - psi - zones.front_half_angle_deg,
                          90 - psi + zones.front_half_angle_deg, fc="#2ca02c", alpha=0.12,
                          ec="#2ca02c", lw=0.6, zorder=2))
        b.plot(rows[:, 1], rows[:, 0], "x", color="#9467bd", ms=7, zorder=7)
        for ob in world.obstacles:
            p = ob.state(td)
            b.add_patch(Polygon(_circle(p[:2], ob.radius)[:, ::-1], closed=True, fc="none",
                                ec="#9467bd", lw=1.0, zorder=6))
            b.annotate(f"{td:.0f} s", (p[1], p[0]), textcoords="offset points", xytext=(5, 5),
                       fontsize=7, color="#9467bd")
    for ap in approaches:
        ob = next((o for o in world.obstacles if o.name == ap.name), None)
        if ob is None:
            continue
        p = ob.state(ap.t)
        k = min(int(np.searchsorted(t, ap.t)), len(t) - 1)
        b.add_patch(Polygon(_circle(p[:2], ob.radius)[:, ::-1], closed=True, fc="none",
                            ec="#d62728", ls="--", lw=1.2, zorder=6))
        b.plot(eta[k, 1], eta[k, 0], "o", color="#d62728", ms=4, zorder=7)
        b.annotate(f"{ob.name} closest: {ap.distance:.2f} m at {ap.t:.1f} s", (p[1], p[0]),
                   textcoords="offset points", xytext=(8, -4), fontsize=7, color="#d62728")
    pts = eta[:k_end, :2]
    obs = np.vstack([ob.waypoints for ob in world.obstacles] + [pts]) if world.obstacles else pts
    lo, hi = obs.min(axis=0) - 2.0, obs.max(axis=0) + 2.0
    b.set_xlim(lo[1], hi[1])
    b.set_ylim(lo[0], hi[0])
    b.set_aspect("equal")
    b.plot([], [], "x", color="#9467bd", label="obstacle reported (/perception/obstacles)")
    b.add_patch(Wedge((0, 0), 0, 0, 0, fc="#2ca02c", alpha=0.12, label="front camera zone"))
    b.legend(fontsize=8, loc="lower right")
    b.grid(alpha=0.3)
    b.set_xlabel("East [m]")
    b.set_ylabel("North [m]")
    b.set_title(f"The first {end:.0f} s: the obstacle in the front zone")
    return fig
