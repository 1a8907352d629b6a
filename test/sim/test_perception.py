"""Simulated perception (vortex_sim/perception.py): the detection zones of sec. 5.2.1 against an
independent computation (complex numbers for the bearing, at the zone edges, behind, below,
across the +-pi wrap), what each class reports, the pinger bearing against scipy's rotations,
and the realism: seeded, a pure function of (t_ns, eta, seed)."""
import cmath
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from vortex_common.config import ConfigError
from vortex_sim.perception import (CameraZones, Perception, Realism, format_dropouts,
                                   in_bottom_zone, in_front_zone, in_view, parse_dropouts,
                                   settings_from_dict)
from vortex_sim.world import CLASSES
from vortex_sim.world_file import load_world

ZONES = CameraZones()
RNG = np.random.default_rng(11)


def oracle_front(eta, p, rng=5.0, half_deg=20.0):
    """Seen by the front camera: 3-D distance and the angle between the heading and the
    horizontal direction to the point, as the argument of a complex quotient."""
    dx, dy, dz = (p[i] - eta[i] for i in range(3))
    if dx == 0.0 and dy == 0.0:
        return False
    off = abs(cmath.phase(complex(dx, dy) / cmath.exp(1j * eta[5])))
    return math.sqrt(dx * dx + dy * dy + dz * dz) <= rng and off <= math.radians(half_deg)


def oracle_bottom(eta, p, radius=5.0):
    return p[2] > eta[2] and math.hypot(p[0] - eta[0], p[1] - eta[1]) <= radius


def at(eta, r, bearing_deg, dz=0.0):
    """The point at horizontal range r and bearing (from north) from eta's position."""
    b = math.radians(bearing_deg)
    return np.array([eta[0] + r * math.cos(b), eta[1] + r * math.sin(b), eta[2] + dz])


EDGE_CASES = [
    # (heading [deg], range [m], bearing [deg], dz [m], front, bottom)
    (0.0, 4.999, 0.0, 0.0, True, False),            # just inside 5 m
    (0.0, 5.001, 0.0, 0.0, False, False),           # just outside
    (0.0, 3.0, 19.99, 0.0, True, False),            # just inside +20 deg
    (0.0, 3.0, -19.99, 0.0, True, False),           # just inside -20 deg
    (0.0, 3.0, 20.01, 0.0, False, False),           # just outside
    (0.0, 3.0, -20.01, 0.0, False, False),
    (0.0, 4.0, 0.0, 3.01, False, True),             # 3-D range 5.0 + : front out, bottom in
    (0.0, 4.0, 0.0, 2.99, True, True),              # 3-D range < 5: both
    (0.0, 3.0, 180.0, 0.0, False, False),           # behind
    (0.0, 3.0, 180.0, 1.0, False, True),            # behind and below
    (0.0, 4.99, 135.0, 2.0, False, True),           # below, at the bottom radius
    (0.0, 5.01, 135.0, 2.0, False, False),          # below, just beyond it
    (0.0, 0.0, 0.0, 2.0, False, True),              # straight below
    (0.0, 0.0, 0.0, -2.0, False, False),            # straight above
    (0.0, 2.0, 0.0, -1.0, True, False),             # ahead and above: front only
    (179.0, 3.0, -178.0, 0.0, True, False),         # across the +-pi wrap: 3 deg off
    (-179.0, 3.0, 178.0, 0.0, True, False),
    (-170.0, 3.0, 165.0, 0.0, False, False),        # 25 deg off across the wrap
    (180.0, 3.0, -161.0, 0.0, True, False),         # 19 deg off
    (360.0 + 10.0, 3.0, 25.0, 0.0, True, False),    # heading not wrapped: 15 deg off
]


@pytest.mark.parametrize("heading, r, b, dz, front, bottom", EDGE_CASES)
def test_zone_edges_against_the_oracle(heading, r, b, dz, front, bottom):
    eta = np.array([3.0, -2.0, 1.5, 0.0, 0.0, math.radians(heading)])
    p = at(eta, r, b, dz)
    assert oracle_front(eta, p) == front and oracle_bottom(eta, p) == bottom
    assert in_front_zone(eta, p[None, :], ZONES)[0] == front
    assert in_bottom_zone(eta, p[None, :], ZONES)[0] == bottom
    assert in_view(eta, p[None, :], ZONES)[0] == (front or bottom)


