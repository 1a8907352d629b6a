"""The nodes one at a time, in-process, fed by a test node: bad input on every topic is rejected
(counted, logged at most once a second per kind), nothing crashes and good input still gets
through; the allocator's watchdog; parameters refused with a reason."""
from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter

from rosutil import released
from vortex_common.control_modes import ControlMode
from vortex_control.controller_node import ControllerNode
from vortex_control.thrust_allocator_node import ThrustAllocatorNode
from vortex_control.thruster_interface_node import ThrusterInterfaceNode
from vortex_guidance.guidance_node import GuidanceNode
from vortex_guidance.path_generator_node import PathGeneratorNode
from vortex_msgs_py import contract as C
from vortex_msgs_py import cdr as R
from vortex_msgs_py import convert as V
from vortex_sim.simulator_node import SimulatorNode

BIN = Path(sys.executable).parent
NS = 1_000_000_000
SIM_TIME = [Parameter("use_sim_time", value=True), *released()]
#: The chain nodes with the lockstep's exact pairing: every message of a burst is taken (with
#: the robot's newest pairing a burst is one message, the newest).
EXACT = SIM_TIME + [Parameter("pairing", value="exact")]
WAYPOINTS = np.array([[0.0, 0.0], [4.0, 1.0], [8.0, 0.0]])


class Feeder(Node):
    """Publishes on every contract topic and keeps what it hears on the outputs."""

    def __init__(self, context) -> None:
        super().__init__("feeder", context=context)
        self.pub = {t.name: self.create_publisher(t.msg_type, t.name, t.qos) for t in C.TOPICS}
        self.got: dict[str, list] = {t.name: [] for t in C.TOPICS}
        self.got_at: dict[str, list] = {t.name: [] for t in C.TOPICS}   # sim time [ns] when heard
        self.t_ns = 0
        for t in (C.SEGMENTS, C.PATH, C.REFERENCE, C.REFERENCE_POSE, C.WRENCH, C.FORCES,
                  C.ODOMETRY, C.HEALTH, C.PWM):
            self.create_subscription(t.msg_type, t.name, self._keeper(t.name), C.reader_qos(t))

    def _keeper(self, name):
        def keep(msg):
            self.got[name].append(msg)
            self.got_at[name].append(self.t_ns)
        return keep

    def send(self, topic: C.Topic, msg) -> None:
        self.pub[topic.name].publish(msg)

    def clock(self, t_ns: int) -> None:
        self.t_ns = t_ns
        self.send(C.CLOCK, V.clock_msg(t_ns))

    def odometry(self, t_ns: int, eta=(0.0, 0.0, 1.0, 0.0, 0.0, 0.2), nu=(0.0,) * 6) -> None:
        self.send(C.ODOMETRY, V.odometry_msg(t_ns, eta, nu))


def matched(ros, feeder, topic, n=1) -> bool:
    return ros.spin_until(lambda: feeder.pub[topic.name].get_subscription_count() >= n, 10.0)


def clock_reaches(ros, node, t_ns) -> bool:
    return ros.spin_until(lambda: node.get_clock().now().nanoseconds >= t_ns, 5.0)


# ----------------------------------------------------------------------------- path generator
def test_path_generator_rejects_bad_waypoints_and_keeps_its_path(ros):
    gen = ros.add(PathGeneratorNode(context=ros.context))
    feed = ros.add(Feeder(ros.context))
    assert matched(ros, feed, C.WAYPOINTS)
    feed.send(C.WAYPOINTS, V.path_msg(0, WAYPOINTS, 1.0))
    assert ros.spin_until(lambda: len(feed.got[C.SEGMENTS.name]) == 1)
    first = V.segments_from_msg(feed.got[C.SEGMENTS.name][0])
    assert first.generation == 1 and first.coefficients.shape == (2, 8, 2)
    assert first.depth == 1.0
    bad = [np.array([[0.0, 0.0], [4.0, 1.0], [4.0, 1.0]]),          # duplicate
           np.array([[0.0, 0.0], [4.0, math.nan], [8.0, 0.0]]),       # non-finite
           np.array([[0.0, 0.0], [4.0, math.inf], [8.0, 0.0]]),
           np.array([[0.0, 0.0], [4.0, 0.0], [0.0, 0.0]])]            # exact reversal
    for wp in bad:
        feed.send(C.WAYPOINTS, V.path_msg(0, wp, 1.0))
        ros.spin_for(0.2)
    assert gen.rejected["waypoints"] == len(bad)
    assert len(feed.got[C.SEGMENTS.name]) == 1                         # nothing published
    np.testing.assert_array_equal(gen.waypoints, WAYPOINTS)            # old path kept
    # The list grows: the path grows with the same generation, the old segments unchanged.
    longer = np.vstack([WAYPOINTS, [[12.0, 2.0]]])
    feed.send(C.WAYPOINTS, V.path_msg(0, longer, 1.0))
    assert ros.spin_until(lambda: len(feed.got[C.SEGMENTS.name]) == 2)
    grown = V.segments_from_msg(feed.got[C.SEGMENTS.name][1])
    assert grown.generation == 1 and grown.coefficients.shape == (3, 8, 2)
    np.testing.assert_array_equal(grown.coefficients[:2], first.coefficients)
    # Sampled display path: starts and ends at the waypoints, in odom.
    path = feed.got[C.PATH.name] if feed.got[C.PATH.name] else None
    assert ros.spin_until(lambda: len(feed.got[C.PATH.name]) == 2)
    path = feed.got[C.PATH.name][-1]
    assert path.header.frame_id == C.FRAME_WORLD
    p0, p1 = path.poses[0].pose.position, path.poses[-1].pose.position
    np.testing.assert_allclose([p0.x, p0.y, p1.x, p1.y], [0.0, 0.0, 12.0, 2.0], atol=1e-9)


# ----------------------------------------------------------------------------- guidance
@pytest.fixture
def guidance_graph(ros):
    gen = ros.add(PathGeneratorNode(context=ros.context, parameter_overrides=SIM_TIME))
    gd = ros.add(GuidanceNode(context=ros.context, parameter_overrides=EXACT))
    feed = ros.add(Feeder(ros.context))
    assert matched(ros, feed, C.ODOMETRY) and matched(ros, feed, C.CLOCK, 2)
    feed.clock(10 * NS)
    feed.send(C.WAYPOINTS, V.path_msg(0, WAYPOINTS, 1.0))
    feed.send(C.CONTROL_MODE, V.mode_msg(ControlMode.MANEUVER))
    assert ros.spin_until(lambda: gd.guidance.path is not None and gd.mode == ControlMode.MANEUVER)
    assert clock_reaches(ros, gd, 10 * NS)
    return gen, gd, feed


def test_guidance_rejects_bad_odometry_and_answers_good(ros, guidance_graph, capfd):
    _, gd, feed = guidance_graph
    bad = [((math.nan, 0.0, 1.0, 0.0, 0.0, 0.0), 10 * NS),
           ((0.0, math.inf, 1.0, 0.0, 0.0, 0.0), 10 * NS),
           ((0.0, 0.0, 1.0, 0.0, 0.0, 0.0), 5 * NS)]          # stale: 5 s old
    for eta, t in bad:
        feed.odometry(t, eta)
    assert ros.spin_until(lambda: gd.rejected["odometry"] == 3)
    feed.odometry(10 * NS)
    assert ros.spin_until(lambda: len(feed.got[C.REFERENCE.name]) == 1)
    t, values = V.reference_from_msg(feed.got[C.REFERENCE.name][0])
    assert t == 10 * NS and values[V.reference_index("z_d")] == 1.0
    # A flood of bad odometry: every message counted, a warning at most once a second.
    for _ in range(50):
        feed.odometry(10 * NS + 1, (math.nan,) * 6)
    assert ros.spin_until(lambda: gd.rejected["odometry"] == 53)
    feed.odometry(10 * NS + 20_000_000)                                  # still alive
    assert ros.spin_until(lambda: len(feed.got[C.REFERENCE.name]) == 2)
    err = capfd.readouterr().err
    warnings = [ln for ln in err.splitlines() if "rejected odometry" in ln]
    assert 1 <= len(warnings) <= 3, warnings
    assert any("stale" in ln for ln in warnings) or any("NaN" in ln for ln in warnings)


