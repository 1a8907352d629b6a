"""System tests of health -> behaviour (docs/health.md) in SIL: a leak in a mission makes the
vehicle surface and the mission end naming it; a risk manager stopped (SIGSTOP) for 5 s of wall
time before mission_obstacle's crossing (its last leg alone: octagon_leg_obstacle.yaml) counts
as a risk: the vehicle holds and the obstacle stays clear. Each scenario runs once (module fixtures) and every check reads its bag; the in-process
responses to each condition are in test_health.py."""
from __future__ import annotations

import json
import re
import signal
import time
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from rclpy.serialization import deserialize_message

from missionutil import approaches, node_pids, send, when_store_says
from rosutil import domain_for
from test_supervisor_sil import SCENARIOS, Mission
from vortex_common.config import config_path, load_yaml
from vortex_common.control_modes import ControlMode
from vortex_msgs_py import contract as C

pytestmark = [pytest.mark.sil, pytest.mark.ros, pytest.mark.slow]

#: What the checks read (the recorder keeps up with a fast graph when it records little).
TOPICS = ["--topics", C.ODOMETRY.name, C.MISSION_STATE.name, C.RISK_STATE.name,
          C.CONTROL_MODE.name, C.WORLD_OBSTACLES.name, C.RISK_HEARTBEAT.name,
          C.LEAK.name, C.BATTERY.name, C.DIAGNOSTICS.name]
#: How long the risk manager is stopped [s wall] (issue 19).
STOP_S = 5.0
#: What every path of the mission keeps between the hull and an object's surface [m]
#: (config/nodes.yaml's mission manager).
CLEARANCE_M = load_yaml(config_path("nodes.yaml"))["/**/mission_manager"]["ros__parameters"][
    "clearance_m"]


def messages(bag: Path, topic) -> list[tuple[float, object]]:
    """(log time [s], message) of every message of ``topic`` (a contract row) in ``bag``."""
    out = []
    with open(bag, "rb") as fh:
        for _s, _c, msg in make_reader(fh).iter_messages(topics=[topic.name],
                                                         log_time_order=True):
            out.append((msg.log_time / 1e9, deserialize_message(msg.data, topic.msg_type)))
    return out


def node_statuses(bag: Path, node: str) -> list[tuple[float, int, str]]:
    """(log time, level, message) of ``node``'s reports on /diagnostics."""
    out = []
    for t, m in messages(bag, C.DIAGNOSTICS):
        for st in m.status:
            if st.name.rsplit("/", 1)[-1] == node:
                out.append((t, int.from_bytes(st.level, "little") if isinstance(
                    st.level, bytes) else int(st.level), st.message))
    return out


