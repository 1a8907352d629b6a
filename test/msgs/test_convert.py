"""vortex_msgs_py.convert: every codec against rclpy's own (de)serialisation and the model's
rotation matrix; every decoder rejects malformed input with a MessageError."""
import math

import numpy as np
import pytest
from geometry_msgs.msg import PoseStamped, WrenchStamped
from nav_msgs.msg import Odometry, Path
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String

from vortex_msgs_py import cdr as R
from vortex_msgs_py import convert as V
from vortex_msgs_py import contract as C
from vortex_msgs_py.contract import FRAME_BODY, FRAME_WORLD
from vortex_common.model import rotation_matrix

rng = np.random.default_rng(7)


def quat_to_matrix(x, y, z, w):
    """Rotation matrix of a unit quaternion (the textbook formula, independent of convert.py)."""
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


@pytest.mark.parametrize("k", range(50))
def test_quaternion_is_the_rotation_of_4_4(k):
    phi, psi = rng.uniform(-math.pi, math.pi, 2)
    theta = rng.uniform(-1.5, 1.5)
    q = V.quaternion_from_euler(phi, theta, psi)
    np.testing.assert_allclose(np.linalg.norm(q), 1.0, atol=1e-15)
    np.testing.assert_allclose(quat_to_matrix(*q), rotation_matrix(phi, theta, psi), atol=1e-14)
    np.testing.assert_allclose(V.euler_from_quaternion(*q), (phi, theta, psi), atol=1e-9)


def random_state():
    eta = np.concatenate([rng.normal(0, 10, 3), rng.uniform(-1, 1, 2), rng.uniform(-3, 3, 1)])
    return eta, rng.normal(0, 1, 6)


def test_odometry_round_trip_and_frames():
    eta, nu = random_state()
    m = V.odometry_msg(12_345_678_901, eta, nu)
    assert (m.header.frame_id, m.child_frame_id) == (FRAME_WORLD, FRAME_BODY)
    back = V.odometry_from_msg(deserialize_message(serialize_message(m), Odometry))
    assert back.t_ns == 12_345_678_901
    np.testing.assert_allclose(back.eta, eta, atol=1e-12)
    np.testing.assert_array_equal(back.nu, nu)


def test_odometry_encoder_equals_rclpy_and_cdr_decoder_equals_msg_decoder():
    enc = R.OdometryEncoder()
    for _ in range(20):
        eta, nu = random_state()
        t = int(rng.integers(0, 10**12))
        fast = enc.encode(t, eta, nu)
        assert deserialize_message(fast, Odometry) == V.odometry_msg(t, eta, nu)
        slow = serialize_message(V.odometry_msg(t, eta, nu))
        a, b = R.odometry_from_cdr(slow), V.odometry_from_msg(V.odometry_msg(t, eta, nu))
        assert a.t_ns == b.t_ns == t
        np.testing.assert_array_equal(a.eta, b.eta)
        np.testing.assert_array_equal(a.nu, b.nu)


@pytest.mark.parametrize("spoil", ["nan", "inf", "frame", "quaternion", "truncated"])
def test_odometry_decoders_reject(spoil):
    m = V.odometry_msg(1, np.zeros(6), np.zeros(6))
    if spoil == "nan":
        m.pose.pose.position.x = math.nan
    elif spoil == "inf":
        m.twist.twist.angular.z = math.inf
    elif spoil == "frame":
        m.header.frame_id = "map"
    elif spoil == "quaternion":
        m.pose.pose.orientation.w = 0.5
    data = serialize_message(m)
    if spoil == "truncated":
        data = data[:60]
    else:
        with pytest.raises(V.MessageError):
            V.odometry_from_msg(m)
    with pytest.raises(V.MessageError):
        R.odometry_from_cdr(data)


def test_reference_codecs():
    vals = rng.normal(0, 3, len(V.REFERENCE_NAMES))
    fast = R.reference_encoder().encode(987_654_321, vals)
    assert deserialize_message(fast, JointState) == V.reference_msg(987_654_321, vals)
    for data in (fast, serialize_message(V.reference_msg(987_654_321, vals))):
        t, v = R.reference_from_cdr(data)
        assert t == 987_654_321
        np.testing.assert_array_equal(v, vals)
    t, v = V.reference_from_msg(V.reference_msg(5, vals))
    np.testing.assert_array_equal(v, vals)
    assert V.reference_index("s") == V.REFERENCE_NAMES.index("s")