def test_each_odometry_gets_a_reference_and_the_display_pose_comes_at_10_hz(ros,
                                                                           guidance_graph):
    """Each odometry is answered by a reference of the guidance's entries alone, stamped with
    it (the controller pairs them); the display pose comes with the first reference of each
    0.1 s (reference_pose_period_s) and is the reference's eta_d."""
    _, gd, feed = guidance_graph
    eta, nu = (0.1, -0.05, 1.2, 0.01, -0.02, 0.2), (0.3, 0.01, -0.02, 0.0, 0.01, 0.05)
    for k in range(12):                                  # 10.00 .. 10.22 s, 20 ms apart
        feed.odometry(10 * NS + k * 20_000_000, eta, nu)
        assert ros.spin_until(lambda: len(feed.got[C.REFERENCE.name]) == k + 1)
    refs = [V.reference_from_msg(m) for m in feed.got[C.REFERENCE.name]]
    assert [t for t, _ in refs] == [10 * NS + k * 20_000_000 for k in range(12)]
    assert all(len(v) == len(V.REFERENCE_NAMES) == 17 for _, v in refs)
    ros.spin_for(0.1)
    poses = feed.got[C.REFERENCE_POSE.name]
    stamps = [p.header.stamp.sec * NS + p.header.stamp.nanosec for p in poses]
    assert stamps == [10 * NS, 10 * NS + 100_000_000, 10 * NS + 200_000_000], stamps
    by_stamp = dict(refs)
    for p, t in zip(poses, stamps):
        v = by_stamp[t]
        assert (p.pose.position.x, p.pose.position.y) == (v[V.reference_index("x_d")],
                                                          v[V.reference_index("y_d")])


def test_guidance_rejects_old_odometry_and_answers_a_resent_one_again(ros, guidance_graph):
    _, gd, feed = guidance_graph
    feed.odometry(10 * NS)
    assert ros.spin_until(lambda: len(feed.got[C.REFERENCE.name]) == 1)
    s0 = gd.guidance.s
    feed.odometry(10 * NS)                 # the same stamp again: the same answer again
    assert ros.spin_until(lambda: len(feed.got[C.REFERENCE.name]) == 2)
    assert feed.got[C.REFERENCE.name][1] == feed.got[C.REFERENCE.name][0]
    assert gd.guidance.s == s0             # nothing integrated
    feed.odometry(10 * NS - 20_000_000)    # older: rejected
    assert ros.spin_until(lambda: gd.rejected["odometry"] == 1)
    ros.spin_for(0.2)
    assert len(feed.got[C.REFERENCE.name]) == 2


def test_guidance_in_dp_stops_smoothly_then_holds_the_path_variable(ros, guidance_graph):
    """DP while the vehicle moves stops it as RISK_DP does (no jump in the speed reference),
    then holds: the path variable stands still and the velocity reference is zero."""
    _, gd, feed = guidance_graph
    dt = 20_000_000
    for k in range(10):
        feed.odometry(10 * NS + k * dt)
    assert ros.spin_until(lambda: len(feed.got[C.REFERENCE.name]) == 10)
    s_moving = V.reference_from_msg(feed.got[C.REFERENCE.name][-1])[1][V.reference_index("s")]
    assert s_moving > 0.0
    feed.send(C.CONTROL_MODE, V.mode_msg(ControlMode.DP))
    assert ros.spin_until(lambda: gd.mode == ControlMode.DP)
    n = 10 + int(5.0 / 0.02)                       # the stop ramp lasts 1.5 u/a_max at most
    for k in range(10, n):
        feed.odometry(10 * NS + k * dt)
        if k % 20 == 0:       # (odometry further ahead of the node clock than 0.5 s is refused)
            feed.clock(10 * NS + k * dt)
            assert ros.spin_until(lambda: len(feed.got[C.REFERENCE.name]) == k + 1), (
                len(feed.got[C.REFERENCE.name]), k, dict(gd.rejected))
    assert ros.spin_until(lambda: len(feed.got[C.REFERENCE.name]) == n)
    refs = [V.reference_from_msg(m)[1] for m in feed.got[C.REFERENCE.name]]
    u_d = np.array([r[V.reference_index("u_d")] for r in refs])
    assert np.max(np.abs(np.diff(u_d))) <= 0.2 * 0.02 * 1.05       # within a_max: no jump
    s = np.array([r[V.reference_index("s")] for r in refs[-20:]])
    np.testing.assert_array_equal(s, s[0])
    last = refs[-1]
    vel = [last[V.reference_index(k)] * last[V.reference_index("v_s")]
           for k in ("x_d_s", "y_d_s", "psi_d_s")]
    assert vel == [0.0, 0.0, 0.0]


def test_the_kill_switch_holds_the_guidance_reference_on_the_path_until_released(ros,
                                                                           guidance_graph):
    """Killed, the vehicle is not driven: the reference must wait for it, not run on along the
    path (after the release the controller would chase a reference metres ahead). It ramps
    down as in RISK_DP and stands still; released, it moves on along the same path."""
    from std_msgs.msg import Bool
    _, gd, feed = guidance_graph
    assert matched(ros, feed, C.KILL_SWITCH)
    dt = 20_000_000
    s_of = lambda m: V.reference_from_msg(m)[1][V.reference_index("s")]  # noqa: E731

    def steps(k0, k1):
        for k in range(k0, k1):
            feed.odometry(10 * NS + k * dt)
            if k % 20 == 0:
                feed.clock(10 * NS + k * dt)
                assert ros.spin_until(lambda: len(feed.got[C.REFERENCE.name]) == k + 1)
        assert ros.spin_until(lambda: len(feed.got[C.REFERENCE.name]) == k1)
        return [s_of(m) for m in feed.got[C.REFERENCE.name][k0:k1]]
    moving = steps(0, 10)
    assert moving[-1] > moving[0]
    feed.send(C.KILL_SWITCH, Bool(data=True))
    assert ros.spin_until(lambda: gd.operator.killed)
    held = steps(10, 10 + int(3.0 / 0.02))          # the ramp: u_max / risk_deceleration
    # stopped: no speed along the path any more (what is left is the update law (6.5) drawing
    # s towards the motionless vehicle: slowly, and back, never on)
    assert abs(held[-1] - held[-20]) < 1e-3 and held[-1] <= held[-20] + 1e-12
    assert max(held) - moving[-1] < 0.5              # it stopped within a short way
    feed.send(C.KILL_SWITCH, Bool(data=False))
    assert ros.spin_until(lambda: not gd.operator.killed)
    n = len(feed.got[C.REFERENCE.name])
    again = steps(n, n + 100)
    assert again[-1] > held[-1] and gd.mode == ControlMode.MANEUVER


# ----------------------------------------------------------------------------- controller
def test_controller_rejects_bad_input_and_pairs_by_stamp(ros):
    ctl = ros.add(ControllerNode(context=ros.context, parameter_overrides=EXACT))
    feed = ros.add(Feeder(ros.context))
    assert matched(ros, feed, C.ODOMETRY) and matched(ros, feed, C.REFERENCE)
    feed.clock(NS)
    assert clock_reaches(ros, ctl, NS)
    ref = np.zeros(len(V.REFERENCE_NAMES))
    ref[V.reference_index("x_d_s")] = 1.0
    ref[V.reference_index("z_d")] = 1.0
    feed.odometry(NS, (math.nan,) * 6)
    bad_ref = V.reference_msg(NS, ref)
    bad_ref.position[2] = math.inf
    feed.send(C.REFERENCE, bad_ref)
    renamed = V.reference_msg(NS, ref)
    renamed.name[0] = "north"
    feed.send(C.REFERENCE, renamed)
    assert ros.spin_until(lambda: ctl.rejected["odometry"] == 1 and ctl.rejected["reference"] == 2)
    assert not feed.got[C.WRENCH.name]
    # A reference for a stamp with no odometry yet waits; its odometry then completes the pair.
    feed.send(C.REFERENCE, V.reference_msg(NS, ref))
    ros.spin_for(0.2)
    assert not feed.got[C.WRENCH.name]
    feed.odometry(NS, (0.0, 0.0, 1.0, 0.0, 0.0, 0.0))
    assert ros.spin_until(lambda: len(feed.got[C.WRENCH.name]) == 1)
    t, tau = V.wrench_from_msg(feed.got[C.WRENCH.name][0])
    assert t == NS and np.all(np.isfinite(tau))


