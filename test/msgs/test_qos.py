"""QoS beside other software: the vehicle's inputs hear best-effort and reliable publishers alike
(state estimators, joystick drivers and vortex-auv's nodes publish with the sensor-data
profile), a site overrides a topic's QoS from a params file (rclpy's QoS overrides), a bad
override is refused naming the file and the key, and the operator's kill switch is heard from a
volatile publisher as well as from a latching one."""
from __future__ import annotations

import numpy as np
import pytest
import yaml
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Bool

from rosutil import released
from vortex_control.controller_node import ControllerNode
from vortex_control.thrust_allocator_node import ThrustAllocatorNode
from vortex_msgs_py import contract as C
from vortex_msgs_py import convert as V
from vortex_msgs_py.parameters import ParameterError
from vortex_supervisor.risk_manager_node import RiskManagerNode

NS = 1_000_000_000
STEP = 20_000_000
#: The robot's chain: newest pairing, node clocks on /clock.
ROBOT = [Parameter("use_sim_time", value=True), Parameter("pairing", value="newest"),
         *released()]


def profile(reliability: ReliabilityPolicy) -> QoSProfile:
    """What another team's node would publish odometry with: the sensor-data profile (best
    effort) or the default reliable one."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5, reliability=reliability,
                      durability=DurabilityPolicy.VOLATILE)


class Estimator(Node):
    """Publishes odometry (and /clock, and the guidance's reference) as a foreign node would;
    keeps the thruster forces."""

    def __init__(self, context, reliability: ReliabilityPolicy) -> None:
        super().__init__("estimator", context=context)
        self.odom = self.create_publisher(C.ODOMETRY.msg_type, C.ODOMETRY.name,
                                          profile(reliability))
        self.clock = self.create_publisher(C.CLOCK.msg_type, C.CLOCK.name, C.CLOCK.qos)
        self.ref = self.create_publisher(C.REFERENCE.msg_type, C.REFERENCE.name,
                                         C.REFERENCE.qos)
        self.forces: list = []
        self.create_subscription(C.FORCES.msg_type, C.FORCES.name, self.forces.append,
                                 C.reader_qos(C.FORCES))


@pytest.mark.parametrize("reliability", [ReliabilityPolicy.BEST_EFFORT,
                                         ReliabilityPolicy.RELIABLE])
def test_best_effort_and_reliable_odometry_drive_controller_and_allocator(ros, reliability):
    ctl = ros.add(ControllerNode(context=ros.context, parameter_overrides=ROBOT))
    alloc = ros.add(ThrustAllocatorNode(context=ros.context, parameter_overrides=ROBOT))
    est = ros.add(Estimator(ros.context, reliability))
    # both nodes take the odometry (the allocator's failure detector); a reliable reader would
    # not match a best-effort writer at all
    assert ros.spin_until(lambda: est.odom.get_subscription_count() >= 2
                          and est.ref.get_subscription_count() >= 1
                          and est.clock.get_subscription_count() >= 2, 10.0)
    ref = np.zeros(len(V.REFERENCE_NAMES))
    ref[V.reference_index("x_d")] = 1.0                 # 1 m ahead: the controller pushes
    ref[V.reference_index("x_d_s")] = 1.0
    for k in range(1, 30):
        t = NS + k * STEP
        est.clock.publish(V.clock_msg(t))
        assert ros.spin_until(lambda: ctl.get_clock().now().nanoseconds >= t
                              and alloc.get_clock().now().nanoseconds >= t, 5.0)
        est.odom.publish(V.odometry_msg(t, (0.0, 0.0, 1.0, 0.0, 0.0, 0.0), (0.0,) * 6))
        ros.spin_for(0.005)
        est.ref.publish(V.reference_msg(t, ref))
        ros.spin_until(lambda: len(est.forces) >= k, 1.0)
    assert ctl.received[C.ODOMETRY.name] > 10 and alloc.received[C.ODOMETRY.name] > 10
    assert len(est.forces) > 10, "the chain did not answer"
    f = np.array(V.forces_from_msg(est.forces[-1], 8))
    assert np.abs(f).max() > 1.0                        # thrust towards the reference


def _write(tmp_path, name, data) -> str:
    p = tmp_path / name
    p.write_text(yaml.safe_dump(data))
    return str(p)


def test_qos_override_from_a_params_file_takes_effect(ros, tmp_path):
    """The risk manager's odometry is best effort on the robot (depth 1: the newest); a site
    file makes it reliable and deeper, the way vortex-sil makes it reliable for the lockstep."""
    plain = ros.add(RiskManagerNode(context=ros.context))
    sub = next(s for s in plain.subscriptions if s.topic_name == "/odometry")
    assert sub.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT
    assert sub.qos_profile.depth == 1
    site = {"/**/risk_manager": {"ros__parameters": {"qos_overrides": {"/manta/odometry": {
        "subscription": {"reliability": "reliable", "depth": 7}}}}}}
    f = _write(tmp_path, "site.yaml", site)
    node = ros.add(RiskManagerNode(context=ros.context, namespace="/manta",
                                   cli_args=["--ros-args", "--params-file", f],
                                   params_files=[(f, site)]))
    sub = next(s for s in node.subscriptions if s.topic_name == "/manta/odometry")
    assert sub.qos_profile.reliability == ReliabilityPolicy.RELIABLE
    assert sub.qos_profile.depth == 7
    # what the graph sees of it, from another node: a reliable reader now
    assert ros.spin_until(lambda: any(
        i.qos_profile.reliability == ReliabilityPolicy.RELIABLE
        for i in plain.get_subscriptions_info_by_topic("/manta/odometry")), 5.0)


@pytest.mark.parametrize("override, words", [
    ({"/odometry": {"subscription": {"reliability": "sometimes"}}}, "not one of"),
    ({"/odometry": {"subscription": {"depth": -1}}}, "integer >= 0"),
    ({"/odometry": {"subscription": {"reliabilty": "reliable"}}}, "unknown QoS policy"),
    ({"odometry": {"subscription": {"depth": 3}}}, "full topic name"),
])
def test_a_bad_qos_override_is_refused_naming_file_and_key(ros, tmp_path, override, words):
    site = {"/**/risk_manager": {"ros__parameters": {"qos_overrides": override}}}
    f = _write(tmp_path, "bad.yaml", site)
    with pytest.raises(ParameterError) as e:
        RiskManagerNode(context=ros.context, params_files=[(f, site)])
    assert f in str(e.value) and "qos_overrides." in str(e.value) and words in str(e.value)


@pytest.mark.parametrize("durability", [DurabilityPolicy.VOLATILE,
                                        DurabilityPolicy.TRANSIENT_LOCAL])
def test_the_kill_switch_is_heard_from_volatile_and_latching_publishers(ros, durability):
    """``ros2 topic pub`` and vortex-auv's operation mode manager publish the kill switch
    reliable and volatile, which a transient-local reader alone would not match."""
    alloc = ros.add(ThrustAllocatorNode(context=ros.context, parameter_overrides=ROBOT))
    op = ros.add(Node("operator", context=ros.context))
    pub = op.create_publisher(Bool, C.KILL_SWITCH.name, QoSProfile(
        depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=durability))
    assert ros.spin_until(lambda: pub.get_subscription_count() >= 1, 10.0)
    ros.spin_for(0.2)
    pub.publish(Bool(data=True))
    assert ros.spin_until(lambda: alloc.operator.killed, 5.0)
    pub.publish(Bool(data=False))
    assert ros.spin_until(lambda: not alloc.operator.killed, 5.0)