def test_the_reference_is_the_guidances_alone():
    """17 entries, the guidance's (any guidance can publish it); a value beyond the bounds or
    NaN is refused."""
    assert len(V.REFERENCE_NAMES) == 17 and V.REFERENCE_NAMES[-1] == "omega"
    vals = np.zeros(len(V.REFERENCE_NAMES))
    for k, bad in ((V.reference_index("x_d"), 2e9), (V.reference_index("omega"), math.nan)):
        spoilt = vals.copy()
        spoilt[k] = bad
        for decode in (lambda: R.reference_from_cdr(R.reference_encoder().encode(5, spoilt)),
                       lambda: V.reference_from_msg(V.reference_msg(5, spoilt))):
            with pytest.raises(V.MessageError, match="reference"):
                decode()


def test_a_reference_of_a_stop_15_bag_is_read_only_when_asked():
    """A bag of stop 15's runs has the odometry after the 17 guidance entries: the bag readers
    take it (``legacy``: the state dropped), the controller does not."""
    m = V.reference_msg(5, np.zeros(len(V.REFERENCE_NAMES)))
    old = np.arange(len(V.REFERENCE_WITH_STATE_NAMES), dtype=float)
    m.name, m.position = list(V.REFERENCE_WITH_STATE_NAMES), list(old)
    data = serialize_message(m)
    with pytest.raises(V.MessageError, match="names do not match"):
        R.reference_from_cdr(data)
    t, v = R.reference_from_cdr(data, legacy=True)
    assert t == 5
    np.testing.assert_array_equal(v, old[:len(V.REFERENCE_NAMES)])
    for broken in (data[:40], data[:len(data) - 30]):           # refused, whatever the path
        with pytest.raises(V.MessageError, match="reference"):
            R.reference_from_cdr(broken, legacy=True)


@pytest.mark.parametrize("spoil", ["name", "count", "nan", "frame", "truncated"])
def test_reference_decoders_reject(spoil):
    m = V.reference_msg(5, np.ones(len(V.REFERENCE_NAMES)))
    if spoil == "name":
        m.name[4] = "y_d_t"
    elif spoil == "count":
        m.position = m.position[:-1]
    elif spoil == "nan":
        m.position[3] = math.nan
    elif spoil == "frame":
        m.header.frame_id = "base_link"
    data = serialize_message(m)
    if spoil == "truncated":
        data = data[:-20]
    for decode in ([R.reference_from_cdr] + ([] if spoil in ("truncated", "frame") else
                                             [lambda d: V.reference_from_msg(deserialize_message(d, JointState))])):
        with pytest.raises(V.MessageError):
            decode(data)


def test_wrench_and_forces_codecs():
    tau = rng.normal(0, 10, 6)
    fast = R.wrench_encoder().encode(42, tau)
    assert deserialize_message(fast, WrenchStamped) == V.wrench_msg(42, tau)
    t, back = R.wrench_from_cdr(serialize_message(V.wrench_msg(42, tau)))
    assert t == 42
    np.testing.assert_array_equal(back, tau)
    f = rng.uniform(-29, 34, 8)
    fast = R.forces_encoder(8).encode(0, f)
    assert deserialize_message(fast, Float64MultiArray) == V.forces_msg(f)
    np.testing.assert_array_equal(R.forces_from_cdr(serialize_message(V.forces_msg(f)), 8), f)
    np.testing.assert_array_equal(V.forces_from_msg(V.forces_msg(f), 8), f)