# ----------------------------------------------------------------------------- allocator
def test_the_watchdog_is_checked_on_every_clock_update(ros):
    """In simulation the allocator checks its watchdog on each update of its node clock (a jump
    callback of the clock, fed by the clock's own /clock subscription; no second /clock
    subscription): one check per /clock message, however fast they come, and a clock going
    back is checked too."""
    alloc = ros.add(ThrustAllocatorNode(context=ros.context, parameter_overrides=EXACT))
    feed = ros.add(Feeder(ros.context))
    assert matched(ros, feed, C.CLOCK)
    assert feed.pub[C.CLOCK.name].get_subscription_count() == 1       # the TimeSource's only
    checks: list[int] = []
    real = alloc.check_watchdog
    alloc.check_watchdog = lambda: (checks.append(alloc.now_ns()), real())[1]
    stamps = [NS + k * 20_000_000 for k in range(10)] + [NS // 2]
    for t in stamps:
        feed.clock(t)
        assert clock_reaches(ros, alloc, t) if t > NS // 2 else ros.spin_until(
            lambda: alloc.get_clock().now().nanoseconds == t)
        assert ros.spin_until(lambda: checks and checks[-1] == t), (checks[-3:], t)
    assert checks == stamps


def test_allocator_rejects_nan_wrench_and_watchdog_zeroes_thrust(ros):
    alloc = ros.add(ThrustAllocatorNode(context=ros.context, parameter_overrides=EXACT))
    feed = ros.add(Feeder(ros.context))
    assert matched(ros, feed, C.WRENCH) and matched(ros, feed, C.CLOCK)
    step = 20_000_000
    tau = [10.0, 0.0, 5.0, 0.0, 0.0, 1.0]
    t = NS
    for _ in range(25):                                  # 0.5 s of wrenches at 50 Hz
        feed.clock(t)
        assert clock_reaches(ros, alloc, t)
        feed.send(C.WRENCH, V.wrench_msg(t, tau))
        n = len(feed.got[C.FORCES.name])
        assert ros.spin_until(lambda: len(feed.got[C.FORCES.name]) == n + 1)
        t += step
    f = V.forces_from_msg(feed.got[C.FORCES.name][-1], 8)
    assert np.abs(f).max() > 1.0
    n = len(feed.got[C.FORCES.name])
    feed.send(C.WRENCH, V.wrench_msg(t - step, [0.0, math.nan, 0.0, 0.0, 0.0, 0.0]))
    other = V.wrench_msg(t - step, tau)
    other.header.frame_id = C.FRAME_WORLD
    feed.send(C.WRENCH, other)
    assert ros.spin_until(lambda: alloc.rejected["wrench"] == 2)
    assert alloc.rejected_stamp["wrench"] == 0          # refused for their values
    feed.send(C.WRENCH, V.wrench_msg(t - step - NS, tau))      # 1 s old: refused as stale
    assert ros.spin_until(lambda: alloc.rejected["wrench"] == 3)
    assert alloc.rejected_stamp["wrench"] == 1
    assert len(feed.got[C.FORCES.name]) == n            # nothing allocated for them
    t_last = t - step
    # The wrenches stop; the clock goes on. Zero thrust within 0.5 s of sim time.
    t_zero = None
    while t < t_last + 2 * NS:
        feed.clock(t)
        assert clock_reaches(ros, alloc, t)
        ros.spin_for(0.005)
        zeros = [at for m, at in zip(feed.got[C.FORCES.name][n:], feed.got_at[C.FORCES.name][n:])
                 if not np.any(V.forces_from_msg(m, 8))]
        if zeros:
            t_zero = zeros[0]
            break
        t += step
    assert t_zero is not None, "the watchdog never commanded zero thrust"
    assert t_zero - t_last <= 0.5 * NS, (t_zero - t_last) / NS
    assert alloc.holding and alloc.trips == 1
    # Wrenches come back: thrust again.
    feed.send(C.WRENCH, V.wrench_msg(t, tau))
    assert ros.spin_until(lambda: not alloc.holding)


def _allocate_steps(ros, feed, alloc, t, tau, steps, step=20_000_000):
    """``steps`` control periods: clock, one valid wrench, its answer; the time after them."""
    for _ in range(steps):
        feed.clock(t)
        assert clock_reaches(ros, alloc, t)
        n = len(feed.got[C.FORCES.name])
        feed.send(C.WRENCH, V.wrench_msg(t, tau))
        assert ros.spin_until(lambda: len(feed.got[C.FORCES.name]) == n + 1)
        t += step
    return t


def test_kill_switch_zeroes_thrust_at_once_and_holds_through_valid_wrenches(ros):
    """Kill switch on: zero forces at once (before the next control period's wrench: in the
    kill switch's callback), every valid wrench after it answered with zeros, until it is
    released; operation mode OFF does the same, MANUAL allocates (an operator's wrench) and
    an unknown mode value is taken as OFF."""
    from std_msgs.msg import Bool, UInt8
    alloc = ros.add(ThrustAllocatorNode(context=ros.context, parameter_overrides=EXACT))
    feed = ros.add(Feeder(ros.context))
    assert matched(ros, feed, C.WRENCH) and matched(ros, feed, C.KILL_SWITCH)
    assert matched(ros, feed, C.OPERATION_MODE) and matched(ros, feed, C.CLOCK)
    tau = [10.0, 0.0, 5.0, 0.0, 0.0, 1.0]
    forces = lambda: [V.forces_from_msg(m, 8) for m in feed.got[C.FORCES.name]]  # noqa: E731
    t = _allocate_steps(ros, feed, alloc, NS, tau, 5)
    assert np.abs(forces()[-1]).max() > 1.0
    n = len(feed.got[C.FORCES.name])
    feed.send(C.KILL_SWITCH, Bool(data=True))
    # zeros with no wrench and no clock in between: within one control period
    assert ros.spin_until(lambda: len(feed.got[C.FORCES.name]) > n, 2.0)
    assert not np.any(forces()[n]) and feed.got_at[C.FORCES.name][n] == t - 20_000_000
    t = _allocate_steps(ros, feed, alloc, t, tau, 10)        # valid wrenches: still zeros
    assert all(not np.any(f) for f in forces()[n:])
    assert alloc.rejected.total() == 0 and alloc.kill_events == 1
    feed.send(C.KILL_SWITCH, Bool(data=False))
    assert ros.spin_until(lambda: not alloc.operator.killed)
    t = _allocate_steps(ros, feed, alloc, t, tau, 1)
    np.testing.assert_allclose(forces()[-1], alloc.allocator.allocate(np.array(tau)).f,
                               atol=1e-12)                   # released: allocated again
    for mode, stops in ((C.OPERATION_OFF, True), (C.OPERATION_MANUAL, False), (7, True),
                        (C.OPERATION_AUTONOMOUS, False)):
        feed.send(C.OPERATION_MODE, UInt8(data=mode))
        assert ros.spin_until(lambda: alloc.operator.mode == (mode if mode != 7 else
                                                              C.OPERATION_OFF))
        t = _allocate_steps(ros, feed, alloc, t, tau, 2)
        assert (not np.any(forces()[-1])) is stops, mode
    assert alloc.rejected["operation mode"] == 1             # the 7


def test_allocator_takes_health_reports_within_one_step(ros, vehicle):
    """A report on /thrusters/health reconfigures the allocator before the next wrench: the
    failed thruster gets exactly 0 N, a derated one stays within its scaled bounds, the others
    give what the core allocator with that health gives; malformed reports are rejected."""
    from vortex_control.allocation import DEFAULT_PRIORITY, ThrustAllocator
    alloc = ros.add(ThrustAllocatorNode(context=ros.context, parameter_overrides=SIM_TIME))
    feed = ros.add(Feeder(ros.context))
    assert matched(ros, feed, C.WRENCH) and matched(ros, feed, C.HEALTH)
    assert matched(ros, feed, C.CLOCK)
    feed.clock(NS)
    assert clock_reaches(ros, alloc, NS)
    core = ThrustAllocator.from_params(vehicle.thrusters, dof_weights="range",
                                       priority=DEFAULT_PRIORITY)
    tau = [30.0, -10.0, 20.0, 1.0, 0.5, 6.0]

    def allocate(t):
        n = len(feed.got[C.FORCES.name])
        feed.send(C.WRENCH, V.wrench_msg(t, tau))
        assert ros.spin_until(lambda: len(feed.got[C.FORCES.name]) == n + 1)
        return V.forces_from_msg(feed.got[C.FORCES.name][-1], 8)
    np.testing.assert_allclose(allocate(NS), core.allocate(np.array(tau)).f, atol=1e-12)
    health = [1.0, 1.0, 0.0, 1.0, 1.0, 1.0, 1.0, 0.5]
    feed.send(C.HEALTH, V.health_msg(NS, "operator", health))
    assert ros.spin_until(lambda: len(alloc.reconfigurations) == 1)
    f = allocate(NS + 20_000_000)
    assert f[2] == 0.0 and abs(f[7]) <= 0.5 * 34.8
    np.testing.assert_allclose(f, core.with_health(health).allocate(np.array(tau)).f, atol=1e-12)
    # another source cannot clear it; the same source can
    feed.send(C.HEALTH, V.health_msg(NS, "simulator", [1.0] * 8))
    ros.spin_for(0.2)
    assert len(alloc.reconfigurations) == 1 and alloc.fta.health[2] == 0.0
    bad = V.health_msg(NS, "operator", [1.0] * 8)
    bad.status.pop()
    feed.send(C.HEALTH, bad)
    assert ros.spin_until(lambda: alloc.rejected["thruster health"] == 1)
    feed.send(C.HEALTH, V.health_msg(NS, "operator", [1.0] * 8))
    assert ros.spin_until(lambda: len(alloc.reconfigurations) == 2)
    np.testing.assert_allclose(allocate(NS + 40_000_000), core.allocate(np.array(tau)).f,
                               atol=1e-12)


