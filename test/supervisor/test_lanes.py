"""Obstacle lanes (vortex_supervisor/lanes.py) against hand-worked geometry: a lane from a track
that swims along a line, the band a path enters and where, and when the crossing is allowed."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest

from vortex_supervisor.lanes import (CROSSING_S, LANE_EXTENSION_M, LOOKED_VALID_S, PASS_S,
                                     TURN_MARGIN_M,
                                     PASSED_VALID_S, Lanes)


@dataclass
class FakeTrack:
    """What Lanes.update reads of a world-model track."""

    id: int
    xy: np.ndarray
    velocity: np.ndarray
    last_t: float


def swim(lanes, track_id, start, velocity, t0, t1, dt=0.1):
    """Feed a track that swims from ``start`` at ``velocity`` from t0 to t1, seen every frame."""
    start, velocity = np.asarray(start, float), np.asarray(velocity, float)
    for t in np.arange(t0, t1 + 1e-9, dt):
        lanes.update(t, [FakeTrack(track_id, start + velocity * (t - t0), velocity, t)])


def test_a_track_swimming_along_a_line_makes_one_lane_along_it():
    lanes = Lanes(radius_m=0.4)
    swim(lanes, 7, (0.0, 2.0), (0.0, -0.3), 0.0, 10.0)     # 3 m south along x = 0
    assert len(lanes.lanes) == 1
    lane = lanes.lanes[0]
    assert abs(abs(lane.direction[1]) - 1.0) < 1e-9          # along y
    assert abs(float(lane.offset(np.array([0.0, -5.0])))) < 1e-9     # x = 0 is on it
    assert lane.hi - lane.lo == pytest.approx(3.0, abs=0.01)  # the stretch it was seen on
    assert lane.last_speed == pytest.approx(0.3)
    # the way back along the same line (a new track: out of view and seen again) joins it
    swim(lanes, 8, (0.2, -1.0), (0.0, 0.3), 30.0, 32.0)
    assert len(lanes.lanes) == 1 and lanes.lanes[0].track == 8
    assert lanes.lanes[0].going * lanes.lanes[0].direction[1] > 0     # now going north
    # a still track and a track on a line 3 m away are not this lane
    swim(lanes, 9, (5.0, 5.0), (0.0, 0.0), 40.0, 45.0)
    assert len(lanes.lanes) == 1
    swim(lanes, 10, (3.0, 2.0), (0.0, -0.3), 50.0, 55.0)
    assert len(lanes.lanes) == 2


def test_a_track_seen_over_less_than_half_a_metre_is_no_lane_yet():
    lanes = Lanes()
    swim(lanes, 1, (0.0, 0.0), (0.3, 0.0), 0.0, 1.0)          # 0.3 m: jitter or a start
    assert lanes.lanes == []
    swim(lanes, 1, (0.3, 0.0), (0.3, 0.0), 1.1, 3.0)
    assert len(lanes.lanes) == 1


def lane_along_y(last_s=0.0, going=1, t=0.0, speed=0.3):
    """A lane on x = 0 seen from y = -2 to 2, last seen at y = last_s at time t."""
    lanes = Lanes(radius_m=0.4)
    swim(lanes, 1, (0.0, -2.0), (0.0, speed), t - 20.0, t - 20.0 + 4.0 / speed)
    lane = lanes.lanes[0]
    lane.last_s = float(lane.s(np.array([0.0, last_s])))
    lane.going = going if lane.direction[1] > 0 else -going
    lane.last_t = t
    return lanes, lane


def at(lane, y):
    """The arc length along a lane of :func:`lane_along_y` of its point at ``y``."""
    return float(lane.s(np.array([0.0, y])))


def test_a_path_across_the_lane_enters_its_band_where_the_geometry_says():
    lanes, lane = lane_along_y()
    clearance = 0.86                                   # hull 0.36 + margin 0.5
    w = 0.4 + clearance
    path = np.array([[-5.0, 1.0], [5.0, 1.0]])         # square across at y = 1
    c = lanes.crossing(path, clearance)
    assert c is not None and c.lane is lane
    assert c.half_width == pytest.approx(w)
    assert c.ahead_m == pytest.approx(5.0 - w, abs=0.1)
    assert float(lane.point(c.s)[1]) == pytest.approx(1.0, abs=1e-9)
    # a path that stays clear of the band, or passes beyond its stretch, enters none
    assert lanes.crossing(np.array([[-5.0, 1.0], [-2.0, 1.0]]), clearance) is None
    far = 2.0 + LANE_EXTENSION_M + 0.5
    assert lanes.crossing(np.array([[-5.0, far], [5.0, far]]), clearance) is None
    # nor one that starts inside the band (the vehicle gets out rather than waits in it)
    assert lanes.crossing(np.array([[0.5, 1.0], [5.0, 1.0]]), clearance) is None


def test_crossing_is_allowed_only_when_the_obstacle_is_known_clear():
    clearance = 0.86
    path = np.array([[-5.0, 0.0], [5.0, 0.0]])         # crossing at y = 0
    t = 100.0
    # in view, past the band and going away to a turn 8 m out: go
    lanes, lane = lane_along_y(last_s=2.0, going=1, t=t)
    lane.turn_hi = at(lane, 8.0)
    c = lanes.crossing(path, clearance)
    assert lanes.verdict(c, t)[0]
    # in view, 2 m before the crossing and coming: wait
    lanes, lane = lane_along_y(last_s=-2.0, going=1, t=t)
    c = lanes.crossing(path, clearance)
    assert not lanes.verdict(c, t)[0]
    # coming from farther than it can reach while the vehicle crosses (twice CROSSING_S)
    lanes, lane = lane_along_y(last_s=-(1.26 + 2 * CROSSING_S * 0.3 + 0.5), going=1, t=t)
    c = lanes.crossing(path, clearance)
    assert lanes.verdict(c, t)[0]
    # out of view 3 s after it was seen at 0.5 m past the crossing going away at 0.3 m/s:
    # carried on it is 1.4 m past, beyond the band (1.26 m): go; 1 s after, 0.8 m: wait
    lanes, lane = lane_along_y(last_s=0.5, going=1, t=t - 3.0)
    lane.turn_hi = at(lane, 8.0)
    c = lanes.crossing(path, clearance)
    assert lanes.verdict(c, t)[0]
    assert not lanes.verdict(c, t - 2.0)[0]
    # ... but not longer than PASSED_VALID_S after the sighting: it may have turned
    assert not lanes.verdict(c, t - 3.0 + PASSED_VALID_S + 0.5)[0]
    # out of view long: only after looking both ways (each look fresh)
    later = t + 60.0
    assert not lanes.verdict(c, later)[0]
    lane.looked[1] = later - 1.0
    assert not lanes.verdict(c, later)[0]
    lane.looked[-1] = later
    assert lanes.verdict(c, later)[0]
    assert not lanes.verdict(c, later + LOOKED_VALID_S)[0]
    # once it set out across, it is not stopped for that lane for PASS_S, unless it sees the
    # obstacle coming
    lane.cleared_t = later + 30.0
    assert lanes.verdict(c, later + 30.0 + PASS_S - 1.0)[0]
    assert not lanes.verdict(c, later + 30.0 + PASS_S + 1.0)[0]
    lane.last_t, lane.last_s = later + 31.0, float(c.s) - lane.going * 1.0     # 1 m, coming
    assert not lanes.verdict(c, later + 31.0)[0]


def test_an_obstacle_that_passed_counts_as_gone_only_while_it_cannot_be_back():
    """The lane on x = 0 seen from y = -2 to 2 at 0.3 m/s, the path across it at y = 0 (band
    half width 1.26 m). The diver is seen at y = 2 going north, past the band:

    - its lap's north end not known: gone (a lap not seen to turn is taken to go on);
    - seen to turn at y = 2.5: out 0.5 m and back 1.24 m, 5.8 s, less than CROSSING_S: wait,
      and say why;
    - seen to turn at y = 4: out 2 m and back 2.74 m, 15.8 s: go, and the crossing stays
      allowed for those 15.8 s after setting out (not PASS_S);
    - last seen 5 s ago at y = 1.3 going north (carried on 2.8 m, past the band), the turn at
      y = 4: out 2.7 m and back 2.74 m is 18.1 s from the sighting, 13.1 s from now: go; at
      y = 3 instead, 11.5 - 5 = 6.5 s: wait.

    A lap turning at y = -2.5 and y = 3 is too short to cross behind from either side (from
    the band's edge to the turn and back: 2 x 1.74 m north, 2 x 1.24 m south, 11.6 and 8.3 s);
    one turning at y = 4 is not (18.3 s)."""
    from vortex_supervisor.lanes import TURNS_BACK
    clearance = 0.86
    path = np.array([[-5.0, 0.0], [5.0, 0.0]])
    t = 100.0
    lanes, lane = lane_along_y(last_s=2.0, going=1, t=t)
    c = lanes.crossing(path, clearance)
    assert Lanes.return_s(c, t) == math.inf
    assert Lanes.verdict(c, t) == (True, "the obstacle passed and goes away")
    lane.turn_hi = at(lane, 2.5)
    assert Lanes.return_s(c, t) == pytest.approx(1.74 / 0.3)
    assert Lanes.verdict(c, t) == (False, TURNS_BACK)
    lane.turn_hi = at(lane, 4.0)
    assert Lanes.return_s(c, t) == pytest.approx(4.74 / 0.3)
    ok, why = Lanes.verdict(c, t)
    assert ok and Lanes.clear_for(c, t, why) == pytest.approx(4.74 / 0.3)
    lane.cleared_t, lane.cleared_for = t, Lanes.clear_for(c, t, why)
    lane.last_t = t - 20.0                                 # out of view since
    assert Lanes.verdict(c, t + 15.0) == (True, "crossing")
    assert Lanes.verdict(c, t + 16.5)[0] is False
    lanes, lane = lane_along_y(last_s=1.3, going=1, t=t - 5.0)
    lane.turn_hi = at(lane, 4.0)
    c = lanes.crossing(path, clearance)
    assert Lanes.return_s(c, t) == pytest.approx((2.7 + 2.74) / 0.3 - 5.0)
    assert Lanes.verdict(c, t) == (True, "the obstacle passed and went away")
    lane.turn_hi = at(lane, 3.0)
    assert Lanes.verdict(c, t) == (False, TURNS_BACK)
    lane.turn_lo = at(lane, -2.5)
    assert Lanes.never_behind(c)
    lane.turn_hi = at(lane, 4.0)
    assert not Lanes.never_behind(c)


def test_the_last_look_is_at_the_side_the_obstacle_was_seen_on():
    clearance = 0.86
    path = np.array([[-5.0, 0.0], [5.0, 0.0]])
    lanes, lane = lane_along_y(last_s=2.0, going=-1)     # north of the crossing
    c = lanes.crossing(path, clearance)
    first, last = lanes.look_sides(c)
    north = 1 if lane.direction[1] > 0 else -1
    assert last == north and first == -north
    lanes, lane = lane_along_y(last_s=0.0, going=1)      # at the crossing, going north
    c = lanes.crossing(path, clearance)
    assert lanes.look_sides(c)[1] == (1 if lane.going > 0 else -1)
    assert math.isfinite(c.s)


def test_a_turn_seen_either_side_of_a_reversal_bounds_the_lane_where_it_turned():
    """Out along x = 0 north to y = 3 (seen), out of view for 6 s, seen again at y = 2 going
    south: it went out to s_turn and back, (s_turn - 3) + (s_turn - 2) = 0.3 * 6, so
    s_turn = 3.4; counted once it went 0.5 m the new way. Until the far end is seen too, the
    band reaches LANE_EXTENSION_M beyond the stretch seen there."""
    lanes = Lanes(radius_m=0.4)
    swim(lanes, 1, (0.0, 0.0), (0.0, 0.3), 0.0, 10.0)          # y 0 -> 3
    lane = lanes.lanes[0]
    assert lane.direction[1] == pytest.approx(1.0) and lane.turn_hi is None
    swim(lanes, 1, (0.0, 2.0), (0.0, -0.3), 16.0, 17.0)        # y 2 -> 1.7: not yet 0.5 m
    assert lane.turn_hi is None and lane.reversal is not None
    swim(lanes, 1, (0.0, 1.7), (0.0, -0.3), 17.1, 19.0)        # on to 1.13
    assert lane.turn_hi == pytest.approx(3.4, abs=0.02)
    assert not lane.bounded
    lo, hi = lane.ends()
    assert hi == pytest.approx(3.4 + TURN_MARGIN_M, abs=0.02)
    assert lo == pytest.approx(lane.lo - LANE_EXTENSION_M)
    # out of view again, back north from y = 0.5 after 10 s: it turned at (1.13 + 0.5 - 3) / 2
    swim(lanes, 1, (0.0, 0.5), (0.0, 0.3), 29.0, 31.0)
    assert lane.turn_lo == pytest.approx((1.13 + 0.5 - 0.3 * 10.0) / 2.0, abs=0.03)
    assert lane.bounded


def test_a_reversal_that_goes_back_the_old_way_is_no_turn():
    lanes = Lanes(radius_m=0.4)
    swim(lanes, 1, (0.0, 0.0), (0.0, 0.3), 0.0, 10.0)
    lane = lanes.lanes[0]
    swim(lanes, 1, (0.0, 3.0), (0.0, -0.3), 10.1, 10.5)        # a noisy velocity: 0.12 m
    swim(lanes, 1, (0.0, 2.9), (0.0, 0.3), 10.6, 14.0)         # and north again
    assert lane.turn_hi is None and lane.reversal is None


def test_inside_a_band_and_holding_there_is_not_crossing():
    """The band of a lane along y (x = 0, seen y -2..2): half width 0.4 + 0.86; a point at
    x = 1.0 is in it, x = 1.3 is not. Having set out across it (PASS_S) lets a vehicle cross,
    not hold in the band."""
    lanes, lane = lane_along_y(last_s=-1.0, going=-1, t=0.0)
    assert [c.lane.id for c in lanes.inside(np.array([1.0, 0.0]), 0.86)] == [lane.id]
    assert lanes.inside(np.array([1.3, 0.0]), 0.86) == []
    assert lanes.inside(np.array([0.0, 2.0 + LANE_EXTENSION_M + 0.1]), 0.86) == []
    c, = lanes.inside(np.array([1.0, 0.0]), 0.86)
    lane.cleared_t = 20.0
    t = 30.0                                                    # out of view for 30 s
    assert Lanes.verdict(c, t) == (True, "crossing")
    assert Lanes.verdict(c, t, holding=True) == (False, "the obstacle is out of view")


@dataclass
class DeepTrack(FakeTrack):
    """A track with the obstacle's depth, as world_model.Track has it."""

    z: float = 1.5


def test_a_lane_the_vehicle_passes_well_below_is_no_lane_to_it():
    """An obstacle swimming along x = 0 at 1.5 m depth: its band's half width is 0.4 + 0.86 =
    1.26 m, in depth as across. A path across it at 3.5 m (2 m below) does not enter it, nor
    does a point in it; at 2.5 m (1 m below), or on the way down from 1.5 m, it does. A lane
    whose depth was never seen counts at every depth."""
    lanes = Lanes(radius_m=0.4)
    for t in np.arange(0.0, 10.0, 0.1):
        lanes.update(t, [DeepTrack(1, np.array([0.0, 2.0 - 0.3 * t]), np.array([0.0, -0.3]),
                                   t, z=1.5)])
    lane, = lanes.lanes
    assert lane.z == pytest.approx(1.5)
    path, clearance = np.array([[-5.0, 0.0], [5.0, 0.0]]), 0.86
    assert lanes.crossing(path, clearance) is not None             # no depth given
    assert lanes.crossing(path, clearance, (3.5, 3.5)) is None
    assert lanes.crossing(path, clearance, (1.5 + 1.27, 3.5)) is None
    assert lanes.crossing(path, clearance, (2.5, 2.5)) is not None
    assert lanes.crossing(path, clearance, (1.5, 3.5)) is not None  # on the way down
    assert lanes.inside(np.array([0.5, 0.0]), clearance, (3.5, 3.5)) == []
    assert len(lanes.inside(np.array([0.5, 0.0]), clearance, (1.5, 1.5))) == 1
    lane.z = None
    assert lanes.crossing(path, clearance, (3.5, 3.5)) is not None


def test_a_lane_begun_from_a_bad_velocity_is_fitted_to_where_the_obstacle_was_seen():
    """A diver swims at 0.3 m/s along the line through the origin at 30 deg; the camera's
    positions jitter by 0.1 m (seeded) and the tracker's velocity is 50 deg off for the first
    3 s (a young track's estimate). Once the diver was seen over 1.5 m the lane is fitted to
    the sightings: after 6 m it lies within 3 deg of the true line and within 0.1 m of its
    points; the track that sees the diver come back along it (its velocity right) joins this
    lane instead of starting one of its own (30 deg off the first direction: it would)."""
    rng = np.random.default_rng(3)
    lanes = Lanes(radius_m=0.4)
    true_u = np.array([math.cos(math.radians(30.0)), math.sin(math.radians(30.0))])
    bad_u = np.array([math.cos(math.radians(80.0)), math.sin(math.radians(80.0))])
    for t in np.arange(0.0, 20.0, 0.1):
        xy = 0.3 * t * true_u + rng.normal(0.0, 0.1, 2)
        v = 0.3 * (bad_u if t < 3.0 else true_u)
        lanes.update(t, [FakeTrack(1, xy, v, t)])
    lane, = lanes.lanes
    angle = math.degrees(math.acos(min(1.0, abs(float(lane.direction @ true_u)))))
    assert angle < 3.0, angle
    for s in (0.0, 3.0, 6.0):
        assert abs(float(lane.offset(s * true_u))) < 0.1
    assert lane.hi - lane.lo == pytest.approx(6.0, abs=0.4)
    swim(lanes, 2, 5.0 * true_u, -0.3 * true_u, 40.0, 43.0)
    assert len(lanes.lanes) == 1 and lane.track == 2


def test_two_fitted_lanes_of_one_obstacle_become_one():
    """A diver swims 3 m north along x = 0 (a lane, fitted); lost, it is found again at y = 8,
    beyond that lane's ends, by a track whose velocity is 45 deg off: a lane of its own,
    fitted once it has followed the diver 3 m north. The diver turns and swims back south to
    y = 2. Both lanes lie on one line: one is left (the one seen more, the second), seen over
    y 0..11, last seen where the second track saw it, with the turn at y = 11."""
    lanes = Lanes(radius_m=0.4)
    swim(lanes, 1, (0.0, 0.0), (0.0, 0.3), 0.0, 10.0)
    first, = lanes.lanes
    bad = 0.3 * np.array([math.sin(math.radians(45.0)), math.cos(math.radians(45.0))])
    for t in np.arange(20.0, 30.05, 0.1):                  # y 8 -> 11, velocity 45 deg off
        lanes.update(t, [FakeTrack(2, np.array([0.0, 8.0 + 0.3 * (t - 20.0)]), bad, t)])
    assert len(lanes.lanes) == 2 and all(ln.fitted for ln in lanes.lanes)
    second = next(ln for ln in lanes.lanes if ln is not first)
    swim(lanes, 2, (0.0, 11.0), (0.0, -0.3), 30.1, 60.1)      # back south to y = 2
    lane, = lanes.lanes
    assert lane is second
    along = sorted(float(lane.s(np.array([0.0, y]))) for y in (0.0, 11.0))
    assert (lane.lo, lane.hi) == pytest.approx(along, abs=0.2)
    assert lane.last_t == pytest.approx(60.1) and lane.track == 2
    assert float(lane.point(lane.last_s)[1]) == pytest.approx(2.0, abs=0.1)
    turn = lane.turn_hi if lane.direction[1] > 0 else lane.turn_lo
    assert float(lane.point(turn)[1]) == pytest.approx(11.0, abs=0.3)
    assert abs(float(lane.offset(np.array([0.0, 3.0])))) < 0.05


@dataclass
class LineTrack(FakeTrack):
    """... with the velocity of the line the world model fits to its recent detections."""

    line_v: list | None = None


def test_a_short_lane_lies_along_its_tracks_line_not_along_a_bad_velocity():
    """A diver crosses the view for 4 s at 0.25 m/s along the line through the origin at
    -70 deg (1 m: too short to fit the lane to its sightings), its positions jittering by
    0.1 m (seeded); the tracker's velocity is 60 deg off all along, the line fitted to the
    detections (``line_v``) is right from 3 s on. The lane lies along the diver's line: within
    5 deg of it and 0.15 m of its points, out to 3 m beyond where it was seen; along the bad
    velocity (no line given) it is 60 deg off, a point 3 m along the true line over 2 m off it."""
    rng = np.random.default_rng(5)
    true_u = np.array([math.cos(math.radians(-70.0)), math.sin(math.radians(-70.0))])
    bad_u = np.array([math.cos(math.radians(-10.0)), math.sin(math.radians(-10.0))])
    lanes = Lanes(radius_m=0.4)
    for t in np.arange(0.0, 4.0, 0.1):
        xy = 0.25 * t * true_u + rng.normal(0.0, 0.1, 2)
        line = list(0.25 * true_u) if t >= 3.0 else None
        lanes.update(t, [LineTrack(1, xy, 0.25 * bad_u, t, line)])
    lane, = lanes.lanes
    assert not lane.fitted
    angle = math.degrees(math.acos(min(1.0, abs(float(lane.direction @ true_u)))))
    assert angle < 5.0, angle
    for s in (0.0, 1.0, 4.0):
        assert abs(float(lane.offset(s * true_u))) < 0.15
    # where it was seen: from about the first sighting to the last along the new line
    assert lane.hi - lane.lo == pytest.approx(1.0, abs=0.3)
    # the old behaviour, for the contrast the docstring states
    old = Lanes(radius_m=0.4)
    for t in np.arange(0.0, 5.0, 0.1):
        old.update(t, [FakeTrack(1, 0.25 * t * true_u, 0.25 * bad_u, t)])
    assert abs(float(old.lanes[0].offset(3.0 * true_u))) > 2.0


def test_a_short_lane_off_its_line_goes_once_the_obstacles_line_is_known():
    """A young track sees the diver over 1 m of the line x = 0 with its velocity 50 deg off:
    a lane along that wrong direction, too short to fit. A second track follows the diver
    along x = 0 over 4 m (its lane fitted): the first lane's stretch lies within a metre of
    that line, within its ends, and it is dropped; a lane 3 m away is not."""
    lanes = Lanes(radius_m=0.4)
    bad = 0.3 * np.array([math.sin(math.radians(50.0)), math.cos(math.radians(50.0))])
    for t in np.arange(0.0, 3.4, 0.1):
        lanes.update(t, [FakeTrack(1, np.array([0.0, 0.3 * t]), bad, t)])
    assert len(lanes.lanes) == 1 and not lanes.lanes[0].fitted
    first = lanes.lanes[0]
    swim(lanes, 9, (3.0, 0.0), (0.0, 0.3), 5.0, 8.5)           # another diver, 3 m east
    swim(lanes, 2, (0.0, -1.0), (0.0, 0.3), 20.0, 34.0)         # the diver again, 4.2 m
    assert first not in lanes.lanes
    assert len(lanes.lanes) == 2
    assert any(ln.fitted and abs(float(ln.offset(np.array([0.0, 5.0])))) < 1e-6
               for ln in lanes.lanes)
