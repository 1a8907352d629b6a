"""The world model (vortex_supervisor/world_model.py) on hand-worked cases: N-of-M confirmation,
deletion of what should be seen and is not, two close objects kept apart, a ghost that never
becomes an object, a moving obstacle's velocity, implausible detections and floods refused and
counted; the pinger tracker's frequency filter and triangulation."""
from __future__ import annotations

import math

import numpy as np
import pytest

from vortex_supervisor.world_model import (OBSTACLE, PingerTracker, WorldModel, WorldModelError,
                                           WorldModelParams)

ETA = np.array([0.0, 0.0, 1.5, 0.0, 0.0, 0.0])      # at the origin, facing north (x)
DT = 0.1


def frame(*rows):
    return np.array(rows, dtype=float).reshape(-1, 4)


def feed(m, cls, t0, frames, eta=ETA):
    """Feed one frame of ``cls`` per camera period from ``t0``; returns the time after."""
    t = t0
    for f in frames:
        m.update(t, eta, {cls: [f]})
        t += DT
    return t


def test_confirmed_after_n_of_m_and_not_before():
    m = WorldModel(WorldModelParams(confirm_hits=3, confirm_window=5))
    buoy = frame([3.0, 0.2, 1.5, 0.0])
    empty = frame()
    # seen, missed, seen, missed, seen: the 3rd hit within 5 expected frames confirms
    for k, (f, confirmed) in enumerate([(buoy, False), (empty, False), (buoy, False),
                                        (empty, False), (buoy, True)]):
        m.update(k * DT, ETA, {"buoy": [f]})
        assert bool(m.confirmed("buoy")) == confirmed, k
    tr = m.confirmed("buoy")[0]
    assert (tr.x, tr.y) == pytest.approx((3.0, 0.2))
    assert tr.hits == 3


def test_a_ghost_is_never_confirmed_and_is_dropped():
    m = WorldModel(WorldModelParams(confirm_hits=3, confirm_window=5))
    t = 0.0
    for f in [frame([2.0, -0.5, 1.5, 0.0])] + [frame()] * 6:
        # the gate is seen meanwhile: the frames are not a perception dropout
        m.update(t, ETA, {"buoy": [f], "gate": [frame([4.0, 1.0, 1.0, 0.0])]})
        t += DT
    assert m.confirmed("buoy") == []
    assert m.tracks["buoy"] == []                  # had its 5 expected frames: gone
    # a ghost in one frame of ten, anywhere in the camera's zone (as the emulator draws them,
    # and at 5 times its 2 %): never an object
    rng = np.random.default_rng(3)
    for _ in range(300):
        r, b = rng.uniform(1.0, 4.5), rng.uniform(-0.3, 0.3)
        f = frame([r * math.cos(b), r * math.sin(b), 1.5, 0.0]) if rng.random() < 0.1 \
            else frame()
        m.update(t, ETA, {"buoy": [f]})
        t += DT
    assert m.confirmed("buoy") == []


def test_deleted_when_in_view_and_not_seen_but_kept_out_of_view():
    p = WorldModelParams(delete_frames=15, delete_after_s=2.0)
    m = WorldModel(p)
    post = frame([3.0, 0.0, 1.5, 0.0])
    t = feed(m, "gate", 0.0, [post] * 5)
    assert len(m.confirmed("gate")) == 1
    # something else is seen (the frames are not blank), the post in view is not: after 15
    # frames and 2 s since it was last seen it is deleted
    other = {"buoy": [frame([2.0, 0.5, 1.5, 0.0])]}
    for k in range(25):
        m.update(t, ETA, {"gate": [frame()], **other})
        t += DT
        seen_for = t - DT - 0.4
        if seen_for < 2.0 - 1e-9:
            assert m.confirmed("gate"), k
    assert m.confirmed("gate") == []
    # out of view (the vehicle turned away): kept however long it is not seen
    m2 = WorldModel(p)
    t = feed(m2, "gate", 0.0, [post] * 5)
    away = np.array([0.0, 0.0, 1.5, 0.0, 0.0, math.pi])
    for _ in range(100):
        m2.update(t, away, {"gate": [frame()], **other})
        t += DT
    assert len(m2.confirmed("gate")) == 1


