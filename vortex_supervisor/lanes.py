"""Obstacle lanes: where the moving obstacles seen go back and forth, and whether the vehicle may
cross such a lane now (no ROS; beyond the thesis).

The front camera sees +-20 deg (thesis sec. 5.2.1). A diver or an ROV that swims laps across
the course crosses in front of the vehicle, leaves the view to the side, turns at the end of
its lap and comes back along the same line, from where the camera does not look: a vehicle
that goes on across that line once the obstacle is out of sight meets it there, from the side.
The tracker's constant-velocity prediction cannot know of the turn. So every confirmed obstacle
track that moved is remembered as a *lane*: the line it travels on (a point, a unit direction),
the stretch of it the obstacle was seen on, its speed, where and when it was last seen and
which way it went, and its depth (a lane the vehicle passes well above or below is none to
it). A lane is kept for the whole mission (laps go on). Its line, first along one velocity
estimate, is fitted to the sightings once they span FIT_MIN_SPAN_M (:meth:`Lanes._refit`),
and a lane too short to fit that lies along a fitted one is dropped (:meth:`Lanes._absorb`).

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

An obstacle that passed may turn back: where it was seen to turn at the end it swims to, it
counts as gone only while it cannot be back at the band before the crossing is over
(:data:`CROSSING_S`, :meth:`Lanes.return_s`): out to that turn and back, at the largest speed
seen. An end not seen to turn is taken to go on (an obstacle that could turn anywhere would
never let the vehicle cross behind it). A lap too short for that from either side, both its
ends known, is crossed round an end (the mission's planner keeps its paths out of the band of
a lane seen to turn at both ends); where the way must cross it all the same, right behind the
obstacle as it passes.

Once it sets out across, it is not stopped again for that lane for :data:`PASS_S` (after an
obstacle that passed, for as long as it cannot be back: :meth:`Lanes.clear_for`) unless it
sees the obstacle coming. Otherwise the mission manager stops short of the band and looks:
first the side the obstacle is not believed on, then the side it went to (the last look is
the freshest). A vehicle that comes to hold still inside a band (a task's stop, a path that
begins there) on which it may not cross by these rules gets out of it first, to the nearer
edge (:meth:`Lanes.inside`): a lap coming back would meet it there, from the side.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

#: An obstacle track counts as moving above this speed [m/s], and as a lane once it was seen
#: over this much of its line [m] (a still false detection's jitter is not a lap).
MOVING_MPS = 0.08
MIN_SPAN_M = 0.5
#: A lane's line is fitted to the sightings of its obstacle (total least squares: through
#: their centroid along their principal axis) once it was seen over FIT_MIN_SPAN_M, and while
#: the sightings lie along a line (the spread across it at most FIT_MAX_ASPECT of the spread
#: along it); a sighting counts when it is FIT_STEP_M from the last one that did (one that
#: stands still is not many) [m], [-], [m]. Its first direction, that of one velocity estimate
#: of a track seen over half a metre, can be tens of degrees off under a camera's noise.
FIT_MIN_SPAN_M = 1.5
FIT_MAX_ASPECT = 0.5
FIT_STEP_M = 0.1
#: A track joins a lane whose line it is within this far of, moving within LANE_MATCH_DEG of the
#: lane's direction (either way) [m], [deg]; else it starts a lane of its own.
LANE_MATCH_M = 1.0
LANE_MATCH_DEG = 30.0
#: The band of a lane reaches this far beyond the stretch the obstacle was seen on [m], or
#: TURN_MARGIN_M beyond where it was seen to turn back.
LANE_EXTENSION_M = 4.0
TURN_MARGIN_M = 1.0
#: A reversal of the obstacle's direction counts as a turn at the lane's end once it was seen
#: going the new way over this much [m] (a noisy velocity's sign is no turn), within
#: TURN_WITHIN_S of the sighting before it [s] (the turn point is estimated from the two; had
#: it turned three times meanwhile, the estimate lies beyond the true end: on the safe side).
TURN_CONFIRM_M = 0.5
TURN_WITHIN_S = 60.0
#: An obstacle last seen going away from the crossing counts (carried on at its speed) for this
#: long after the sighting [s]; a look both ways that saw nothing, for this long [s].
PASSED_VALID_S = 6.0
LOOKED_VALID_S = 12.0
#: Once the vehicle sets out across a lane (the band close ahead and the crossing allowed) it
#: is not stopped for that lane for this long [s]: the way there, planned again, and across.
PASS_S = 25.0
#: An obstacle seen this recently is "in view" [s].
IN_VIEW_S = 0.5
#: Why a crossing behind an obstacle that passed is not allowed (:meth:`Lanes.verdict`).
TURNS_BACK = "the obstacle passed but could be back before the crossing is over"
#: Why a crossing behind an obstacle that passed is allowed: seen now going away, or seen
#: going away lately and carried on beyond the band (:meth:`Lanes.verdict`).
PASSED = "the obstacle passed and goes away"
PASSED_LATELY = "the obstacle passed and went away"
#: ... and why it is, right behind it, on a lap too short for better (:meth:`Lanes.never_behind`).
SHORT_LAP = "the obstacle passed, on a lap too short to wait for more"
#: The vehicle needs about this long to cross a band from where it stopped short of it [s]: an
#: obstacle seen coming that needs longer than twice this to reach the crossing lets it go.
CROSSING_S = 12.0


@dataclass
class Lane:
    """One obstacle's line of travel.

    id : the lane's number; origin (2,) [m] and direction (2,) unit: the line in odom; lo, hi :
    the stretch the obstacle was seen on, as arc lengths along ``direction`` from ``origin``
    [m]; speed : the largest speed seen [m/s]; radius : the obstacle's radius assumed [m];
    last_t [s], last_s [m], going (+1 / -1 along ``direction``), last_speed [m/s], z (the
    obstacle's depth [m]; None: not known): the last sighting; track : the id of the track
    that saw it last; looked : side -> when the vehicle looked along that side of the lane and
    saw nothing [s]; cleared_t : when the vehicle set out across it [s], cleared_for : for how
    long that lets it go on across [s]; rerouted : the mission planned its path again round the
    lane's ends (:meth:`Lanes.never_behind`).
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
    cleared_for: float = PASS_S                    # ... and may go on across for [s]
    rerouted: bool = False                         # a path was planned round its end
    last_speed: float = 0.0                        # the speed at the last sighting [m/s]
    left: int = 0                                  # times the vehicle got out of its band
    z: float | None = None                         # the obstacle's depth last seen [m]
    #: the sightings the line is fitted to: their count, sums of x, y, xx, xy, yy, and the
    #: last one counted
    fit: list = field(default_factory=lambda: [0, 0.0, 0.0, 0.0, 0.0, 0.0])
    fit_last: np.ndarray | None = None
    fitted: bool = False                           # the line was fitted to the sightings
    #: where the obstacle was seen to turn back at each end (arc lengths; None: not seen), and
    #: a reversal not yet confirmed: (new direction, arc length where it was first seen so,
    #: the turn point estimated)
    turn_lo: float | None = None
    turn_hi: float | None = None
    reversal: tuple | None = None

    def ends(self) -> tuple[float, float]:
        """The stretch the obstacle may be on (arc lengths [m]): out to a turn point seen plus
        TURN_MARGIN_M, else the stretch seen plus LANE_EXTENSION_M (a lap goes on past where
        it was seen)."""
        lo = self.lo - LANE_EXTENSION_M if self.turn_lo is None else \
            min(self.lo, self.turn_lo) - TURN_MARGIN_M
        hi = self.hi + LANE_EXTENSION_M if self.turn_hi is None else \
            max(self.hi, self.turn_hi) + TURN_MARGIN_M
        return lo, hi

    @property
    def bounded(self) -> bool:
        """Whether the obstacle was seen to turn back at both ends (it swims laps between)."""
        return self.turn_lo is not None and self.turn_hi is not None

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
    """Where a path first enters a lane's band: the lane, the band's half width
    ``half_width`` [m], how far along the path from its start the band begins ``ahead_m`` [m]
    and the entry point ``xy`` (2,); :attr:`s` its arc length along the lane [m]."""

    lane: Lane
    half_width: float
    ahead_m: float
    xy: np.ndarray

    @property
    def s(self) -> float:
        """The crossing's arc length along the lane [m], in the lane's line as it is now (a
        refit moves the line, :meth:`Lanes.update`)."""
        return float(self.lane.s(self.xy))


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
            line = _line_direction(tr)
            along = u if line is None else line       # the direction the lane is drawn along
            lane = self._lane_of(tr.id, xy, along)
            if lane is None:
                first = self._first[tr.id]
                if abs(float((xy - first) @ along)) < MIN_SPAN_M:
                    continue                          # not yet seen over a stretch
                lane = Lane(id=self._next, origin=first.copy(), direction=along.copy(),
                            lo=0.0, hi=0.0, speed=speed, radius=self.radius_m, last_t=t,
                            last_s=0.0, going=1, track=tr.id)
                self._next += 1
                self.lanes.append(lane)
                for p in (first, xy):
                    s = float(lane.s(p))
                    lane.lo, lane.hi = min(lane.lo, s), max(lane.hi, s)
                _count(lane, first)
            _count(lane, xy)
            if not lane.fitted and line is not None:
                self._redirect(lane, line, (self._first[tr.id], xy))
            s = float(lane.s(xy))
            going = 1 if float(u @ lane.direction) >= 0.0 else -1
            self._turns(lane, t, s, going, speed)
            lane.lo, lane.hi = min(lane.lo, s), max(lane.hi, s)
            lane.speed, lane.last_speed = max(lane.speed, speed), speed
            lane.last_t, lane.last_s, lane.track = t, s, tr.id
            z = getattr(tr, "z", None)
            lane.z = None if z is None else float(z)
            lane.going = going
            lane.looked.clear()
            self._refit(lane)
        self._absorb()

    @staticmethod
    def _refit(lane: Lane) -> None:
        """The lane's line fitted to its sightings (FIT_MIN_SPAN_M, FIT_MAX_ASPECT): through
        their centroid along their principal axis, turned the lane's way; its origin the old
        origin's foot on the new line (a line that does not move keeps its arc lengths), and
        every arc length it holds carried over (the point it names, projected)."""
        n, sx, sy, sxx, sxy, syy = lane.fit
        if n < 3 or lane.hi - lane.lo < FIT_MIN_SPAN_M:
            return
        c = np.array([sx / n, sy / n])
        cxx, cxy, cyy = sxx / n - c[0] ** 2, sxy / n - c[0] * c[1], syy / n - c[1] ** 2
        half = 0.5 * (cxx + cyy)
        root = math.hypot(0.5 * (cxx - cyy), cxy)
        big, small = half + root, max(half - root, 0.0)
        if big <= 0.0 or small > FIT_MAX_ASPECT ** 2 * big:
            return
        a = 0.5 * math.atan2(2.0 * cxy, cxx - cyy)
        Lanes._move(lane, c, np.array([math.cos(a), math.sin(a)]))
        lane.fitted = True

    @staticmethod
    def _redirect(lane: Lane, u: np.ndarray, seen: tuple) -> None:
        """A lane not yet fitted turned to its track's line direction ``u`` (2,) unit
        (:func:`_line_direction`), through the centroid of its sightings, its stretch seen
        reaching at least over the points ``seen`` ((2,) each: where the track was first
        seen, where it is): its first direction, one velocity estimate's, can be tens of
        degrees off, and a lap seen over less than FIT_MIN_SPAN_M would keep it until it is
        fitted."""
        n, sx, sy = lane.fit[:3]
        Lanes._move(lane, np.array([sx / n, sy / n]), u)
        for p in seen:
            s = float(lane.s(p))
            lane.lo, lane.hi = min(lane.lo, s), max(lane.hi, s)

    @staticmethod
    def _move(lane: Lane, c: np.ndarray, d: np.ndarray) -> None:
        """Put the lane's line through the point ``c`` (2,) along the unit ``d`` (2,), turned
        the lane's way; its origin the old origin's foot on the new line (a line that does not
        move keeps its arc lengths), and every arc length it holds carried over (the point it
        names, projected)."""
        if float(d @ lane.direction) < 0.0:
            d = -d
        o = c + float((lane.origin - c) @ d) * d

        def carried(s: float) -> float:
            return float((lane.point(s) - o) @ d)
        lo, hi = carried(lane.lo), carried(lane.hi)
        lane.last_s = carried(lane.last_s)
        if lane.turn_lo is not None:
            lane.turn_lo = carried(lane.turn_lo)
        if lane.turn_hi is not None:
            lane.turn_hi = carried(lane.turn_hi)
        if lane.reversal is not None:
            g, s1, est = lane.reversal
            lane.reversal = (g, carried(s1), carried(est))
        lane.origin, lane.direction = o, d
        lane.lo, lane.hi = min(lo, hi), max(lo, hi)

    def _absorb(self) -> None:
        """Drop each lane not fitted (seen over less than FIT_MIN_SPAN_M: its line is one
        velocity estimate's) whose stretch seen lies, both ends, within LANE_MATCH_M of a
        fitted lane's line and within that lane's ends: the same obstacle, seen before its
        lane was known well (a lane tens of degrees off its true line, out to LANE_EXTENSION_M
        beyond, would stand where no obstacle swims); and fold a fitted lane into another
        fitted one, seen more, that its stretch lies so along, within LANE_MATCH_DEG of its
        direction (:meth:`_fold`)."""
        fitted = [f for f in self.lanes if f.fitted]
        if not fitted:
            return
        keep = []
        for u in self.lanes:
            if not u.fitted and any(_along(f, u.point(u.lo)) and _along(f, u.point(u.hi))
                                    for f in fitted):
                continue
            keep.append(u)
        # two fitted lanes on one line (one obstacle, lost and found again by a track whose
        # first velocity was too far off to join its lane): the one seen less folds into the
        # other
        cos_max = math.cos(math.radians(LANE_MATCH_DEG))
        for small in sorted((f for f in keep if f.fitted), key=lambda f: f.fit[0]):
            big = next((f for f in keep if f is not small and f.fitted
                        and f.fit[0] >= small.fit[0]
                        and abs(float(f.direction @ small.direction)) >= cos_max
                        and _along(f, small.point(small.lo))
                        and _along(f, small.point(small.hi))), None)
            if big is not None:
                self._fold(big, small)
                keep.remove(small)
        self.lanes[:] = keep

    @staticmethod
    def _fold(a: Lane, b: Lane) -> None:
        """Fold the lane ``b`` into ``a`` (the same obstacle's, on one line): the stretch seen
        and the turns in ``a``'s arc lengths, the newer last sighting, the largest speed, the
        looks, the crossing set out on, and the sightings for the fit."""
        sign = 1 if float(a.direction @ b.direction) >= 0.0 else -1

        def s_of(s_b: float) -> float:
            return float(a.s(b.point(s_b)))
        lo_b, hi_b = sorted((s_of(b.lo), s_of(b.hi)))
        a.lo, a.hi = min(a.lo, lo_b), max(a.hi, hi_b)
        turn_lo, turn_hi = (b.turn_lo, b.turn_hi) if sign > 0 else (b.turn_hi, b.turn_lo)
        if turn_lo is not None:
            a.turn_lo = s_of(turn_lo) if a.turn_lo is None else min(a.turn_lo, s_of(turn_lo))
        if turn_hi is not None:
            a.turn_hi = s_of(turn_hi) if a.turn_hi is None else max(a.turn_hi, s_of(turn_hi))
        a.speed = max(a.speed, b.speed)
        if b.last_t > a.last_t:
            a.last_t, a.last_s, a.going = b.last_t, s_of(b.last_s), sign * b.going
            a.last_speed, a.track, a.z, a.reversal = b.last_speed, b.track, b.z, None
        for side, when in b.looked.items():
            a.looked[sign * side] = max(a.looked.get(sign * side, -math.inf), when)
        if b.cleared_t > a.cleared_t:
            a.cleared_t, a.cleared_for = b.cleared_t, b.cleared_for
        a.left, a.rerouted = max(a.left, b.left), a.rerouted or b.rerouted
        a.fit = [x + y for x, y in zip(a.fit, b.fit)]

    @staticmethod
    def _turns(lane: Lane, t: float, s: float, going: int, speed: float) -> None:
        """A sighting at arc length ``s`` going ``going`` (+1 / -1) at ``t``: a reversal from the
        last sighting (within TURN_WITHIN_S) starts a turn estimate, where the obstacle, at
        the mean speed, went out to and came back from: s_turn = (s_last + s + g v dt) / 2 (g the
        old direction), no nearer than either sighting; once it has gone TURN_CONFIRM_M the new
        way the turn counts for that end."""
        r = lane.reversal
        if r is not None and r[0] != going:
            lane.reversal = r = None                 # back the old way: no turn after all
        if r is None and going != lane.going and t - lane.last_t <= TURN_WITHIN_S:
            v = 0.5 * (speed + lane.last_speed)
            est = 0.5 * (lane.last_s + s + lane.going * v * (t - lane.last_t))
            est = max(est, lane.last_s, s) if lane.going > 0 else min(est, lane.last_s, s)
            lane.reversal = r = (going, s, est)
        if r is not None and going * (s - r[1]) >= TURN_CONFIRM_M:
            if going < 0:
                lane.turn_hi = r[2] if lane.turn_hi is None else max(lane.turn_hi, r[2])
            else:
                lane.turn_lo = r[2] if lane.turn_lo is None else min(lane.turn_lo, r[2])
            lane.reversal = None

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

    def crossing(self, path: np.ndarray, clearance_m: float,
                 depths: tuple[float, ...] = (), skip: Lane | None = None) -> Crossing | None:
        """The first lane band the polyline ``path`` (m, 2) (from the vehicle) enters, with a
        band's half width = the lane's obstacle radius + ``clearance_m`` (the hull's radius and
        the margin); None when it enters none. A path that starts inside a band is not
        stopped for it (the vehicle gets out rather than waits in it). The path is looked at
        every SAMPLE_M along each leg (both ends included). Lanes the vehicle passes above or
        below at every one of ``depths`` [m] (:meth:`apart`) do not count, nor ``skip``."""
        path = np.asarray(path, dtype=float).reshape(-1, 2)
        if not self.lanes or len(path) < 2:
            return None
        pts, ahead = path_samples(path)
        best: Crossing | None = None
        for lane in self.lanes:
            w = lane.radius + clearance_m
            if lane is skip or self.apart(lane, depths, clearance_m):
                continue
            lo, hi = lane.ends()
            s = (pts - lane.origin) @ lane.direction
            off = (pts - lane.origin) @ np.array([-lane.direction[1], lane.direction[0]])
            inside = (np.abs(off) < w) & (lo <= s) & (s <= hi)
            if inside[0] or not inside.any():
                continue
            k = int(np.argmax(inside))
            if best is None or ahead[k] < best.ahead_m:
                best = Crossing(lane, w, float(ahead[k]), pts[k].copy())
        return best

    def inside(self, xy: np.ndarray, clearance_m: float,
               depths: tuple[float, ...] = ()) -> list[Crossing]:
        """The lane bands (half width as :meth:`crossing`) the point ``xy`` (2,) is in, each as
        a crossing at that point (``ahead_m`` 0); lanes apart in depth (:meth:`apart`) do not
        count."""
        xy = np.asarray(xy, dtype=float)
        out = []
        for lane in self.lanes:
            w = lane.radius + clearance_m
            if self.apart(lane, depths, clearance_m):
                continue
            s = float(lane.s(xy))
            lo, hi = lane.ends()
            if abs(float(lane.offset(xy))) < w and lo <= s <= hi:
                out.append(Crossing(lane, w, 0.0, xy.copy()))
        return out

    @staticmethod
    def apart(lane: Lane, depths: tuple[float, ...], clearance_m: float) -> bool:
        """Whether the vehicle at each of ``depths`` [m] (where it is and where it is going;
        none given, or the obstacle's depth not known: never apart) passes above or below the
        lane's obstacle by at least the band's half width (the obstacle's radius +
        ``clearance_m``), as the bottom tasks do, 2 m below the obstacles."""
        if lane.z is None or not len(depths):
            return False
        w = lane.radius + clearance_m
        return all(abs(float(d) - lane.z) >= w for d in depths)

    @staticmethod
    def verdict(c: Crossing, t: float, holding: bool = False) -> tuple[bool, str]:
        """(may cross now, why) for the crossing ``c`` at time ``t`` (module docstring). Where
        the obstacle is out of view it is carried on along the lane at the speed last seen for
        at most PASSED_VALID_S: an obstacle seen going away from the crossing has passed once
        it is beyond the band so carried on (the camera, turned to one side of the lane, sees
        it only near the crossing). ``holding``: whether the vehicle may stay where ``c`` is
        (in the band): having set out across within PASS_S does not count then."""
        lane = c.lane
        age = t - lane.last_t
        rel = lane.last_s - c.s                 # where it was last seen, from the crossing
        if age <= IN_VIEW_S:                    # what it sees now goes first
            if lane.going * rel > c.half_width:
                if Lanes.return_s(c, t) >= CROSSING_S:
                    return True, PASSED
                return Lanes._short_lap(c)
            if lane.going * rel < 0.0 and (
                    abs(rel) - c.half_width) > 2.0 * CROSSING_S * lane.speed:
                return True, "the obstacle comes but is far"
            return False, "the obstacle is coming"
        if t - lane.cleared_t <= lane.cleared_for and not holding:
            return True, "crossing"
        if age <= PASSED_VALID_S and lane.going * (rel + lane.going * lane.last_speed * age) \
                > c.half_width and lane.going * rel > -c.half_width:
            if Lanes.return_s(c, t) >= CROSSING_S:
                return True, PASSED_LATELY
            return Lanes._short_lap(c)
        if all(t - lane.looked.get(side, -math.inf) <= LOOKED_VALID_S for side in (1, -1)):
            return True, "looked both ways: nothing"
        return False, "the obstacle is out of view"

    @staticmethod
    def return_s(c: Crossing, t: float) -> float:
        """The soonest [s] after ``t`` that the obstacle of the crossing ``c``'s lane, last seen
        going away from it, can be back at the band: from its last sighting out to where its
        lap was seen to turn at that end (no nearer than the sighting) and back to the band's
        edge, at the largest speed seen, less the time since the sighting. Negative: it may be
        there now; infinite: that end was not seen to turn."""
        lane = c.lane
        g = lane.going
        end = lane.turn_hi if g > 0 else lane.turn_lo
        if end is None:
            return math.inf
        far = max(g * end, g * lane.last_s)          # along the way it went [m]
        way = (far - g * lane.last_s) + (far - (g * c.s + c.half_width))
        return way / max(lane.speed, 1e-3) - (t - lane.last_t)

    @staticmethod
    def _short_lap(c: Crossing) -> tuple[bool, str]:
        """The verdict behind an obstacle that passed and may be back before the crossing is
        over: wait (a later pass, or the turn seen at that end, may leave more time), unless
        its lap is too short for any pass to (:meth:`never_behind`) and the way round its end
        was tried: then now, right behind it, is the best there is."""
        if c.lane.rerouted and Lanes.never_behind(c):
            return True, SHORT_LAP
        return False, TURNS_BACK

    @staticmethod
    def clear_for(c: Crossing, t: float, why: str) -> float:
        """How long [s] a crossing allowed at ``t`` for the reason ``why``
        (:meth:`verdict`) stays allowed once the vehicle sets out: PASS_S, or, behind an
        obstacle that passed, until it can be back (:meth:`return_s`), if sooner."""
        if why in (PASSED, PASSED_LATELY):
            return min(PASS_S, Lanes.return_s(c, t))
        return PASS_S

    @staticmethod
    def never_behind(c: Crossing) -> bool:
        """Whether the lap of ``c``'s lane, seen to turn at both ends, is too short to cross
        behind its obstacle from either side: going away from just beyond the band, it is back
        within CROSSING_S both ways."""
        lane = c.lane
        if not lane.bounded:
            return False
        room = max(lane.turn_hi - (c.s + c.half_width), (c.s - c.half_width) - lane.turn_lo)
        return 2.0 * room / max(lane.speed, 1e-3) < CROSSING_S

    @staticmethod
    def look_sides(c: Crossing) -> tuple[int, int]:
        """The two sides (+1 / -1 along the lane) to look at, the one the obstacle is believed
        on last: where it was last seen, or, seen at the crossing, the way it went."""
        lane = c.lane
        rel = lane.last_s - c.s
        side = (1 if rel > 0 else -1) if abs(rel) > 0.5 else lane.going
        return -side, side


def _line_direction(tr) -> np.ndarray | None:
    """(2,) the unit direction of the line fitted to the track's recent detections
    (world_model.Track.line_v), if it has one and moves along it faster than MOVING_MPS."""
    v = getattr(tr, "line_v", None)
    if v is None:
        return None
    speed = math.hypot(float(v[0]), float(v[1]))
    return None if speed < MOVING_MPS else np.array([v[0] / speed, v[1] / speed])


def _along(lane: Lane, xy: np.ndarray) -> bool:
    """Whether the point ``xy`` (2,) lies within LANE_MATCH_M of the lane's line, within its
    ends."""
    lo, hi = lane.ends()
    return abs(float(lane.offset(xy))) < LANE_MATCH_M and lo <= float(lane.s(xy)) <= hi


def _count(lane: Lane, xy: np.ndarray) -> None:
    """Count the sighting ``xy`` (2,) for the lane's fit if it is FIT_STEP_M from the last one
    counted."""
    if lane.fit_last is not None and math.dist(lane.fit_last, xy) < FIT_STEP_M:
        return
    f = lane.fit
    f[0] += 1
    f[1] += float(xy[0])
    f[2] += float(xy[1])
    f[3] += float(xy[0] * xy[0])
    f[4] += float(xy[0] * xy[1])
    f[5] += float(xy[1] * xy[1])
    lane.fit_last = np.array(xy, dtype=float)


#: The spacing at which :meth:`Lanes.crossing` looks along a path [m].
SAMPLE_M = 0.1


def path_samples(path: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(N, 2) points along the polyline ``path`` (m, 2), each leg from its start to its end
    at most SAMPLE_M apart (a leg's end is the next one's start: both kept, in order), and
    (N,) how far along the path each lies [m]."""
    out, ahead, done = [], [], 0.0
    for a, b in zip(path[:-1], path[1:]):
        length = float(np.hypot(*(b - a)))
        n = max(2, int(math.ceil(length / SAMPLE_M)) + 1)
        f = np.linspace(0.0, 1.0, n)
        out.append(a + f[:, None] * (b - a))
        ahead.append(done + f * length)
        done += length
    return np.vstack(out), np.concatenate(ahead)


__all__ = ["Crossing", "Lane", "Lanes", "path_samples"]
