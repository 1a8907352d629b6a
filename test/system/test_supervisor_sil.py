"""System tests of the supervisor in SIL (vortex-sil on the mission scenarios): the full RoboSub
mission with noisy perception, detections injected from outside into a mission whose mission
manager is then killed mid-mission, an obstacle crossing, and a mission that fails (exit code
5). Everything is judged from the recorded bag against the world's ground truth
(test/missionutil.py). (The mission with perfect perception, a lost target retried and a task
timeout skipped run in-process: test_mission_loop.py.)"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from missionutil import (approaches, edited_mission, gave_way, left_buoy, passed_through,
                         signal_node, state_is, when_store_says)
from rosutil import domain_for, processes_in_domain
from vortex_msgs_py import contract as C
from vortex_sim.bag_metrics import read_mission, read_odometry
from vortex_sim.scenario import load_scenario
from conftest import REPO

SCENARIOS = REPO / "test" / "scenarios"
BIN = Path(sys.executable).parent
#: What the checks read: a composed run records only these, so that the recorder (a process of
#: its own, behind DDS) keeps up with a graph running at 20-30x real time.
CHECKED = ["--topics", C.ODOMETRY.name, C.MISSION_STATE.name, C.RISK_STATE.name,
           C.CONTROL_MODE.name, C.WORLD_OBSTACLES.name]


def sil_env(domain: int, tmp: Path) -> dict[str, str]:
    return dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_LOG_DIR=str(tmp / "ros_log"),
                ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", TMPDIR=str(tmp))


class Mission:
    """A vortex-sil run of a mission scenario, recorded, and what the bag says."""

    def __init__(self, scenario, tmp: Path, domain: int, *args: str, kill_when=None) -> None:
        self.scenario = load_scenario(scenario)
        self.bag = tmp / "run.mcap"
        self.domain = domain
        cmd = [str(BIN / "vortex-sil"), "--scenario", str(scenario), "--record", str(self.bag),
               "--json", str(tmp / "run.json"), "--keep-run-dir", *args]
        self.tmp = tmp
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                env=sil_env(domain, tmp))
        self.killed = kill_when(proc, tmp, domain) if kill_when else None
        self.stdout, self.stderr = proc.communicate(timeout=600)
        self.returncode = proc.returncode
        self.left = processes_in_domain(domain)
        if self.bag.exists():
            self.mission = read_mission(self.bag)
            self.t, self.eta, self.nu = read_odometry(self.bag)

    def log(self, node: str = "mission_manager") -> str:
        """The node's log of the run (for the messages of failed assertions)."""
        logs = sorted(self.tmp.glob(f"vortex-sil-*/logs/{node}.log"))
        return logs[-1].read_text()[-4000:] if logs else ""

    @property
    def states(self) -> list[str]:
        """The mission states in order (a respawned mission manager publishes the state it
        resumed in once more: repeats are one)."""
        out: list[str] = []
        for _, s in self.mission.states:
            if not out or out[-1] != s:
                out.append(s)
        return out


def expected_states(scenario) -> list[str]:
    return ["Idle"] + [f"{t.name}/{c}" for t in scenario.mission.tasks for c in t.commands] \
        + ["MissionComplete"]


def check_complete(run: Mission) -> None:
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-2000:]
    assert run.states[-1] == "MissionComplete", run.states[-3:]
    assert "mission: MissionComplete" in run.stdout and "0 lost" in run.stdout, run.stdout
    assert "collision: none" in run.stdout, run.stdout
    assert run.left == []


def inject_detections(proc, tmp: Path, domain: int) -> int:
    """A ``kill_when`` that injects from outside, into a mission run: once the mission
    manager's readers have matched its writers (what is sent before is lost: the topics are
    volatile), gate detections 50 km away until 10.5 s of sim time (before the start), then for
    5 s of wall time 1000 random poses per message at 100 Hz on the gate and buoy topics;
    returns how many far ones it sent."""
    from geometry_msgs.msg import PoseArray
    from test_faults import Injector
    from vortex_msgs_py.convert import pose_array_msg
    inj = Injector(domain)
    pub = {t: inj.node.create_publisher(PoseArray, C.PERCEPTION_CLASSES[t].name,
                                        C.PERCEPTION_CLASSES[t].qos) for t in ("gate", "buoy")}
    rng = np.random.default_rng(1)
    sent = 0
    try:
        inj.wait_for_sim_time(500_000_000, timeout=90)

        def matched() -> bool:
            return all(any(w.node_name == "mission_manager"
                           for w in inj.node.get_subscriptions_info_by_topic(p.topic_name))
                       for p in pub.values())
        assert inj.spin_until(matched, 30.0), "the mission manager's readers did not match"
        assert inj.now_ns() < 9_000_000_000, "matched too late for the far detections"
        far = np.array([[50_000.0, 0.5, 1.0, 0.0], [50_000.0, -1.0, 1.0, 0.0]])
        while inj.now_ns() < 10_500_000_000 and proc.poll() is None:
            pub["gate"].publish(pose_array_msg(inj.now_ns(), far))
            inj.spin_until(lambda: False, 0.01)
            sent += 1
        end = time.monotonic() + 5.0                        # the flood, 5 s of wall time
        while time.monotonic() < end and proc.poll() is None:
            poses = np.column_stack([rng.uniform(-3, 40, (1000, 2)), rng.uniform(0, 4, 1000),
                                     rng.uniform(-3, 3, 1000)])
            for p in pub.values():
                p.publish(pose_array_msg(inj.now_ns(), poses))
            inj.spin_until(lambda: False, 0.01)
    except BaseException:
        proc.kill()
        raise
    finally:
        inj.close()
    return sent