def test_controller_models_the_allocator_it_feeds(ros, vehicle):
    """The controller's lead filter acts on what the allocator attains: its model allocator has
    the allocation settings config/tuning.yaml gives both nodes (the "/**" section) and the
    health reports of /thrusters/health; malformed reports are rejected."""
    from vortex_common.config import load_yaml, ros_parameters
    from vortex_control.allocation import ThrustAllocator
    from vortex_control.thrust_allocator_node import ALLOCATION_SETTING_PARAMS
    from conftest import REPO
    tuning = load_yaml(REPO / "config" / "tuning.yaml")
    names = {p.name for p in ALLOCATION_SETTING_PARAMS}
    ctl_params = ros_parameters(tuning, "controller", declared={p.name for p in
                                                                ControllerNode.PARAMS})
    alloc_params = ros_parameters(tuning, "thrust_allocator",
                                  declared={p.name for p in ThrustAllocatorNode.PARAMS})
    assert names <= set(ctl_params) and {k: ctl_params[k] for k in names} == \
        {k: alloc_params[k] for k in names}
    overrides = SIM_TIME + [Parameter(k, value=v) for k, v in ctl_params.items() if k in names]
    ctl = ros.add(ControllerNode(context=ros.context, parameter_overrides=overrides))
    alloc = ros.add(ThrustAllocatorNode(context=ros.context, parameter_overrides=overrides))
    feed = ros.add(Feeder(ros.context))
    assert matched(ros, feed, C.HEALTH, 2)
    rng = np.random.default_rng(5)
    taus = rng.normal(size=(20, 6)) * [150.0, 150.0, 150.0, 20.0, 20.0, 60.0]   # mostly beyond

    def same():
        return all(np.allclose(ctl.fta.allocate(t).tau, alloc.allocator.allocate(t).tau,
                               rtol=0, atol=1e-12) for t in taus)
    assert same()
    plain = ThrustAllocator.from_params(vehicle.thrusters)        # not what the stack uses
    assert not all(np.allclose(ctl.fta.allocate(t).tau, plain.allocate(t).tau) for t in taus)
    health = [1.0, 0.0, 1.0, 1.0, 0.6, 1.0, 1.0, 1.0]
    feed.send(C.HEALTH, V.health_msg(NS, "simulator", health))
    assert ros.spin_until(lambda: ctl.fta.health.tolist() == health
                          and alloc.fta.health.tolist() == health)
    assert same()
    bad = V.health_msg(NS, "simulator", [1.0] * 8)
    bad.status.pop()
    feed.send(C.HEALTH, bad)
    assert ros.spin_until(lambda: ctl.rejected["thruster health"] == 1)
    assert ctl.fta.health.tolist() == health


# ----------------------------------------------------------------------------- thruster interface
def test_thruster_interface_pulses_kill_switch_watchdog_and_shutdown(ros):
    """Forces -> pulses of the T200 curve at 12 V; neutral at start, on the kill switch (until
    released), after the watchdog timeout and at shutdown; bad forces rejected."""
    from std_msgs.msg import Bool

    from vortex_control.thruster_interface import (PwmMap, ThrustCurve, load_interface,
                                                   load_thrust_table)
    node = ros.add(ThrusterInterfaceNode(context=ros.context, parameter_overrides=[
        Parameter("watchdog_timeout_s", value=0.3), *released()]))
    feed = ros.add(Feeder(ros.context))
    assert matched(ros, feed, C.FORCES) and matched(ros, feed, C.KILL_SWITCH)
    got = feed.got[C.PWM.name]
    assert ros.spin_until(lambda: len(got) >= 1)
    assert list(got[0].data) == [1500] * 8                           # neutral at start
    params = load_interface("vehicle.yaml", 8)
    ref = PwmMap(ThrustCurve(load_thrust_table(), 12.0, params.deadband_us), params)
    f = [10.0, -5.0, 0.0, 30.0, -25.0, 0.5, 1.0, 40.0]

    def send_and_get():
        n = len(got)
        feed.send(C.FORCES, V.forces_msg(f))
        assert ros.spin_until(lambda: any(list(m.data) != [1500] * 8 for m in got[n:]))
        return [list(m.data) for m in got[n:] if list(m.data) != [1500] * 8][0]
    assert send_and_get() == ref.pulses(f)
    assert node.map.saturated == 1                                    # 40 N > 36.42 N
    feed.send(C.KILL_SWITCH, Bool(data=True))
    assert ros.spin_until(lambda: node.killed)
    n = len(got)
    for _ in range(5):
        feed.send(C.FORCES, V.forces_msg(f))
    ros.spin_for(0.4)
    assert got[n:] and all(list(m.data) == [1500] * 8 for m in got[n:])   # forces ignored
    feed.send(C.KILL_SWITCH, Bool(data=False))
    assert ros.spin_until(lambda: not node.killed)
    assert send_and_get() == ref.pulses(f)
    # the forces stop: neutral within the timeout (+ the 20 ms check)
    n = len(got)
    ros.spin_for(0.6)
    assert node.trips == 1 and list(got[-1].data) == [1500] * 8
    feed.send(C.FORCES, V.forces_msg([0.0] * 7))
    feed.send(C.FORCES, V.forces_msg([math.nan] * 8))
    assert ros.spin_until(lambda: node.rejected["thruster forces"] == 2)
    # shutdown: one more neutral
    assert send_and_get() == ref.pulses(f)
    n = len(got)
    node.on_shutdown(ros.executor)
    assert ros.spin_until(lambda: len(got) > n and list(got[-1].data) == [1500] * 8)


