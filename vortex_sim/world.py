"""The RoboSub world of a SIL run (thesis sec. 2.6): the TRANSDEC basin, the start dock, the
course's objects, the pingers and the moving obstacles, read from ``config/worlds/*.yaml`` and
checked into frozen dataclasses (no ROS).

Frame ``odom`` NED [m] (x north, y east, z down, 0 at the surface); yaw [rad] from north
towards east. Every mistake in a world file is a :class:`~vortex_common.config.ConfigError`
naming the file and the field (``robosub_2019.yaml: buoys[1].center_m: expected shape (3,),
got (2,)``): unknown or missing fields, wrong shapes or types, NaN/inf, an object outside the
basin or below its bottom, two objects that overlap, an obstacle whose path runs into an
object. The file format is described in docs/world.md ("World files").
"""
from __future__ import annotations

import bisect
import dataclasses
import functools
import math
import os
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import numpy as np

from vortex_common.angles import wrap_to_pi
from vortex_common.config import MAX_POSITION_M, ConfigError, as_float, as_matrix
from vortex_common.model import rotation_z

from .shapes import (Box, Capsule, Hull, Primitive, bounding_sphere, hull_track_distance,
                     point_segment_distance, shapes_distance)

#: The object classes perception reports, in topic order (/perception/<class>).
CLASSES = ("gate", "path_marker", "buoy", "bin", "torpedo_board", "octagon")
#: Buoy kinds (sec. 2.6): a flat buoy with an image on both sides, a three-sided prism rotating.
BUOY_KINDS = ("two_sided", "three_sided")
#: Lid states of the two bins (sec. 2.6: always one open and one closed).
LID_STATES = ("open", "closed")
#: Sides of the gate's small (40 %) section, looking along the gate's normal yaw_deg.
GATE_SIDES = ("left", "right")
#: Coin-flip start headings (sec. 2.6, fig. 2.11).
COIN_FLIPS = ("heads", "tails")
#: RPM range of the three-sided buoy (sec. 2.6: "between 1 and 5").
BUOY_RPM = (1.0, 5.0)
#: Sample spacing of the overlap checks [m] (their error is below it).
CHECK_SPACING_M = 0.02

# RGBA colours of the display markers.
ORANGE = (1.0, 0.45, 0.0, 1.0)
BLACK = (0.1, 0.1, 0.1, 1.0)
RED = (0.85, 0.1, 0.1, 1.0)
WHITE = (0.9, 0.9, 0.9, 1.0)
YELLOW = (0.95, 0.85, 0.1, 1.0)
BLUE = (0.2, 0.4, 1.0, 1.0)
GREY = (0.5, 0.5, 0.5, 1.0)


# ----------------------------------------------------------------------------- dataclasses
@dataclass(frozen=True)
class WorldObject:
    """One object of the course.

    name : str          unique, e.g. ``gate``, ``buoy_2``
    cls : str           one of :data:`CLASSES`
    kind : str          e.g. ``two_sided``, ``open``; the class name where there is one kind
    position : (3,)     its reference position in odom [m] (centre; path marker: the bend;
                        bin: the centre of the opening; octagon: the centre at the surface)
    yaw : float         its heading [rad] at t = 0 (gate, board: normal; path marker: second
                        section; buoy: normal of face 0; bin: the frame's long axis)
    size : (3,)         nominal [length or thickness, width, height] [m] (for display)
    shape : tuple       the solid as primitives at t = 0 (:mod:`vortex_sim.shapes`)
    refs : (n, 3)       what perception reports a pose for: gate: each post at mid-height of
                        the legs; every other class: ``position``
    faces : tuple       outward normals [rad] at t = 0 of the faces a camera can see (gate,
                        board: both sides; buoy: its two or three faces); empty: ``yaw`` is the
                        reported heading
    spin : float        yaw rate about the vertical through ``position`` [rad/s] (three-sided
                        buoy), positive from north towards east
    touchable : bool    meant to be touched (buoys): reaching it is a touch, not a collision
    colors : tuple      RGBA per primitive of ``shape`` (display)
    field : str         the world file's field it came from (error messages)
    """

    name: str
    cls: str
    kind: str
    position: np.ndarray
    yaw: float
    size: np.ndarray
    shape: tuple[Primitive, ...]
    refs: np.ndarray
    faces: tuple[float, ...] = ()
    spin: float = 0.0
    touchable: bool = False
    colors: tuple[tuple[float, float, float, float], ...] = ()
    field: str = ""

    def yaw_at(self, t: float) -> float:
        """Heading [rad] at sim time ``t`` [s], wrapped to [-pi, pi)."""
        return float(wrap_to_pi(self.yaw + self.spin * t))

    def shape_at(self, t: float) -> tuple[Primitive, ...]:
        """The primitives at sim time ``t`` [s] (a spinning object turned by ``spin t``)."""
        if self.spin == 0.0 or t == 0.0:
            return self.shape
        R = rotation_z(self.spin * t)
        return tuple(p.moved(R, self.position) for p in self.shape)

    def swept_shape(self) -> tuple[Primitive, ...]:
        """A solid holding the object at every time (the spinning buoy: its bounding cylinder)."""
        if self.spin == 0.0:
            return self.shape
        c = self.position
        r = 0.0
        for prim in self.shape:
            pts, sweep = prim.surface_points(CHECK_SPACING_M)
            r = max(r, float(np.hypot(pts[:, 0] - c[0], pts[:, 1] - c[1]).max()) + sweep)
        h = 0.5 * float(self.size[2])
        return (Capsule(c - [0.0, 0.0, h], c + [0.0, 0.0, h], r),)


