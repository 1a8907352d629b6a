"""Obstacle lanes: where the moving obstacles seen go back and forth, and whether the vehicle may
cross such a lane now (no ROS; beyond the thesis).

The front camera sees +-20 deg (thesis sec. 5.2.1). A diver or an ROV that swims laps across
the course crosses in front of the vehicle, leaves the view to the side, turns at the end of
its lap and comes back along the same line, from where the camera does not look: a vehicle
that goes on across that line once the obstacle is out of sight meets it there, from the side.
The tracker's constant-velocity prediction cannot know of the turn. So every confirmed obstacle
track that moved is remembered as a *lane*: the line it travels on (a point, a unit direction),
the stretch of it the obstacle was seen on, its speed, where and when it was last seen and
which way it went. A lane is kept for the whole mission (laps go on).

Before a path enters a lane's band (the lane's line, widened by the obstacle's radius, the
hull's and the clearance; along it the stretch seen, plus :data:`LANE_EXTENSION_M` each way:
a lap goes on past where it was seen), the vehicle may cross only when it knows where the
obstacle is (:meth:`Lanes.verdict`):

- it sees it now, beyond the crossing and going away (it passed), or coming but so far away
  that the crossing is over before it arrives;
- it saw it going away from the crossing within :data:`PASSED_VALID_S`, and carried on at the
  speed seen it is beyond the band by now;
- it looked along the lane both ways (the mission manager turns the camera) within
  :data:`LOOKED_VALID_S` and saw nothing (the obstacle is farther than the camera sees).

Once it sets out across, it is not stopped again for that lane for :data:`PASS_S` unless it
sees the obstacle coming. Otherwise the mission manager stops short of the band and looks:
first the side the obstacle is not believed on, then the side it went to (the last look is
the freshest).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

#: An obstacle track counts as moving above this speed [m/s], and as a lane once it was seen
#: over this much of its line [m] (a still false detection's jitter is not a lap).
MOVING_MPS = 0.08
MIN_SPAN_M = 0.5
#: A track joins a lane whose line it is within this far of, moving within LANE_MATCH_DEG of the
#: lane's direction (either way) [m], [deg]; else it starts a lane of its own.
LANE_MATCH_M = 1.0
LANE_MATCH_DEG = 30.0
#: The band of a lane reaches this far beyond the stretch the obstacle was seen on [m].
LANE_EXTENSION_M = 4.0
#: An obstacle last seen going away from the crossing counts (carried on at its speed) for this
#: long after the sighting [s]; a look both ways that saw nothing, for this long [s].
PASSED_VALID_S = 6.0
LOOKED_VALID_S = 12.0
#: Once the vehicle sets out across a lane (the band close ahead and the crossing allowed) it
#: is not stopped for that lane for this long [s]: the way there, planned again, and across.
PASS_S = 25.0
#: An obstacle seen this recently is "in view" [s].
IN_VIEW_S = 0.5
#: The vehicle needs about this long to cross a band from where it stopped short of it [s]: an
#: obstacle seen coming that needs longer than twice this to reach the crossing lets it go.
CROSSING_S = 12.0


@dataclass
class Lane:
    """One obstacle's line of travel.

    id : the lane's number; origin (2,) [m] and direction (2,) unit: the line in odom; lo, hi :
    the stretch the obstacle was seen on, as arc lengths along ``direction`` from ``origin``
    [m]; speed : the largest speed seen [m/s]; radius : the obstacle's radius assumed [m];
    last_t [s], last_s [m], going (+1 / -1 along ``direction``), last_speed [m/s]: the last
    sighting; track : the id of the track that saw it last; looked : side -> when the
    vehicle looked along that side of the lane and saw nothing [s]; cleared_t : when the
    vehicle set out across it [s].
    """

    id: int
    origin: np.ndarray
    direction: np.ndarray
    lo: float
    hi: float
    speed: float
    radius: float
    last_t: float
    last_s: float
    going: int
    track: int
    looked: dict = field(default_factory=dict)     # side (+1/-1) -> time it was seen empty [s]
    cleared_t: float = -math.inf                   # the vehicle set out to cross at [s]
    last_speed: float = 0.0                        # the speed at the last sighting [m/s]

    def s(self, xy: np.ndarray) -> np.ndarray:
        """Arc length along the lane of the points ``xy`` (..., 2) [m]."""
        return (np.asarray(xy, dtype=float) - self.origin) @ self.direction

    def offset(self, xy: np.ndarray) -> np.ndarray:
        """Signed distance of the points ``xy`` (..., 2) from the lane's line [m]."""
        d = np.asarray(xy, dtype=float) - self.origin
        return d @ np.array([-self.direction[1], self.direction[0]])

    def point(self, s: float) -> np.ndarray:
        """(2,) the point of the line at arc length ``s``."""
        return self.origin + s * self.direction


@dataclass(frozen=True)
class Crossing:
    """Where a path first enters a lane's band: the lane, the arc length along the lane of the
    crossing ``s`` [m], the band's half width ``half_width`` [m], how far along the path from
    its start the band begins ``ahead_m`` [m] and the entry point ``xy`` (2,)."""

    lane: Lane
    s: float
    half_width: float
    ahead_m: float
    xy: np.ndarray