def test_thruster_interface_process_goes_neutral_on_sigint(ros):
    """The console script, as on the robot: neutral until the operator releases the kill switch
    (the safe start), running pulses, then SIGINT: the last pulses it sends are neutral, and it
    exits 0."""
    import signal

    from std_msgs.msg import Bool
    feed = ros.add(Feeder(ros.context))
    env = dict(os.environ, ROS_DOMAIN_ID=str(ros.domain))
    p = subprocess.Popen([str(BIN / "vortex-thruster-interface")], env=env,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        got = feed.got[C.PWM.name]
        assert ros.spin_until(lambda: feed.pub[C.FORCES.name].get_subscription_count() >= 1
                              and feed.pub[C.KILL_SWITCH.name].get_subscription_count() >= 1
                              and len(got) >= 1, 20.0)
        for _ in range(10):
            feed.send(C.FORCES, V.forces_msg([8.0] * 8))
            ros.spin_for(0.02)
        assert all(list(m.data) == [1500] * 8 for m in got)     # started killed: neutral
        feed.send(C.KILL_SWITCH, Bool(data=False))
        ros.spin_for(0.2)
        for _ in range(20):
            feed.send(C.FORCES, V.forces_msg([8.0] * 8))
            ros.spin_for(0.02)
        assert any(list(m.data) != [1500] * 8 for m in got)
        p.send_signal(signal.SIGINT)
        ros.spin_until(lambda: p.poll() is not None, 10.0)
        ros.spin_for(0.3)
        out, err = p.communicate(timeout=10)
        assert p.returncode == 0, err
        assert list(got[-1].data) == [1500] * 8
    finally:
        if p.poll() is None:
            p.kill()


# ----------------------------------------------------------------------------- simulator
def test_simulator_rejects_bad_forces(ros):
    sim = ros.add(SimulatorNode(context=ros.context, parameter_overrides=[
        Parameter("scenario_file", value="path_a")]))
    feed = ros.add(Feeder(ros.context))
    assert matched(ros, feed, C.FORCES)
    assert ros.spin_until(lambda: len(feed.got[C.ODOMETRY.name]) >= 1)     # step 0 is out
    feed.send(C.FORCES, V.forces_msg(np.zeros(7)))
    feed.send(C.FORCES, V.forces_msg([math.nan] + [0.0] * 7))
    assert ros.spin_until(lambda: sim.rejected["thruster forces"] == 2)
    assert sim.k == 0                                       # lockstep still waits
    feed.send(C.FORCES, V.forces_msg(np.zeros(8)))
    assert ros.spin_until(lambda: sim.k == 1 and len(feed.got[C.ODOMETRY.name]) == 2)
    o = V.odometry_from_msg(feed.got[C.ODOMETRY.name][1])
    assert o.t_ns == 20_000_000


# ----------------------------------------------------------------------------- parameters
def run_script(name, *ros_args, env_domain):
    env = dict(os.environ, ROS_DOMAIN_ID=str(env_domain))
    return subprocess.run([str(BIN / name), "--ros-args", *ros_args], capture_output=True,
                          text=True, timeout=60, env=env)


@pytest.mark.parametrize("script, args, words", [
    ("vortex-controller", ["-p", "K1:=[0.5, 0.5]"], ["K1", "3 elements"]),
    ("vortex-controller", ["-p", "K2:=[20.0, -1.0, 4.0]"], ["K2", "minimum"]),
    ("vortex-path-generator", ["-p", "lambda:=-1.0"], ["lambda"]),
    ("vortex-guidance", ["-p", "u_max:=fast"], ["u_max"]),
    ("vortex-thrust-allocator", ["-p", "vehicle_file:=/nonexistent.yaml"], ["no such file"]),
    ("vortex-thrust-allocator", ["-p", "priority:=yaw > surge"], ["priority", "every DOF"]),
    ("vortex-thrust-allocator", ["-p", "dof_weights:=[1.0, 1.0]"], ["dof_weights", "6"]),
    ("vortex-thrust-allocator", ["-p", "thruster_weights:=[1.0, 2.0]"], ["thruster_weights",
                                                                          "expected 8"]),
    ("vortex-thrust-allocator", ["-p", "detection_threshold:=1.5"], ["detection_threshold"]),
    ("vortex-thruster-interface", ["-p", "supply_voltage_V:=24.0"], ["supply_voltage_V"]),
    ("vortex-simulator", ["-p", "scenario_file:=no_such_scenario"], ["no_such_scenario"]),
])
def test_bad_parameters_are_refused_with_a_reason(request, script, args, words):
    from rosutil import domain_for
    r = run_script(script, *args, env_domain=domain_for(request.node.nodeid))
    assert r.returncode == 2, r.stderr
    line = [ln for ln in r.stderr.splitlines() if "error:" in ln]
    assert len(line) == 1 and "Traceback" not in r.stderr, r.stderr
    for w in words:
        assert w in line[0], line[0]


def test_parameters_are_read_only_at_run_time_and_described(ros):
    gd = ros.add(GuidanceNode(context=ros.context, parameter_overrides=released()))
    res = gd.set_parameters([Parameter("mu", value=0.1)])[0]
    assert not res.successful and "read-only" in res.reason
    assert gd.p["mu"] == 0.02
    d = gd.describe_parameter("u_max")
    assert d.description and d.floating_point_range[0].to_value == 3.0


def test_the_contract_says_who_publishes_and_subscribes(ros, tmp_path):
    """Every node built together: the publishers and subscribers of each contract topic are
    the ones the contract (and so the docs/topics.md table and the lockstep start-up) names."""
    from vortex_msgs_py.graph import NODES
    overrides = {"recorder": [Parameter("output", value=str(tmp_path / "c.mcap"))],
                 "simulator": [Parameter("scenario_file", value="path_a")]}
    built = [ros.add(spec.node_class()(context=ros.context,
                                       parameter_overrides=overrides.get(spec.name, released())))
             for spec in NODES]
    probe = built[0]

    def endpoints(t, kind):
        infos = (probe.get_publishers_info_by_topic if kind == "pub"
                 else probe.get_subscriptions_info_by_topic)(t.name)
        return {i.node_name for i in infos}

    # A topic's publishers and its stand-ins (the waypoint source for the supervisor) all
    # publish it when every node is built together; a topic whose publisher is not in this
    # graph (the kill switch: an operator's) has none.
    names = {spec.name for spec in NODES}
    ours = [t for t in C.TOPICS if set(t.publishers) & names]
    assert ros.spin_until(lambda: all(endpoints(t, "pub") for t in ours), 10.0)
    ros.spin_for(0.5)
    for t in C.TOPICS:
        assert endpoints(t, "pub") == set(t.any_publishers) & names, t.name
        subs = endpoints(t, "sub")
        if t is C.CLOCK:                 # every node with use_sim_time takes /clock; built
            assert subs == {"recorder"}, subs   # here without it, only the recorder (records it)
        else:
            assert subs == set(t.subscribers), (t.name, subs)
    for n in built:
        if hasattr(n, "writer"):
            n.writer.close()


def test_config_files_give_every_parameter_of_every_node():
    """config/nodes.yaml and config/tuning.yaml together set every declared parameter of every
    node (but the SIL wiring vortex-sil and the launch files set, and the cameras, whose
    defaults are config/vehicle.yaml's), each value one the node takes."""
    from vortex_common.config import load_yaml, ros_parameters
    from vortex_msgs_py.graph import NODES
    from conftest import REPO
    files = [load_yaml(REPO / "config" / f) for f in ("nodes.yaml", "tuning.yaml")]
    cameras = {"front_range_m", "front_half_angle_deg", "bottom_radius_m", "camera_rate_hz"}
    wiring = {"simulator": {"wait_for_subscribers"}, "mission_manager": cameras,
              "perception": cameras}
    for spec in NODES:
        table = {p.name: p for p in spec.node_class().PARAMS}
        given = {}
        for data in files:
            given.update(ros_parameters(data, spec.name, declared=table))
        assert set(given) - {"use_sim_time"} <= set(table), (spec.name, set(given) - set(table))
        assert set(table) - set(given) == wiring.get(spec.name, set()), spec.name
        for name, value in given.items():
            table[name].check(value)
            if isinstance(table[name].default, float):
                assert isinstance(value, float), (spec.name, name, "write floats as 1.0")


def test_local_bus_delivers_in_order_in_the_form_asked_and_latches_state():
    """The composed runs' intra-process delivery (vortex_msgs_py.node.LocalBus)."""
    from rclpy.serialization import deserialize_message, serialize_message
    from std_msgs.msg import String

    from vortex_msgs_py.bus import LocalBus
    bus = LocalBus({"simulator", "waypoint_source", "thrust_allocator"})
    assert bus.serves(C.ODOMETRY) and bus.serves(C.CONTROL_MODE) and not bus.serves(C.REFERENCE)
    got = []
    bus.add(C.FORCES, lambda m: got.append(("raw", m)), raw=True)
    bus.add(C.FORCES, lambda m: got.append(("msg", m)), raw=False)
    f = V.forces_msg(np.arange(8.0))
    bus.post(C.FORCES.name, f)                                  # a message ...
    bus.post(C.FORCES.name, R.forces_encoder(8).encode(0, np.ones(8)))   # ... then bytes
    assert bus.run() == 4 and not bus.queue
    assert [k for k, _ in got] == ["raw", "msg", "raw", "msg"]
    assert deserialize_message(got[0][1], type(f)) == f and got[1][1] == f
    np.testing.assert_array_equal(V.forces_from_msg(got[3][1], 8), np.ones(8))
    # State topics are latched: a subscriber that comes later gets the last message.
    bus.post(C.CONTROL_MODE.name, V.mode_msg(ControlMode.MANEUVER))
    bus.post(C.CONTROL_MODE.name, V.mode_msg(ControlMode.DP))
    late = []
    bus.add(C.CONTROL_MODE, late.append, raw=True)
    bus.run()
    assert [deserialize_message(m, String).data for m in late] == [ControlMode.DP]
    # Streams are not latched.
    bus.post(C.ODOMETRY.name, serialize_message(V.odometry_msg(1, np.zeros(6), np.zeros(6))))
    later = []
    bus.add(C.ODOMETRY, later.append, raw=True)
    bus.run()
    assert later == []


# ----------------------------------------------------------------------------- hardening
def test_absurd_odometry_is_refused_like_nan(ros, guidance_graph):
    """Finite but absurd values (issue 9, item 1): a pose 1e300 m away or a speed of 1e200 m/s
    is no measurement; guidance and controller refuse it like NaN (before, the controller exited
    with code 2) and answer good odometry afterwards."""
    _, gd, feed = guidance_graph
    ctl = ros.add(ControllerNode(context=ros.context, parameter_overrides=EXACT))
    assert matched(ros, feed, C.ODOMETRY, 3) and matched(ros, feed, C.CLOCK, 3)
    feed.clock(10 * NS)
    assert clock_reaches(ros, ctl, 10 * NS)
    feed.odometry(10 * NS, (1e300, 0.0, 1.0, 0.0, 0.0, 0.0))
    feed.odometry(10 * NS, (0.0, 0.0, 1.0, 0.0, 0.0, 0.0), nu=(1e200, 0, 0, 0, 0, 0))
    assert ros.spin_until(lambda: gd.rejected["odometry"] == 2 and ctl.rejected["odometry"] == 2)
    feed.odometry(10 * NS)
    assert ros.spin_until(lambda: len(feed.got[C.WRENCH.name]) == 1)
    t, tau = V.wrench_from_msg(feed.got[C.WRENCH.name][0])
    assert t == 10 * NS and np.all(np.isfinite(tau))


def test_absurd_wrench_and_forces_are_saturated(ros):
    """A wrench of 1e200 N (before: the allocator exited with code 2) and eight forces of 1e308
    N (before: the simulator did; their sum overflows) are the thrusters' saturation, which is
    the physics: the commands stay within the limits and the plant stays finite."""
    alloc = ros.add(ThrustAllocatorNode(context=ros.context, parameter_overrides=EXACT))
    sim = ros.add(SimulatorNode(context=ros.context, parameter_overrides=[
        Parameter("scenario_file", value="path_a")]))
    feed = ros.add(Feeder(ros.context))
    assert matched(ros, feed, C.WRENCH, 2) and matched(ros, feed, C.FORCES, 2)
    feed.send(C.WRENCH, V.wrench_msg(0, [1e200, 0.0, 0.0, 0.0, 0.0, 0.0]))
    assert ros.spin_until(lambda: len(feed.got[C.FORCES.name]) == 1)
    f = V.forces_from_msg(feed.got[C.FORCES.name][0], 8)
    lim = alloc.allocator
    assert np.all(f <= lim.f_max + 1e-9) and np.all(f >= lim.f_min - 1e-9)
    achieved = lim.T @ f
    assert achieved[0] > 50.0 and np.abs(achieved[1:]).max() < 1e-6     # pure surge, saturated
    assert ros.spin_until(lambda: sim.started and sim.waiting)
    k = sim.k
    feed.send(C.FORCES, V.forces_msg([1e308] * 8))
    assert ros.spin_until(lambda: sim.k == k + 1)
    assert np.all(np.isfinite(sim.model.x)) and sim.rejected["thruster forces"] == 0
    assert not alloc.exit_code and not sim.exit_code


def test_an_error_raised_by_a_callback_rejects_the_message_not_the_node(ros):
    """The node base's safety net: a ValueError or ArithmeticError raised while handling a
    message rejects that message (counted under its topic); the node goes on."""
    from vortex_msgs_py.node import VortexNode
    probe = ros.add(VortexNode("probe", (), context=ros.context))
    feed = ros.add(Feeder(ros.context))
    calls = []

    def handler(msg):
        calls.append(msg)
        if len(calls) == 1:
            raise ZeroDivisionError("float division by zero")
    probe.subscribe(C.CONTROL_MODE, handler)
    assert matched(ros, feed, C.CONTROL_MODE)
    feed.send(C.CONTROL_MODE, V.mode_msg(ControlMode.DP))
    assert ros.spin_until(lambda: probe.rejected[C.CONTROL_MODE.name] == 1)
    feed.send(C.CONTROL_MODE, V.mode_msg(ControlMode.MANEUVER))
    assert ros.spin_until(lambda: len(calls) == 2)
    assert probe.rejected[C.CONTROL_MODE.name] == 1


def test_a_stamp_from_the_future_is_rejected_and_locks_nothing_out(ros, guidance_graph):
    """An odometry stamped 1000 s ahead (item 2): before, guidance jumped to FINISHED and
    rejected every later odometry as "not after the last one"."""
    _, gd, feed = guidance_graph
    feed.odometry(10 * NS + 1000 * NS)
    assert ros.spin_until(lambda: gd.rejected["odometry"] == 1)
    for k in range(5):
        feed.odometry(10 * NS + k * 20_000_000)
    assert ros.spin_until(lambda: len(feed.got[C.REFERENCE.name]) == 5)
    assert gd.rejected["odometry"] == 1 and gd.status == C.PATH_FOLLOWING
    s = V.reference_from_msg(feed.got[C.REFERENCE.name][-1])[1][V.reference_index("s")]
    assert 0.0 < s < 0.1


def test_controller_and_allocator_refuse_future_stamps(ros):
    ctl = ros.add(ControllerNode(context=ros.context, parameter_overrides=EXACT))
    alloc = ros.add(ThrustAllocatorNode(context=ros.context, parameter_overrides=EXACT))
    feed = ros.add(Feeder(ros.context))
    assert matched(ros, feed, C.ODOMETRY) and matched(ros, feed, C.REFERENCE)
    assert matched(ros, feed, C.WRENCH, 2) and matched(ros, feed, C.CLOCK, 2)
    feed.clock(NS)
    assert clock_reaches(ros, ctl, NS) and clock_reaches(ros, alloc, NS)
    ref = np.zeros(len(V.REFERENCE_NAMES))
    ref[V.reference_index("x_d_s")] = 1.0
    later = NS + 1000 * NS
    feed.odometry(later)
    feed.send(C.REFERENCE, V.reference_msg(later, ref))
    feed.send(C.WRENCH, V.wrench_msg(later, [1.0, 0, 0, 0, 0, 0]))
    assert ros.spin_until(lambda: ctl.rejected["odometry"] == 1 and alloc.rejected["wrench"] >= 1
                          and ctl.rejected["reference"] == 1)
    feed.odometry(NS)
    feed.send(C.REFERENCE, V.reference_msg(NS, ref))
    assert ros.spin_until(lambda: len(feed.got[C.WRENCH.name]) >= 1)
    assert ros.spin_until(lambda: len(feed.got[C.FORCES.name]) >= 1)     # the allocator too
    assert V.wrench_from_msg(feed.got[C.WRENCH.name][-1])[0] == NS


def test_a_clock_that_jumps_back_is_followed(ros, guidance_graph):
    """A simulator reset or a replayed bag started again (item 2): the node clock jumps back;
    odometry stamped in the new time line is answered, and the allocator's watchdog still
    trips (before, it waited until the clock passed the old time again)."""
    _, gd, feed = guidance_graph
    alloc = ros.add(ThrustAllocatorNode(context=ros.context, parameter_overrides=EXACT))
    assert matched(ros, feed, C.WRENCH, 2) and matched(ros, feed, C.CLOCK, 3)
    feed.odometry(10 * NS)
    assert ros.spin_until(lambda: len(feed.got[C.REFERENCE.name]) == 1)
    feed.clock(10 * NS)
    assert clock_reaches(ros, alloc, 10 * NS)
    feed.send(C.WRENCH, V.wrench_msg(10 * NS, [10.0, 0, 0, 0, 0, 0]))
    assert ros.spin_until(lambda: len(feed.got[C.FORCES.name]) == 1)
    # the clock starts again from 1 s
    feed.clock(NS)
    assert ros.spin_until(lambda: gd.get_clock().now().nanoseconds == NS)
    feed.odometry(NS)
    assert ros.spin_until(lambda: len(feed.got[C.REFERENCE.name]) == 2), gd.rejected
    assert V.reference_from_msg(feed.got[C.REFERENCE.name][1])[0] == NS
    assert gd.clock_jumps == 1
    # no wrench in the new time line: zero thrust within 0.5 s of it
    t = NS
    while t <= 2 * NS and not alloc.holding:
        t += 20_000_000
        feed.clock(t)
        assert clock_reaches(ros, alloc, t)
        ros.spin_for(0.005)
    assert alloc.holding and t - NS <= 0.5 * NS, (t - NS) / NS


def test_controller_with_newest_pairing_answers_a_reference_whose_odometry_was_lost(ros):
    """The robot's pairing (item 4): a reference is answered with the newest fresh odometry,
    so an odometry the controller missed costs no wrench (with exact pairing it waits for an
    odometry that never comes)."""
    ctl = ros.add(ControllerNode(context=ros.context, parameter_overrides=SIM_TIME))
    assert ctl.p["pairing"] == "newest"                    # the default: the robot's
    feed = ros.add(Feeder(ros.context))
    assert matched(ros, feed, C.ODOMETRY) and matched(ros, feed, C.REFERENCE)
    feed.clock(NS)
    assert clock_reaches(ros, ctl, NS)
    ref = np.zeros(len(V.REFERENCE_NAMES))
    ref[V.reference_index("x_d_s")] = 1.0
    ref[V.reference_index("z_d")] = 1.0
    dt = 20_000_000
    feed.odometry(NS)
    ros.spin_for(0.1)
    feed.send(C.REFERENCE, V.reference_msg(NS, ref))
    assert ros.spin_until(lambda: len(feed.got[C.WRENCH.name]) == 1)
    # the odometry of the next step never reaches the controller; its reference does
    feed.send(C.REFERENCE, V.reference_msg(NS + dt, ref))
    assert ros.spin_until(lambda: len(feed.got[C.WRENCH.name]) == 2)
    assert V.wrench_from_msg(feed.got[C.WRENCH.name][1])[0] == NS + dt
    # a stale reference (older than odometry_timeout_s) is not answered
    feed.clock(2 * NS)
    assert clock_reaches(ros, ctl, 2 * NS)
    feed.send(C.REFERENCE, V.reference_msg(NS + 2 * dt, ref))
    assert ros.spin_until(lambda: ctl.rejected["reference"] == 1)
    assert len(feed.got[C.WRENCH.name]) == 2


def test_a_long_waypoint_list_does_not_hold_up_the_references(ros, guidance_graph):
    """1000 waypoints (item 5: before, the guidance rebuilt and compared the whole path, 1.6 s
    without references): each reference after it costs at most SEGMENTS_PER_STEP segments of
    building, the path grows ahead of s as the odometry comes."""
    import time
    from vortex_guidance.path import SEGMENTS_PER_STEP
    gen, gd, feed = guidance_graph
    rng = np.random.default_rng(0)
    wp = np.cumsum(np.abs(rng.normal(1.0, 0.3, (1000, 2))), axis=0)
    feed.send(C.WAYPOINTS, V.path_msg(0, wp, 1.0))
    assert ros.spin_until(lambda: gd.generation == 2, 20.0)
    assert gd.feed.path.n_segments <= SEGMENTS_PER_STEP
    assert gd.feed.pending == 999 - gd.feed.path.n_segments
    worst = 0.0
    for k in range(20):
        n = len(feed.got[C.REFERENCE.name])
        t0 = time.perf_counter()
        feed.odometry(10 * NS + k * 20_000_000, (wp[0, 0], wp[0, 1], 1.0, 0.0, 0.0, 0.8))
        assert ros.spin_until(lambda: len(feed.got[C.REFERENCE.name]) == n + 1)
        worst = max(worst, time.perf_counter() - t0)
        assert gd.feed.path.n_segments <= (k + 2) * SEGMENTS_PER_STEP
    assert gd.feed.path.n_segments >= 8                    # the horizon ahead of s is built
    print(f"slowest reference after a 1000-waypoint list: {worst * 1e3:.1f} ms "
          "(send, deliver, answer)")


def test_a_node_that_hangs_while_stopping_ends_at_the_next_signal(request, tmp_path):
    """A stop that hangs (seen once, not reproduced) cannot keep a node alive: the next stop
    signal, 2 s or more after the first, ends it at once and says where each thread was.
    Signals in quick succession are one request to stop."""
    import signal as sg
    import time
    from rosutil import domain_for
    script = tmp_path / "hung.py"
    script.write_text(
        "import sys, time\n"
        "from vortex_msgs_py.node import VortexNode\n"
        "from vortex_msgs_py.runtime import run_node\n"
        "class Hung(VortexNode):\n"
        "    PARAMS = ()\n"
        "    def __init__(self, **kw):\n"
        "        super().__init__('hung', (), **kw)\n"
        "    def on_shutdown(self, executor):\n"
        "        print('stopping', file=sys.stderr, flush=True)\n"
        "        time.sleep(600)\n"
        "sys.exit(run_node(Hung, 'hung'))\n")
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_for(request.node.nodeid)),
               ROS_LOG_DIR=str(tmp_path / "log"))
    p = subprocess.Popen([sys.executable, str(script)], stderr=subprocess.PIPE, text=True,
                         env=env)
    try:
        line = p.stderr.readline()
        while "ready" not in line:
            line = p.stderr.readline()
            assert line, "the node never came up"
        p.send_signal(sg.SIGINT)
        assert "stopping" in p.stderr.readline()
        p.send_signal(sg.SIGTERM)            # at once: the same request, nothing happens
        time.sleep(2.2)
        assert p.poll() is None
        p.send_signal(sg.SIGTERM)
        err = p.communicate(timeout=20)[1]
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 128 + sg.SIGTERM
    assert "second SIGTERM while stopping" in err and "in on_shutdown" in err, err