def test_a_bottom_object_far_off_the_bottom_camera_s_axis_is_not_deleted_unseen():
    # a path marker 2 m below and 3 m to the side (56 deg off straight down, behind the front
    # camera): inside the bottom camera's zone, where its detections have thinned out to none;
    # not seen for 5 s it is kept. Straight below (0.5 m aside, 14 deg) it would be seen: a miss
    # for 5 s deletes it.
    below = np.array([0.0, 0.0, 2.8, 0.0, 0.0, math.pi])        # facing away from it
    for side, kept in ((3.0, True), (0.5, False)):
        m = WorldModel(WorldModelParams())
        marker = frame([side, 0.0, 4.8, 0.0])
        t = feed(m, "path_marker", 0.0, [marker] * 4, eta=below)
        assert m.confirmed("path_marker")
        other = {"buoy": [frame([-3.0, 0.5, 2.8, 0.0])]}          # the frames are not blank
        for _ in range(50):
            m.update(t, below, {"path_marker": [frame()], **other})
            t += DT
        off_axis = math.degrees(math.atan2(side, 4.8 - 2.8))
        assert (off_axis > WorldModelParams().bottom_expect_deg) == kept
        assert bool(m.confirmed("path_marker")) == kept, side


def test_a_dropout_does_not_delete_what_was_seen():
    m = WorldModel(WorldModelParams(dropout_grace_s=3.0))
    t = feed(m, "gate", 0.0, [frame([3.0, 0.0, 1.5, 0.0])] * 5)
    blank = {c: [frame()] for c in ("gate", "buoy", "bin")}
    for _ in range(25):                 # 2.5 s in which no camera reports anything at all
        m.update(t, ETA, blank)
        t += DT
    assert len(m.confirmed("gate")) == 1


def test_two_close_objects_stay_two_tracks():
    # two buoys 1.0 m apart, both seen every frame with noise: two tracks at their places
    rng = np.random.default_rng(11)
    a, b = np.array([3.0, -0.5]), np.array([3.0, 0.5])
    m = WorldModel()
    t = 0.0
    for _ in range(30):
        na, nb = a + 0.05 * rng.standard_normal(2), b + 0.05 * rng.standard_normal(2)
        m.update(t, ETA, {"buoy": [frame([*nb, 1.5, 0.0], [*na, 1.5, 0.0])]})
        t += DT
    got = sorted((tr.y, tr.x) for tr in m.confirmed("buoy"))
    assert len(got) == 2
    np.testing.assert_allclose(got, [(-0.5, 3.0), (0.5, 3.0)], atol=0.05)


def test_the_kalman_estimate_is_the_mean_and_its_variance_shrinks_as_one_over_n():
    # an oracle: with the static model (q -> 0) the filter's estimate is the running mean of the
    # detections, its variance r / n (a noise that does not grow with range)
    p = WorldModelParams(q_static=0.0, position_sigma_m=0.2, position_sigma_per_m=0.0)
    m = WorldModel(p)
    rng = np.random.default_rng(5)
    dets = np.array([3.0, 0.0]) + 0.1 * rng.standard_normal((20, 2))
    for k, d in enumerate(dets):
        m.update(k * DT, ETA, {"torpedo_board": [frame([*d, 2.0, math.pi])]})
    tr = m.confirmed("torpedo_board")[0]
    np.testing.assert_allclose(tr.xy, dets.mean(axis=0), atol=1e-12)
    assert tr.variance() == pytest.approx(0.2 ** 2 / 20)