@dataclass(frozen=True)
class Pinger:
    """An acoustic pinger: name; position (3,) in odom [m]; frequency [Hz]."""

    name: str
    position: np.ndarray
    frequency_hz: float


@dataclass(frozen=True)
class Obstacle:
    """A moving obstacle: a sphere of ``radius`` at ``depth`` following its waypoints.

    It waits at the first waypoint until ``start`` [s], then moves along the waypoints at
    ``speed`` [m/s]; at the end it stops there, or with ``loop`` goes on from the last waypoint
    back to the first and round again. Its yaw is that of the leg it is on (while it waits: the
    first leg's; once stopped: the last leg's).

    name; radius [m]; depth [m]; waypoints (k, 2) [north, east] [m]; speed [m/s]; start [s];
    loop : bool
    """

    name: str
    radius: float
    depth: float
    waypoints: np.ndarray
    speed: float
    start: float
    loop: bool

    @functools.cached_property
    def _legs(self) -> tuple[np.ndarray, np.ndarray]:
        """The route's corners (m, 2) (with ``loop`` the first again at the end) and the arc
        length at each (m,) [m]; computed once (the obstacle is frozen)."""
        pts = np.vstack([self.waypoints, self.waypoints[:1]]) if self.loop else self.waypoints
        return pts, np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])

    @functools.cached_property
    def _legs_list(self) -> tuple[list[list[float]], list[float]]:
        """:attr:`_legs` as Python lists, for :meth:`state` at one time."""
        pts, cum = self._legs
        return pts.tolist(), cum.tolist()

    @property
    def path_length(self) -> float:
        """Length of one pass (one lap with ``loop``) [m]."""
        return float(self._legs[1][-1])

    def state(self, t: float | np.ndarray) -> np.ndarray:
        """[x, y, z, yaw] at sim time(s) ``t`` [s]: (4,), or (n, 4) for an array of times."""
        if np.ndim(t) == 0:
            return self._state_at(float(t))
        pts, cum = self._legs
        tt = np.atleast_1d(np.asarray(t, dtype=float))
        s = np.maximum(tt - self.start, 0.0) * self.speed
        s = np.mod(s, cum[-1]) if self.loop else np.minimum(s, cum[-1])
        k = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(cum) - 2)
        d = pts[k + 1] - pts[k]
        frac = (s - cum[k]) / (cum[k + 1] - cum[k])
        xy = pts[k] + frac[:, None] * d
        return np.column_stack([xy, np.full(len(tt), self.depth), np.arctan2(d[:, 1], d[:, 0])])

    def _state_at(self, t: float) -> np.ndarray:
        """:meth:`state` at one time, on floats: the same operations in the same order (the
        same bits), without numpy's cost per call on arrays of one (the in-process loops ask
        for every obstacle's state every step)."""
        pts, cum = self._legs_list
        s = max(t - self.start, 0.0) * self.speed
        s = math.fmod(s, cum[-1]) if self.loop else min(s, cum[-1])
        k = min(max(bisect.bisect_right(cum, s) - 1, 0), len(cum) - 2)
        (x0, y0), (x1, y1) = pts[k], pts[k + 1]
        dx, dy = x1 - x0, y1 - y0
        frac = (s - cum[k]) / (cum[k + 1] - cum[k])
        return np.array([x0 + frac * dx, y0 + frac * dy, self.depth, math.atan2(dy, dx)])


@dataclass(frozen=True)
class Basin:
    """The basin: outline (k, 2) polygon [north, east] [m] at the surface; bottom depth [m]."""

    outline: np.ndarray
    bottom: float

    def contains(self, xy: np.ndarray, clearance: float = 0.0) -> np.ndarray:
        """Whether each point (n, 2) lies inside the outline, at least ``clearance`` [m] from
        its edges, (n,) bool."""
        return _inside_polygon(np.atleast_2d(xy), self.outline, clearance)


@dataclass(frozen=True)
class Dock:
    """The start dock (sec. 2.6): outline (k, 2) [m] at the surface; launch point (2,) [m],
    where the vehicle is put in the water; edge_yaw [rad]: direction of the dock's edge there."""

    outline: np.ndarray
    launch_point: np.ndarray
    edge_yaw: float


@dataclass(frozen=True)
class DisplayItem:
    """One display marker (vortex_msgs_py.convert.marker_array_msg builds a Marker from it).

    shape : "box", "cylinder", "sphere" or "line_strip"; ns : namespace (the object's name);
    position (3,) [m]; axis (3,) : unit vector of a cylinder's axis (a box: [cos yaw, sin yaw,
    0] of its x axis); scale (3,) [m]; color RGBA; points (k, 3) of a line strip [m].
    """

    shape: str
    ns: str
    position: np.ndarray
    axis: np.ndarray
    scale: np.ndarray
    color: tuple[float, float, float, float]
    points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))