# ----------------------------------------------------------------------------- a leak
@pytest.fixture(scope="module")
def leak(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("leak")
    return Mission(SCENARIOS / "mission_leak.yaml", tmp, domain_for("health::leak"),
                   "--composed", *TOPICS)


def test_a_leak_surfaces_the_vehicle_and_the_mission_fails_naming_it(leak):
    assert leak.returncode == 5, leak.stdout[-2000:] + leak.stderr[-2000:]
    assert leak.left == []
    t_leak = leak.scenario.sensor_faults.leak_at_s
    states = leak.states
    # at once from the task it was in to the surface: no hold first
    assert states[-2:] == ["Aborting/Surface",
                           "MissionFailed: leak: water in the hull (leak sensor)"], states
    assert states[-3].startswith("EnterGate/")
    t_surface = leak.mission.first("Aborting/Surface")
    assert t_leak <= t_surface <= t_leak + 0.5
    # it rose: deeper than 1 m before the leak, at the surface at the end
    before = leak.eta[(leak.t > t_leak - 2.0) & (leak.t < t_leak), 2]
    assert before.min() > 1.0
    assert leak.eta[-1, 2] < leak.scenario.mission.depth_tolerance_m + 0.05
    summary = json.loads((leak.bag.parent / "run.json").read_text())
    assert summary["mission"].startswith("MissionFailed: leak")


def test_the_leak_is_in_the_bag_and_on_diagnostics(leak):
    sensor = messages(leak.bag, C.LEAK)
    assert [m.data for _, m in sensor][:1] == [False] and sensor[-1][1].data is True
    battery = messages(leak.bag, C.BATTERY)
    assert len(battery) >= 60 and 0.85 < battery[-1][1].percentage < 0.9
    reports = [r for r in node_statuses(leak.bag, "mission_manager") if "health: leak" in r[2]]
    assert reports, node_statuses(leak.bag, "mission_manager")[-3:]
    assert all(level == 2 for _, level, _m in reports)            # ERROR
    assert "-> surface" in reports[0][2]


# ----------------------------------------------------------------------------- a risk manager
def stop_risk_manager_when(state: str, after_s: float):
    """A ``kill_when``: SIGSTOP the risk manager for STOP_S of wall time once the objective
    store says ``state`` with a path segment added at ``after_s`` of sim time or later (the
    store's own sim-time mark: where the run is in sim time, whatever the machine's speed),
    then SIGCONT; returns the pids stopped."""
    def due(o) -> bool:
        return o.get("state") == state and any(row[6] >= after_s for row in o.get("segments", []))

    def stop(_store: Path, domain: int) -> list[int]:
        pids = node_pids(domain, "vortex-risk-manager")
        send(pids, signal.SIGSTOP)
        time.sleep(STOP_S)
        send(pids, signal.SIGCONT)
        return pids
    return when_store_says(due, stop, timeout_s=400.0, poll_s=0.02)


@pytest.fixture(scope="module")
def stopped(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("risk_stopped")
    return Mission(SCENARIOS / "octagon_leg_obstacle.yaml", tmp,
                   domain_for("health::risk_stopped"), "--processes", *TOPICS,
                   # (in the mission's lockstep rounds a stopped risk manager would stop the
                   # simulation too: left out of them, it runs on sim time as on the robot)
                   "--outside-rounds", "risk_manager",
                   # the first leg towards the octagon's pinger (added at about 15.4 s): the
                   # ROV comes into the danger zone of a vehicle that goes on at about 31 s
                   kill_when=stop_risk_manager_when("Transition3_SearchForTarget", 15.0))


def heartbeat_gap(bag: Path) -> tuple[float, float]:
    """The longest time in which no heartbeat of the risk manager arrived (the recorder's log
    times, sim time) [s]. (Not their stamps: once it runs again, the risk manager answers the
    frames queued meanwhile, old stamps that fill the gap.)"""
    t = np.array([lt for lt, _m in messages(bag, C.RISK_HEARTBEAT)])
    k = int(np.argmax(np.diff(t)))
    return float(t[k]), float(t[k + 1])


def real_time_factor(stdout: str) -> float:
    """vortex-sil's 'simulated 300.0 s in 36.9 s (8.1x real time)'."""
    return float(re.search(r"\(([0-9.]+)x real time\)", stdout).group(1))


def test_a_stopped_risk_manager_makes_the_vehicle_hold_and_the_obstacle_stays_clear(stopped):
    assert stopped.killed, stopped.stdout[-2000:]
    assert stopped.returncode != 3, stopped.stdout[-2000:]        # no stall
    assert stopped.left == []
    a, b = heartbeat_gap(stopped.bag)
    # STOP_S of wall time: at least as many seconds of sim time (vortex-sil runs faster than
    # real time; 9-40 s of sim time by the machine's speed). The properties the run must show
    # are the ones below, each relative to this gap.
    assert b - a > STOP_S, (a, b)
    # counted as a risk within the timeout: 1 s of sim time and 0.5 s of wall time with nothing
    # from it (at the run's mean speed, twice: the speed varies within a run), and a tick
    rtf = real_time_factor(stopped.stdout)
    risk_dp = [t for t, m in stopped.mission.modes if m == ControlMode.RISK_DP and a < t < b]
    assert risk_dp and risk_dp[0] - a <= 1.0 + rtf, (a, rtf, stopped.mission.modes)
    # it held: stopped (the RISK_DP ramp: 1.5 s) until the risk manager answered again
    speed = np.hypot(stopped.nu[:, 0], stopped.nu[:, 1])
    held = (stopped.t >= risk_dp[0] + 1.5) & (stopped.t < b)
    assert held.sum() >= 100 and speed[held].max() < 0.05, speed[held].max()
    # the obstacle stayed clear of the hull, throughout, by the mission's clearance. (Where the
    # vehicle meets the ROV depends on the machine: 5 s of wall time are 15-40 s of sim time.
    # On a slow run it resumes early and gives way at the ROV's lane while the ROV passes; the
    # stop 1.5 m short of the lane leaves about 0.8 m between the nose and the ROV.)
    rov = approaches(stopped.scenario.world, stopped.t, stopped.eta)["rov"]
    assert rov.distance > CLEARANCE_M and not rov.collision, rov
    # the mission said why it held, and the control-mode manager reported it on /diagnostics
    cmm = [r for r in node_statuses(stopped.bag, "control_mode_manager")
           if "risk manager silent" in r[2]]
    assert any(a < t < b for t, _l, _m in cmm), cmm
    mm = [r for r in node_statuses(stopped.bag, "mission_manager")
          if "risk_manager_silent" in r[2]]
    assert mm, node_statuses(stopped.bag, "mission_manager")[-3:]
    # and in the mission state's text while it held (the recorded /supervisor/mission_state)
    held = [t for t, h in stopped.mission.holds if h == "risk_manager_silent"]
    assert held and a < held[0] < b, stopped.mission.holds
    assert not any(s.startswith("MissionFailed") for s in stopped.states)
    # back, it did not trust what it had not seen: a risk handling from its first frame, left
    # as any other (the ROV that crossed meanwhile beyond keep_clear_m)
    log = stopped.log("risk_manager")
    assert "risk handling (RISK_DP) until the zone is seen clear" in log, log[-1500:]
