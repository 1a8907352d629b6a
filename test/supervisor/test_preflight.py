"""vortex-preflight (issue 19, item 4) against a SIL run in real time (path A): ``--dry-run``
passes every check; with the robot's expectations the nodes SIL does not run are named missing;
with the simulator stopped the odometry is named stale; bad options are one line, exit 2; and
the checks' evaluation without ROS."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from rclpy.node import Node

from rosutil import processes_in_domain
from vortex_msgs_py import contract as C
from vortex_supervisor.preflight import Result, Stream, check_stream, expected_nodes

BIN = Path(sys.executable).parent


def preflight(env, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([str(BIN / "vortex-preflight"), *args], env=env, capture_output=True,
                          text=True, timeout=120)


def test_preflight_against_a_sil_run(ros, tmp_path):
    env = dict(os.environ, ROS_DOMAIN_ID=str(ros.domain), ROS_LOG_DIR=str(tmp_path / "log"),
               ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", TMPDIR=str(tmp_path))
    sil = subprocess.Popen([str(BIN / "vortex-sil"), "--scenario", "path_a", "--real-time",
                            "--duration", "60", "--processes"], env=env, text=True,
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        heard = []
        listener = ros.add(Node("listener", context=ros.context))
        listener.create_subscription(C.REFERENCE.msg_type, C.REFERENCE.name, heard.append,
                                     C.QOS_SENSOR)
        assert ros.spin_until(lambda: len(heard) > 20, 60.0), "the SIL run did not start"
        ok = preflight(env, "--dry-run")
        assert ok.returncode == 0, ok.stdout + ok.stderr
        lines = ok.stdout.splitlines()
        for name in ("node guidance", "node controller", "node thrust_allocator",
                     "node simulator", "node waypoint_source", "topic /odometry",
                     "topic /guidance/reference", "kill switch", "thruster 7"):
            assert any(ln.startswith(f"[PASS] {name}:") for ln in lines), (name, ok.stdout)
        assert any(ln.startswith("[PASS] params ") and "nodes.yaml" in ln for ln in lines)
        assert lines[-1].endswith("checks, 0 failed"), lines[-1]
        # the vehicle's expectations: what SIL does not run is missing, named
        robot = preflight(env)
        assert robot.returncode == 1
        assert "[FAIL] node thruster_interface: missing from the graph" in robot.stdout
        assert "[FAIL] node mission_manager: missing from the graph" in robot.stdout
        assert "thruster_interface" in robot.stdout.splitlines()[-1]
        # the simulator stopped: no odometry (nor references) any more
        sim = [p for p, c in processes_in_domain(ros.domain) if "vortex-simulator" in c]
        assert sim
        os.kill(sim[0], signal.SIGSTOP)
        try:
            stale = preflight(env, "--dry-run")
        finally:
            os.kill(sim[0], signal.SIGCONT)
        assert stale.returncode == 1, stale.stdout
        odo = next(ln for ln in stale.stdout.splitlines() if "topic /odometry" in ln)
        assert odo.startswith("[FAIL]") and ("stale" in odo or "no message" in odo), odo
        assert "topic /odometry" in stale.stdout.splitlines()[-1]
    finally:
        sil.send_signal(signal.SIGINT)
        sil.communicate(timeout=60)
    assert processes_in_domain(ros.domain) == []


@pytest.mark.parametrize("args, words", [(["--window-s", "0"], "--window-s"),
                                         (["--spin-force", "50"], "--spin-force"),
                                         (["--namespace", "manta"], "--namespace"),
                                         (["--bogus"], "unrecognized")])
def test_bad_options_are_one_line_exit_2(args, words):
    r = preflight(dict(os.environ, ROS_DOMAIN_ID="229"), *args)
    assert r.returncode == 2 and r.stderr.startswith("vortex-preflight: error:") and words in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr


# ----------------------------------------------------------------------------- without ROS
def test_a_stream_is_judged_on_rate_silence_and_stamp_age():
    s = Stream(C.ODOMETRY, 40.0, 0.5)
    at_50 = [k * 0.02 for k in range(100)]                     # 2 s at 50 Hz, ending at 1.98
    assert check_stream(s, at_50, 1_980_000_000, 2_000_000_000, 2.0, 2.0).ok
    slow = check_stream(s, at_50[::3], 1_980_000_000, 2_000_000_000, 2.0, 2.0)
    assert not slow.ok and "below 40 Hz" in slow.detail
    silent = check_stream(s, at_50, 1_980_000_000, 2_000_000_000, 3.5, 2.0)
    assert not silent.ok and "no message for 1.5 s" in silent.detail
    old = check_stream(s, at_50, 1_000_000_000, 2_000_000_000, 2.0, 2.0)
    assert not old.ok and "1.00 s old" in old.detail
    none = check_stream(s, [], None, None, 2.0, 2.0)
    assert not none.ok and none.detail == "no message in 2 s"
    assert Result("x", False, "y").line() == "[FAIL] x: y"


def test_the_expected_nodes_follow_the_graph():
    assert "thruster_interface" in expected_nodes(set(), dry_run=False)
    route = expected_nodes({"guidance"}, dry_run=True)
    assert "waypoint_source" in route and "mission_manager" not in route
    mission = expected_nodes({"mission_manager"}, dry_run=True)
    assert {"risk_manager", "control_mode_manager", "perception"} <= set(mission)
    assert "thruster_interface" not in mission


def test_each_thruster_is_spun_alone_when_confirmed_and_the_kill_switch_stays_on(ros, tmp_path):
    """The vehicle's end of the chain (allocator and thruster interface, started as the robot
    starts them: killed): with ``--yes`` each thruster's ESC channel leaves neutral alone, one
    after the other, and the kill switch the operator never released is left on."""
    import time

    from vortex_control.thrust_allocator_node import ThrustAllocatorNode
    from vortex_control.thruster_interface_node import ThrusterInterfaceNode
    ti = ros.add(ThrusterInterfaceNode(context=ros.context))
    alloc = ros.add(ThrustAllocatorNode(context=ros.context))
    assert ti.killed and alloc.operator.killed                 # the safe start
    env = dict(os.environ, ROS_DOMAIN_ID=str(ros.domain), ROS_LOG_DIR=str(tmp_path / "log"),
               ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    p = subprocess.Popen([str(BIN / "vortex-preflight"), "--yes", "--window-s", "1"], env=env,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    end = time.monotonic() + 90
    while p.poll() is None and time.monotonic() < end:
        ros.spin_for(0.05)
    out, err = p.communicate(timeout=10)
    assert p.returncode == 1, err                              # no odometry, nodes missing
    spun = [ln for ln in out.splitlines() if ln.startswith("[PASS] thruster ")]
    assert len(spun) == 8, out
    channels = {ln.split("ESC channel ")[1].split(")")[0] for ln in spun}
    assert len(channels) == 8                                  # one channel each, all of them
    assert "[PASS] kill switch:" in out and "left on" in out
    ros.spin_for(0.3)
    assert ti.killed and alloc.operator.killed                 # as the operator had it
