"""The perception emulator node (vortex_sim/perception_node.py) in-process, fed odometry by a test
node: a frame at each camera period, stamped like its odometry, with what the core computes;
empty arrays when nothing is seen; the latched markers; the pinger frequency switch; bad input
rejected; bad parameters refused in one line."""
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

from vortex_msgs_py import contract as C
from vortex_msgs_py import convert as V
from vortex_sim.perception import Perception
from vortex_sim.perception_node import PerceptionNode
from vortex_sim.world import CLASSES
from vortex_sim.world_file import load_world

NS = 1_000_000_000
STEP = 20_000_000                     # 50 Hz odometry
BIN = Path(sys.executable).parent
OUT = [*C.PERCEPTION_CLASSES.values(), C.PERCEPTION_OBSTACLES, C.PINGER, C.WORLD_OBSTACLES]


class Probe(Node):
    """Publishes odometry and the pinger frequency, keeps everything perception publishes."""

    def __init__(self, context) -> None:
        super().__init__("probe", context=context)
        self.odom = self.create_publisher(C.ODOMETRY.msg_type, C.ODOMETRY.name, C.ODOMETRY.qos)
        self.freq = self.create_publisher(C.PINGER_FREQUENCY.msg_type, C.PINGER_FREQUENCY.name,
                                          C.PINGER_FREQUENCY.qos)
        self.got = {t.name: [] for t in OUT + [C.WORLD_MARKERS]}
        for t in OUT + [C.WORLD_MARKERS]:
            self.create_subscription(t.msg_type, t.name, self.got[t.name].append, C.reader_qos(t))

    def send(self, t_ns, eta):
        self.odom.publish(V.odometry_msg(t_ns, eta, np.zeros(6)))


def stamps(msgs):
    return [V.stamp_ns(m.header.stamp) for m in msgs]


@pytest.fixture
def graph(ros):
    node = ros.add(PerceptionNode(context=ros.context))
    probe = ros.add(Probe(ros.context))
    assert ros.spin_until(lambda: probe.odom.get_subscription_count() >= 1
                          and probe.freq.get_subscription_count() >= 1
                          and all(probe.count_publishers(t.name) for t in OUT), 10.0)
    assert ros.spin_until(lambda: len(probe.got[C.WORLD_MARKERS.name]) == 1, 10.0)
    return node, probe


def eta_at(k):
    """A pose moving north through the gate at 0.5 m/s, 1.5 m deep."""
    return np.array([0.5 * k * STEP / NS, 0.5, 1.5, 0.0, 0.0, 0.0])