def test_wrench_and_forces_decoders_reject():
    bad = V.wrench_msg(1, [0, 0, math.nan, 0, 0, 0])
    with pytest.raises(V.MessageError, match="NaN"):
        R.wrench_from_cdr(serialize_message(bad))
    with pytest.raises(V.MessageError, match="NaN"):
        V.wrench_from_msg(bad)
    other = V.wrench_msg(1, np.zeros(6))
    other.header.frame_id = "odom"
    with pytest.raises(V.MessageError, match="frame"):
        R.wrench_from_cdr(serialize_message(other))
    with pytest.raises(V.MessageError, match="expected 8"):
        R.forces_from_cdr(serialize_message(V.forces_msg(np.zeros(7))), 8)
    with pytest.raises(V.MessageError, match="NaN"):
        R.forces_from_cdr(serialize_message(V.forces_msg([0.0] * 7 + [math.inf])), 8)
    with pytest.raises(V.MessageError):
        R.forces_from_cdr(serialize_message(V.forces_msg(np.zeros(8)))[:30], 8)


def test_pose_and_control_state_encoders():
    fast = R.reference_pose_encoder()(7, 1.0, -2.0, 3.0, 2.5)
    assert deserialize_message(fast, PoseStamped) == V.reference_pose_msg(7, 1.0, -2.0, 3.0, 2.5)
    vals = rng.normal(size=len(V.CONTROL_STATE_NAMES))
    fast = R.control_state_encoder().encode(9, vals)
    assert deserialize_message(fast, JointState) == V.control_state_msg(9, vals)


def test_waypoints():
    wp = np.array([[0.0, 0.0], [5.0, 1.0], [9.0, -2.0]])
    m = deserialize_message(serialize_message(V.path_msg(3, wp, 1.5)), Path)
    back, depth = V.waypoints_from_msg(m)
    np.testing.assert_array_equal(back, wp)
    assert depth == 1.5
    for bad, match in ((np.array([[0.0, 0.0], [0.0, 0.0]]), "duplicate"),
                       (np.array([[0.0, 0.0], [math.nan, 1.0]]), "NaN"),
                       (np.array([[0.0, 0.0]]), "at least 2")):
        with pytest.raises(V.MessageError, match=match):
            V.waypoints_from_msg(V.path_msg(0, bad, 1.0))


def test_segments_round_trip():
    seg = V.PathSegments(3, 0.35, 1.2, rng.normal(size=(4, 2)), rng.normal(size=(3, 8, 2)))
    back = V.segments_from_msg(deserialize_message(serialize_message(V.segments_msg(seg)),
                                                   Float64MultiArray))
    assert (back.generation, back.lam, back.depth) == (3, 0.35, 1.2)
    np.testing.assert_array_equal(back.waypoints, seg.waypoints)
    np.testing.assert_array_equal(back.coefficients, seg.coefficients)
    m = V.segments_msg(seg)
    m.data = m.data[:-1]
    with pytest.raises(V.MessageError, match="do not fit"):
        V.segments_from_msg(m)


def test_modes():
    for mode in ("MANEUVER", "DP", "RISK_DP"):
        assert V.mode_from_msg(V.mode_msg(mode)) == mode
    with pytest.raises(V.MessageError, match="not one of"):
        V.mode_from_msg(String(data="PANIC"))


def test_time():
    for t in (0, 1, 999_999_999, 1_000_000_000, 123_456_789_012_345):
        assert V.stamp_ns(V.time_msg(t)) == t


