"""The world files and their core (vortex_sim/world.py): the shipped courses have RoboSub 2019's
dimensions and the layout the mission needs, obstacles move as their closed form says, the
coin flip points where sec. 2.6 says, every mistake in a world file is one line naming the
file and the field, and the closest approach of a track is what geometry says."""
import copy
import math
import warnings

import numpy as np
import pytest
import yaml

from conftest import REPO
from worldchecks import (angle_between, check_coin_flip, check_course_geometry,
                         check_dimensions, check_display_items, check_obstacle_positions,
                         check_three_sided_buoy, unit)
from vortex_common.config import ConfigError
from vortex_sim.shapes import Hull, load_hull
from vortex_sim.world import (CLASSES, CONTACT_TOLERANCE_M, Obstacle, hull_clearances,
                              world_from_dict)
from vortex_sim.world_file import load_world

WORLDS = ("robosub_2019", "robosub_2019_b")
A_FILE = REPO / "config" / "worlds" / "robosub_2019.yaml"


@pytest.fixture(scope="module", params=WORLDS)
def world(request):
    return load_world(request.param)


# ----------------------------------------------------------------------------- dimensions
def test_robosub_2019_dimensions(world):
    check_dimensions(world)


def test_the_three_sided_buoy_is_an_equilateral_prism_that_turns(world):
    check_three_sided_buoy(world)


# ----------------------------------------------------------------------------- the layout
def test_course_geometry_the_mission_needs(world):
    check_course_geometry(world)


def test_layout_b_is_another_course():
    a, b = load_world("robosub_2019"), load_world("robosub_2019_b")
    assert a.object("gate").position[:2] @ unit(0) > 4 and b.object("gate").position[:2] @ unit(90) > 4
    assert angle_between(a.start_yaw("heads"), b.start_yaw("heads")) > math.radians(45)
    turn = [[np.sign(math.remainder(m.shape[1].yaw - m.shape[0].yaw, 2 * math.pi))
             for m in w.objects_of("path_marker")] for w in (a, b)]
    assert turn[0] == [-t for t in turn[1]]
    # the small section is on the other side (left-to-right posts: gap of the small one first)
    def small_first(w):
        p = w.object("gate").refs
        return np.linalg.norm(p[1] - p[0]) < np.linalg.norm(p[2] - p[1])
    assert small_first(a) != small_first(b)
    # the same pingers (the mission file names their frequencies), at other places
    assert [p.frequency_hz for p in a.pingers] == [p.frequency_hz for p in b.pingers]
    assert all(np.linalg.norm(pa.position - pb.position) > 5.0
               for pa, pb in zip(a.pingers, b.pingers))


def test_the_obstacle_of_layout_a_crosses_the_way_early(world):
    if world.name != "robosub_2019":
        pytest.skip("layout A's requirement")
    ob = world.obstacles[0]
    assert 0.2 <= ob.speed <= 0.4 and 0.3 <= ob.radius <= 0.5 and abs(ob.depth - 1.5) <= 0.2
    assert ob.start + ob.path_length / ob.speed <= 60.0
    # it crosses the line from path marker 1 to the buoys
    m1 = world.objects_of("path_marker")[0].position[:2]
    pair = np.mean([b.position[:2] for b in world.objects_of("buoy")], axis=0)
    p, q = ob.waypoints[0], ob.waypoints[-1]

    def side(a, b, c):
        return np.sign((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]))
    assert side(m1, pair, p) != side(m1, pair, q) and side(p, q, m1) != side(p, q, pair)


# ----------------------------------------------------------------------------- obstacles
def test_obstacle_trajectory_closed_form():
    ob = Obstacle("o", 0.4, 1.5, np.array([[0.0, 0.0], [3.0, 4.0], [3.0, 10.0]]), speed=0.5,
                  start=2.0, loop=False)
    # waits at the first waypoint, heading along the first leg
    np.testing.assert_allclose(ob.state(0.0), [0.0, 0.0, 1.5, math.atan2(4, 3)])
    # 4 s after the start: 2 m along the first leg (length 5)
    np.testing.assert_allclose(ob.state(6.0), [1.2, 1.6, 1.5, math.atan2(4, 3)])
    # 12 s after: 5 m (the corner) + 1 m up the second leg (east)
    np.testing.assert_allclose(ob.state(14.0), [3.0, 5.0, 1.5, math.pi / 2])
    # stops at the end (11 m: 22 s after the start), heading of the last leg
    np.testing.assert_allclose(ob.state(100.0), [3.0, 10.0, 1.5, math.pi / 2])
    ts = np.array([0.0, 6.0, 14.0, 100.0])
    np.testing.assert_allclose(ob.state(ts)[:, :2], [[0, 0], [1.2, 1.6], [3, 5], [3, 10]])
    loop = Obstacle("l", 0.4, 1.5, np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 3.0]]), speed=1.0,
                    start=0.0, loop=True)
    assert loop.path_length == pytest.approx(12.0)                  # 4 + 3 + 5 back
    # 9.5 s: 2.5 m along the closing leg from (4, 3) back to (0, 0): (4, 3) - 0.5 (4, 3)
    np.testing.assert_allclose(loop.state(9.5), [2.0, 1.5, 1.5, math.atan2(-3, -4)])
    np.testing.assert_allclose(loop.state(9.5 + 12.0 * 7), loop.state(9.5), atol=1e-9)
    np.testing.assert_allclose(loop.state(12.0), [0.0, 0.0, 1.5, 0.0], atol=1e-12)


