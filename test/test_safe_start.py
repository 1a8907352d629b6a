"""The safe start on the robot (issue 19, item 1): the nodes started with the robot's params files
(config/nodes.yaml + config/tuning.yaml) command no thrust until the operator's latched kill
switch and operation mode arm them, and the mission waits for the start (service or switch) and
its countdown; the countdown's core without ROS."""
from __future__ import annotations

import math

import numpy as np
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import Bool, UInt8

from vortex_common.config import load_yaml
from vortex_common.control_modes import ControlMode
from vortex_control.controller_node import ControllerNode
from vortex_control.thrust_allocator_node import ThrustAllocatorNode
from vortex_guidance.guidance_node import GuidanceNode
from vortex_msgs_py import contract as C
from vortex_msgs_py import convert as V
from vortex_supervisor.mission_manager_node import MissionManagerNode
from vortex_supervisor.start import StartCountdown
from conftest import REPO

STACK = [REPO / "config" / "nodes.yaml", REPO / "config" / "tuning.yaml"]
NS = 1_000_000_000
STEP = 20_000_000


def robot_node(ros, cls, *extra: Parameter):
    """``cls`` as the robot launch starts it: both params files, nothing of SIL's."""
    args = ["--ros-args"]
    for f in STACK:
        args += ["--params-file", str(f)]
    return ros.add(cls(context=ros.context, cli_args=args,
                       params_files=[(str(f), load_yaml(f)) for f in STACK],
                       parameter_overrides=[Parameter("use_sim_time", value=True), *extra]))


class Bench(Node):
    """The vehicle's estimator and the operator's tool: odometry, /clock, a DP setpoint, the
    latched kill switch, operation mode and start switch; keeps the forces and mission states."""

    def __init__(self, context) -> None:
        super().__init__("bench", context=context)
        self.pub = {t.name: self.create_publisher(t.msg_type, t.name, t.qos) for t in (
            C.CLOCK, C.ODOMETRY, C.CONTROL_MODE, C.DP_SETPOINT, C.KILL_SWITCH, C.OPERATION_MODE,
            C.START_SWITCH)}
        self.forces: list = []
        self.states: list[str] = []
        self.create_subscription(C.FORCES.msg_type, C.FORCES.name, self.forces.append,
                                 C.reader_qos(C.FORCES))
        self.create_subscription(C.MISSION_STATE.msg_type, C.MISSION_STATE.name,
                                 lambda m: self.states.append(m.data),
                                 C.reader_qos(C.MISSION_STATE))

    def send(self, t, msg) -> None:
        self.pub[t.name].publish(msg)


def steps(ros, bench, nodes, t0: int, n: int) -> int:
    """``n`` control steps from ``t0`` [ns]: /clock, then the odometry at the vehicle's pose."""
    t = t0
    for _ in range(n):
        t += STEP
        bench.send(C.CLOCK, V.clock_msg(t))
        assert ros.spin_until(lambda: all(x.get_clock().now().nanoseconds >= t for x in nodes), 5.0)
        bench.send(C.ODOMETRY, V.odometry_msg(t, (0.0, 0.0, 1.0, 0.0, 0.0, 0.0), (0.0,) * 6))
        ros.spin_for(0.03)
    return t


def peak(forces) -> float:
    return max((float(np.abs(V.forces_from_msg(m, 8)).max()) for m in forces), default=math.nan)