@dataclass(frozen=True)
class World:
    """A checked world: :func:`load_world`.

    name, description, source : str; basin : Basin; dock : Dock; objects : tuple of
    WorldObject (file order); pingers : tuple of Pinger (the torpedo board's, then the
    octagon's); obstacles : tuple of Obstacle
    """

    name: str
    description: str
    source: str
    basin: Basin
    dock: Dock
    objects: tuple[WorldObject, ...]
    pingers: tuple[Pinger, ...]
    obstacles: tuple[Obstacle, ...]

    # ---------------------------------------------------------------- queries
    def objects_of(self, cls: str) -> tuple[WorldObject, ...]:
        """The objects of class ``cls``, in file order."""
        return tuple(o for o in self.objects if o.cls == cls)

    def object(self, name: str) -> WorldObject:
        """The object called ``name``."""
        for o in self.objects:
            if o.name == name:
                return o
        raise KeyError(name)

    def obstacle_positions(self, t: float) -> np.ndarray:
        """(k, 3) true centres [m] of the obstacles at sim time ``t`` [s]."""
        return self.obstacle_states(t)[:, :3]

    def obstacle_states(self, t: float) -> np.ndarray:
        """(k, 4) [x, y, z, yaw] of the obstacles at sim time ``t`` [s] (yaw of their velocity)."""
        if not self.obstacles:
            return np.zeros((0, 4))
        return np.array([o.state(t) for o in self.obstacles])

    def ground_truth(self, t: float = 0.0) -> tuple[WorldObject, ...]:
        """Every object as it is at sim time ``t`` [s] (class, kind, position, yaw, shape)."""
        out = []
        for o in self.objects:
            if o.spin == 0.0:
                out.append(o)
            else:
                out.append(_replace(o, yaw=o.yaw_at(t), shape=o.shape_at(t),
                                    faces=tuple(float(wrap_to_pi(f + o.spin * t)) for f in o.faces),
                                    spin=0.0))
        return tuple(out)

    def pinger(self, frequency_hz: float, tolerance_hz: float = 0.5) -> Pinger | None:
        """The pinger of this frequency (within ``tolerance_hz``), or None."""
        for p in self.pingers:
            if abs(p.frequency_hz - frequency_hz) <= tolerance_hz:
                return p
        return None

    def start_yaw(self, coin_flip: str) -> float:
        """Initial heading [rad] of the coin flip (sec. 2.6, fig. 2.11): ``heads``
        perpendicular to the dock, pointing out into the course (away from the dock);
        ``tails`` parallel to the dock, pointing away from the gate."""
        if coin_flip not in COIN_FLIPS:
            raise ConfigError(f"coin_flip: '{coin_flip}' is not one of {', '.join(COIN_FLIPS)}")
        d = self.dock
        if coin_flip == "heads":
            return _heads_yaw(d)
        gate = self.objects_of("gate")
        if not gate:
            raise ConfigError(f"{self.source}: tails needs a gate to point away from")
        return _tails_yaw(d, gate[0].position[:2])

    def display_items(self) -> tuple[DisplayItem, ...]:
        """Markers of everything at t = 0: each object's primitives in its colours, the
        pingers, the basin outline at the surface and at the bottom, the dock."""
        items = []
        for o in self.objects:
            colors = o.colors or (GREY,) * len(o.shape)
            for prim, color in zip(o.shape, colors):
                items.append(_display(prim, o.name, color))
        for p in self.pingers:
            items.append(DisplayItem("sphere", p.name, p.position, np.array([0.0, 0.0, 1.0]),
                                     np.full(3, 0.15), BLUE))
        ring = np.vstack([self.basin.outline, self.basin.outline[:1]])
        for z, ns in ((0.0, "basin_surface"), (self.basin.bottom, "basin_bottom")):
            items.append(DisplayItem("line_strip", ns, np.zeros(3), np.array([0.0, 0.0, 1.0]),
                                     np.array([0.05, 0.0, 0.0]), GREY,
                                     np.column_stack([ring, np.full(len(ring), z)])))
        dock = np.vstack([self.dock.outline, self.dock.outline[:1]])
        items.append(DisplayItem("line_strip", "dock", np.zeros(3), np.array([0.0, 0.0, 1.0]),
                                 np.array([0.08, 0.0, 0.0]), YELLOW,
                                 np.column_stack([dock, np.zeros(len(dock))])))
        return tuple(items)


def _replace(o: WorldObject, **changes: Any) -> WorldObject:
    return dataclasses.replace(o, **changes)


def _display(prim: Primitive, ns: str, color) -> DisplayItem:
    if isinstance(prim, Box):
        return DisplayItem("box", ns, prim.center, np.array([math.cos(prim.yaw), math.sin(prim.yaw), 0.0]),
                           2.0 * prim.half, color)
    d = prim.b - prim.a
    length = float(np.linalg.norm(d))
    if length == 0.0:
        return DisplayItem("sphere", ns, prim.a, np.array([0.0, 0.0, 1.0]),
                           np.full(3, 2.0 * prim.radius), color)
    return DisplayItem("cylinder", ns, 0.5 * (prim.a + prim.b), d / length,
                       np.array([2.0 * prim.radius, 2.0 * prim.radius, length]), color)


def _heads_yaw(d: Dock) -> float:
    e = np.array([math.cos(d.edge_yaw), math.sin(d.edge_yaw)])
    n = np.array([-e[1], e[0]])
    if n @ (d.launch_point - d.outline.mean(axis=0)) < 0.0:
        n = -n
    return math.atan2(n[1], n[0])


def _tails_yaw(d: Dock, gate_xy: np.ndarray) -> float:
    e = np.array([math.cos(d.edge_yaw), math.sin(d.edge_yaw)])
    if e @ (gate_xy - d.launch_point) > 0.0:
        e = -e
    return math.atan2(e[1], e[0])