def test_far_detections_weigh_less_than_near_ones():
    # an oracle: with the static model (q -> 0) the filter's estimate is the information-weighted
    # mean of the detections, each weighted by 1 / (sigma0 + k * range)^2, its variance the
    # inverse of the summed weights
    p = WorldModelParams(q_static=0.0, position_sigma_m=0.1, position_sigma_per_m=0.06)
    m = WorldModel(p)
    dets, eta = [], []
    for k in range(12):
        e = ETA.copy()
        e[0] = -2.0 if k % 2 else 0.0                   # from 5 m and from 3 m, in turn
        dets.append([3.0 + 0.05 * (-1) ** (k // 2), 0.1 * (k % 3 - 1), 1.5, math.pi])
        eta.append(e)
        m.update(k * DT, e, {"torpedo_board": [frame(dets[-1])]})
    dets, eta = np.array(dets), np.array(eta)
    rng = np.linalg.norm(dets[:, :3] - eta[:, :3], axis=1)
    w = 1.0 / (0.1 + 0.06 * rng) ** 2
    tr = m.confirmed("torpedo_board")[0]
    np.testing.assert_allclose(tr.xy, (w[:, None] * dets[:, :2]).sum(axis=0) / w.sum(),
                               atol=1e-12)
    assert tr.variance() == pytest.approx(1.0 / w.sum())
    # a detection 0.7 m off a buoy's track, seen from 5 m (sigma 0.40 m: the association radius
    # grows from 0.6 m to 0.81 m), is the track's; seen from 2.1 m (sigma 0.23 m, radius 0.6 m)
    # it is not: it starts a track of its own
    near, far = ETA.copy(), ETA.copy()
    near[0], far[0] = 1.0, -2.0
    for who, e, n_tracks in (("far", far, 1), ("near", near, 2)):
        m = WorldModel(p)
        feed(m, "buoy", 0.0, [frame([3.0, 0.0, 1.5, math.pi])] * 6, eta=e)
        m.update(1.0, e, {"buoy": [frame([3.0, 0.7, 1.5, math.pi])]})
        assert len(m.tracks["buoy"]) == n_tracks, who


def test_a_moving_obstacle_s_velocity():
    # a diver crossing at 0.3 m/s eastwards 3 m ahead, seen with 5 cm noise
    rng = np.random.default_rng(2)
    m = WorldModel(classes=(OBSTACLE,))
    t = 0.0
    for _ in range(60):
        xy = np.array([3.0, -0.9 + 0.3 * t]) + 0.05 * rng.standard_normal(2)
        m.update(t, ETA, {OBSTACLE: [frame([*xy, 1.5, math.pi / 2])]})
        t += DT
    tr = m.confirmed(OBSTACLE)[0]
    assert tr.velocity == pytest.approx([0.0, 0.3], abs=0.05)
    # carried on while out of view
    assert tr.at(t + 2.0) == pytest.approx([3.0, -0.9 + 0.3 * (t + 2.0 - DT)], abs=0.2)


def test_implausible_detections_and_floods_are_refused_and_counted():
    square = ((-5.0, -5.0), (40.0, -5.0), (40.0, 5.0), (-5.0, 5.0))
    m = WorldModel(WorldModelParams(area=square, max_detections=16))
    far = frame([50_000.0, 0.0, 1.5, 0.0])              # 50 km away: beyond the camera
    behind = frame([-3.0, 0.0, 1.5, 0.0])                # behind the vehicle, same depth
    nan = frame([math.nan, 0.0, 1.5, 0.0])
    flood = np.column_stack([np.random.default_rng(0).uniform(0, 4, (1000, 2)),
                             np.full(1000, 1.5), np.zeros(1000)])
    for k in range(10):
        m.update(k * DT, ETA, {"gate": [far, behind, nan, flood]})
    assert m.tracks["gate"] == []
    assert m.rejected["gate: outside the camera's zone"] == 20
    assert m.rejected["gate: not finite"] == 10
    assert m.rejected["gate: more than 16 detections in one message"] == 10_000
    # outside the operating area, though the camera could see that far: refused too
    edge = np.array([38.0, 0.0, 1.5, 0.0, 0.0, 0.0])
    m.update(2.0, edge, {"buoy": [frame([42.5, 0.0, 1.5, 0.0])]})
    assert m.rejected["buoy: outside the operating area"] == 1


def test_a_ghost_closer_than_the_camera_sees_is_refused_and_never_an_object():
    # a false board detection 0.3 m ahead of the vehicle in every third frame: never expected
    # there (closer than min_range_m), so N of M could not refute it; it must be refused
    m = WorldModel(WorldModelParams(confirm_hits=3, confirm_window=6, min_range_m=0.6))
    near = frame([0.3, 0.05, 1.4, 0.0])
    t = feed(m, "torpedo_board", 0.0, [near, frame(), frame()] * 20)
    assert m.tracks["torpedo_board"] == []
    assert m.rejected["torpedo_board: outside the camera's zone"] == 20
    # the same at 1.5 m is seen (and confirmed: it is there)
    feed(m, "torpedo_board", t, [frame([1.5, 0.05, 1.4, 0.0])] * 3)
    assert len(m.confirmed("torpedo_board")) == 1
    # a bin 0.4 m below the vehicle (0.41 m away) is the bottom camera's: plausible
    feed(m, "bin", t, [frame([0.1, 0.0, 1.9, 0.0])] * 3)
    assert len(m.confirmed("bin")) == 1
    # an obstacle that close is a diver about to touch: kept for the risk manager
    feed(m, OBSTACLE, t, [frame([0.5, 0.0, 1.5, 0.0])] * 4)
    assert m.tracks[OBSTACLE]


def test_the_gate_is_three_posts_that_form_a_gate():
    m = WorldModel()
    legs = [[4.0, -1.5], [4.0, -0.3], [4.0, 1.5]]
    ghost_far = [3.0, 0.8]           # off the gate's line
    t = 0.0
    for _ in range(6):
        m.update(t, ETA, {"gate": [frame(*[[*p, 1.0, 0.0] for p in legs + [ghost_far]])]})
        t += DT
    posts = m.gate_posts()
    assert sorted((round(tr.y, 2)) for tr in posts) == [-1.5, -0.3, 1.5]


def test_a_post_whose_detections_feed_two_tracks_in_turn_is_one_track():
    # a post at (3, 0) whose detections fall 0.35 m to either side in turn, 0.7 m apart (more
    # than the merge distance and the association radius): two tracks, never detected in one
    # frame; once each has 8 hits they are one, at the post (the mean, by hand)
    m = WorldModel()
    frames = [frame([3.0, 0.35 if k % 2 == 0 else -0.35, 1.5, 0.0]) for k in range(40)]
    t = feed(m, "gate", 0.0, frames[:6])
    assert len(m.confirmed("gate")) == 2
    feed(m, "gate", t, frames[6:])
    (tr,) = m.tracks["gate"]
    assert tr.x == pytest.approx(3.0, abs=1e-9) and tr.y == pytest.approx(0.0, abs=0.02)
    # two posts 0.8 m apart seen together in every frame stay two
    m = WorldModel()
    feed(m, "gate", 0.0, [frame([3.0, 0.4, 1.5, 0.0], [3.0, -0.4, 1.5, 0.0])] * 40)
    assert sorted(round(tr.y, 6) for tr in m.confirmed("gate")) == [-0.4, 0.4]


def test_gate_detections_go_to_the_track_that_makes_them_likeliest():
    # a certain track (variance 0.01) at y = 0 and an uncertain one (0.25) at y = 0.85; a
    # detection at y = 0.3 (variance 0.01) is 2.1 sigma from the first and 1.1 from the second,
    # but the first's Gaussian density there is the larger: the oracle is the density
    from scipy.stats import multivariate_normal
    from vortex_supervisor.world_model import Track
    m = WorldModel()
    tracks = [Track(id=1, cls="gate", x=3.0, y=0.0, z=1.5, c=1.0, s=0.0, p=0.01, first_t=0.0,
                    last_t=0.0, t=0.0, confirmed=True),
              Track(id=2, cls="gate", x=3.0, y=0.85, z=1.5, c=1.0, s=0.0, p=0.25, first_t=0.0,
                    last_t=0.0, t=0.0, confirmed=True)]
    det = frame([3.0, 0.3, 1.5, 0.0])
    dens = [multivariate_normal([tr.x, tr.y], (tr.p + 0.01) * np.eye(2)).pdf(det[0, :2])
            for tr in tracks]
    assert m._associate("gate", tracks, det, np.array([0.01])) == [(0, int(np.argmax(dens)))]
    assert int(np.argmax(dens)) == 0


def test_bad_parameters():
    with pytest.raises(WorldModelError, match="confirm_hits"):
        WorldModelParams(confirm_hits=0)
    with pytest.raises(WorldModelError, match="must not exceed"):
        WorldModelParams(confirm_hits=7, confirm_window=6)
    with pytest.raises(WorldModelError, match="position_sigma_m"):
        WorldModelParams(position_sigma_m=math.nan)
    with pytest.raises(WorldModelError, match="area"):
        WorldModelParams(area=((0.0, 0.0), (1.0, 1.0)))


def test_the_store_round_trip_keeps_the_tracks():
    m = WorldModel()
    feed(m, "buoy", 0.0, [frame([3.0, 0.2, 1.5, 1.0])] * 4)
    back = WorldModel.from_dict(m.to_dict())
    assert [(tr.id, tr.x, tr.y, tr.hits, tr.confirmed) for tr in back.confirmed("buoy")] == \
        [(tr.id, tr.x, tr.y, tr.hits, tr.confirmed) for tr in m.confirmed("buoy")]


# ----------------------------------------------------------------------------- pingers
def bearing_to(eta, p):
    """Independent: the direction (3,) in the body frame (FRD, level) towards p."""
    d = np.asarray(p, dtype=float) - eta[:3]
    c, s = math.cos(eta[5]), math.sin(eta[5])
    b = np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1], d[2]])
    return b / np.linalg.norm(b)