@pytest.fixture(scope="module")
def injected(tmp_path_factory):
    """The short mission (gate, path marker, buoys), every node its own process, recorded with
    /diagnostics, and two faults from outside, one after the other: detections injected (see
    :func:`inject_detections`; the start delayed to 12 s for the far ones), and later, on the
    way to the buoy, the mission manager killed (SIGKILL), which vortex-sil respawns. (Composed,
    the mission manager hears the perception topics from the process's own bus only, and no
    node can be killed alone. The short mission: the injections are over before the gate; the
    full mission's tasks after the buoys, run as processes, cost three times the CPU of the
    composed run of :func:`full`, which the lockstep makes the same run.) ``killed``: (far
    detections sent, the killed pids)."""
    from rosutil import ShmWatch
    tmp = tmp_path_factory.mktemp("injected")
    sc = yaml.safe_load((SCENARIOS / "mission_short.yaml").read_text())
    sc.update(name="injected", mission_start_delay_s=12.0)
    (tmp / "injected.yaml").write_text(yaml.safe_dump(sc))
    shutil.copy(SCENARIOS / sc["mission"], tmp / sc["mission"])
    domain = domain_for("supervisor::injected")
    kill = when_store_says(state_is("TouchBuoys_FollowPath"),
                           signal_node("vortex-mission-manager"))

    def faults(proc, tmp: Path, domain: int) -> tuple[int, list[int] | None]:
        return inject_detections(proc, tmp, domain), kill(proc, tmp, domain)
    shm = ShmWatch(domain)
    run = Mission(tmp / "injected.yaml", tmp, domain, "--processes", *CHECKED,
                  C.DIAGNOSTICS.name, kill_when=faults)
    run.shm_left = shm.leaked()
    return run


@pytest.fixture(scope="module", params=[
    # The RoboSub mission, composed, with noisy perception (0.15 m, 5 deg, 20 % misses, 2 %
    # ghosts per frame and class, a dropout): the world model's case, on layout A's tails. The
    # lockstep makes a composed run the in-process loop's run (test_sil_repeat.py); the
    # mission with perfect perception and both coin flips of both layouts with noise run
    # in-process (test_mission_loop.py), and the README's main job runs mission_heads as
    # processes. (Layout B with noise in SIL once touched the second buoy on its EnterOctagon
    # path, planned again three times: an open finding; in-process it passes.)
    (SCENARIOS / "realistic_a_tails.yaml", ["--composed", *CHECKED])],
    ids=lambda p: Path(p[0]).stem)
def full(request, tmp_path_factory):
    name, how = request.param
    stem = Path(name).stem
    return Mission(name, tmp_path_factory.mktemp(stem), domain_for(f"supervisor::{stem}"), *how)


def test_the_full_mission_completes_with_each_tasks_states_in_order(full):
    check_complete(full)
    # with noise a path may be planned again (FollowPath -> GeneratePath): the first entries
    # in order, every task entered
    order = list(dict.fromkeys(full.states))
    assert order == [s for s in expected_states(full.scenario) if s in order]
    assert all(any(s.startswith(f"{t.name}/") for s in full.states)
               for t in full.scenario.mission.tasks)
    # no risk handling: these runs have no moving obstacle, only ghosts
    assert full.mission.risk_windows() == [] or full.scenario.world.obstacles
    summary = json.loads((full.bag.parent / "run.json").read_text())
    assert summary["mission"] == "MissionComplete" and not summary["collision"]


def test_it_passes_the_small_gate_section_and_touches_the_left_buoy(full):
    check_gate_and_buoy(full)


def check_gate_and_buoy(run: Mission) -> None:
    world = run.scenario.world
    assert passed_through(world, run.eta, "small")
    a = approaches(world, run.t, run.eta)
    marker = world.objects_of("path_marker")[0]
    seen_from = marker.position[:2] + 2.0 * np.array([np.cos(marker.yaw), np.sin(marker.yaw)])
    chosen = left_buoy(world, seen_from)
    assert a[chosen].touched
    assert [n for n, x in a.items() if x.touched] == [chosen]