# ----------------------------------------------------------------------------- geometry helpers
def _segments_intersect(p1, p2, q1, q2) -> bool:
    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
    d1, d2 = cross(q1, q2, p1), cross(q1, q2, p2)
    d3, d4 = cross(p1, p2, q1), cross(p1, p2, q2)
    return (d1 * d2 < 0.0) and (d3 * d4 < 0.0)


def _polygon_area(poly: np.ndarray) -> float:
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def _inside_polygon(p: np.ndarray, poly: np.ndarray, clearance: float = 0.0) -> np.ndarray:
    """Even-odd rule, then at least ``clearance`` from every edge."""
    x, y = p[:, 0][:, None], p[:, 1][:, None]
    a, b = poly, np.roll(poly, -1, axis=0)
    ax, ay, bx, by = a[:, 0], a[:, 1], b[:, 0], b[:, 1]
    crosses = ((ay > y) != (by > y)) & (x < (bx - ax) * (y - ay) / np.where(by == ay, 1.0, by - ay) + ax)
    inside = np.count_nonzero(crosses, axis=1) % 2 == 1
    if clearance > 0.0:
        d = np.full(len(p), np.inf)
        p3 = np.column_stack([p, np.zeros(len(p))])
        for k in range(len(poly)):
            a3 = np.array([poly[k, 0], poly[k, 1], 0.0])
            b3 = np.array([poly[(k + 1) % len(poly), 0], poly[(k + 1) % len(poly), 1], 0.0])
            np.minimum(d, point_segment_distance(p3, a3, b3), out=d)
        inside &= d >= clearance
    return inside


# ----------------------------------------------------------------------------- reading
#: The largest magnitude of any number in a world file (positions, sizes, angles, speeds,
#: times): the contract's position bound [m]; beyond it the geometry overflows.
MAX_WORLD_NUMBER = MAX_POSITION_M


class _Section:
    """A mapping of the world file with its field path, for one-line errors."""

    def __init__(self, data: Any, where: str, src: str, allowed: Sequence[str],
                 required: Sequence[str] = ()) -> None:
        self.src, self.where = src, where
        if not isinstance(data, Mapping):
            raise ConfigError(f"{src}: {where}: expected a mapping with {', '.join(allowed)}")
        for key in data:
            if key not in allowed:
                raise ConfigError(f"{src}: {self.path(str(key))}: unknown field (allowed: "
                                  f"{', '.join(allowed)})")
        for key in required:
            if key not in data:
                raise ConfigError(f"{src}: {where}: missing field '{key}'")
        self.data = data

    def path(self, key: str) -> str:
        return f"{self.where}.{key}" if self.where else key

    def field(self, key: str) -> str:
        return f"{self.src}: {self.path(key)}"

    def bounded(self, key: str, values: np.ndarray) -> np.ndarray:
        """``values`` if every one is within +-:data:`MAX_WORLD_NUMBER`, else ConfigError
        naming the field (and the element): the geometry after it would overflow, and the
        overflow's consequence name another field (the gate "outside the basin")."""
        far = np.abs(values) > MAX_WORLD_NUMBER
        if np.any(far):
            if values.ndim == 0:
                at, bad = "", float(values)
            else:
                i = int(np.argmax(far.reshape(len(values), -1).any(axis=1)))
                at, bad = f"[{i}]", values[i].tolist()
            raise ConfigError(f"{self.field(key)}{at}: {bad} is beyond the +-"
                              f"{MAX_WORLD_NUMBER:g} a world file's numbers may be")
        return values

    def num(self, key: str, default: float | None = None, **kw: Any) -> float:
        if key not in self.data:
            if default is None:
                raise ConfigError(f"{self.src}: {self.where}: missing field '{key}'")
            return default
        value = as_float(self.data[key], self.field(key), **kw)
        self.bounded(key, np.array(value))
        return value

    def pos(self, key: str, n: int) -> np.ndarray:
        if key not in self.data:
            raise ConfigError(f"{self.src}: {self.where}: missing field '{key}'")
        return self.bounded(key, as_matrix(self.data[key], (n,), self.field(key)))

    def points(self, key: str, least: int) -> np.ndarray:
        raw = self.data.get(key)
        if not isinstance(raw, list) or len(raw) < least:
            raise ConfigError(f"{self.field(key)}: expected a list of at least {least} "
                              f"[north, east] points")
        return self.bounded(key, as_matrix(raw, (len(raw), 2), self.field(key)))

    def choice(self, key: str, allowed: Sequence[str], default: str | None = None) -> str:
        value = self.data.get(key, default)
        if value is None:
            raise ConfigError(f"{self.src}: {self.where}: missing field '{key}'")
        if not isinstance(value, str) or value not in allowed:
            raise ConfigError(f"{self.field(key)}: '{value}' is not one of {', '.join(allowed)}")
        return value

    def flag(self, key: str, default: bool) -> bool:
        value = self.data.get(key, default)
        if not isinstance(value, bool):
            raise ConfigError(f"{self.field(key)}: expected true or false, got {value!r}")
        return value

    def sub(self, key: str, allowed: Sequence[str], required: Sequence[str] = ()) -> "_Section":
        if key not in self.data:
            raise ConfigError(f"{self.src}: {self.where or 'top level'}: missing field '{key}'")
        return _Section(self.data[key], self.path(key), self.src, allowed, required)

    def items(self, key: str, allowed: Sequence[str], required: Sequence[str], count: int | None = None
              ) -> list["_Section"]:
        raw = self.data.get(key)
        if not isinstance(raw, list) or not raw:
            raise ConfigError(f"{self.field(key)}: expected a list of mappings")
        if count is not None and len(raw) != count:
            raise ConfigError(f"{self.field(key)}: expected {count} entries, got {len(raw)}")
        return [_Section(r, f"{self.path(key)}[{k}]", self.src, allowed, required)
                for k, r in enumerate(raw)]