def test_zones_on_random_points_and_poses_match_the_oracle():
    zones = CameraZones(front_range_m=4.0, front_half_angle_deg=35.0, bottom_radius_m=2.5)
    for _ in range(50):
        eta = np.r_[RNG.uniform(-5, 5, 2), RNG.uniform(0, 4), RNG.uniform(-0.3, 0.3, 2),
                    RNG.uniform(-4, 4)]
        pts = eta[:3] + RNG.uniform(-6, 6, (200, 3))
        got_f = in_front_zone(eta, pts, zones)
        got_b = in_bottom_zone(eta, pts, zones)
        for k, p in enumerate(pts):
            assert got_f[k] == oracle_front(eta, p, 4.0, 35.0)
            assert got_b[k] == oracle_bottom(eta, p, 2.5)


def test_roll_and_pitch_do_not_change_the_zones():
    eta = np.array([0.0, 0.0, 1.5, 0.0, 0.0, 0.4])
    tilted = eta.copy()
    tilted[3:5] = [0.4, -0.3]
    pts = RNG.uniform(-6, 6, (300, 3)) + eta[:3]
    np.testing.assert_array_equal(in_view(eta, pts, ZONES), in_view(tilted, pts, ZONES))


def test_zones_are_checked():
    with pytest.raises(ValueError, match="front_range_m"):
        CameraZones(front_range_m=0.0)
    with pytest.raises(ValueError, match="front_half_angle_deg"):
        CameraZones(front_half_angle_deg=200.0)
    with pytest.raises(ValueError, match="bottom_radius_m"):
        CameraZones(bottom_radius_m=float("nan"))


# ----------------------------------------------------------------------------- what is reported
@pytest.fixture(scope="module")
def world():
    return load_world("robosub_2019")


def test_every_class_is_reported_and_empty_when_nothing_is_seen(world):
    per = Perception(world)
    # at the basin's far corner, looking at the wall: nothing
    obs = per.observe(0, np.array([41.0, 14.0, 1.5, 0.0, 0.0, 0.0]))
    assert set(obs.objects) == set(CLASSES)
    for c in CLASSES:
        assert obs.objects[c].shape == (0, 4)
    assert obs.obstacles.shape == (0, 4)


def test_gate_posts_from_the_dock_and_their_yaw_points_away(world):
    per = Perception(world)
    gate = world.object("gate")
    eta = np.array([0.0, 0.5, 1.5, 0.0, 0.0, 0.0])          # 4.5 m before it, facing it
    got = per.observe(0, eta).objects["gate"]
    seen = [p for p in gate.refs if oracle_front(eta, p) or oracle_bottom(eta, p)]
    assert len(got) == len(seen) == 3
    np.testing.assert_allclose(got[:, :3], gate.refs)
    np.testing.assert_allclose(got[:, 3], 0.0, atol=1e-12)   # the normal, away from the vehicle
    # from the other side, looking back: the normal flips to point away again
    back = np.array([9.0, 0.5, 1.5, 0.0, 0.0, math.pi])
    got = per.observe(0, back).objects["gate"]
    assert len(got) == 3
    np.testing.assert_allclose(np.cos(got[:, 3]), -1.0)


def test_path_marker_below_gives_its_bend_and_second_section(world):
    per = Perception(world)
    m1 = world.object("path_marker_1")
    eta = np.array([m1.position[0] - 1.0, m1.position[1], 1.5, 0.0, 0.0, math.pi / 2])
    got = per.observe(0, eta).objects["path_marker"]
    assert len(got) == 1
    np.testing.assert_allclose(got[0, :3], m1.position)
    assert got[0, 3] == pytest.approx(math.radians(45.0))        # the second section