def test_only_bearings_of_the_selected_pinger_heard_after_its_selection():
    pt = PingerTracker()
    old, new = np.array([27.0, 3.0, 4.9]), np.array([33.0, -3.0, 4.9])
    eta = np.array([24.0, 3.0, 1.5, 0.0, 0.0, 0.0])
    pt.add(10.0, eta, bearing_to(eta, old), 25000.0)
    pt.add(10.1, eta, bearing_to(eta, old), 30000.0)   # mislabelled, but before the switch
    pt.add(10.3, eta, bearing_to(eta, new), 30000.0)
    # the switch to 30 kHz at t = 10.2: only the bearing heard after it counts
    h = pt.direction(30000.0, 10.2, eta[:2], 10.3)
    assert h == pytest.approx(math.atan2(-6.0, 9.0), abs=1e-9)
    assert pt.direction(30000.0, 11.0, eta[:2], 11.0) is None


def test_triangulated_from_two_places():
    p = np.array([33.0, -3.0, 4.9])
    pt = PingerTracker(baseline_m=1.5)
    rng = np.random.default_rng(4)
    for k in range(20):
        eta = np.array([24.0 + 0.2 * k, 3.0 + 0.3 * k, 1.5, 0.0, 0.0, 0.3])
        b = bearing_to(eta, p)
        az = math.atan2(b[1], b[0]) + math.radians(2.0) * rng.standard_normal()
        el = math.asin(b[2])
        pt.add(k * 0.5, eta, np.array([math.cos(el) * math.cos(az),
                                       math.cos(el) * math.sin(az), math.sin(el)]), 30000.0)
    est = pt.position(30000.0)
    assert est is not None and est == pytest.approx(p[:2], abs=1.0)
    assert pt.position(25000.0) is None
    # from one place only: no position
    one = PingerTracker()
    eta = np.array([24.0, 3.0, 1.5, 0.0, 0.0, 0.0])
    for k in range(5):
        one.add(k * 0.1, eta, bearing_to(eta, p), 30000.0)
    assert one.position(30000.0) is None
    assert not one.add(1.0, eta, np.array([0.0, 0.0, 1.0]), 30000.0)   # straight down
    assert one.refused == 1