def test_an_obstacle_crossing_ahead_makes_it_give_way_and_the_leg_completes(tmp_path):
    """The leg towards the octagon with the ROV crossing it (octagon_leg_obstacle.yaml), in SIL:
    the vehicle holds before the ROV's lane, crosses it behind the ROV, keeps clear, and the
    mission completes; judged from the bag against the world's truth."""
    run = Mission(SCENARIOS / "octagon_leg_obstacle.yaml", tmp_path,
                  domain_for("supervisor::obstacle"), "--composed", *CHECKED)
    check_complete(run)
    w = gave_way(run.scenario.world.obstacles[0], run.t, run.eta, run.nu)
    assert w is not None, "the vehicle never crossed the ROV's leg"
    assert w.behind_m > 1.0 and w.held_s >= 5.0, w
    # it held on the mission's DP setpoint (giving way), not for a risk: nothing came into
    # the danger zone
    assert run.mission.risk_windows() == []
    in_effect = [m for t, m in run.mission.modes if t <= w.crossed_t - 40.0][-1:] + \
        [m for t, m in run.mission.modes if w.crossed_t - 40.0 < t <= w.crossed_t]
    assert "DP" in in_effect and "RISK_DP" not in in_effect, run.mission.modes
    a = approaches(run.scenario.world, run.t, run.eta)
    assert a["rov"].distance > 1.0 and not a["rov"].collision, a["rov"]
    assert run.states == expected_states(run.scenario)  # the mission went on where it stopped


def test_a_killed_mission_manager_is_respawned_and_resumes(injected):
    run = injected
    _, killed = run.killed
    assert killed, run.stdout[-2000:]
    check_complete(run)
    assert "respawned: mission_manager (exit code -9)" in run.stdout
    # what the killed process left in /dev/shm is gone with the run (issue 21, item 5: its
    # 9 Fast DDS files stayed, its first process being no longer among the run's)
    assert not run.shm_left, run.shm_left
    # it went on from the stored objective: no task state twice, the states in order
    assert run.states == expected_states(run.scenario), run.log()


def test_a_mission_that_fails_exits_5_naming_the_state(tmp_path):
    sc = edited_mission(tmp_path, EnterGate={"timeout_s": 2.0,
                                             "on_failure": {"retries": 0, "then": "abort"}})
    (tmp_path / "scenario.yaml").write_text(yaml.safe_dump(sc))
    run = Mission(tmp_path / "scenario.yaml", tmp_path, domain_for("supervisor::fail"),
                  "--composed", *CHECKED)
    assert run.returncode == 5
    assert run.states[-3:] == ["Aborting/Hold", "Aborting/Surface",
                               "MissionFailed: EnterGate: timed out after 2 s"]
    assert "the mission ended in 'MissionFailed: EnterGate: timed out after 2 s'" in run.stderr


def test_implausible_and_flooded_detections_are_refused_counted_and_the_mission_completes(
        injected):
    """The short mission with detections injected from outside (and its mission manager killed
    later, on the way to the buoy). The world model refuses them
    (counted, on /diagnostics, with the reason), the mission completes without collision, every
    task's states in order, through the small gate section to the left buoy."""
    sent, _ = injected.killed
    assert sent > 10
    check_complete(injected)
    assert injected.states == expected_states(injected.scenario)
    check_gate_and_buoy(injected)
    # the mission manager's diagnostics: its last values (the counts only grow)
    from mcap.reader import make_reader
    from rclpy.serialization import deserialize_message
    values: dict[str, int] = {}
    with open(injected.bag, "rb") as fh:
        for _s, _c, msg in make_reader(fh).iter_messages(topics=[C.DIAGNOSTICS.name]):
            arr = deserialize_message(msg.data, C.DIAGNOSTICS.msg_type)
            for st in arr.status:
                if "mission_manager" in st.name:
                    for kv in st.values:
                        if kv.key == "frames beyond the rate" or kv.key.startswith("refused"):
                            values[kv.key] = max(values.get(kv.key, 0), int(kv.value))
    # every far message (two detections) was looked at and refused whole, or dropped unread
    # as one frame more than a tick takes (a flood is not more news)
    far = values.get("refused: gate: outside the camera's zone", 0) // 2
    assert far > 0 and far + values.get("frames beyond the rate", 0) >= sent, (sent, values)
    # the flood: 1000 poses a message, refused whole on both topics
    for cls in ("gate", "buoy"):
        assert values.get(f"refused: {cls}: more than 16 detections in one message", 0) >= 1000, \
            values
    # the injector is a writer outside the lockstep rounds: the run says it does not repeat
    stats = sorted(injected.tmp.glob("vortex-sil-*/stats/simulator.json"))
    assert stats, "no simulator stats"
    degraded = json.loads(stats[-1].read_text()).get("lockstep_degraded") or ""
    assert "injector (outside the rounds) published on /perception/" in degraded, degraded