def test_an_obstacles_state_at_one_time_is_that_of_the_array_path_to_the_bit():
    """The scalar path (the loops' every step) against the vectorised one, the oracle of the
    closed-form test above, at random times before, during and long after a route, looped
    and not, on a route of random corners."""
    rng = np.random.default_rng(7)
    for loop in (False, True):
        wp = np.cumsum(rng.uniform(-3.0, 3.0, (6, 2)), axis=0)
        ob = Obstacle("o", 0.3, 1.0, wp, speed=0.37, start=4.5, loop=loop)
        ts = np.concatenate([[0.0, 4.5], rng.uniform(0.0, 500.0, 300)])
        many = ob.state(ts)
        one = np.array([ob.state(float(t)) for t in ts])
        assert np.array_equal(one, many), np.abs(one - many).max()
        assert np.array_equal(ob.state(np.float64(ts[5])), many[5])


def test_world_obstacle_positions_are_the_obstacles_states(world):
    check_obstacle_positions(world)


# ----------------------------------------------------------------------------- coin flip
def test_coin_flip_headings(world):
    check_coin_flip(world)


# ----------------------------------------------------------------------------- bad files
def base():
    return yaml.safe_load(A_FILE.read_text())


def setp(data, path, value):
    keys = path.split(".")
    d = data
    for k in keys[:-1]:
        d = d[int(k)] if k.isdigit() else d[k]
    last = keys[-1]
    if value is DELETE:
        del d[last]
    elif last.isdigit():
        d[int(last)] = value
    else:
        d[last] = value


DELETE = object()
BAD = [
    ("wind", 3.0, "wind: unknown field"),
    ("buoys.1.center_m", [10.38, 4.2], r"buoys\[1\]\.center_m: expected shape \(3,\), got \(2,\)"),
    ("gate.width_m", float("nan"), "gate.width_m: must be finite"),
    ("gate.width_m", "wide", "gate.width_m: expected a number"),
    ("gate.yaw_deg", DELETE, "gate: missing field 'yaw_deg'"),
    ("gate.colour", "orange", "gate.colour: unknown field"),
    ("gate.small_section", "middle", "gate.small_section: 'middle' is not one of left, right"),
    ("gate.center_m", [4.5, 0.0], "dock.edge_yaw_deg: the gate lies on the dock's normal"),
    ("buoys.0.kind", "four_sided", r"buoys\[0\]\.kind: 'four_sided' is not one of"),
    ("buoys.1.rpm", 7.0, r"buoys\[1\]\.rpm: must be <= 5"),
    ("buoys.1.rpm", 0.5, r"buoys\[1\]\.rpm: the three-sided buoy turns at 1 to 5 RPM"),
    ("buoys.0.rpm", 2.0, r"buoys\[0\]\.rpm: only the three_sided buoy rotates"),
    ("buoys.1.center_m", [11.8, 3.2, 1.5], r"buoys\[1\]: buoy_2 overlaps buoy_1"),
    ("buoys.1", {"center_m": [10.38, 4.2, 1.5], "kind": "two_sided", "yaw_deg": 225.0,
                 "width_m": 0.61, "height_m": 1.22, "thickness_m": 0.05},
     "expected one two_sided and one three_sided"),
    ("octagon.center_m", [50.0, 0.0], "octagon: outside the basin"),
    ("torpedo_board.center_m", [26.0, 3.0, 4.5], "torpedo_board: below the basin's bottom"),
    ("buoys.0.center_m", [11.8, 2.78, -1.0], r"buoys\[0\]: above the surface"),
    ("obstacles.0.waypoints_m", [[4.5, -3.0], [4.5, 3.0]], r"obstacles\[0\]\.waypoints_m: the path "
     "of diver runs into gate"),
    ("obstacles.0.waypoints_m", [[4.5, -3.0], [4.5, -3.0]], r"obstacles\[0\]\.waypoints_m\[1\]: coincides"),
    ("obstacles.0.loop", "yes", r"obstacles\[0\]\.loop: expected true or false"),
    ("obstacles.0.speed_mps", -0.3, r"obstacles\[0\]\.speed_mps: must be > 0"),
    ("obstacles.0.name", "gate", r"obstacles\[0\]\.name: 'gate' is the name of another object"),
    ("basin.outline_m", [[-3, -15], [42, 15], [42, -10], [-3, 15]], "basin.outline_m: edges 0 and 2 cross"),
    ("basin.outline_m", [[0, 0], [1, 1], [2, 2]], "basin.outline_m: the polygon has no area"),
    ("basin.bottom_depth_m", 0.0, "basin.bottom_depth_m: must be > 0"),
    ("dock.launch_point_m", [-1.0, 0.0], "dock.launch_point_m: inside the dock's outline"),
    ("bins.lids", ["open", "open"], "bins.lids: expected"),
    ("bins.bin_size_m", [0.6, 0.45], r"bins.bin_size_m: expected shape \(3,\), got \(2,\)"),
    ("bins.spacing_m", 0.3, "bin_2 overlaps bin_1"),
    ("octagon.pinger.frequency_hz", 25000.0, "the pingers need different frequencies"),
    ("torpedo_board.pinger.position_m", [27.0, 30.0, 4.88], "pinger_torpedo_board: outside the basin"),
    ("path_markers.0.turn_deg", 0.0, r"path_markers\[0\]\.turn_deg: must not be 0"),
    ("path_markers.0.bend_m", [12.86, 5.26], "path_marker_2 overlaps path_marker_1"),
    ("path_markers", [{"bend_m": [7.2, -0.4]}], "path_markers: expected 2 entries, got 1"),
]