def test_the_robot_params_give_no_thrust_until_the_operator_arms_it(ros):
    gd = robot_node(ros, GuidanceNode)
    ctl = robot_node(ros, ControllerNode)
    alloc = robot_node(ros, ThrustAllocatorNode)
    chain = (gd, ctl, alloc)
    bench = ros.add(Bench(ros.context))
    assert all(n.operator.killed and n.operator.mode == C.OPERATION_MANUAL for n in chain)
    assert ros.spin_until(lambda: bench.pub[C.ODOMETRY.name].get_subscription_count() >= 2
                          and bench.pub[C.KILL_SWITCH.name].get_subscription_count() >= 3
                          and bench.pub[C.DP_SETPOINT.name].get_subscription_count() >= 1, 10.0)
    bench.send(C.CONTROL_MODE, V.mode_msg(ControlMode.DP))
    bench.send(C.DP_SETPOINT, V.setpoint_msg(0, 1.0, 0.0, 0.0, 1.0))    # 1 m ahead
    t = steps(ros, bench, chain, NS, 25)
    assert ctl.published[C.WRENCH.name] == 0                   # MANUAL: commands nothing
    assert bench.forces and peak(bench.forces) == 0.0          # killed: zero forces only
    # the kill switch released, still MANUAL: the stack does not drive
    bench.send(C.KILL_SWITCH, Bool(data=False))
    assert ros.spin_until(lambda: not any(n.operator.killed for n in chain), 5.0)
    seen = len(bench.forces)
    t = steps(ros, bench, chain, t, 25)
    assert ctl.published[C.WRENCH.name] == 0
    assert all(not np.any(V.forces_from_msg(m, 8)) for m in bench.forces[seen:])  # none, or 0
    # armed: AUTONOMOUS
    bench.send(C.OPERATION_MODE, UInt8(data=C.OPERATION_AUTONOMOUS))
    assert ros.spin_until(lambda: all(n.operator.autonomous for n in chain), 5.0)
    seen = len(bench.forces)
    steps(ros, bench, chain, t, 25)
    assert ctl.published[C.WRENCH.name] > 10
    assert peak(bench.forces[seen:]) > 1.0                     # thrust towards the setpoint


def test_the_robot_mission_waits_for_the_start_switch_and_counts_down(ros, tmp_path):
    mm = robot_node(ros, MissionManagerNode,
                    Parameter("objective_file", value=str(tmp_path / "objective.json")))
    bench = ros.add(Bench(ros.context))
    assert mm.p["start_delay_s"] < 0 and mm.p["start_countdown_s"] == 10.0   # the robot's
    assert ros.spin_until(lambda: bench.pub[C.START_SWITCH.name].get_subscription_count() >= 2
                          and bench.pub[C.CLOCK.name].get_subscription_count() >= 1, 10.0)
    bench.send(C.KILL_SWITCH, Bool(data=False))
    bench.send(C.OPERATION_MODE, UInt8(data=C.OPERATION_AUTONOMOUS))
    assert ros.spin_until(lambda: mm.operator.autonomous, 5.0)

    def run_to(t_s: float, start: float) -> None:
        t = start
        while t < t_s - 1e-9:
            t = min(t + 0.5, t_s)
            bench.send(C.CLOCK, V.clock_msg(int(t * NS)))
            bench.send(C.ODOMETRY, V.odometry_msg(int(t * NS), (0.0, 0.0, 0.5, 0, 0, 0),
                                                  (0.0,) * 6))
            ros.spin_for(0.05)
    run_to(30.0, 0.0)                        # 30 s armed, no start: it waits
    ros.spin_for(0.3)
    assert bench.states and set(bench.states) == {"Idle"}
    bench.send(C.START_SWITCH, Bool(data=True))             # the magnet: counts 10 s
    assert ros.spin_until(lambda: mm.countdown.counting, 5.0)
    run_to(39.0, 30.0)
    ros.spin_for(0.3)
    assert set(bench.states) == {"Idle"}, bench.states
    run_to(41.0, 39.0)
    assert ros.spin_until(lambda: bench.states[-1] != "Idle", 5.0)
    # (the state path: fed no perception, the started mission may say a hold for it)
    assert V.mission_state_parts(bench.states[-1])[0] == f"{mm.mission.tasks[0].name}/SetDepth"


# ----------------------------------------------------------------------------- the core
def test_a_countdown_starts_once_at_its_end_and_can_be_cancelled():
    c = StartCountdown(10.0)
    assert not c.due(100.0) and math.isnan(c.left_s(0.0))     # nothing asked
    assert c.request(5.0) and not c.request(6.0)              # a second request is refused
    assert c.left_s(8.0) == pytest.approx(7.0)
    assert c.cancel() and not c.counting and not c.cancel()
    assert c.request(20.0)
    assert not c.due(29.999) and c.due(30.0) and not c.due(31.0)   # once
    assert not c.request(40.0)                                # it has started
    assert StartCountdown(0.0).request(1.0)


@pytest.mark.parametrize("bad", [-1.0, math.nan, math.inf])
def test_a_bad_countdown_is_refused_naming_it(bad):
    with pytest.raises(ValueError, match="start_countdown_s"):
        StartCountdown(bad)
