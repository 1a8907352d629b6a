"""The supervisor's nodes (vortex_supervisor/*_node.py) fed from a test node: what they publish,
the start and abort services, bad input counted and survived."""
from __future__ import annotations

import math

import numpy as np
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_srvs.srv import Trigger

from rosutil import released
from vortex_msgs_py import contract as C
from vortex_msgs_py import convert as V
from vortex_supervisor.control_mode_manager_node import ControlModeManagerNode
from vortex_supervisor.mission_manager_node import MissionManagerNode
from vortex_supervisor.risk_manager_node import RiskManagerNode

NS = 1_000_000_000
SIM_TIME = [Parameter("use_sim_time", value=True), *released()]
#: The control-mode manager without its watch of the risk manager's heartbeat
UNWATCHED = [Parameter("risk_timeout_s", value=0.0)]


class Probe(Node):
    """Publishes on the supervisor's inputs and keeps what it publishes."""

    INPUTS = (C.CLOCK, C.ODOMETRY, C.PERCEPTION_OBSTACLES, C.MODE_REQUEST, C.RISK_STATE,
              C.RISK_HEARTBEAT, C.LEAK, C.BATTERY, C.HEALTH, *C.PERCEPTION_CLASSES.values())
    OUTPUTS = (C.CONTROL_MODE, C.RISK_STATE, C.MISSION_STATE, C.MODE_REQUEST, C.DP_SETPOINT,
               C.SPEED, C.WAYPOINTS)

    def __init__(self, context) -> None:
        super().__init__("probe", context=context)
        self.pub = {t.name: self.create_publisher(t.msg_type, t.name, t.qos) for t in self.INPUTS}
        self.got = {t.name: [] for t in self.OUTPUTS}
        for t in self.OUTPUTS:
            self.create_subscription(t.msg_type, t.name, self.got[t.name].append, C.reader_qos(t))

    def send(self, t, msg) -> None:
        self.pub[t.name].publish(msg)

    def last(self, t):
        return self.got[t.name][-1].data if self.got[t.name] else None


def wait_matched(ros, probe, topics) -> None:
    assert ros.spin_until(lambda: all(probe.pub[t.name].get_subscription_count() >= 1
                                      for t in topics), 10.0)


def test_control_mode_manager_follows_the_mission_and_the_risk(ros):
    ros.add(ControlModeManagerNode(context=ros.context, parameter_overrides=UNWATCHED))
    probe = ros.add(Probe(ros.context))
    wait_matched(ros, probe, (C.MODE_REQUEST, C.RISK_STATE))
    ros.spin_for(0.3)
    assert probe.got[C.CONTROL_MODE.name] == []               # nothing before a request
    probe.send(C.MODE_REQUEST, V.mode_request_msg("MANEUVER"))
    assert ros.spin_until(lambda: probe.last(C.CONTROL_MODE) == "MANEUVER")
    probe.send(C.RISK_STATE, V.risk_state_msg(C.RISK_HANDLING))
    assert ros.spin_until(lambda: probe.last(C.CONTROL_MODE) == "RISK_DP")
    probe.send(C.MODE_REQUEST, V.mode_request_msg("DP"))       # waits behind the risk
    probe.send(C.RISK_STATE, V.risk_state_msg(C.RISK_NORMAL))
    assert ros.spin_until(lambda: probe.last(C.CONTROL_MODE) == "DP")
    assert [m.data for m in probe.got[C.CONTROL_MODE.name]] == ["MANEUVER", "RISK_DP", "DP"]


def test_control_mode_manager_rejects_what_it_cannot_take(ros):
    cm = ros.add(ControlModeManagerNode(context=ros.context, parameter_overrides=UNWATCHED))
    probe = ros.add(Probe(ros.context))
    wait_matched(ros, probe, (C.MODE_REQUEST, C.RISK_STATE))
    from std_msgs.msg import String
    probe.send(C.MODE_REQUEST, String(data="RISK_DP"))        # the mission cannot ask for it
    probe.send(C.RISK_STATE, String(data="Panic"))
    assert ros.spin_until(lambda: cm.rejected["mode request"] == 1
                          and cm.rejected["risk state"] == 1)
    probe.send(C.MODE_REQUEST, V.mode_request_msg("MANEUVER"))
    assert ros.spin_until(lambda: probe.last(C.CONTROL_MODE) == "MANEUVER")