def test_every_encoder_output_decodes_in_rosbags():
    """rosbags (the independent reader of the bags) refuses more than 3 trailing bytes: rclpy's
    own JointState with empty velocity/effort has 8, the encoders none."""
    from rosbags.typesys import Stores, get_typestore
    ts = get_typestore(Stores.ROS2_JAZZY)
    vals = rng.normal(size=len(V.REFERENCE_NAMES))
    ref = ts.deserialize_cdr(R.reference_encoder().encode(3, vals), "sensor_msgs/msg/JointState")
    np.testing.assert_array_equal(ref.position, vals)
    assert list(ref.name) == list(V.REFERENCE_NAMES)
    st = ts.deserialize_cdr(R.control_state_encoder().encode(3, np.arange(12.0)),
                            "sensor_msgs/msg/JointState")
    np.testing.assert_array_equal(st.position, np.arange(12.0))
    w = ts.deserialize_cdr(R.wrench_encoder().encode(3, np.arange(6.0)), "geometry_msgs/msg/WrenchStamped")
    assert (w.wrench.force.x, w.wrench.torque.z) == (0.0, 5.0)
    f = ts.deserialize_cdr(R.forces_encoder(8).encode(0, np.arange(8.0)), "std_msgs/msg/Float64MultiArray")
    np.testing.assert_array_equal(f.data, np.arange(8.0))
    o = ts.deserialize_cdr(R.OdometryEncoder().encode(3, [1, 2, 3, 0, 0, 0], np.arange(6.0)),
                           "nav_msgs/msg/Odometry")
    assert o.pose.pose.position.z == 3.0 and o.twist.twist.angular.z == 5.0
    p = ts.deserialize_cdr(R.reference_pose_encoder()(3, 1.0, 2.0, 3.0, 0.0), "geometry_msgs/msg/PoseStamped")
    assert p.pose.orientation.w == 1.0
    assert len(R.exact_serialize(V.reference_msg(0, vals))) == len(serialize_message(V.reference_msg(0, vals))) - 8


# ----------------------------------------------------------------------------- thruster health
def test_health_round_trip_through_rclpy_and_rosbags():
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from rosbags.typesys import Stores, get_typestore
    factors = [1.0, 0.5, 1.0, 0.0, 1.0, 1.0, 0.25, 1.0]
    reasons = [""] * 8
    reasons[3] = "failed: detected at 20.10 s"
    m = V.health_msg(20_100_000_000, "thrust_allocator", factors, reasons)
    assert [s.level for s in m.status] == [DiagnosticStatus.OK, DiagnosticStatus.WARN,
                                          DiagnosticStatus.OK, DiagnosticStatus.ERROR,
                                          DiagnosticStatus.OK, DiagnosticStatus.OK,
                                          DiagnosticStatus.WARN, DiagnosticStatus.OK]
    assert m.status[3].name == "thrust_allocator: thruster 3"
    assert m.status[3].message == "failed: detected at 20.10 s"
    assert m.status[1].message == "derated to 50 %"
    data = serialize_message(m)
    source, t, back = V.health_from_msg(deserialize_message(data, DiagnosticArray), 8)
    assert (source, t) == ("thrust_allocator", 20_100_000_000)
    np.testing.assert_array_equal(back, factors)
    # an independent reader decodes it too
    ts = get_typestore(Stores.ROS2_JAZZY)
    msg = ts.deserialize_cdr(data, "diagnostic_msgs/msg/DiagnosticArray")
    assert [kv.value for st in msg.status for kv in st.values] == [repr(f) for f in factors]




@pytest.mark.parametrize("mutate, match", [
    (lambda m: m.status.pop(), "expected 3 statuses"),
    (lambda m: setattr(m.status[1], "name", "simulator: motor 1"), "is not '<source>: thruster"),
    (lambda m: setattr(m.status[1], "name", "other: thruster 1"), "mixes sources"),
    (lambda m: setattr(m.status[1], "name", "simulator: thruster 0"), "given twice"),
    (lambda m: setattr(m.status[1], "name", "simulator: thruster 7"), "out of range"),
    (lambda m: setattr(m.status[0].values[0], "value", "nan"), r"must be in \[0, 1\]"),
    (lambda m: setattr(m.status[0].values[0], "value", "1.5"), r"must be in \[0, 1\]"),
    (lambda m: setattr(m.status[0].values[0], "value", "ok"), "no numeric 'factor'"),
    (lambda m: setattr(m.status[0], "values", []), "no numeric 'factor'"),
    (lambda m: setattr(m.status[2], "level", m.status[0].level), "does not match factor"),
])
def test_malformed_health_reports_are_refused(mutate, match):
    m = V.health_msg(0, "simulator", [1.0, 1.0, 0.0])
    mutate(m)
    with pytest.raises(V.MessageError, match=match):
        V.health_from_msg(m, 3)


@pytest.mark.parametrize("args, match", [
    (("", [1.0]), "source must be a name"), (("a: b", [1.0]), "source must be a name"),
    (("sim", [1.5]), r"must be in \[0, 1\]"),
])
def test_health_msg_checks_its_input(args, match):
    with pytest.raises(V.MessageError, match=match):
        V.health_msg(0, *args)