@pytest.mark.parametrize("path, value, words", BAD, ids=[b[0] + ":" + b[2][:30] for b in BAD])
def test_bad_world_is_refused_naming_file_and_field(tmp_path, path, value, words):
    data = base()
    setp(data, path, value if value is DELETE else copy.deepcopy(value))
    f = tmp_path / "bad_world.yaml"
    f.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError, match=words) as exc:
        load_world(f)
    msg = str(exc.value)
    assert msg.startswith(f"{f}: ") and "\n" not in msg, msg


HUGE = [   # issue 21, item 8: 1e300 printed numpy overflow warnings first, and the reason
           # named another field ("gate: outside the basin") or was an OverflowError
    ("basin.outline_m", [[-3.0, -15.0], [1e300, -15.0], [1e300, 15.0], [-3.0, 15.0]],
     r"basin\.outline_m\[1\]: \[1e\+300, -15.0\] is beyond the \+-100000"),
    ("basin.bottom_depth_m", 1e300, r"basin\.bottom_depth_m: 1e\+300 is beyond"),
    ("gate.center_m", [1e300, 0.5], r"gate\.center_m\[0\]: 1e\+300 is beyond"),
    ("gate.width_m", 1e300, r"gate\.width_m: 1e\+300 is beyond"),
    ("gate.yaw_deg", 1e300, r"gate\.yaw_deg: 1e\+300 is beyond"),
    ("buoys.0.center_m", [11.8, 1e300, 1.5], r"buoys\[0\]\.center_m\[1\]: 1e\+300 is beyond"),
    ("octagon.diameter_m", 1e300, r"octagon\.diameter_m: 1e\+300 is beyond"),
    ("obstacles.0.waypoints_m", [[4.5, -3.0], [-1e300, 3.0]],
     r"obstacles\[0\]\.waypoints_m\[1\]: \[-1e\+300, 3.0\] is beyond"),
]


@pytest.mark.parametrize("path, value, words", HUGE, ids=[h[0] for h in HUGE])
def test_a_huge_number_is_refused_naming_its_field_without_warnings(tmp_path, path, value,
                                                                   words):
    data = base()
    setp(data, path, copy.deepcopy(value))
    f = tmp_path / "huge_world.yaml"
    f.write_text(yaml.safe_dump(data))
    with warnings.catch_warnings():
        warnings.simplefilter("error")              # a numpy overflow warning fails the test
        with pytest.raises(ConfigError, match=words) as exc:
            load_world(f)
    assert str(exc.value).startswith(f"{f}: ") and "\n" not in str(exc.value)