def test_control_mode_manager_counts_a_silent_risk_manager_as_a_risk(ros):
    cm = ros.add(ControlModeManagerNode(context=ros.context, parameter_overrides=SIM_TIME))
    probe = ros.add(Probe(ros.context))
    wait_matched(ros, probe, (C.MODE_REQUEST, C.RISK_HEARTBEAT, C.CLOCK))
    probe.send(C.MODE_REQUEST, V.mode_request_msg("MANEUVER"))

    def at(t_s, beat=True):
        probe.send(C.CLOCK, V.clock_msg(int(t_s * NS)))
        if beat:
            probe.send(C.RISK_HEARTBEAT, V.clock_msg(int(t_s * NS)))
        ros.spin_for(0.12)
    for k in range(1, 6):
        at(0.1 * k)
    assert ros.spin_until(lambda: probe.last(C.CONTROL_MODE) == "MANEUVER")
    for k in range(6, 25):                      # silent from 0.5 s: stale after 1.5 s
        at(0.1 * k, beat=False)
    assert ros.spin_until(lambda: probe.last(C.CONTROL_MODE) == "RISK_DP")
    assert cm.updater.run()[1].startswith("risk manager silent for more than 1 s")
    at(2.5)
    assert ros.spin_until(lambda: probe.last(C.CONTROL_MODE) == "MANEUVER")
    assert [m.data for m in probe.got[C.CONTROL_MODE.name]] == ["MANEUVER", "RISK_DP",
                                                                "MANEUVER"]


def odometry(t_ns, x=0.0, y=0.0, psi=0.0):
    return V.odometry_msg(t_ns, (x, y, 1.5, 0.0, 0.0, psi), (0.0,) * 6)


def test_risk_manager_handles_an_obstacle_ahead_and_survives_bad_input(ros):
    # (stamps of 1 s against the wall clock: no blackout and backlog checks, which would find
    # them decades old)
    rm = ros.add(RiskManagerNode(context=ros.context, parameter_overrides=[
        Parameter("clear_s", value=0.5), Parameter("keep_clear_m", value=0.0),
        Parameter("blackout_s", value=0.0)]))
    probe = ros.add(Probe(ros.context))
    wait_matched(ros, probe, (C.ODOMETRY, C.PERCEPTION_OBSTACLES))
    assert ros.spin_until(lambda: probe.last(C.RISK_STATE) == C.RISK_NORMAL)   # latched at start
    probe.send(C.ODOMETRY, odometry(NS))
    ros.spin_for(0.1)
    bad = V.pose_array_msg(NS, np.array([[1.0, math.nan, 1.5, 0.0]]))
    probe.send(C.PERCEPTION_OBSTACLES, bad)
    assert ros.spin_until(lambda: rm.rejected["obstacles"] == 1)
    # seen in 4 frames (the world model's confirmation of an obstacle), then 3 m ahead (out of
    # the 2 m zone; where it was, it is not seen: that track is deleted)
    for k in range(40):
        t = NS + k * NS // 10
        probe.send(C.ODOMETRY, odometry(t))
        ahead = [[1.5, 0.2, 1.5, 0.0]] if k < 4 else [[3.5, 0.2, 1.5, 0.0]]
        probe.send(C.PERCEPTION_OBSTACLES, V.pose_array_msg(t, np.array(ahead)))
        ros.spin_for(0.03)
        if k == 2:
            assert probe.last(C.RISK_STATE) == C.RISK_NORMAL      # not yet confirmed
        if k == 5:
            assert ros.spin_until(lambda: probe.last(C.RISK_STATE) == C.RISK_HANDLING)
    assert ros.spin_until(lambda: probe.last(C.RISK_STATE) == C.RISK_NORMAL)
    assert rm.events == 1


@pytest.fixture
def mission_node(ros, tmp_path):
    params = SIM_TIME + [Parameter("start_delay_s", value=-1.0),
                         Parameter("objective_file", value=str(tmp_path / "objective.json"))]
    mm = ros.add(MissionManagerNode(context=ros.context, parameter_overrides=params))
    probe = ros.add(Probe(ros.context))
    wait_matched(ros, probe, (C.CLOCK, C.ODOMETRY))
    return mm, probe


def call(ros, node, name):
    client = node.create_client(Trigger, name)
    assert client.wait_for_service(timeout_sec=10.0)
    future = client.call_async(Trigger.Request())
    assert ros.spin_until(future.done, 10.0)
    return future.result()


def tick(ros, probe, t_s):
    probe.send(C.CLOCK, V.clock_msg(int(t_s * NS)))
    probe.send(C.ODOMETRY, odometry(int(t_s * NS)))
    ros.spin_for(0.15)


def test_mission_manager_publishes_dp_at_once_and_starts_on_the_service(ros, mission_node):
    mm, probe = mission_node
    # before any clock: DP requested (the control mode is known, the guidance can hold)
    assert ros.spin_until(lambda: probe.last(C.MODE_REQUEST) == "DP")
    assert ros.spin_until(lambda: probe.last(C.MISSION_STATE) == "Idle")
    for k in range(1, 6):
        tick(ros, probe, k * 0.1)
    assert probe.last(C.MISSION_STATE) == "Idle"              # start_delay_s < 0: waits
    reply = call(ros, probe, C.SERVICE_START)
    assert reply.success and reply.message == "starting"
    assert not call(ros, probe, C.SERVICE_START).success      # only once
    for k in range(6, 10):
        tick(ros, probe, k * 0.1)
    assert ros.spin_until(lambda: state_of(probe) == "EnterGate/SetDepth")
    sp = V.setpoint_from_msg(probe.got[C.DP_SETPOINT.name][-1])
    assert sp[3] == 1.5                                       # the task's depth
    assert probe.last(C.SPEED) == pytest.approx(0.4)
    assert (mm.stats()["mission_history"][0]) == "EnterGate/SetDepth"