@pytest.mark.parametrize("frames", [C.Frames("map", "manta/base_link"), C.Frames("w", "b"),
                                    C.Frames("a_longer_world_frame_name", "x")])
def test_codecs_with_a_site_s_frames_equal_rclpy_and_refuse_the_defaults(frames):
    """Frames are parameters (world_frame, body_frame): every fast codec, with other frame ids
    (other lengths, so other CDR alignments), still equals rclpy's own serialisation, decodes
    what it encodes, and refuses the contract's default frames."""
    eta, nu = random_state()
    t = 7 * 10**9 + 3
    fast = R.OdometryEncoder(frames).encode(t, eta, nu)
    assert deserialize_message(fast, Odometry) == V.odometry_msg(t, eta, nu, frames=frames)
    got = R.odometry_from_cdr(serialize_message(V.odometry_msg(t, eta, nu, frames=frames)),
                              frames=frames)
    np.testing.assert_allclose(got.eta, eta, atol=1e-12)
    np.testing.assert_array_equal(R.odometry_from_cdr(fast, frames=frames).nu, nu)
    ref = rng.normal(size=len(V.REFERENCE_NAMES))
    fast = R.reference_encoder(frames).encode(t, ref)
    assert deserialize_message(fast, JointState) == V.reference_msg(t, ref, frames=frames)
    np.testing.assert_array_equal(R.reference_from_cdr(fast, frames=frames)[1], ref)
    tau = rng.normal(size=6)
    fast = R.wrench_encoder(frames).encode(t, tau)
    assert deserialize_message(fast, WrenchStamped) == V.wrench_msg(t, tau, frames=frames)
    np.testing.assert_array_equal(R.wrench_from_cdr(fast, frames=frames)[1], tau)
    pose = R.reference_pose_encoder(frames)(t, 1.0, 2.0, 3.0, 0.5)
    assert deserialize_message(pose, PoseStamped).header.frame_id == frames.world
    wp = np.array([[0.0, 0.0], [5.0, 1.0]])
    V.waypoints_from_msg(V.path_msg(t, wp, 1.0, frames=frames), frames=frames)
    for wrong in (lambda: R.odometry_from_cdr(serialize_message(V.odometry_msg(t, eta, nu)),
                                              frames=frames),
                  lambda: R.reference_from_cdr(R.reference_encoder().encode(t, ref),
                                               frames=frames),
                  lambda: R.wrench_from_cdr(R.wrench_encoder().encode(t, tau), frames=frames),
                  lambda: V.waypoints_from_msg(V.path_msg(t, wp, 1.0), frames=frames),
                  lambda: V.setpoint_from_msg(V.setpoint_msg(t, 0.0, 0.0, 0.0, 1.0),
                                              frames=frames),
                  lambda: V.pose_array_from_msg(V.pose_array_msg(t, np.zeros((1, 4))),
                                                frames=frames),
                  lambda: V.bearing_from_msg(V.bearing_msg(t, [1.0, 0.0, 0.0], 25000.0),
                                             frames=frames)):
        with pytest.raises(V.MessageError, match="frame"):
            wrong()


def test_a_pinger_bearing_says_whose_it_is_and_older_bearings_still_read():
    from geometry_msgs.msg import Vector3Stamped
    t = 12_300_000_000
    m = V.bearing_msg(t, [0.6, 0.8, 0.0], 30000.0)
    got_t, b, f = V.bearing_from_msg(m)
    assert (got_t, f) == (t, 30000.0)
    np.testing.assert_array_equal(b, [0.6, 0.8, 0.0])
    old = Vector3Stamped()                      # the layout of bags recorded before
    old.header.frame_id = "base_link"
    old.vector.x = 1.0
    assert V.bearing_from_msg(old)[2] is None   # it did not say whose it was
    for bad, why in ((V.bearing_msg(t, [0.6, 0.8, 0.0], -1.0), "frequency"),
                     (V.bearing_msg(t, [0.6, 0.8, 0.0], math.nan), "frequency"),
                     (V.bearing_msg(t, [2.0, 0.0, 0.0], 25000.0), "unit vector")):
        with pytest.raises(V.MessageError, match=why):
            V.bearing_from_msg(bad)
    renamed = V.bearing_msg(t, [1.0, 0.0, 0.0], 25000.0)
    renamed.name = ["a", "b", "c", "d"]
    with pytest.raises(V.MessageError, match="entries"):
        V.bearing_from_msg(renamed)