def _polygon(s: _Section, key: str) -> np.ndarray:
    poly = s.points(key, 3)
    if abs(_polygon_area(poly)) < 1e-6:
        raise ConfigError(f"{s.field(key)}: the polygon has no area")
    n = len(poly)
    for i in range(n):
        for j in range(i + 1, n):
            if abs(i - j) in (1, n - 1):
                continue
            if _segments_intersect(poly[i], poly[(i + 1) % n], poly[j], poly[(j + 1) % n]):
                raise ConfigError(f"{s.field(key)}: edges {i} and {j} cross (not a simple polygon)")
    return poly


def _yaw(s: _Section, key: str) -> float:
    return math.radians(s.num(key))


def _gate(s: _Section) -> WorldObject:
    c = s.pos("center_m", 2)
    yaw = _yaw(s, "yaw_deg")
    width = s.num("width_m", low=0.0, low_open=True)
    legs = s.num("leg_height_m", low=0.0, low_open=True)
    top = s.num("top_depth_m", low=0.0)
    frac = s.num("small_fraction", low=0.0, low_open=True, high=0.5)
    d = s.num("pipe_diameter_m", low=0.0, low_open=True)
    small = s.choice("small_section", GATE_SIDES)
    # Lateral axis: to the right of the normal (NED: normal rotated +90 deg).
    right = np.array([-math.sin(yaw), math.cos(yaw)])
    w = 0.5 * width
    # Posts from left to right as seen looking along the normal; the divider splits off the
    # small section, small_fraction of the width, from the leg on its side (sec. 2.6).
    divider = (-w + frac * width) if small == "left" else (w - frac * width)
    lateral = (-w, divider, w)
    z_top, z_mid, z_bot = top, top + 0.5 * legs, top + legs
    r = 0.5 * d
    shape: list[Primitive] = [Capsule(np.r_[c + right * y, z_top], np.r_[c + right * y, z_bot], r)
                              for y in lateral]
    shape.append(Capsule(np.r_[c - right * w, z_top], np.r_[c + right * w, z_top], r))
    refs = np.array([np.r_[c + right * y, z_mid] for y in lateral])
    return WorldObject("gate", "gate", "gate", np.r_[c, z_mid], yaw, np.array([d, width, legs]),
                       tuple(shape), refs, faces=(yaw, yaw + math.pi),
                       colors=(ORANGE, ORANGE, ORANGE, BLACK), field="gate")


def _path_marker(s: _Section, k: int, bottom: float) -> WorldObject:
    bend = s.pos("bend_m", 2)
    first = _yaw(s, "first_yaw_deg")
    turn = s.num("turn_deg", low=-90.0, high=90.0)
    if turn == 0.0:
        raise ConfigError(f"{s.field('turn_deg')}: must not be 0 (the second section is turned "
                          "+45 or -45 deg on the first, sec. 2.6)")
    length = s.num("section_length_m", low=0.0, low_open=True)
    width = s.num("section_width_m", low=0.0, low_open=True)
    thick = s.num("thickness_m", low=0.0, low_open=True)
    depth = s.num("depth_m", default=bottom - 0.5 * thick, low=0.0)
    second = first + math.radians(turn)
    half = np.array([0.5 * length, 0.5 * width, 0.5 * thick])
    d1 = np.array([math.cos(first), math.sin(first)])
    d2 = np.array([math.cos(second), math.sin(second)])
    shape = (Box(np.r_[bend - 0.5 * length * d1, depth], first, half),
             Box(np.r_[bend + 0.5 * length * d2, depth], second, half))
    p = np.r_[bend, depth]
    return WorldObject(f"path_marker_{k + 1}", "path_marker", "path_marker", p, second,
                       np.array([2 * length, width, thick]), shape, p[None, :],
                       colors=(ORANGE, ORANGE), field=s.where)


def _buoy(s: _Section, k: int) -> WorldObject:
    c = s.pos("center_m", 3)
    kind = s.choice("kind", BUOY_KINDS)
    yaw = _yaw(s, "yaw_deg")
    width = s.num("width_m", low=0.0, low_open=True)
    height = s.num("height_m", low=0.0, low_open=True)
    thick = s.num("thickness_m", low=0.0, low_open=True)
    if kind == "two_sided":
        if "rpm" in s.data:
            raise ConfigError(f"{s.field('rpm')}: only the three_sided buoy rotates")
        shape = (Box(c, yaw, np.array([0.5 * thick, 0.5 * width, 0.5 * height])),)
        faces = (yaw, yaw + math.pi)
        spin = 0.0
        colors = (RED,)
    else:
        rpm = s.num("rpm", low=-BUOY_RPM[1], high=BUOY_RPM[1])
        if abs(rpm) < BUOY_RPM[0]:
            raise ConfigError(f"{s.field('rpm')}: the three-sided buoy turns at 1 to 5 RPM "
                              f"(sec. 2.6; negative: anticlockwise seen from above), got {rpm}")
        # An equilateral prism with faces of ``width``: face k's outward normal at yaw + k 120
        # deg, its plane at the inradius width / (2 sqrt 3) from the axis.
        inradius = width / (2.0 * math.sqrt(3.0))
        faces = tuple(yaw + 2.0 * math.pi * j / 3.0 for j in range(3))
        shape = tuple(Box(c + np.r_[(inradius - 0.5 * thick) * np.array([math.cos(f), math.sin(f)]), 0.0],
                          f, np.array([0.5 * thick, 0.5 * width, 0.5 * height])) for f in faces)
        spin = 2.0 * math.pi * rpm / 60.0
        colors = (RED, BLUE, YELLOW)
    return WorldObject(f"buoy_{k + 1}", "buoy", kind, c, yaw, np.array([thick, width, height]),
                       shape, c[None, :], faces=faces, spin=spin, touchable=True, colors=colors,
                       field=s.where)