class Lanes:
    """The lanes of the obstacles seen (see the module docstring)."""

    def __init__(self, radius_m: float = 0.4) -> None:
        self.radius_m = float(radius_m)
        self.lanes: list[Lane] = []
        self._next = 1
        self._first: dict[int, np.ndarray] = {}       # track id -> where it was first seen

    def update(self, t: float, tracks) -> None:
        """Take this step's confirmed obstacle tracks (world_model.Track: id, xy, velocity,
        last_t); those seen at ``t`` and moving extend their lanes or start new ones."""
        for tr in tracks:
            if tr.last_t < t - 1e-9:
                continue                             # not seen now: nothing new of it
            xy = np.asarray(tr.xy, dtype=float)
            self._first.setdefault(tr.id, xy.copy())
            v = np.asarray(tr.velocity, dtype=float)
            speed = float(np.hypot(*v))
            if speed < MOVING_MPS:
                continue
            u = v / speed
            lane = self._lane_of(tr.id, xy, u)
            if lane is None:
                first = self._first[tr.id]
                if abs(float((xy - first) @ u)) < MIN_SPAN_M:
                    continue                          # not yet seen over a stretch
                lane = Lane(id=self._next, origin=first.copy(), direction=u.copy(),
                            lo=0.0, hi=0.0, speed=speed, radius=self.radius_m, last_t=t,
                            last_s=0.0, going=1, track=tr.id)
                self._next += 1
                self.lanes.append(lane)
                for p in (first, xy):
                    s = float(lane.s(p))
                    lane.lo, lane.hi = min(lane.lo, s), max(lane.hi, s)
            s = float(lane.s(xy))
            lane.lo, lane.hi = min(lane.lo, s), max(lane.hi, s)
            lane.speed, lane.last_speed = max(lane.speed, speed), speed
            lane.last_t, lane.last_s, lane.track = t, s, tr.id
            lane.going = 1 if float(u @ lane.direction) >= 0.0 else -1
            lane.looked.clear()

    def _lane_of(self, track_id: int, xy: np.ndarray, u: np.ndarray) -> Lane | None:
        cos_max = math.cos(math.radians(LANE_MATCH_DEG))
        best, best_d = None, LANE_MATCH_M
        for lane in self.lanes:
            if lane.track == track_id:
                return lane
            d = abs(float(lane.offset(xy)))
            if d < best_d and abs(float(u @ lane.direction)) >= cos_max:
                best, best_d = lane, d
        return best

    def crossing(self, path: np.ndarray, clearance_m: float) -> Crossing | None:
        """The first lane band the polyline ``path`` (m, 2) (from the vehicle) enters, with a
        band's half width = the lane's obstacle radius + ``clearance_m`` (the hull's radius and
        the margin); None when it enters none. A path that starts inside a band is not
        stopped for it (the vehicle gets out rather than waits in it)."""
        path = np.asarray(path, dtype=float).reshape(-1, 2)
        best: Crossing | None = None
        for lane in self.lanes:
            w = lane.radius + clearance_m
            lo, hi = lane.lo - LANE_EXTENSION_M, lane.hi + LANE_EXTENSION_M
            inside = lambda p: abs(float(lane.offset(p))) < w and lo <= float(lane.s(p)) <= hi  # noqa: E731
            if inside(path[0]):
                continue
            done = 0.0
            for a, b in zip(path[:-1], path[1:]):
                n = max(2, int(math.ceil(float(np.hypot(*(b - a))) / 0.1)) + 1)
                hit = None
                for f in np.linspace(0.0, 1.0, n):
                    if inside(a + f * (b - a)):
                        hit = f
                        break
                if hit is not None:
                    p = a + hit * (b - a)
                    ahead = done + hit * float(np.hypot(*(b - a)))
                    if best is None or ahead < best.ahead_m:
                        best = Crossing(lane, float(lane.s(p)), w, ahead, p)
                    break
                done += float(np.hypot(*(b - a)))
        return best

    @staticmethod
    def verdict(c: Crossing, t: float) -> tuple[bool, str]:
        """(may cross now, why) for the crossing ``c`` at time ``t`` (module docstring). Where
        the obstacle is out of view it is carried on along the lane at the speed last seen for
        at most PASSED_VALID_S: an obstacle seen going away from the crossing has passed once
        it is beyond the band so carried on (the camera, turned to one side of the lane, sees
        it only near the crossing)."""
        lane = c.lane
        age = t - lane.last_t
        rel = lane.last_s - c.s                 # where it was last seen, from the crossing
        if age <= IN_VIEW_S:                    # what it sees now goes first
            if lane.going * rel > c.half_width:
                return True, "the obstacle passed and goes away"
            if lane.going * rel < 0.0 and (
                    abs(rel) - c.half_width) > 2.0 * CROSSING_S * lane.speed:
                return True, "the obstacle comes but is far"
            return False, "the obstacle is coming"
        if t - lane.cleared_t <= PASS_S:
            return True, "crossing"
        if age <= PASSED_VALID_S and lane.going * (rel + lane.going * lane.last_speed * age) \
                > c.half_width and lane.going * rel > -c.half_width:
            return True, "the obstacle passed and went away"
        if all(t - lane.looked.get(side, -math.inf) <= LOOKED_VALID_S for side in (1, -1)):
            return True, "looked both ways: nothing"
        return False, "the obstacle is out of view"

    @staticmethod
    def look_sides(c: Crossing) -> tuple[int, int]:
        """The two sides (+1 / -1 along the lane) to look at, the one the obstacle is believed
        on last: where it was last seen, or, seen at the crossing, the way it went."""
        lane = c.lane
        rel = lane.last_s - c.s
        side = (1 if rel > 0 else -1) if abs(rel) > 0.5 else lane.going
        return -side, side


__all__ = ["Crossing", "Lane", "Lanes"]