def test_frames_are_parameters_and_a_wrong_frame_is_rejected(ros):
    """world_frame/body_frame as a site sets them (an estimator in map / manta/base_link): the
    controller and the allocator take input in those frames only, count the rest as rejected,
    and write their own output in them."""
    frames = C.Frames(world="map", body="manta/base_link")
    site = [Parameter("world_frame", value=frames.world),
            Parameter("body_frame", value=frames.body), Parameter("pairing", value="newest")]
    ctl = ros.add(ControllerNode(context=ros.context, parameter_overrides=SIM_TIME + site))
    alloc = ros.add(ThrustAllocatorNode(context=ros.context, parameter_overrides=SIM_TIME + site))
    feed = ros.add(Feeder(ros.context))
    assert matched(ros, feed, C.ODOMETRY, 2) and matched(ros, feed, C.REFERENCE)
    assert matched(ros, feed, C.WRENCH, 2) and matched(ros, feed, C.CLOCK, 2)
    assert ctl.frame_ids == frames == alloc.frame_ids
    ref = np.zeros(len(V.REFERENCE_NAMES))
    eta, nu = (0.0, 0.0, 1.0, 0.0, 0.0, 0.0), (0.0,) * 6
    t = NS
    feed.clock(t)
    assert clock_reaches(ros, ctl, t) and clock_reaches(ros, alloc, t)
    # the contract's default frames are wrong here: rejected by both, nothing answered
    feed.send(C.ODOMETRY, V.odometry_msg(t, eta, nu))
    feed.send(C.WRENCH, V.wrench_msg(t, [1.0, 0, 0, 0, 0, 0]))
    assert ros.spin_until(lambda: ctl.rejected["odometry"] == 1 and alloc.rejected["odometry"] == 1
                          and alloc.rejected["wrench"] == 1)
    feed.send(C.REFERENCE, V.reference_msg(t, ref))        # its frame is odom: wrong too
    assert ros.spin_until(lambda: ctl.rejected["reference"] == 1)
    ros.spin_for(0.1)
    assert len(feed.got[C.WRENCH.name]) == 1 and feed.got[C.FORCES.name] == []   # its own
    # in the site's frames: answered, and the output carries them
    t += 20_000_000
    feed.clock(t)
    assert clock_reaches(ros, ctl, t)
    feed.send(C.ODOMETRY, V.odometry_msg(t, eta, nu, frames=frames))
    ros.spin_for(0.05)
    feed.send(C.REFERENCE, V.reference_msg(t, ref, frames=frames))
    assert ros.spin_until(lambda: len(feed.got[C.WRENCH.name]) == 2 and
                          len(feed.got[C.FORCES.name]) >= 1)
    assert feed.got[C.WRENCH.name][1].header.frame_id == frames.body
    assert ctl.rejected.total() == 2 and alloc.rejected.total() == 2