def _bins(s: _Section, bottom: float) -> list[WorldObject]:
    c = s.pos("center_m", 2)
    yaw = _yaw(s, "yaw_deg")
    size = s.pos("bin_size_m", 3)
    if np.any(size <= 0.0):
        raise ConfigError(f"{s.field('bin_size_m')}: every size must be > 0")
    spacing = s.num("spacing_m", low=0.0, low_open=True)
    lids = s.data.get("lids")
    if (not isinstance(lids, list) or len(lids) != 2 or any(v not in LID_STATES for v in lids)
            or sorted(lids) != ["closed", "open"]):
        raise ConfigError(f"{s.field('lids')}: expected [open, closed] or [closed, open] (sec. "
                          f"2.6: one bin open, one closed), got {lids!r}")
    axis = np.array([math.cos(yaw), math.sin(yaw)])
    out = []
    for j, lid in enumerate(lids):
        xy = c + (j - 0.5) * spacing * axis
        top = np.r_[xy, bottom - size[2]]
        box = Box(np.r_[xy, bottom - 0.5 * size[2]], yaw, 0.5 * size)
        out.append(WorldObject(f"bin_{j + 1}", "bin", lid, top, yaw, size.copy(), (box,),
                               top[None, :], colors=(WHITE if lid == "open" else BLACK,),
                               field=s.where))
    return out


def _pinger_section(s: _Section, name: str, at: np.ndarray | None) -> Pinger:
    freq = s.num("frequency_hz", low=0.0, low_open=True)
    pos = s.pos("position_m", 3) if at is None else at
    return Pinger(name, pos, freq)


def _torpedo_board(s: _Section) -> tuple[WorldObject, Pinger]:
    c = s.pos("center_m", 3)
    yaw = _yaw(s, "yaw_deg")
    width = s.num("width_m", low=0.0, low_open=True)
    height = s.num("height_m", low=0.0, low_open=True)
    thick = s.num("thickness_m", low=0.0, low_open=True)
    board = WorldObject("torpedo_board", "torpedo_board", "torpedo_board", c, yaw,
                        np.array([thick, width, height]),
                        (Box(c, yaw, np.array([0.5 * thick, 0.5 * width, 0.5 * height])),),
                        c[None, :], faces=(yaw, yaw + math.pi), colors=(YELLOW,),
                        field="torpedo_board")
    p = s.sub("pinger", ("position_m", "frequency_hz"), ("position_m", "frequency_hz"))
    return board, _pinger_section(p, "pinger_torpedo_board", None)


def _octagon(s: _Section, bottom: float) -> tuple[WorldObject, Pinger]:
    c = s.pos("center_m", 2)
    diameter = s.num("diameter_m", low=0.0, low_open=True)
    d = s.num("pipe_diameter_m", low=0.0, low_open=True)
    a = np.arange(8) * math.pi / 4.0 + math.pi / 8.0
    corners = c + 0.5 * diameter * np.column_stack([np.cos(a), np.sin(a)])
    shape = tuple(Capsule(np.r_[corners[k], 0.0], np.r_[corners[(k + 1) % 8], 0.0], 0.5 * d)
                  for k in range(8))
    p = np.r_[c, 0.0]
    octagon = WorldObject("octagon", "octagon", "octagon", p, 0.0, np.array([diameter, diameter, d]),
                          shape, p[None, :], colors=(WHITE,) * 8, field="octagon")
    ps = s.sub("pinger", ("frequency_hz",), ("frequency_hz",))
    # sec. 2.6: "In the center of this octagon, an acoustic pinger is located": on the bottom
    return octagon, _pinger_section(ps, "pinger_octagon", np.r_[c, bottom])


def _obstacle(s: _Section, k: int) -> Obstacle:
    wp = s.points("waypoints_m", 2)
    steps = np.linalg.norm(np.diff(wp, axis=0), axis=1)
    if np.any(steps < 1e-6):
        j = int(np.argmax(steps < 1e-6)) + 1
        raise ConfigError(f"{s.field('waypoints_m')}[{j}]: coincides with the waypoint before it")
    loop = s.flag("loop", False)
    if loop and np.linalg.norm(wp[-1] - wp[0]) < 1e-6:
        raise ConfigError(f"{s.field('waypoints_m')}: with loop, do not repeat the first "
                          "waypoint at the end (the loop closes by itself)")
    name = s.data.get("name", f"obstacle_{k + 1}")
    if not isinstance(name, str) or not name:
        raise ConfigError(f"{s.field('name')}: expected a name")
    return Obstacle(name=name, radius=s.num("radius_m", low=0.0, low_open=True),
                    depth=s.num("depth_m", low=0.0), waypoints=wp,
                    speed=s.num("speed_mps", low=0.0, low_open=True, high=5.0),
                    start=s.num("start_s", default=0.0, low=0.0), loop=loop)