def test_frames_at_the_camera_rate_with_what_the_core_sees(ros, graph):
    node, probe = graph
    for k in range(31):                                   # 0 .. 0.6 s
        probe.send(k * STEP, eta_at(k))
        if k == 0:
            probe.send(0, eta_at(0))                      # the lockstep's resent first step
    want = [k * 100_000_000 for k in range(7)]
    assert ros.spin_until(lambda: all(len(probe.got[t.name]) >= 7 for t in OUT), 10.0)
    ros.spin_for(0.3)
    per = Perception(load_world("robosub_2019"))
    for t in OUT:
        assert stamps(probe.got[t.name]) == want, t.name
    for j, t_ns in enumerate(want):
        obs = per.observe(t_ns, eta_at(t_ns // STEP))
        for c in CLASSES:
            m = probe.got[C.PERCEPTION_CLASSES[c].name][j]
            assert m.header.frame_id == C.FRAME_WORLD
            _, poses = V.pose_array_from_msg(m)
            np.testing.assert_allclose(poses, obs.objects[c], atol=1e-12)
        _, b, _hz = V.bearing_from_msg(probe.got[C.PINGER.name][j])
        np.testing.assert_allclose(b, obs.pinger_bearing(25000.0), atol=1e-12)
        _, truth = V.pose_array_from_msg(probe.got[C.WORLD_OBSTACLES.name][j])
        np.testing.assert_allclose(truth, per.world.obstacle_states(t_ns / NS), atol=1e-12)
    # the gate is in view, the octagon is not: an empty array, still published
    assert len(probe.got[C.PERCEPTION_GATE.name][0].poses) == 3
    assert all(len(m.poses) == 0 for m in probe.got[C.PERCEPTION_OCTAGON.name])
    assert node.frames == 7


def test_bad_and_out_of_order_odometry_is_rejected(ros, graph):
    node, probe = graph
    probe.send(10 * STEP, eta_at(10))
    bad = V.odometry_msg(11 * STEP, eta_at(11), np.zeros(6))
    bad.pose.pose.position.x = math.nan
    probe.odom.publish(bad)
    probe.send(5 * STEP, eta_at(5))                       # older than the last one
    probe.send(15 * STEP, eta_at(15))
    assert ros.spin_until(lambda: len(probe.got[C.PERCEPTION_GATE.name]) == 2, 10.0)
    ros.spin_for(0.3)
    assert node.rejected["odometry"] == 2
    assert stamps(probe.got[C.PERCEPTION_GATE.name]) == [200_000_000, 300_000_000]


def test_pinger_frequency_selects_the_pinger(ros, graph):
    node, probe = graph
    world = load_world("robosub_2019")
    probe.send(0, eta_at(0))
    assert ros.spin_until(lambda: len(probe.got[C.PINGER.name]) == 1, 10.0)
    probe.freq.publish(V.frequency_msg(30000.0))                   # the octagon's
    assert ros.spin_until(lambda: node.frequency == 30000.0, 10.0)
    turned = eta_at(5) + [0.0, 0.0, 0.0, 0.0, 0.0, 0.4]
    probe.send(5 * STEP, turned)
    assert ros.spin_until(lambda: len(probe.got[C.PINGER.name]) == 2, 10.0)
    _, b, _hz = V.bearing_from_msg(probe.got[C.PINGER.name][1])
    d = world.pingers[1].position - turned[:3]
    R = np.array([[math.cos(0.4), -math.sin(0.4), 0], [math.sin(0.4), math.cos(0.4), 0],
                  [0, 0, 1]])
    np.testing.assert_allclose(b, R.T @ d / np.linalg.norm(d), atol=1e-12)
    probe.freq.publish(V.frequency_msg(12345.0))                   # no such pinger
    assert ros.spin_until(lambda: node.frequency == 12345.0, 10.0)
    probe.send(10 * STEP, eta_at(10))
    assert ros.spin_until(lambda: len(probe.got[C.PERCEPTION_GATE.name]) == 3, 10.0)
    ros.spin_for(0.3)
    assert len(probe.got[C.PINGER.name]) == 2                      # nothing published
    probe.freq.publish(V.frequency_msg(-1.0))
    assert ros.spin_until(lambda: node.rejected["pinger frequency"] == 1, 10.0)
    assert node.frequency == 12345.0


def test_markers_are_latched_for_a_late_subscriber(ros, graph):
    node, probe = graph
    late = ros.add(Node("late", context=ros.context))
    got = []
    late.create_subscription(C.WORLD_MARKERS.msg_type, C.WORLD_MARKERS.name, got.append,
                             C.WORLD_MARKERS.qos)
    assert ros.spin_until(lambda: len(got) == 1, 10.0)
    markers = got[0].markers
    world = load_world("robosub_2019")
    assert len(markers) == len(world.display_items())
    assert all(m.header.frame_id == C.FRAME_WORLD for m in markers)
    assert {m.ns for m in markers} >= {o.name for o in world.objects} | {"basin_surface", "dock"}
    ids = [(m.ns, m.id) for m in markers]
    assert len(set(ids)) == len(ids)                                # unique per namespace


def test_camera_rate_and_zones_are_parameters(ros):
    node = ros.add(PerceptionNode(context=ros.context, parameter_overrides=[
        Parameter("camera_rate_hz", value=5.0), Parameter("front_range_m", value=3.0)]))
    assert node.period_ns == 200_000_000
    assert node.perception.zones.front_range_m == 3.0
    d = node.describe_parameter("front_half_angle_deg")
    assert d.description and d.floating_point_range[0].to_value == 180.0


def run_script(domain, *args):
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    return subprocess.run([str(BIN / "vortex-perception"), "--ros-args", *args],
                          capture_output=True, text=True, timeout=60, env=env)


@pytest.mark.parametrize("args, words", [
    (["-p", "world_file:=atlantis"], "atlantis.yaml: no such file"),
    (["-p", "dropouts_s:=1-2"], "dropouts_s: '1-2' is not start:end"),
    (["-p", "miss_probability:=1.5"], "miss_probability"),
])
def test_bad_parameters_are_one_line(request, args, words):
    from rosutil import domain_for
    r = run_script(domain_for(request.node.nodeid), *args)
    assert r.returncode == 2, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if "error:" in ln]
    assert len(lines) == 1 and "Traceback" not in r.stderr and words in lines[0], r.stderr