def state_of(probe) -> str:
    """The state path of the last mission state (without the hold it may say: with no
    perception or heartbeat fed, a started mission holds for them)."""
    return V.mission_state_parts(probe.last(C.MISSION_STATE) or "")[0]


def test_mission_manager_abort_holds_then_surfaces(ros, mission_node):
    mm, probe = mission_node
    call(ros, probe, C.SERVICE_START)
    for k in range(1, 4):
        tick(ros, probe, k * 0.1)
    reply = call(ros, probe, C.SERVICE_ABORT)
    assert reply.success
    t = 0.4
    # the published state says why it aborts (the reason MissionFailed will give)
    surfacing = "Aborting/Surface (aborting: aborted by operator)"
    while probe.last(C.MISSION_STATE) != surfacing and t < 10.0:
        tick(ros, probe, t)
        t += 0.5
    assert probe.last(C.MISSION_STATE) == surfacing
    assert V.setpoint_from_msg(probe.got[C.DP_SETPOINT.name][-1])[3] == 0.0   # to the surface
    probe.send(C.ODOMETRY, V.odometry_msg(int(t * NS), (0.0, 0.0, 0.05, 0, 0, 0), (0.0,) * 6))
    probe.send(C.CLOCK, V.clock_msg(int((t + 0.2) * NS)))
    assert ros.spin_until(lambda: (probe.last(C.MISSION_STATE) or "").startswith("MissionFailed"))
    assert probe.last(C.MISSION_STATE) == "MissionFailed: aborted by operator"
    assert not call(ros, probe, C.SERVICE_ABORT).success      # nothing left to abort


def test_mission_manager_counts_bad_perception_and_goes_on(ros, mission_node):
    mm, probe = mission_node
    from geometry_msgs.msg import PoseArray
    wrong_frame = PoseArray()
    wrong_frame.header.frame_id = "base_link"
    probe.send(C.PERCEPTION_CLASSES["gate"], wrong_frame)
    probe.send(C.PERCEPTION_CLASSES["buoy"],
               V.pose_array_msg(NS, np.array([[math.inf, 0.0, 1.0, 0.0]])))
    assert ros.spin_until(lambda: mm.rejected["gate poses"] == 1 and mm.rejected["buoy poses"] == 1)
    assert call(ros, probe, C.SERVICE_START).success
    for k in range(1, 5):
        tick(ros, probe, k * 0.1)
    assert ros.spin_until(lambda: state_of(probe) == "EnterGate/SetDepth")


def test_mission_manager_takes_the_health_inputs_and_surfaces_for_a_leak(ros, mission_node):
    mm, probe = mission_node
    m = mm.allocator.count

    def alive(t_s):
        probe.send(C.RISK_HEARTBEAT, V.clock_msg(int(t_s * NS)))
        probe.send(C.PERCEPTION_OBSTACLES, V.pose_array_msg(int(t_s * NS), np.zeros((0, 4))))
        probe.send(C.BATTERY, V.battery_msg(int(t_s * NS), 80.0, 16.0))
        tick(ros, probe, t_s)
    call(ros, probe, C.SERVICE_START)
    for k in range(1, 6):
        alive(0.1 * k)
    assert ros.spin_until(lambda: state_of(probe) == "EnterGate/SetDepth")
    assert mm.core.conditions == {}
    assert mm.battery == (pytest.approx(80.0), pytest.approx(16.0))
    # one thruster lost: the rest reach the mission's needs, it goes on (reported)
    dead = [1.0] * m
    dead[3] = 0.0
    probe.send(C.HEALTH, V.health_msg(NS, "simulator", dead))
    alive(0.6)
    assert ros.spin_until(lambda: mm.reach is not None)
    alive(0.7)
    assert mm.core.responses == {"thruster_lost": "report"}, mm.core.conditions
    assert "thruster 3 failed" in mm.updater.run()[1]
    # a leak: at once to the surface, MissionFailed naming it
    probe.send(C.LEAK, V.leak_msg(True))
    ros.spin_for(0.1)
    alive(0.8)
    assert ros.spin_until(lambda: probe.last(C.MISSION_STATE) ==
                          "Aborting/Surface (aborting: leak: water in the hull (leak sensor))")
    level, message, values = mm.updater.run()
    assert level == V.DIAG_ERROR and "health: leak: water in the hull (leak sensor) -> surface" \
        in message
    assert dict(values)["health conditions"] == "leak, thruster_lost"
    probe.send(C.ODOMETRY, V.odometry_msg(NS, (0.0, 0.0, 0.05, 0, 0, 0), (0.0,) * 6))
    probe.send(C.CLOCK, V.clock_msg(int(1.0 * NS)))
    assert ros.spin_until(lambda: (probe.last(C.MISSION_STATE) or "").startswith("MissionFailed"))
    assert probe.last(C.MISSION_STATE) == "MissionFailed: leak: water in the hull (leak sensor)"