TOP_FIELDS = ("name", "description", "basin", "dock", "gate", "path_markers", "buoys", "bins",
              "torpedo_board", "octagon", "obstacles")


def world_from_dict(data: Mapping[str, Any], source: str) -> World:
    """Check a world mapping (docs/world.md, "World files", gives the fields) into a :class:`World`."""
    top = _Section(data, "", source, TOP_FIELDS,
                   ("basin", "dock", "gate", "path_markers", "buoys", "bins", "torpedo_board",
                    "octagon"))
    b = top.sub("basin", ("outline_m", "bottom_depth_m"), ("outline_m", "bottom_depth_m"))
    basin = Basin(_polygon(b, "outline_m"), b.num("bottom_depth_m", low=0.0, low_open=True))
    d = top.sub("dock", ("outline_m", "launch_point_m", "edge_yaw_deg"),
                ("outline_m", "launch_point_m", "edge_yaw_deg"))
    dock = Dock(_polygon(d, "outline_m"), d.pos("launch_point_m", 2), _yaw(d, "edge_yaw_deg"))
    gate = _gate(top.sub("gate", ("center_m", "yaw_deg", "width_m", "leg_height_m", "top_depth_m",
                                  "small_section", "small_fraction", "pipe_diameter_m")))
    markers = [_path_marker(s, k, basin.bottom) for k, s in enumerate(top.items(
        "path_markers", ("bend_m", "first_yaw_deg", "turn_deg", "section_length_m",
                         "section_width_m", "thickness_m", "depth_m"), (), count=2))]
    buoys = [_buoy(s, k) for k, s in enumerate(top.items(
        "buoys", ("center_m", "kind", "yaw_deg", "width_m", "height_m", "thickness_m", "rpm"), (),
        count=2))]
    kinds = sorted(o.kind for o in buoys)
    if kinds != ["three_sided", "two_sided"]:
        raise ConfigError(f"{source}: buoys: expected one two_sided and one three_sided buoy "
                          f"(sec. 2.6), got {', '.join(o.kind for o in buoys)}")
    bins = _bins(top.sub("bins", ("center_m", "yaw_deg", "bin_size_m", "spacing_m", "lids")),
                 basin.bottom)
    board, board_pinger = _torpedo_board(top.sub(
        "torpedo_board", ("center_m", "yaw_deg", "width_m", "height_m", "thickness_m", "pinger")))
    octagon, octagon_pinger = _octagon(top.sub("octagon", ("center_m", "diameter_m",
                                                           "pipe_diameter_m", "pinger")),
                                       basin.bottom)
    obstacles = []
    if "obstacles" in top.data and top.data["obstacles"] not in (None, []):
        obstacles = [_obstacle(s, k) for k, s in enumerate(top.items(
            "obstacles", ("name", "radius_m", "depth_m", "waypoints_m", "speed_mps", "start_s",
                          "loop"), ("radius_m", "depth_m", "waypoints_m", "speed_mps")))]
    objects = (gate, *markers, *buoys, *bins, board, octagon)
    pingers = (board_pinger, octagon_pinger)
    world = World(name=str(data.get("name", os.path.splitext(os.path.basename(source))[0])),
                  description=str(data.get("description", "")), source=source, basin=basin,
                  dock=dock, objects=objects, pingers=pingers, obstacles=tuple(obstacles))
    check_world(world)
    return world


def check_world(w: World) -> None:
    """The placement checks of :func:`world_from_dict`; ConfigError naming the field."""
    src, basin = w.source, w.basin
    d = w.dock
    if not basin.contains(d.launch_point[None, :])[0]:
        raise ConfigError(f"{src}: dock.launch_point_m: outside the basin")
    if _inside_polygon(d.launch_point[None, :], d.outline)[0]:
        raise ConfigError(f"{src}: dock.launch_point_m: inside the dock's outline (it is where "
                          "the vehicle is put in the water)")
    gate = w.objects_of("gate")[0]
    e = np.array([math.cos(d.edge_yaw), math.sin(d.edge_yaw)])
    if abs(e @ (gate.position[:2] - d.launch_point)) < 0.1:
        raise ConfigError(f"{src}: dock.edge_yaw_deg: the gate lies on the dock's normal through "
                          "the launch point, so a 'tails' heading (parallel to the dock, away "
                          "from the gate, sec. 2.6) has no side; move the gate or the launch point")
    names = set()
    for o in w.objects:
        if o.name in names:
            raise ConfigError(f"{src}: {o.field}: a second object called '{o.name}'")
        names.add(o.name)
        _check_inside(w, o.swept_shape(), o.field, o.position[2])
    for i, a in enumerate(w.objects):
        sa = a.swept_shape()
        ca, ra = bounding_sphere(sa)
        for b in w.objects[i + 1:]:
            sb = b.swept_shape()
            cb, rb = bounding_sphere(sb)
            if np.linalg.norm(ca - cb) > ra + rb:
                continue
            if shapes_distance(sa, sb, CHECK_SPACING_M) <= 0.0:
                raise ConfigError(f"{src}: {b.field}: {b.name} overlaps {a.name}")
    freqs = [p.frequency_hz for p in w.pingers]
    for p in w.pingers:
        if not basin.contains(p.position[None, :2])[0] or not 0.0 <= p.position[2] <= basin.bottom:
            raise ConfigError(f"{src}: {p.name}: outside the basin")
    if len(set(freqs)) != len(freqs) or min(abs(a - b) for i, a in enumerate(freqs)
                                            for b in freqs[i + 1:]) < 1.0:
        raise ConfigError(f"{src}: octagon.pinger.frequency_hz: the pingers need different "
                          f"frequencies (the mission selects one by its frequency), got {freqs}")
    for k, ob in enumerate(w.obstacles):
        where = f"obstacles[{k}]"
        if ob.name in names:
            raise ConfigError(f"{src}: {where}.name: '{ob.name}' is the name of another object")
        names.add(ob.name)
        pts, _ = ob._legs
        path = tuple(Capsule(np.r_[pts[j], ob.depth], np.r_[pts[j + 1], ob.depth], ob.radius)
                     for j in range(len(pts) - 1))
        _check_inside(w, path, where, ob.depth)
        for o in w.objects:
            if shapes_distance(path, o.swept_shape(), CHECK_SPACING_M) <= 0.0:
                raise ConfigError(f"{src}: {where}.waypoints_m: the path of {ob.name} runs into "
                                  f"{o.name}")