def test_a_crossing_obstacles_line_gives_its_direction_where_the_filter_does_not():
    """A diver crosses 3 m ahead at 0.25 m/s, 30 deg off the camera's axis, for 8 s, detected
    with 0.25 m of noise per axis and a third of the frames missed (like the harsh preset at
    that range); 20 seeds. The track has no line before its detections span
    LINE_MIN_SPAN_S. The line's direction, over every frame that has one, is within 8 deg of
    the diver's at the median and 20 deg at the 90th percentile (its error, about
    sigma sqrt(12 / N) / T per axis, falls as the span T grows); the filter's velocity over
    the same frames is more than 40 deg off in a tenth of them."""
    from vortex_supervisor.world_model import LINE_MIN_SPAN_S
    u = np.array([math.cos(math.radians(120.0)), math.sin(math.radians(120.0))])
    start = np.array([3.0, -0.6])

    def angle(v):
        return math.degrees(math.acos(float(np.asarray(v) @ u) / float(np.hypot(*v))))
    line_err, filter_err = [], []
    for seed in range(20):
        rng = np.random.default_rng(seed)
        m = WorldModel(WorldModelParams())
        for k in range(80):                        # 8 s at 10 Hz
            t = k * DT
            xy = start + 0.25 * t * u
            f = frame() if rng.random() < 1 / 3 else frame(
                [xy[0] + 0.25 * rng.normal(), xy[1] + 0.25 * rng.normal(), 1.5, 0.0])
            m.update(t, ETA, {OBSTACLE: [f]})
            trs = [tr for tr in m.tracks[OBSTACLE] if tr.confirmed]
            if len(trs) != 1:
                continue
            tr, = trs
            if t - tr.recent[0][0] < LINE_MIN_SPAN_S - 1e-9:
                assert tr.line_v is None
            elif tr.line_v is not None:
                line_err.append(angle(tr.line_v))
                filter_err.append(angle([tr.vx, tr.vy]))
    assert len(line_err) > 20 * 30
    assert np.median(line_err) < 8.0 and np.percentile(line_err, 90) < 20.0
    assert np.percentile(filter_err, 90) > 40.0