def test_buoy_yaw_is_its_visible_face_pointing_away(world):
    per = Perception(world)
    b1 = world.object("buoy_1")                                   # two-sided, normal 225 deg
    n = np.array([math.cos(b1.yaw), math.sin(b1.yaw)])
    eta = np.r_[b1.position[:2] + 2.0 * n, 1.5, 0.0, 0.0, b1.yaw + math.pi]
    got = per.observe(0, eta).objects["buoy"]
    row = got[np.argmin(np.linalg.norm(got[:, :3] - b1.position, axis=1))]
    np.testing.assert_allclose(row[:3], b1.position)
    assert math.cos(row[3] - (b1.yaw + math.pi)) == pytest.approx(1.0)   # into the face
    # the three-sided one: its reported yaw follows its rotation until another face turns to us
    b2 = world.object("buoy_2")
    n2 = np.array([math.cos(b2.yaw), math.sin(b2.yaw)])
    eta = np.r_[b2.position[:2] + 3.0 * n2, 1.5, 0.0, 0.0, b2.yaw + math.pi]
    yaws = []
    dt = 0.7
    for t in np.arange(0.0, 13.0, dt):
        rows = per.observe(int(t * 1e9), eta).objects["buoy"]
        k = np.argmin(np.linalg.norm(rows[:, :3] - b2.position, axis=1))
        yaws.append(rows[k, 3])
    step = np.diff(np.unwrap(yaws))
    # 3 RPM: 18 deg/s, and -120 deg when the next face turns towards the vehicle, i.e. once
    # face 0 is 60 deg off and every 120 deg after that (at 3.3 s and 10 s)
    turned = np.isclose(step, b2.spin * dt - 2 * math.pi / 3, atol=1e-12)
    np.testing.assert_allclose(step[~turned], b2.spin * dt, atol=1e-12)
    assert turned.sum() == 2


def test_bins_open_first_and_octagon_at_the_surface(world):
    per = Perception(world)
    bins = world.objects_of("bin")
    c = np.mean([b.position for b in bins], axis=0)
    got = per.observe(0, np.r_[c[:2], 1.5, 0.0, 0.0, 0.0]).objects["bin"]
    assert len(got) == 2
    opened = [b for b in bins if b.kind == "open"][0]
    np.testing.assert_allclose(got[0, :3], opened.position)
    np.testing.assert_allclose(got[:, 3], math.radians(90.0))
    octagon = world.object("octagon")
    eta = np.r_[octagon.position[:2] - [3.0, 0.0], 1.5, 0.0, 0.0, 0.0]
    got = per.observe(0, eta).objects["octagon"]
    np.testing.assert_allclose(got, [[*octagon.position[:2], 0.0, 0.0]])


def test_obstacles_only_in_the_front_zone(world):
    per = Perception(world)
    ob = world.obstacles[0]
    for t in np.arange(0.0, 60.0, 0.7):
        p = ob.state(t)
        for psi in (0.0, 1.0, 2.5, -2.0):
            eta = np.array([7.0, 0.5, 1.5, 0.0, 0.0, psi])
            got = per.observe(int(round(t * 1e9)), eta).obstacles
            if oracle_front(eta, p[:3]):
                np.testing.assert_allclose(got, [p], atol=1e-12)
            else:
                assert got.shape == (0, 4)


def test_pinger_bearing_in_base_link(world):
    per = Perception(world)
    for _ in range(20):
        eta = np.r_[RNG.uniform(0, 30), RNG.uniform(-10, 10), RNG.uniform(0.5, 3),
                    RNG.uniform(-0.3, 0.3, 2), RNG.uniform(-3, 3)]
        obs = per.observe(0, eta)
        for p in world.pingers:
            R = Rotation.from_euler("ZYX", eta[[5, 4, 3]]).as_matrix()
            ref = R.T @ (p.position - eta[:3])
            np.testing.assert_allclose(obs.pinger_bearing(p.frequency_hz),
                                       ref / np.linalg.norm(ref), atol=1e-12)
        assert obs.pinger_bearing(12345.0) is None
    at_pinger = per.observe(0, np.r_[world.pingers[0].position, 0.0, 0.0, 0.0])
    assert at_pinger.pinger_bearing(world.pingers[0].frequency_hz) is None


# ----------------------------------------------------------------------------- realism
NOISY = Realism(position_noise_m=0.2, yaw_noise_deg=5.0, bearing_noise_deg=3.0,
                miss_probability=0.3, false_positive_probability=0.5)
ETA = np.array([0.0, 0.5, 1.5, 0.0, 0.0, 0.0])     # the gate's three posts in view


def frames(per, times, eta=ETA):
    return [per.observe(int(t), eta) for t in times]