def test_the_world_model_message_round_trip():
    from vortex_supervisor.world_model import WorldModel
    wm = WorldModel()
    for k in range(4):
        wm.update(0.1 * k, np.array([0.0, 0.0, 1.5, 0.0, 0.0, 0.0]),
                  {"buoy": [np.array([[3.0, 0.5, 1.5, 0.0]])]})
    got = V.world_model_from_msg(V.world_model_msg(0, wm))
    (cls, tid, p, sigma, confirmed), = got
    assert (cls, tid, confirmed) == ("buoy", wm.confirmed("buoy")[0].id, True)
    np.testing.assert_allclose(p, [3.0, 0.5, 1.5])
    assert sigma == pytest.approx(math.sqrt(wm.confirmed("buoy")[0].variance()))


def test_the_reference_and_control_state_codecs_fill_each_entry_by_name():
    # oracle: each entry name says which field and component it holds
    rng = np.random.default_rng(3)
    ref = V.Reference(eta_d=rng.normal(size=3), eta_d_s=rng.normal(size=3),
                      eta_d_s2=rng.normal(size=3), v_s=0.1, v_s_s=0.2, v_s_t=0.3, s_dot=0.4,
                      z_d=1.5, s=2.5, u_d=0.45, omega=-0.01)
    by_name = dict(zip(V.REFERENCE_NAMES, ref.values()))
    for k, axis in enumerate(("x", "y", "psi")):
        assert by_name[f"{axis}_d"] == ref.eta_d[k]
        assert by_name[f"{axis}_d_s"] == ref.eta_d_s[k]
        assert by_name[f"{axis}_d_s2"] == ref.eta_d_s2[k]
    for name in ("v_s", "v_s_s", "v_s_t", "s_dot", "z_d", "s", "u_d", "omega"):
        assert by_name[name] == getattr(ref, name)
    t_ns, values = R.reference_from_cdr(R.reference_encoder().encode(7, ref.values()))
    back = V.Reference.from_values(values)
    assert t_ns == 7 and back.values() == ref.values()
    st = V.ControlState(z1=np.array([1.0, 2, 3]), z2=np.array([4.0, 5, 6]),
                        xi=np.array([7.0, 8, 9]), zd=(10.0, 11.0, 12.0))
    by_name = dict(zip(V.CONTROL_STATE_NAMES, st.values()))
    assert (by_name["z1_psi"], by_name["z2_u"], by_name["xi_y"], by_name["z_d_dot"]) == (3, 4, 8, 11)
    assert V.ControlState.from_values(np.array(st.values())).values() == st.values()


@pytest.mark.parametrize("state, hold, aborting, text", [
    ("EnterGate/FollowPath", "odometry_stale", "",
     "EnterGate/FollowPath (holding: odometry_stale)"),
    ("EnterGate/FollowPath", "", "", "EnterGate/FollowPath"),
    ("Aborting/Hold", "", "odometry_stale: no odometry for 11.1 s (held 10 s)",
     "Aborting/Hold (aborting: odometry_stale: no odometry for 11.1 s (held 10 s))"),
    # a reason of its own in parentheses is not a hold
    ("MissionFailed: odometry_stale: no odometry for 11.1 s (held 10 s)", "", "",
     "MissionFailed: odometry_stale: no odometry for 11.1 s (held 10 s)")])
def test_a_mission_state_says_a_hold_or_an_abort_and_reads_back(state, hold, aborting, text):
    msg = V.mission_state_msg(state, hold, aborting)
    assert msg.data == text
    assert V.mission_state_parts(V.mission_state_from_msg(msg)) == (state, hold, aborting)