@pytest.mark.parametrize("name", ["world_frame", "body_frame"])
def test_an_empty_frame_is_refused(ros, name):
    from vortex_msgs_py.parameters import ParameterError
    with pytest.raises(ParameterError, match=f"{name}: must not be empty"):
        ControllerNode(context=ros.context, parameter_overrides=[Parameter(name, value=" ")])


def test_diagnostics_report_a_stale_input_and_a_watchdog_hold_with_their_levels(ros):
    """/diagnostics at 1 Hz: the controller, fed odometry that then stops, says WARN naming the
    stale input; the allocator, whose wrenches stop, says ERROR while its watchdog holds, and
    OK again once wrenches come back (the levels a person acts on)."""
    diag: list = []
    alloc = ros.add(ThrustAllocatorNode(context=ros.context, parameter_overrides=EXACT))
    ros.add(ControllerNode(context=ros.context, parameter_overrides=EXACT))
    feed = ros.add(Feeder(ros.context))
    feed.create_subscription(C.DIAGNOSTICS.msg_type, C.DIAGNOSTICS.name,
                             lambda m: diag.extend(V.node_status_from_msg(m)),
                             C.reader_qos(C.DIAGNOSTICS))
    assert matched(ros, feed, C.WRENCH) and matched(ros, feed, C.CLOCK, 2)
    assert matched(ros, feed, C.ODOMETRY, 2)

    def next_status(name, timeout=5.0):
        n = len(diag)
        assert ros.spin_until(lambda: any(d[0] == name for d in diag[n:]), timeout), diag[-3:]
        return [d for d in diag[n:] if d[0] == name][-1]

    # the controller's reference never heard yet: WARN, "... yet"
    assert ros.spin_until(lambda: any(d[0] == "/controller" and
                                      "stale input: no /guidance/reference yet" in d[2]
                                      for d in diag), 5.0), diag[-3:]
    tau = [10.0, 0.0, 5.0, 0.0, 0.0, 1.0]
    t = _allocate_steps(ros, feed, alloc, NS, tau, 3)
    feed.odometry(t - 20_000_000)
    name, level, message, values = next_status("/thrust_allocator")
    assert level == V.DIAG_OK and message == "OK", message
    assert float(values["callback time p99 [us]"]) > 0.0 and values["watchdog holding"] == "False"
    # the wrenches stop, the clock goes on: the watchdog holds -> ERROR
    while not alloc.holding:
        t += 20_000_000
        feed.clock(t)
        assert clock_reaches(ros, alloc, t)
        ros.spin_for(0.002)
    _, level, message, values = next_status("/thrust_allocator")
    assert level == V.DIAG_ERROR and "watchdog holding" in message, message
    assert values["watchdog holding"] == "True"
    # the controller heard odometry once, then nothing for more than a second: WARN
    ros.spin_for(1.1)
    _, level, message, _ = next_status("/controller")
    assert level == V.DIAG_WARN and "stale input: no /odometry for" in message, message
    assert "stale input: no /guidance/reference yet" in message          # never heard
    # a rejected input is reported with its reason
    feed.send(C.WRENCH, V.wrench_msg(t, [math.nan] * 6))
    assert ros.spin_until(lambda: alloc.rejected["wrench"] == 1)
    _, level, message, _ = next_status("/thrust_allocator")
    assert "rejected 1 wrench" in message and "NaN" in message, message
    # wrenches again: the hold ends, ERROR clears
    _allocate_steps(ros, feed, alloc, t + 20_000_000, tau, 2)
    assert not alloc.holding
    _, level, message, _ = next_status("/thrust_allocator")
    assert level != V.DIAG_ERROR, message