def test_realism_is_a_pure_function_of_stamp_pose_and_seed(world):
    times = np.arange(0, 100) * 100_000_000
    a = frames(Perception(world, realism=NOISY, seed=5), times)
    b = frames(Perception(world, realism=NOISY, seed=5), times[::-1])[::-1]   # other order
    for x, y in zip(a, b):
        for c in CLASSES:
            np.testing.assert_array_equal(x.objects[c], y.objects[c])
        np.testing.assert_array_equal(x.obstacles, y.obstacles)
        np.testing.assert_array_equal(x.pinger_bearing(25000.0), y.pinger_bearing(25000.0))
    c = frames(Perception(world, realism=NOISY, seed=6), times)
    assert any(not np.array_equal(x.objects["gate"], y.objects["gate"]) for x, y in zip(a, c))


def test_no_realism_is_the_truth_and_draws_nothing(world):
    exact = Perception(world, realism=Realism(), seed=3)
    assert exact.realism is None
    a = exact.observe(0, ETA).objects["gate"]
    np.testing.assert_array_equal(a, Perception(world).observe(0, ETA).objects["gate"])


def test_noise_misses_and_false_positives_have_their_statistics(world):
    truth = Perception(world).observe(0, ETA).objects["gate"]
    assert len(truth) == 3
    rz = Realism(position_noise_m=0.2, miss_probability=0.3)
    per = Perception(world, realism=rz, seed=1)
    errors, counts = [], []
    for k in range(800):
        got = per.observe(k * 100_000_000, ETA).objects["gate"]
        counts.append(len(got))
        for row in got:
            errors.append(row[:3] - truth[np.argmin(np.linalg.norm(truth[:, :3] - row[:3], axis=1)), :3])
    errors = np.array(errors)
    assert np.mean(counts) == pytest.approx(3 * 0.7, abs=0.09)          # 30 % missed (3 sigma)
    np.testing.assert_allclose(errors.std(axis=0), 0.2, rtol=0.06)
    np.testing.assert_allclose(errors.mean(axis=0), 0.0, atol=0.02)
    ghosts = Perception(world, realism=Realism(false_positive_probability=0.25), seed=2)
    extra = []
    for k in range(800):
        got = ghosts.observe(k * 100_000_000, ETA).objects["octagon"]   # none really in view
        extra.append(len(got))
        if len(got):
            assert in_front_zone(ETA, got[:, :3], ZONES).all()
            assert 0.0 <= got[0, 2] <= world.basin.bottom
    assert np.mean(extra) == pytest.approx(0.25, abs=0.05)              # 3 sigma


def test_dropouts_blank_the_cameras_not_the_pinger(world):
    rz = Realism(dropouts_s=((1.0, 2.0),))
    per = Perception(world, realism=rz, seed=0)
    during, before = per.observe(1_500_000_000, ETA), per.observe(900_000_000, ETA)
    assert all(during.objects[c].shape == (0, 4) for c in CLASSES)
    assert len(before.objects["gate"]) == 3
    assert during.pinger_bearing(25000.0) is not None
    assert len(per.observe(2_000_000_000, ETA).objects["gate"]) == 3      # end exclusive


def test_realism_and_seed_are_checked(world):
    for kw, words in (({"miss_probability": 1.5}, "miss_probability"),
                      ({"position_noise_m": -1.0}, "position_noise_m"),
                      ({"dropouts_s": ((3.0, 2.0),)}, r"dropouts_s\[0\]")):
        with pytest.raises(ValueError, match=words):
            Realism(**kw)
    with pytest.raises(ValueError, match="seed"):
        Perception(world, seed=-1)
    with pytest.raises(ValueError, match="eta"):
        Perception(world).observe(0, np.array([0.0, np.nan, 0, 0, 0, 0]))


def test_dropout_text_round_trip():
    w = ((1.0, 2.5), (10.0, 12.0))
    assert parse_dropouts(format_dropouts(w)) == w
    assert parse_dropouts("") == ()
    with pytest.raises(ValueError, match="'3-4' is not start:end"):
        parse_dropouts("1:2, 3-4")


def test_scenario_perception_block():
    s = settings_from_dict({"seed": 4, "front_range_m": 6.0, "dropouts_s": [[1, 2]],
                            "miss_probability": 0.1}, "s.yaml: perception")
    assert s.seed == 4 and s.zones.front_range_m == 6.0 and s.realism.dropouts_s == ((1.0, 2.0),)
    p = s.as_parameters()
    assert p["dropouts_s"] == "1.0:2.0" and p["miss_probability"] == 0.1
    for data, words in (({"seeds": 1}, "perception.seeds: unknown field"),
                        ({"seed": -3}, "perception.seed"),
                        ({"miss_probability": 2.0}, "perception.miss_probability"),
                        ({"dropouts_s": [[2, 1]]}, r"perception.dropouts_s\[0\]"),
                        ({"dropouts_s": [3]}, r"perception.dropouts_s\[0\]"),
                        ({"front_half_angle_deg": 0.0}, "perception.front_half_angle_deg")):
        with pytest.raises(ConfigError, match=words):
            settings_from_dict(data, "s.yaml: perception")