def test_bad_yaml_and_missing_world(tmp_path):
    f = tmp_path / "w.yaml"
    f.write_text("basin: [1, 2\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_world(f)
    with pytest.raises(ConfigError, match="no such file"):
        load_world("atlantis")


def test_the_shipped_worlds_round_trip_through_dict():
    w = world_from_dict(base(), "a.yaml")
    assert [o.name for o in w.objects] == [o.name for o in load_world("robosub_2019").objects]
    assert set(o.cls for o in w.objects) == set(CLASSES)


# ----------------------------------------------------------------------------- closest approach
HULL = Hull(0.36, 0.16)


def track(p0, p1, n=401, depth=1.5, yaw=None):
    s = np.linspace(0.0, 1.0, n)[:, None]
    xy = np.asarray(p0) + s * (np.asarray(p1) - np.asarray(p0))
    psi = math.atan2(p1[1] - p0[1], p1[0] - p0[0]) if yaw is None else yaw
    eta = np.column_stack([xy, np.full(n, depth), np.zeros(n), np.zeros(n), np.full(n, psi)])
    return np.linspace(0.0, 40.0, n), eta


def approaches(world, t, eta):
    return {a.name: a for a in hull_clearances(world, HULL, t, eta)}


def test_closest_approach_of_a_straight_pass_by_the_two_sided_buoy():
    """A level track parallel to the buoy's face at 1.0 m from its centre plane: the hull's rim
    comes to 1.0 - thickness/2 - radius of the hull; no touch, no collision."""
    w = load_world("robosub_2019")
    buoy = w.object("buoy_1")
    n = np.array([math.cos(buoy.yaw), math.sin(buoy.yaw)])
    along = np.array([-n[1], n[0]])
    c = buoy.position[:2]
    t, eta = track(c + 1.0 * n - 3 * along, c + 1.0 * n + 3 * along, n=601)
    a = approaches(w, t, eta)["buoy_1"]
    assert a.distance == pytest.approx(1.0 - 0.025 - 0.36, abs=0.015)
    assert not a.touched and not a.collision and a.reached_at is None


def test_driving_into_the_buoy_is_a_touch_and_into_a_leg_a_collision():
    w = load_world("robosub_2019")
    buoy = w.object("buoy_1")
    n = np.array([math.cos(buoy.yaw), math.sin(buoy.yaw)])
    c = buoy.position[:2]
    t, eta = track(c + 3.0 * n, c + 0.2 * n)
    a = approaches(w, t, eta)["buoy_1"]
    assert a.touched and not a.collision and a.distance == 0.0
    # the first contact: when the rim reaches the face, 0.36 + 0.025 m from the buoy's centre
    k = int(np.argmin(np.abs(np.linalg.norm(eta[:, :2] - c, axis=1) - (0.36 + 0.025
                                                                        + CONTACT_TOLERANCE_M))))
    assert a.reached_at == pytest.approx(t[k], abs=2 * (t[1] - t[0]))
    leg = w.object("gate").refs[0]
    t, eta = track(leg[:2] + [-3.0, 0.0], leg[:2] + [3.0, 0.0])
    g = approaches(w, t, eta)["gate"]
    assert g.collision and not g.touched


def test_closest_approach_to_an_obstacle_is_exact():
    """A vehicle waiting where the diver of layout A passes: the distance to a sphere is the
    distance of its centre to the hull less its radius, at the diver's closest time."""
    w = load_world("robosub_2019")
    ob = w.obstacles[0]
    t = np.linspace(0.0, 60.0, 3001)
    stop = np.array([6.5, 0.5, 1.5])
    eta = np.tile(np.r_[stop, 0.0, 0.0, 0.0], (len(t), 1))
    a = approaches(w, t, eta)[ob.name]
    centres = ob.state(t)[:, :3]
    q = centres - stop
    d = np.hypot(np.maximum(np.hypot(q[:, 0], q[:, 1]) - 0.28, 0.0), q[:, 2]) - 0.08 - ob.radius
    assert a.distance == pytest.approx(max(d.min(), 0.0), abs=1e-12)
    assert a.t == pytest.approx(t[np.argmin(d)])
    assert 0.1 < d.min() < 1.0                    # close, but not in contact
    assert a.cls == "obstacle" and not a.collision and a.reached_at is None


def test_display_items_cover_every_object_and_the_basin(world):
    check_display_items(world)


def test_load_hull_and_world_agree_on_frames():
    h = load_hull()
    w = load_world("robosub_2019")
    # at the launch point at 1.5 m the hull is clear of every object
    t = np.array([0.0])
    eta = np.array([[0.0, 0.0, 1.5, 0.0, 0.0, 0.0]])
    for a in hull_clearances(w, h, t, eta):
        assert a.distance > 0.5, a