def _check_inside(w: World, shape: Sequence[Primitive], where: str, z_ref: float) -> None:
    src, basin = w.source, w.basin
    if z_ref < 0.0:
        raise ConfigError(f"{src}: {where}: above the surface (z = {z_ref:g} m; odom z is down)")
    for prim in shape:
        pts, r = prim.surface_points(CHECK_SPACING_M)
        ok = basin.contains(pts[:, :2], r)
        if not np.all(ok):
            p = pts[int(np.argmin(ok))]
            raise ConfigError(f"{src}: {where}: outside the basin (at [{p[0]:.2f}, {p[1]:.2f}])")
        deepest = float(pts[:, 2].max()) + r
        if deepest > basin.bottom + 1e-9:
            raise ConfigError(f"{src}: {where}: below the basin's bottom (reaches {deepest:.2f} m, "
                              f"bottom {basin.bottom:g} m)")


# ----------------------------------------------------------------------------- closest approach
#: The hull "reaches" a shape when the distance is at most this [m]: the sampling error of
#: :func:`vortex_sim.shapes.hull_track_distance` at 2 cm spacing is below 1.5 cm.
CONTACT_TOLERANCE_M = 0.02


@dataclass(frozen=True)
class Approach:
    """Closest approach of the hull to one object or obstacle along a run.

    name, cls; distance [m] (0: in contact); t [s] when it was closest; touchable: meant to be
    touched (a buoy); reached_at : first time [s] within CONTACT_TOLERANCE_M, or None
    """

    name: str
    cls: str
    distance: float
    t: float
    touchable: bool
    reached_at: float | None

    @property
    def touched(self) -> bool:
        """A touchable object (buoy) was reached."""
        return self.touchable and self.reached_at is not None

    @property
    def collision(self) -> bool:
        """Anything else was reached."""
        return not self.touchable and self.reached_at is not None


def hull_clearances(world: World, hull: Hull, t: np.ndarray, eta: np.ndarray,
                    spacing: float = 0.02) -> list[Approach]:
    """The closest approach of the hull along a track to every object and obstacle.

    t (N,) [s]; eta (N, 6) poses in odom. Objects: :func:`vortex_sim.shapes.hull_track_distance`
    (error below ``spacing / sqrt 2``), evaluated in order of a lower bound (the distance to
    each primitive's bounding sphere less the hull's radius) until the bound exceeds the best
    distance found and no pose left can reach the object; obstacles (spheres): exact. Returns
    one :class:`Approach` per object, then per obstacle, in world order.
    """
    t = np.asarray(t, dtype=float)
    eta = np.atleast_2d(eta)
    out = []
    for o in world.objects:
        spheres = [prim.bounding_sphere() for prim in o.swept_shape()]
        lower = np.min([np.linalg.norm(eta[:, :3] - c, axis=1) - r for c, r in spheres],
                       axis=0) - hull.radius

        def dist(ks: np.ndarray) -> np.ndarray:
            if o.spin == 0.0:            # a pose held for a while is computed once
                poses, inverse = np.unique(eta[ks], axis=0, return_inverse=True)
                return hull_track_distance(hull, poses, o.shape, spacing)[inverse.ravel()]
            return np.array([hull_track_distance(hull, eta[k:k + 1], o.shape_at(t[k]),
                                                 spacing)[0] for k in ks])
        order = np.argsort(lower, kind="stable")
        best, best_k = math.inf, int(order[0])
        for start in range(0, len(order), 64):
            ks = order[start:start + 64]
            if lower[ks[0]] > best:
                break                      # no pose left can come closer
            d = dist(ks)
            if d.min() < best:
                best, best_k = float(d.min()), int(ks[np.argmin(d)])
        first = None
        if best <= CONTACT_TOLERANCE_M:   # the first pose within the tolerance, in time order
            could = np.nonzero(lower <= CONTACT_TOLERANCE_M)[0]
            for start in range(0, len(could), 64):
                ks = could[start:start + 64]
                hit = ks[dist(ks) <= CONTACT_TOLERANCE_M]
                if hit.size:
                    first = float(t[hit[0]])
                    break
        out.append(Approach(o.name, o.cls, best, float(t[best_k]), o.touchable, first))
    for ob in world.obstacles:
        d = np.maximum(hull.distance_along(eta, ob.state(t)[:, :3]) - ob.radius, 0.0)
        j = int(np.argmin(d))
        reached = d <= CONTACT_TOLERANCE_M
        first = float(t[np.argmax(reached)]) if reached.any() else None
        out.append(Approach(ob.name, "obstacle", float(d[j]), float(t[j]), False, first))
    return out