# ----------------------------------------------------------------------------- growth, presets
def test_the_constant_fields_draw_as_documented(world):
    """Oracle: the draws of a frame, made here from default_rng([seed, t_ns]) in the documented
    order (two bearing normals per pinger, then per class: a uniform per detection for the
    miss, three normals each for the position, one each for the yaw, five uniforms for the
    false positive); the growth fields at 0 leave these numbers as they were."""
    rz = Realism(position_noise_m=0.2, yaw_noise_deg=5.0, miss_probability=0.3)
    per, exact = Perception(world, realism=rz, seed=9), Perception(world)
    for t_ns in (0, 100_000_000, 7_300_000_000):
        rng = np.random.default_rng([9, t_ns])
        rng.standard_normal(2 * len(world.pingers))
        truth = exact.observe(t_ns, ETA).objects
        got = per.observe(t_ns, ETA).objects
        for c in CLASSES:
            n = len(truth[c])
            keep = rng.random(n) >= 0.3
            dp = 0.2 * rng.standard_normal((n, 3))
            dyaw = math.radians(5.0) * rng.standard_normal(n)
            rng.random(5)
            want = truth[c].copy()
            want[:, :3] += dp
            want[:, 3] = (want[:, 3] + dyaw + math.pi) % (2 * math.pi) - math.pi
            np.testing.assert_array_equal(got[c], want[keep])


def test_view_geometry_hand_worked(world):
    per = Perception(world)
    eta = np.array([1.0, 2.0, 1.0, 0.0, 0.0, math.pi / 2])     # facing east
    pts = np.array([[1.0, 5.0, 1.0],                            # 3 m dead ahead
                    [1.0 + 3.0 * math.tan(math.radians(10)), 5.0, 1.0],   # 10 deg to port
                    [1.0, 2.0, 3.0],                            # 2 m straight below
                    [1.0 + 2.0, 2.0, 3.0],                      # below, 45 deg off down
                    [1.0, 3.0, 2.0]])                           # ahead and below: both
    r, off = per.view_geometry(eta, pts)
    np.testing.assert_allclose(r, [3.0, 3.0 / math.cos(math.radians(10)), 2.0, math.sqrt(8),
                                   math.sqrt(2)], atol=1e-12)
    np.testing.assert_allclose(off, [0.0, 10.0, 0.0, 45.0, 0.0], atol=1e-9)


def _spread(world, rz, eta, n=600):
    """Per gate post: how often it was reported and the standard deviation of its error."""
    truth = Perception(world).observe(0, eta).objects["gate"]
    per = Perception(world, realism=rz, seed=4)
    seen, err = np.zeros(len(truth)), [[] for _ in truth]
    for k in range(n):
        for row in per.observe(k * 100_000_000, eta).objects["gate"]:
            j = int(np.argmin(np.linalg.norm(truth[:, :3] - row[:3], axis=1)))
            seen[j] += 1
            err[j].append(row[:3] - truth[j, :3])
    return truth, seen / n, [np.std(np.array(e), axis=0).mean() for e in err]


def test_misses_and_noise_grow_with_range_and_angle(world):
    far = np.array([0.0, 0.5, 1.5, 0.0, 0.0, 0.0])
    near = np.array([2.5, 0.5, 1.5, 0.0, 0.0, 0.0])
    rz = Realism(miss_probability=0.05, miss_per_m=0.1, miss_per_deg=0.01,
                 position_noise_m=0.02, position_noise_per_m=0.04, position_noise_per_deg=0.002)
    for eta in (far, near):
        truth, rate, sigma = _spread(world, rz, eta)
        r, off = Perception(world).view_geometry(eta, truth[:, :3])
        want_miss = np.minimum(0.05 + 0.1 * r + 0.01 * off, 1.0)
        np.testing.assert_allclose(rate, 1.0 - want_miss, atol=0.07)        # > 3 sigma
        np.testing.assert_allclose(sigma, 0.02 + 0.04 * r + 0.002 * off, rtol=0.15)
    # the far posts (about 4.6 m) are missed and scattered more than the near ones (2 m)
    _, rate_far, sigma_far = _spread(world, rz, far)
    _, rate_near, sigma_near = _spread(world, rz, near)
    assert min(rate_near) > max(rate_far) and min(sigma_far) > max(sigma_near)