def test_a_live_gain_change_changes_the_next_wrench_and_an_invalid_one_is_refused(ros):
    """``ros2 param set controller K2 ...`` on a running controller: the next wrench is the
    control law's with the new gains (oracle: the core, control_law with those gains), the one
    before was the old gains'; an out-of-range gain and a structural parameter are refused with
    their reasons and change nothing; the path generator's lambda shapes the next path."""
    from vortex_control.backstepping import BacksteppingGains, PathReference, control_law
    from vortex_control.vehicle import load_vehicle
    ctl = ros.add(ControllerNode(context=ros.context, parameter_overrides=EXACT + [
        Parameter("lag_compensation_s", value=0.0), Parameter("Ki", value=[0.0, 0.0, 0.0])]))
    gen = ros.add(PathGeneratorNode(context=ros.context))
    feed = ros.add(Feeder(ros.context))
    assert matched(ros, feed, C.ODOMETRY) and matched(ros, feed, C.REFERENCE)
    assert matched(ros, feed, C.WAYPOINTS)
    veh = load_vehicle()
    eta = np.array([0.3, -0.2, 1.0, 0.0, 0.0, 0.1])
    nu = np.array([0.2, 0.05, 0.0, 0.0, 0.0, 0.02])
    ref = np.zeros(len(V.REFERENCE_NAMES))
    ref[V.reference_index("x_d_s")] = 1.0
    ref[V.reference_index("v_s")] = 0.3
    ref[V.reference_index("z_d")] = 1.0
    r = PathReference(eta_d=ref[0:3], eta_d_s=ref[3:6], eta_d_s2=ref[6:9], v_s=ref[9],
                      v_s_s=ref[10], v_s_t=ref[11], s_dot=ref[12])

    def surge_of(K2):            # the oracle: the core's control law with these gains
        g = BacksteppingGains.from_values(K1=ctl.p["K1"], K2=K2, kappa=ctl.p["kappa"])
        return control_law(eta[[0, 1, 5]], nu[[0, 1, 5]], np.zeros(3), r, veh.M3, veh.D3,
                           g).tau[0]

    def step(t):
        feed.clock(t)
        assert clock_reaches(ros, ctl, t)
        n = len(feed.got[C.WRENCH.name])
        feed.odometry(t, eta, nu)
        feed.send(C.REFERENCE, V.reference_msg(t, ref))
        assert ros.spin_until(lambda: len(feed.got[C.WRENCH.name]) == n + 1)
        return V.wrench_from_msg(feed.got[C.WRENCH.name][-1])[1][0]

    old = list(ctl.p["K2"])
    x1 = step(NS)
    np.testing.assert_allclose(x1, surge_of(old), rtol=1e-12)
    new = [60.0, 20.0, 4.0]
    res = ctl.set_parameters([Parameter("K2", value=new)])[0]
    assert res.successful, res.reason
    x2 = step(NS + 20_000_000)
    np.testing.assert_allclose(x2, surge_of(new), rtol=1e-12)
    assert abs(x2 - x1) > 1e-3 and ctl.p["K2"] == new and ctl.retunes == 1
    # refused, with the reason; nothing changes
    bad = ctl.set_parameters([Parameter("K1", value=[-1.0, 0.5, 1.0])])[0]
    assert not bad.successful and "K1" in bad.reason and "below the minimum" in bad.reason
    structural = ctl.set_parameters([Parameter("vehicle_file", value="other.yaml")])[0]
    assert not structural.successful and "read-only" in structural.reason
    assert list(ctl.get_parameter("K1").value) == ctl.p["K1"] != [-1.0, 0.5, 1.0]
    np.testing.assert_allclose(step(NS + 40_000_000), surge_of(new), rtol=1e-12)
    # lambda: checked on the current path by the core, used for the next new path
    feed.send(C.WAYPOINTS, V.path_msg(0, WAYPOINTS, 1.0))
    assert ros.spin_until(lambda: len(feed.got[C.SEGMENTS.name]) == 1)
    assert gen.set_parameters([Parameter("lambda", value=0.8)])[0].successful
    feed.send(C.WAYPOINTS, V.path_msg(0, WAYPOINTS[::-1].copy(), 1.0))
    assert ros.spin_until(lambda: len(feed.got[C.SEGMENTS.name]) == 2)
    assert V.segments_from_msg(feed.got[C.SEGMENTS.name][-1]).lam == 0.8
    assert V.segments_from_msg(feed.got[C.SEGMENTS.name][0]).lam == 0.35


def test_an_array_gain_set_through_the_parameter_service_is_taken(ros):
    """The docs' ``ros2 param set /controller K2 "[30.0, 20.0, 4.0]"`` goes through the
    node's set_parameters service, where rclpy hands a double array over as ``array.array``
    (issue 21, item 2: it was refused, "expected a list of floats, got array('d', ...)"; a
    scalar worked). Through the same service: taken, stored as a list, and an out-of-range
    array is still refused with its reason."""
    from rcl_interfaces.srv import SetParameters
    ctl = ros.add(ControllerNode(context=ros.context, parameter_overrides=EXACT))
    client_node = ros.add(Node("param_client", context=ros.context))
    client = client_node.create_client(SetParameters, "/controller/set_parameters")
    assert ros.spin_until(lambda: client.service_is_ready(), timeout=10.0)

    def param_set(name, value):             # what `ros2 param set` sends
        req = SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()])
        future = client.call_async(req)
        assert ros.spin_until(future.done, timeout=10.0)
        return future.result().results[0]

    res = param_set("K2", [30.0, 20.0, 4.0])
    assert res.successful, res.reason
    assert ctl.p["K2"] == [30.0, 20.0, 4.0] and type(ctl.p["K2"]) is list and ctl.retunes == 1
    bad = param_set("K2", [30.0, -20.0, 4.0])
    assert not bad.successful and "K2" in bad.reason and "below the minimum" in bad.reason
    assert ctl.p["K2"] == [30.0, 20.0, 4.0]