def test_drawn_dropouts_come_from_the_seed_alone(world):
    rz = Realism(dropout_rate_per_min=0.5, dropout_duration_s=2.0)
    windows = rz.drawn_dropouts(3, 0, 400)
    assert windows == Realism(dropout_rate_per_min=0.5, dropout_duration_s=2.0).drawn_dropouts(3, 0, 400)
    assert windows != rz.drawn_dropouts(4, 0, 400)
    assert len(windows) == pytest.approx(200, abs=30)                   # 3 sigma of 400 minutes
    assert all(b - a == pytest.approx(2.0) for a, b in windows)
    assert len({int(a // 60) for a, _ in windows}) == len(windows)     # at most one a minute
    per = Perception(world, realism=rz, seed=3)
    a, b = windows[0]
    during = per.observe(int(round((a + 1.0) * 1e9)), ETA)
    assert all(during.objects[c].shape == (0, 4) for c in CLASSES)
    assert during.pinger_bearing(25000.0) is not None
    assert rz.dropped(a + 1.0, 3) and not rz.dropped(b + 0.01, 3) and not rz.dropped(a - 0.01, 3)
    # a window that starts late in a minute reaches into the next, and is found from there
    late = [(a, b) for a, b in windows if a % 60.0 > 58.5]
    for a, b in late:
        assert rz.dropped(b - 0.05, 3)
    with pytest.raises(ValueError, match="dropout_duration_s"):
        Realism(dropout_rate_per_min=0.5)
    with pytest.raises(ValueError, match="dropout_duration_s"):
        Realism(dropout_rate_per_min=0.5, dropout_duration_s=61.0)


def test_pinger_reflections(world):
    truth = Perception(world).observe(0, ETA).pinger_bearing(25000.0)
    per = Perception(world, realism=Realism(bearing_outlier_probability=0.3), seed=8)
    off = []
    for k in range(1000):
        b = per.observe(k * 100_000_000, ETA).pinger_bearing(25000.0)
        off.append(abs(math.remainder(math.atan2(b[1], b[0]) - math.atan2(truth[1], truth[0]),
                                      2 * math.pi)))
    off = np.array(off)
    # 30 % reflections, each off by a uniform angle: 30 % x 330/360 beyond 15 deg, the rest exact
    assert np.mean(off > math.radians(15)) == pytest.approx(0.3 * 330 / 360, abs=0.045)
    assert np.mean(off < 1e-9) == pytest.approx(0.7, abs=0.05)


def test_presets_and_fields_that_override_them():
    from vortex_sim.perception import PRESETS
    none = settings_from_dict({"preset": "none"}, "s.yaml: perception")
    assert none.realism == Realism() and not none.realism.active
    real = settings_from_dict({"preset": "realistic", "seed": 3}, "s.yaml: perception")
    assert real.seed == 3 and real.realism.grows and real.realism.dropout_rate_per_min > 0
    for k, v in PRESETS["realistic"].items():
        assert getattr(real.realism, k) == v
    harsh = settings_from_dict({"preset": "harsh", "miss_per_m": 0.0}, "s.yaml: perception")
    assert harsh.realism.miss_per_m == 0.0                                  # the field wins
    assert harsh.realism.miss_probability == PRESETS["harsh"]["miss_probability"]
    # harsh is harsher than realistic in every number
    for k, v in PRESETS["harsh"].items():
        assert v > PRESETS["realistic"][k], k
    p = harsh.as_parameters()
    assert p["dropout_duration_s"] == PRESETS["harsh"]["dropout_duration_s"] and p["miss_per_m"] == 0.0
    for data, words in (({"preset": "foggy"}, "perception.preset: 'foggy' is not one of none"),
                        ({"preset": "harsh", "miss_per_m": -1.0}, "perception.miss_per_m"),
                        ({"dropout_rate_per_min": 0.5}, "dropout_duration_s")):
        with pytest.raises(ConfigError, match=words):
            settings_from_dict(data, "s.yaml: perception")
